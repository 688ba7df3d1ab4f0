#include "common/agents/scripted_agent.h"

#include <memory>

#include "common/lux/mapgen.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::agents {
namespace {

using ::luxrl::StatusIs;
using ::testing::HasSubstr;

TEST(ScriptedAgentTest, UnknownNamesListTheKnownOnes) {
  EXPECT_THAT(MakeScriptedAgent("genius", 1).status(),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("known: random, idle, ice_miner")));
  for (const std::string& name : ScriptedAgentNames()) {
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<Agent> a, MakeScriptedAgent(name, 1));
    EXPECT_EQ(a->name(), name);
  }
}

// idle places its factories and then never acts: no unit is ever built.
TEST(ScriptedAgentTest, IdleOnlyPlacesFactories) {
  ASSERT_OK_AND_ASSIGN(lux::Game game, lux::ResetGame(lux::EnvConfig(), 11));
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<Agent> a, MakeScriptedAgent("idle", 1));
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<Agent> b, MakeScriptedAgent("idle", 2));
  int main_turns = 0;
  while (!game.done() && main_turns < 50) {
    const lux::StepResult r = game.Step({a->Act(game, 0), b->Act(game, 1)});
    EXPECT_FALSE(r.failed[0] || r.failed[1]);
    if (game.phase() == lux::Phase::kMain) ++main_turns;
  }
  ASSERT_EQ(main_turns, 50);
  for (int p = 0; p < 2; ++p) {
    EXPECT_EQ(game.state().factories[p].size(),
              static_cast<size_t>(game.state().board.factories_per_team));
    EXPECT_TRUE(game.state().units[p].empty());
  }
}

// random acts (robots get built and moved) without ever failing, and its
// choices are a function of its seed.
TEST(ScriptedAgentTest, RandomActsValidlyAndReproducibly) {
  auto play = [](uint64_t seed) {
    absl::StatusOr<lux::Game> made = lux::ResetGame(lux::EnvConfig(), 5);
    EXPECT_OK(made.status());
    lux::Game game = *std::move(made);
    std::unique_ptr<Agent> a = *MakeScriptedAgent("random", seed);
    std::unique_ptr<Agent> b = *MakeScriptedAgent("random", seed + 1);
    int units_seen = 0;
    for (int step = 0; step < 120 && !game.done(); ++step) {
      const lux::StepResult r = game.Step({a->Act(game, 0), b->Act(game, 1)});
      EXPECT_FALSE(r.failed[0] || r.failed[1]) << "step " << step;
      units_seen = std::max<int>(units_seen, game.state().units[0].size() +
                                                 game.state().units[1].size());
    }
    return std::make_pair(units_seen, game.state().env_steps);
  };
  const auto first = play(7);
  EXPECT_GT(first.first, 0);
  EXPECT_EQ(play(7), first);
}

}  // namespace
}  // namespace luxrl::agents
