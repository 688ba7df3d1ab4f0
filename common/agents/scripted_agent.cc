#include "common/agents/scripted_agent.h"

#include <optional>
#include <random>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/rl/actions.h"
#include "common/rl/placement.h"
#include "common/rl/spec.h"
#include "common/util/check.h"

namespace luxrl::agents {
namespace {

// Bid and placement shared by the simple agents: bid 0, the published
// placement heuristic (what training games use).
std::optional<lux::PlayerAction> EarlyPhase(const lux::Game& game, int player) {
  if (game.phase() == lux::Phase::kBid) return lux::MakeBid(0, 0);
  if (game.phase() == lux::Phase::kPlacement) {
    if (!game.IsPlacementTurn(player)) return lux::PlayerAction{};
    return rl::ChoosePlacement(game, player, rl::PlacementConfig{});
  }
  return std::nullopt;
}

class IdleAgent final : public Agent {
 public:
  const std::string& name() const override { return name_; }
  lux::PlayerAction Act(const lux::Game& game, int player) override {
    if (std::optional<lux::PlayerAction> a = EarlyPhase(game, player)) {
      return *a;
    }
    return lux::PlayerAction{};  // an empty action dict: nothing happens
  }

 private:
  const std::string name_ = "idle";
};

class RandomAgent final : public Agent {
 public:
  explicit RandomAgent(uint64_t seed) : rng_(seed) {}
  const std::string& name() const override { return name_; }

  lux::PlayerAction Act(const lux::Game& game, int player) override {
    if (std::optional<lux::PlayerAction> a = EarlyPhase(game, player)) {
      return *a;
    }
    const int size = game.config().map_size;
    if (!spec_.has_value() || spec_->map_size() != size) {
      absl::StatusOr<rl::Spec> made = rl::Spec::Create(size, rl::DefaultFeatureNames());
      LUXRL_CHECK(made.ok());
      spec_.emplace(*std::move(made));
    }
    rl::ComputeMasks(*spec_, game, player, masks_);
    const int cells = spec_->num_cells();
    robot_.assign(static_cast<size_t>(cells), rl::RobotChoice{});
    factory_.assign(static_cast<size_t>(cells), 0);
    for (int c = 0; c < cells; ++c) {
      if (masks_.robot[c] != 0) robot_[c] = SampleRobot(masks_.robot[c]);
      if (masks_.factory[c] != 0) {
        factory_[c] = static_cast<int8_t>(
            SampleBits(masks_.factory[c], 0, rl::kFactoryActions));
      }
    }
    return rl::DecodeActions(*spec_, game, player, robot_.data(),
                             factory_.data());
  }

 private:
  // A uniform index among the set bits [offset, offset + n) of `bits`
  // (relative to offset); 0 when none is set.
  int SampleBits(uint32_t bits, int offset, int n) {
    int allowed = 0;
    for (int i = 0; i < n; ++i) allowed += (bits >> (offset + i)) & 1u;
    if (allowed == 0) return 0;
    int k = std::uniform_int_distribution<int>(0, allowed - 1)(rng_);
    for (int i = 0; i < n; ++i) {
      if (((bits >> (offset + i)) & 1u) != 0 && k-- == 0) return i;
    }
    return 0;
  }
  int Count(uint32_t bits, int component) const {
    int allowed = 0;
    for (int i = 0; i < rl::kRobotComponentSize[component]; ++i) {
      allowed += (bits >> (rl::kRobotComponentOffset[component] + i)) & 1u;
    }
    return allowed;
  }
  int Sample(uint32_t bits, int component) {
    return SampleBits(bits, rl::kRobotComponentOffset[component],
                      rl::kRobotComponentSize[component]);
  }

  // Uniform over joint actions: a type is drawn in proportion to the joint
  // actions it has (a move: its directions; a transfer: directions x
  // amounts x resources; the others: 1), then each component uniformly.
  rl::RobotChoice SampleRobot(uint32_t bits) {
    using rl::RobotComponent;
    const int type_c = static_cast<int>(RobotComponent::kType);
    std::vector<double> weights(rl::kRobotActionTypes, 0.0);
    for (int t = 0; t < rl::kRobotActionTypes; ++t) {
      if (((bits >> (rl::kRobotComponentOffset[type_c] + t)) & 1u) == 0) {
        continue;
      }
      double w = 1;
      if (t == rl::kRobotMove) {
        w = Count(bits, static_cast<int>(RobotComponent::kMoveDirection));
      } else if (t == rl::kRobotTransfer) {
        w = static_cast<double>(
                Count(bits, static_cast<int>(RobotComponent::kTransferDirection))) *
            Count(bits, static_cast<int>(RobotComponent::kAmount)) *
            Count(bits, static_cast<int>(RobotComponent::kResource));
      }
      weights[t] = std::max(w, 1.0);
    }
    rl::RobotChoice choice;
    choice.type = static_cast<int8_t>(
        std::discrete_distribution<int>(weights.begin(), weights.end())(rng_));
    choice.move_direction = static_cast<int8_t>(
        Sample(bits, static_cast<int>(RobotComponent::kMoveDirection)));
    choice.transfer_direction = static_cast<int8_t>(
        Sample(bits, static_cast<int>(RobotComponent::kTransferDirection)));
    choice.amount =
        static_cast<int8_t>(Sample(bits, static_cast<int>(RobotComponent::kAmount)));
    choice.resource = static_cast<int8_t>(
        Sample(bits, static_cast<int>(RobotComponent::kResource)));
    return choice;
  }

  const std::string name_ = "random";
  std::mt19937_64 rng_;
  std::optional<rl::Spec> spec_;
  rl::ActionMasks masks_;
  std::vector<rl::RobotChoice> robot_;
  std::vector<int8_t> factory_;
};

}  // namespace

const std::vector<std::string>& ScriptedAgentNames() {
  static const auto* names = new std::vector<std::string>{"random", "idle"};
  return *names;
}

absl::StatusOr<std::unique_ptr<Agent>> MakeScriptedAgent(const std::string& name,
                                                        uint64_t seed) {
  if (name == "random") return std::make_unique<RandomAgent>(seed);
  if (name == "idle") return std::make_unique<IdleAgent>();
  return absl::InvalidArgumentError(
      absl::StrCat("unknown scripted agent \"", name, "\" (known: ",
                   absl::StrJoin(ScriptedAgentNames(), ", "), ")"));
}

}  // namespace luxrl::agents
