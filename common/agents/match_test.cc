#include "common/agents/match.h"

#include <memory>

#include "common/util/status_matchers.h"
#include "gtest/gtest.h"

namespace luxrl::agents {
namespace {

TEST(WilsonIntervalTest, KnownValues) {
  // 8 of 10: the textbook interval [0.490, 0.943].
  const Interval i = WilsonInterval(8, 10);
  EXPECT_NEAR(i.low, 0.4902, 1e-4);
  EXPECT_NEAR(i.high, 0.9433, 1e-4);
  // All or nothing stays inside [0, 1] and is not a point.
  const Interval none = WilsonInterval(0, 20);
  EXPECT_EQ(none.low, 0.0);
  EXPECT_NEAR(none.high, 0.1611, 1e-4);
  const Interval all = WilsonInterval(20, 20);
  EXPECT_NEAR(all.low, 0.8389, 1e-4);
  EXPECT_EQ(all.high, 1.0);
  const Interval empty = WilsonInterval(0, 0);
  EXPECT_EQ(empty.low, 0.0);
  EXPECT_EQ(empty.high, 1.0);
}

// A whole game of random against idle: it ends (the factories of both run
// dry: neither waters enough), the outcome is consistent with the final
// state and the same for the same seeds.
TEST(PlayGameTest, RandomAgainstIdleEndsConsistently) {
  auto play = [] {
    std::unique_ptr<Agent> a = *MakeScriptedAgent("random", 3);
    std::unique_ptr<Agent> b = *MakeScriptedAgent("idle", 4);
    return PlayGame(lux::EnvConfig(), 21, *a, *b);
  };
  ASSERT_OK_AND_ASSIGN(GameOutcome o, play());
  for (int p = 0; p < 2; ++p) {
    // Failing at the end here means losing the last factory.
    EXPECT_EQ(o.failed[p], o.factories[p] == 0) << "player " << p;
  }
  EXPECT_GT(o.turns, 100);
  EXPECT_LE(o.turns, 1000);
  EXPECT_EQ(o.winner, o.rewards[0] > o.rewards[1]   ? 0
                      : o.rewards[1] > o.rewards[0] ? 1
                                                    : -1);
  // The idle side never waters: it grows no lichen.
  EXPECT_EQ(o.lichen[1], 0);
  ASSERT_OK_AND_ASSIGN(GameOutcome again, play());
  EXPECT_EQ(again.turns, o.turns);
  EXPECT_EQ(again.rewards, o.rewards);
  EXPECT_EQ(again.lichen, o.lichen);
}

}  // namespace
}  // namespace luxrl::agents
