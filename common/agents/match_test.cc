#include "common/agents/match.h"

#include <memory>

#include "common/lux/action_json.h"
#include "common/lux/mapgen.h"
#include "common/lux/obs_json.h"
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

// ice_miner feeds its factories: against idle it outlives idle's factories
// (the game ends when a side has none, here about turn 150), and against
// itself both sides keep every factory for all 1000 turns.
TEST(IceMinerTest, KeepsItsFactoriesAlive) {
  constexpr int kSeeds = 10;
  int full_games = 0;
  for (int seed = 0; seed < kSeeds; ++seed) {
    SCOPED_TRACE(seed);
    std::unique_ptr<Agent> miner = *MakeScriptedAgent("ice_miner", 1);
    std::unique_ptr<Agent> idle = *MakeScriptedAgent("idle", 2);
    ASSERT_OK_AND_ASSIGN(GameOutcome o,
                         PlayGame(lux::EnvConfig(), seed, *miner, *idle));
    EXPECT_EQ(o.winner, 0);
    EXPECT_EQ(o.factories[0], o.factories_placed[0]);
    EXPECT_EQ(o.factories[1], 0);

    std::unique_ptr<Agent> other = *MakeScriptedAgent("ice_miner", 3);
    ASSERT_OK_AND_ASSIGN(GameOutcome self,
                         PlayGame(lux::EnvConfig(), seed, *miner, *other));
    if (self.turns == 1000 && self.factories == self.factories_placed) {
      ++full_games;
    }
  }
  EXPECT_GE(full_games, 9) << "of " << kSeeds;
}

// A game written as a replay replays in the engine to the same end: every
// observation, the turn count and the rewards.
TEST(PlayGameTest, ReplayRoundTrips) {
  std::unique_ptr<Agent> a = *MakeScriptedAgent("ice_miner", 1);
  std::unique_ptr<Agent> b = *MakeScriptedAgent("random", 2);
  nlohmann::ordered_json replay;
  ASSERT_OK_AND_ASSIGN(GameOutcome o,
                       PlayGame(lux::EnvConfig(), 8, *a, *b, &replay));
  EXPECT_EQ(replay["metadata"]["players"]["player_0"], "ice_miner");
  const nlohmann::ordered_json loaded =
      nlohmann::ordered_json::parse(replay.dump());
  const auto& actions = loaded.at("actions");
  const auto& observations = loaded.at("observations");
  ASSERT_EQ(observations.size(), actions.size() + 1);
  ASSERT_OK_AND_ASSIGN(
      lux::Game game,
      lux::ResetGame(lux::EnvConfig(), loaded["metadata"]["seed"].get<int64_t>()));
  nlohmann::ordered_json previous = lux::FullObservation(game.state());
  ASSERT_EQ(previous, observations[0]);
  lux::StepResult r;
  for (size_t k = 0; k < actions.size(); ++k) {
    ASSERT_FALSE(game.done()) << k;
    ASSERT_OK_AND_ASSIGN(lux::JointAction joint,
                         lux::JointActionFromJson(actions[k], game.phase(),
                                                  lux::EnvConfig()));
    r = game.Step(joint);
    ASSERT_EQ(lux::ChangeObservation(game.state(), previous),
              observations[k + 1])
        << "step " << k;
    previous = lux::FullObservation(game.state());
  }
  EXPECT_TRUE(game.done());
  EXPECT_EQ(r.rewards, o.rewards);
  EXPECT_EQ(game.state().real_env_steps(), o.turns);
}

}  // namespace
}  // namespace luxrl::agents
