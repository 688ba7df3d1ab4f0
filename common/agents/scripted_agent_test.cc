#include "common/agents/scripted_agent.h"

#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "common/agents/match.h"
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

// The win-rate sweep of the report (not run by default: 400 games):
//   LUXRL_SWEEP_OPPONENT=ice_miner LUXRL_SWEEP_SEEDS=200 agents_test
//     --gtest_also_run_disabled_tests --gtest_filter='*DISABLED_Sweep*'
// plays lichen_grower against the opponent on seeds 0..N-1, on both sides.
TEST(ScriptedAgentTest, DISABLED_SweepLichenGrower) {
  const char* env_opponent = std::getenv("LUXRL_SWEEP_OPPONENT");
  const char* env_seeds = std::getenv("LUXRL_SWEEP_SEEDS");
  const char* env_first = std::getenv("LUXRL_SWEEP_FIRST");
  const std::string opponent = env_opponent ? env_opponent : "ice_miner";
  const int seeds = env_seeds ? std::atoi(env_seeds) : 200;
  const int first = env_first ? std::atoi(env_first) : 0;
  int win = 0, draw = 0, loss = 0;
  int64_t lichen_us = 0, lichen_them = 0;
  for (int seed = first; seed < first + seeds; ++seed) {
    for (int side = 0; side < 2; ++side) {
      ASSERT_OK_AND_ASSIGN(std::unique_ptr<Agent> us,
                           MakeScriptedAgent("lichen_grower", seed));
      ASSERT_OK_AND_ASSIGN(std::unique_ptr<Agent> them,
                           MakeScriptedAgent(opponent, seed + 1));
      ASSERT_OK_AND_ASSIGN(
          GameOutcome o,
          side == 0 ? PlayGame(lux::EnvConfig(), seed, *us, *them)
                    : PlayGame(lux::EnvConfig(), seed, *them, *us));
      const int w = o.winner < 0 ? -1 : (o.winner == side ? 1 : 0);
      (w == 1 ? win : w == 0 ? loss : draw) += 1;
      lichen_us += o.lichen[side];
      lichen_them += o.lichen[1 - side];
      if (std::getenv("LUXRL_SWEEP_VERBOSE") != nullptr) {
        std::printf("seed %d side %d: %lld vs %lld turns %d factories %d/%d%s\n",
                    seed, side, static_cast<long long>(o.lichen[side]),
                    static_cast<long long>(o.lichen[1 - side]), o.turns,
                    o.factories[side], o.factories_placed[side],
                    w == 1 ? "" : w == 0 ? "  LOSS" : "  DRAW");
      }
    }
  }
  std::printf("lichen_grower vs %s over seeds %d..%d, both sides: %d wins, %d "
              "draws, %d losses (win rate %.3f); mean lichen %.0f vs %.0f\n",
              opponent.c_str(), first, first + seeds - 1, win, draw, loss,
              (win + 0.5 * draw) / (win + draw + loss),
              static_cast<double>(lichen_us) / (2 * seeds),
              static_cast<double>(lichen_them) / (2 * seeds));
}

// Debug aid: prints lichen_grower's economy every LUXRL_TRACE_EVERY turns on
// map LUXRL_TRACE_SEED against ice_miner.
TEST(ScriptedAgentTest, DISABLED_TraceLichenGrower) {
  const char* env_seed = std::getenv("LUXRL_TRACE_SEED");
  const char* env_every = std::getenv("LUXRL_TRACE_EVERY");
  const int seed = env_seed ? std::atoi(env_seed) : 0;
  const int every = env_every ? std::atoi(env_every) : 25;
  ASSERT_OK_AND_ASSIGN(lux::Game game, lux::ResetGame(lux::EnvConfig(), seed));
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<Agent> a,
                       MakeScriptedAgent("lichen_grower", 1));
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<Agent> b, MakeScriptedAgent("ice_miner", 2));
  while (!game.done()) {
    game.Step({a->Act(game, 0), b->Act(game, 1)});
    const lux::State& s = game.state();
    if (s.real_env_steps() < 0 || s.real_env_steps() % every != 0) continue;
    std::printf("turn %d\n", s.real_env_steps());
    for (const lux::Factory& f : s.factories[0]) {
      std::printf("  F%d (%d,%d) w%d m%d ice%d ore%d p%d grow%zu conn%zu\n", f.id,
                  f.pos.x, f.pos.y, f.cargo.water, f.cargo.metal, f.cargo.ice,
                  f.cargo.ore, f.power, f.grow_lichen_positions.size(),
                  f.connected_lichen_positions.size());
    }
    for (const lux::Unit& u : s.units[0]) {
      std::printf("  U%d %c (%d,%d) p%d ice%d ore%d q%zu", u.id,
                  u.type == lux::UnitType::kHeavy ? 'H' : 'L', u.pos.x, u.pos.y,
                  u.power, u.cargo.ice, u.cargo.ore, u.action_queue.size());
      if (!u.action_queue.empty()) {
        std::printf(" [%d %d %d %d n%d]",
                    static_cast<int>(u.action_queue[0].type),
                    static_cast<int>(u.action_queue[0].direction),
                    static_cast<int>(u.action_queue[0].resource),
                    static_cast<int>(u.action_queue[0].amount),
                    static_cast<int>(u.action_queue[0].n));
      }
      std::printf("\n");
    }
  }
}

}  // namespace
}  // namespace luxrl::agents
