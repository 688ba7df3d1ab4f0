// Scripted agents played through the RL action space: their main-phase
// actions are encoded as per-cell choices (rl::EncodeActions) and decoded
// back (rl::DecodeActions), as a rollout against a scripted opponent would
// record and replay them. Checks that an encoded ice_miner still beats idle
// with its factories alive, that the one big loss of the encoding is the
// 95 % transfer cap (with whole-cargo transfers, rl::ActionSpaceOptions, it
// survives a full game against the plain ice_miner); a disabled sweep
// measures the win rates.

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "common/agents/match.h"
#include "common/agents/scripted_agent.h"
#include "common/lux/action.h"
#include "common/lux/config.h"
#include "common/lux/game.h"
#include "common/lux/mapgen.h"
#include "common/rl/actions.h"
#include "common/rl/spec.h"
#include "common/util/status_matchers.h"
#include "gtest/gtest.h"

namespace luxrl::agents {
namespace {

// `inner` with its main-phase actions sent through encode -> decode; bid and
// placement pass through unchanged (the RL space has no choices for them).
class EncodedAgent final : public Agent {
 public:
  explicit EncodedAgent(std::unique_ptr<Agent> inner,
                        bool full_cargo_transfers = false)
      : inner_(std::move(inner)),
        name_("encoded_" + inner_->name()),
        full_cargo_transfers_(full_cargo_transfers) {}

  const std::string& name() const override { return name_; }

  lux::PlayerAction Act(const lux::Game& game, int player) override {
    lux::PlayerAction action = inner_->Act(game, player);
    if (game.phase() != lux::Phase::kMain) return action;
    const int size = game.state().board.size;
    if (!spec_.has_value() || spec_->map_size() != size) {
      rl::ActionSpaceOptions actions;
      actions.whole_cargo_transfers = full_cargo_transfers_;
      absl::StatusOr<rl::Spec> spec =
          rl::Spec::Create(size, rl::DefaultFeatureNames(), actions);
      EXPECT_TRUE(spec.ok()) << spec.status();
      spec_.emplace(*std::move(spec));
    }
    robot_.assign(spec_->num_cells(), rl::RobotChoice{});
    factory_.assign(spec_->num_cells(), rl::kFactoryNoop);
    rl::EncodeActions(*spec_, game, player, action, robot_.data(),
                      factory_.data());
    lux::PlayerAction out =
        rl::DecodeActions(*spec_, game, player, robot_.data(), factory_.data());
    return out;
  }

 private:
  std::unique_ptr<Agent> inner_;
  std::string name_;
  bool full_cargo_transfers_;
  std::optional<rl::Spec> spec_;
  std::vector<rl::RobotChoice> robot_;
  std::vector<int8_t> factory_;
};

std::unique_ptr<Agent> Scripted(const std::string& name, uint64_t seed) {
  absl::StatusOr<std::unique_ptr<Agent>> a = MakeScriptedAgent(name, seed);
  EXPECT_TRUE(a.ok()) << a.status();
  return *std::move(a);
}

std::unique_ptr<Agent> Encoded(const std::string& name, uint64_t seed,
                               bool full_cargo_transfers = false) {
  return std::make_unique<EncodedAgent>(Scripted(name, seed),
                                        full_cargo_transfers);
}

// The encoded ice_miner keeps beating idle from either side, all its
// factories alive (idle's die of thirst, which ends the game early).
TEST(EncodedAgentTest, EncodedIceMinerBeatsIdleAndKeepsItsFactories) {
  for (int64_t seed : {1, 2, 3}) {
    for (int side = 0; side < 2; ++side) {
      SCOPED_TRACE(absl::StrCat("seed ", seed, " side ", side));
      std::unique_ptr<Agent> us = Encoded("ice_miner", 1);
      std::unique_ptr<Agent> them = Scripted("idle", 2);
      ASSERT_OK_AND_ASSIGN(GameOutcome o,
                           side == 0
                               ? PlayGame(lux::EnvConfig(), seed, *us, *them)
                               : PlayGame(lux::EnvConfig(), seed, *them, *us));
      EXPECT_EQ(o.winner, side);
      EXPECT_FALSE(o.failed[side]);
      EXPECT_EQ(o.factories[side], o.factories_placed[side]);
    }
  }
}

// The encoded agents never fail (every decoded action is in space), and a
// robot-less agent encodes to no entries at all.
TEST(EncodedAgentTest, EncodedIdleSendsNothing) {
  ASSERT_OK_AND_ASSIGN(lux::Game game, lux::ResetGame(lux::EnvConfig(), 4));
  EncodedAgent a(Scripted("idle", 1));
  EncodedAgent b(Scripted("idle", 2));
  int main_turns = 0;
  while (!game.done() && main_turns < 20) {
    const lux::JointAction joint = {a.Act(game, 0), b.Act(game, 1)};
    if (game.phase() == lux::Phase::kMain) {
      ++main_turns;
      EXPECT_TRUE(joint[0].main.entries.empty());
      EXPECT_TRUE(joint[1].main.entries.empty());
    }
    const lux::StepResult r = game.Step(joint);
    EXPECT_FALSE(r.failed[0] || r.failed[1]);
  }
  EXPECT_EQ(main_turns, 20);
}

// Against a lasting opponent the encoded agents' factories die: their robots
// hand over "all" of their ice, which the 95 % bucket cannot, and stay on the
// factory forever handing over the last unit (actions.h). With the whole
// cargo movable (env.whole_cargo_transfers), the encoding keeps ice_miner's
// play: it survives a full game against the plain ice_miner on either side.
TEST(EncodedAgentTest, WithFullCargoTransfersEncodedIceMinerKeepsItsFactories) {
  const int64_t seed = 1;
  for (int side = 0; side < 2; ++side) {
    SCOPED_TRACE(absl::StrCat("side ", side));
    std::unique_ptr<Agent> us =
        Encoded("ice_miner", 1, /*full_cargo_transfers=*/true);
    std::unique_ptr<Agent> them = Scripted("ice_miner", 2);
    ASSERT_OK_AND_ASSIGN(GameOutcome o,
                         side == 0
                             ? PlayGame(lux::EnvConfig(), seed, *us, *them)
                             : PlayGame(lux::EnvConfig(), seed, *them, *us));
    EXPECT_EQ(o.turns, 1000);
    EXPECT_FALSE(o.failed[side]);
    EXPECT_EQ(o.factories[side], o.factories_placed[side]);
  }
}

// Behaviour cloning's premise: on the robots where CheckEncoding finds no
// loss, the choices do what the scripted action does. Checked on the engine
// itself: on every turn of two full games (ice_miner vs lichen_grower) where
// no robot of either side loses anything, the step with the decoded choices
// gives the same units (positions, cargo), factories and board as the step
// with the scripted actions; power may differ only by queue costs. The loss
// counts are printed (the report of what the space cannot express).
TEST(EncodedAgentTest, ChoicesWithoutLossDoWhatTheScriptedActionsDo) {
  rl::ActionSpaceOptions actions;
  actions.whole_cargo_transfers = true;
  const lux::EnvConfig config;
  ASSERT_OK_AND_ASSIGN(
      rl::Spec spec,
      rl::Spec::Create(config.map_size, rl::DefaultFeatureNames(), actions));
  int64_t robot_turns = 0, compared_turns = 0, main_turns = 0;
  int64_t losses[rl::kNumEncodingLosses] = {};
  std::vector<rl::RobotChoice> robot(spec.num_cells());
  std::vector<int8_t> factory(spec.num_cells());
  std::vector<rl::EncodingLoss> loss(spec.num_cells());
  for (int64_t seed : {1, 2}) {
    ASSERT_OK_AND_ASSIGN(lux::Game game, lux::ResetGame(config, seed));
    std::unique_ptr<Agent> a = Scripted("ice_miner", seed);
    std::unique_ptr<Agent> b = Scripted("lichen_grower", seed + 1);
    while (!game.done()) {
      const lux::JointAction joint = {a->Act(game, 0), b->Act(game, 1)};
      if (game.phase() != lux::Phase::kMain) {
        game.Step(joint);
        continue;
      }
      ++main_turns;
      lux::JointAction decoded;
      bool lossless = true;
      for (int p = 0; p < 2; ++p) {
        rl::EncodeActions(spec, game, p, joint[p], robot.data(),
                          factory.data());
        rl::CheckEncoding(spec, game, p, joint[p], robot.data(), loss.data());
        robot_turns += static_cast<int64_t>(game.state().units[p].size());
        for (rl::EncodingLoss l : loss) {
          if (l == rl::EncodingLoss::kNone) continue;
          ++losses[static_cast<int>(l)];
          lossless = false;
        }
        decoded[p] =
            rl::DecodeActions(spec, game, p, robot.data(), factory.data());
      }
      if (lossless) {
        ++compared_turns;
        lux::Game with_choices = game;
        with_choices.Step(decoded);
        game.Step(joint);
        const lux::State& want = game.state();
        const lux::State& got = with_choices.state();
        ASSERT_EQ(got.board.rubble, want.board.rubble)
            << "turn " << want.env_steps;
        ASSERT_EQ(got.board.lichen, want.board.lichen)
            << "turn " << want.env_steps;
        for (int p = 0; p < 2; ++p) {
          ASSERT_EQ(got.units[p].size(), want.units[p].size())
              << "turn " << want.env_steps;
          for (const lux::Unit& u : want.units[p]) {
            const lux::Unit* v = with_choices.FindUnit(p, u.id);
            ASSERT_NE(v, nullptr)
                << "turn " << want.env_steps << " unit " << u.id;
            EXPECT_EQ(v->pos.x, u.pos.x) << "unit " << u.id;
            EXPECT_EQ(v->pos.y, u.pos.y) << "unit " << u.id;
            EXPECT_EQ(v->cargo, u.cargo) << "unit " << u.id;
            EXPECT_LE(std::abs(v->power - u.power),
                      config.Robot(u.type).action_queue_power_cost)
                << "unit " << u.id;
          }
          ASSERT_EQ(got.factories[p].size(), want.factories[p].size());
          for (size_t i = 0; i < want.factories[p].size(); ++i) {
            EXPECT_EQ(got.factories[p][i].cargo, want.factories[p][i].cargo);
          }
        }
      } else {
        game.Step(joint);
      }
    }
  }
  std::printf(
      "%lld main-phase turns, %lld robot-turns; %lld turns without "
      "loss compared on the engine\n",
      static_cast<long long>(main_turns), static_cast<long long>(robot_turns),
      static_cast<long long>(compared_turns));
  for (int l = 1; l < rl::kNumEncodingLosses; ++l) {
    std::printf("  %s: %lld robot-turns\n",
                rl::EncodingLossName(static_cast<rl::EncodingLoss>(l)),
                static_cast<long long>(losses[l]));
  }
  // Most turns are exact: the comparison covers most of the games.
  EXPECT_GT(compared_turns, main_turns / 2);
}

// The win-rate sweep of the report (not run by default: 80 games a pair):
//   LUXRL_SWEEP_SEEDS=40 agents_test --gtest_also_run_disabled_tests
//     --gtest_filter='*DISABLED_SweepEncoded*'
// plays, on seeds 0..N-1 and both sides: encoded ice_miner vs idle, encoded
// ice_miner vs ice_miner, encoded lichen_grower vs ice_miner, and the plain
// lichen_grower vs ice_miner as the reference. LUXRL_SWEEP_FULL_TRANSFER=1
// plays the encoded agents with whole-cargo transfers.
TEST(EncodedAgentTest, DISABLED_SweepEncoded) {
  const char* env_seeds = std::getenv("LUXRL_SWEEP_SEEDS");
  const int seeds = env_seeds != nullptr ? std::atoi(env_seeds) : 40;
  const bool full = std::getenv("LUXRL_SWEEP_FULL_TRANSFER") != nullptr;
  struct Pair {
    std::string us;
    bool encoded;
    std::string them;
  };
  for (const Pair& pair :
       std::vector<Pair>{{"ice_miner", true, "idle"},
                         {"ice_miner", true, "ice_miner"},
                         {"lichen_grower", true, "ice_miner"},
                         {"lichen_grower", false, "ice_miner"}}) {
    int win = 0, draw = 0, loss = 0, lost_factories = 0, games_losing_one = 0;
    int64_t lichen_us = 0, lichen_them = 0;
    for (int seed = 0; seed < seeds; ++seed) {
      for (int side = 0; side < 2; ++side) {
        std::unique_ptr<Agent> us = pair.encoded ? Encoded(pair.us, seed, full)
                                                 : Scripted(pair.us, seed);
        std::unique_ptr<Agent> them = Scripted(pair.them, seed + 1);
        ASSERT_OK_AND_ASSIGN(
            GameOutcome o, side == 0
                               ? PlayGame(lux::EnvConfig(), seed, *us, *them)
                               : PlayGame(lux::EnvConfig(), seed, *them, *us));
        const int w = o.winner < 0 ? -1 : (o.winner == side ? 1 : 0);
        (w == 1 ? win : w == 0 ? loss : draw) += 1;
        lost_factories += o.factories_placed[side] - o.factories[side];
        games_losing_one += o.factories[side] < o.factories_placed[side];
        lichen_us += o.lichen[side];
        lichen_them += o.lichen[1 - side];
      }
    }
    std::printf(
        "%s%s vs %s, seeds 0..%d both sides: %d wins, %d draws, %d losses "
        "(win rate %.3f); mean lichen %.0f vs %.0f; lost %d factories in %d "
        "of %d games\n",
        pair.encoded ? (full ? "encoded (full cargo) " : "encoded ") : "",
        pair.us.c_str(), pair.them.c_str(), seeds - 1, win, draw, loss,
        (win + 0.5 * draw) / (2.0 * seeds),
        static_cast<double>(lichen_us) / (2 * seeds),
        static_cast<double>(lichen_them) / (2 * seeds), lost_factories,
        games_losing_one, 2 * seeds);
  }
}

}  // namespace
}  // namespace luxrl::agents
