#include "common/agents/scripted_agent.h"

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>

#include "common/agents/match.h"
#include "common/lux/action_json.h"
#include "common/lux/mapgen.h"
#include "absl/strings/str_cat.h"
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
                       HasSubstr("known: random, idle, ice_miner, lichen_grower")));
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

// Plays `a` (player 0) against `b` until main turn `turns` (or the end);
// fails the test when either agent's action is invalid.
lux::Game PlayUntil(int64_t seed, Agent& a, Agent& b, int turns) {
  absl::StatusOr<lux::Game> made = lux::ResetGame(lux::EnvConfig(), seed);
  EXPECT_OK(made.status());
  lux::Game game = *std::move(made);
  while (!game.done() && game.state().real_env_steps() < turns) {
    const lux::StepResult r = game.Step({a.Act(game, 0), b.Act(game, 1)});
    EXPECT_FALSE(r.failed[0] || r.failed[1])
        << "turn " << game.state().real_env_steps();
  }
  return game;
}

// The rubble within Manhattan distance `radius` of `player`'s factories'
// footprints (factory tiles excluded).
int64_t RubbleNearFactories(const lux::State& s, int player, int radius) {
  int64_t total = 0;
  const lux::Board& b = s.board;
  for (int x = 0; x < b.size; ++x) {
    for (int y = 0; y < b.size; ++y) {
      bool near = false;
      for (const lux::Factory& f : s.factories[player]) {
        const int dx = std::max(0, std::abs(x - f.pos.x) - 1);
        const int dy = std::max(0, std::abs(y - f.pos.y) - 1);
        near |= dx + dy >= 1 && dx + dy <= radius;
      }
      if (near) total += b.rubble[b.Index(x, y)];
    }
  }
  return total;
}

// lichen_grower's economy at turn 300 against ice_miner: every factory
// alive, more robots than ice_miner (lights built from metal, a second heavy
// where the power allows), rubble next to its factories dug away by the
// lights, and lichen growing.
TEST(ScriptedAgentTest, LichenGrowerBuildsClearsAndGrows) {
  for (int64_t seed : {7, 16}) {
    SCOPED_TRACE(seed);
    std::unique_ptr<Agent> a = *MakeScriptedAgent("lichen_grower", 1);
    std::unique_ptr<Agent> b = *MakeScriptedAgent("ice_miner", 2);
    absl::StatusOr<lux::Game> start = lux::ResetGame(lux::EnvConfig(), seed);
    ASSERT_OK(start.status());
    const lux::Game game = PlayUntil(seed, *a, *b, 300);
    const lux::State& s = game.state();
    ASSERT_EQ(s.real_env_steps(), 300);
    EXPECT_EQ(static_cast<int>(s.factories[0].size()), s.board.factories_per_team);
    EXPECT_GT(s.units[0].size(), s.units[1].size() + 2);
    EXPECT_GT(s.stats[0].generation.built.light, 2);
    if (seed == 7) {  // map 16 has no ore near its factories
      EXPECT_GT(s.stats[0].generation.ore.heavy + s.stats[0].generation.ore.light,
                0);
    }
    EXPECT_GT(s.stats[0].destroyed.rubble.light, 200);
    // Rubble near the factories went down: the factories stand where they
    // were placed, so compare with the map's initial rubble around them.
    lux::State initial = s;
    initial.board.rubble = start->state().board.rubble;
    EXPECT_LT(RubbleNearFactories(s, 0, 3),
              RubbleNearFactories(initial, 0, 3) * 3 / 4);
    EXPECT_GT(s.stats[0].generation.lichen, 1000);
  }
}

// lichen_grower wins these maps against ice_miner on either side, all its
// factories alive (it wins most maps, but loses a factory on more than half
// of them: the sweep below measures both).
TEST(ScriptedAgentTest, LichenGrowerBeatsIceMiner) {
  for (int64_t seed : {5, 7, 8}) {
    for (int side = 0; side < 2; ++side) {
      SCOPED_TRACE(absl::StrCat("seed ", seed, " side ", side));
      std::unique_ptr<Agent> us = *MakeScriptedAgent("lichen_grower", 1);
      std::unique_ptr<Agent> them = *MakeScriptedAgent("ice_miner", 2);
      ASSERT_OK_AND_ASSIGN(GameOutcome o,
                           side == 0 ? PlayGame(lux::EnvConfig(), seed, *us, *them)
                                     : PlayGame(lux::EnvConfig(), seed, *them, *us));
      EXPECT_EQ(o.winner, side);
      EXPECT_EQ(o.turns, 1000);  // nobody lost every factory
      EXPECT_FALSE(o.failed[side]);
      EXPECT_EQ(o.factories[side], o.factories_placed[side]);
    }
  }
}

// lichen_grower decides from the state of the turn alone: a fresh agent on a
// game rebuilt from the state without the engine's lichen caches (as a kit
// agent rebuilds it from observations) acts exactly as the one that played
// the game so far.
TEST(ScriptedAgentTest, LichenGrowerIsAFunctionOfTheState) {
  std::unique_ptr<Agent> a = *MakeScriptedAgent("lichen_grower", 1);
  std::unique_ptr<Agent> b = *MakeScriptedAgent("ice_miner", 2);
  ASSERT_OK_AND_ASSIGN(lux::Game game, lux::ResetGame(lux::EnvConfig(), 3));
  int compared = 0;
  while (!game.done() && game.state().real_env_steps() < 250) {
    const lux::PlayerAction mine = a->Act(game, 0);
    if (game.phase() == lux::Phase::kMain) {
      lux::State bare = game.state();
      for (std::vector<lux::Factory>& fs : bare.factories) {
        for (lux::Factory& f : fs) {
          f.grow_lichen_positions.clear();
          f.connected_lichen_positions.clear();
        }
      }
      ASSERT_OK_AND_ASSIGN(lux::Game rebuilt, lux::Game::FromState(bare));
      std::unique_ptr<Agent> fresh = *MakeScriptedAgent("lichen_grower", 9);
      ASSERT_EQ(lux::PlayerActionToJson(fresh->Act(rebuilt, 0), game.phase()),
                lux::PlayerActionToJson(mine, game.phase()))
          << "turn " << game.state().real_env_steps();
      ++compared;
    }
    game.Step({mine, b->Act(game, 1)});
  }
  EXPECT_EQ(compared, 250);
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
  int factories_lost = 0, games_losing_one = 0;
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
      factories_lost += o.factories_placed[side] - o.factories[side];
      games_losing_one += o.factories[side] < o.factories_placed[side];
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
  std::printf("lichen_grower lost %d factories, in %d of %d games\n",
              factories_lost, games_losing_one, 2 * seeds);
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
