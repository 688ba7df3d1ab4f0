#include "common/agents/scripted_agent.h"

#include <algorithm>
#include <cstdlib>
#include <limits>
#include <map>
#include <optional>
#include <random>
#include <set>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/rl/actions.h"
#include "common/rl/placement.h"
#include "common/rl/spec.h"
#include "common/util/check.h"

namespace luxrl::agents {
namespace {

// The scripted agents place with the published heuristic.
std::optional<lux::PlayerAction> EarlyPhase(const lux::Game& game, int player) {
  return BidOrPlacement(game, player, rl::PlacementConfig{});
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


// ice_miner: every factory keeps one heavy robot that digs the ice tile
// nearest to it and brings the ice home; a factory waters its lichen only
// when its water covers the upkeep of every remaining turn. Stateless: each
// turn is planned from the state alone.
class IceMinerAgent final : public Agent {
 public:
  const std::string& name() const override { return name_; }

  lux::PlayerAction Act(const lux::Game& game, int player) override {
    if (std::optional<lux::PlayerAction> a = EarlyPhase(game, player)) {
      return *a;
    }
    const lux::State& s = game.state();
    lux::PlayerAction action;
    occupied_.clear();
    for (int p = 0; p < lux::kNumPlayers; ++p) {
      for (const lux::Unit& u : s.units[p]) occupied_.insert(Key(u.pos));
    }
    // Opponent factory tiles cannot be entered.
    blocked_.clear();
    for (const lux::Factory& f : s.factories[1 - player]) {
      for (int dx = -1; dx <= 1; ++dx) {
        for (int dy = -1; dy <= 1; ++dy) {
          blocked_.insert(Key({f.pos.x + dx, f.pos.y + dy}));
        }
      }
    }
    std::set<int> claimed_ice;
    std::vector<int> robots_of(s.factories[player].size(), 0);
    // A robot's home is the factory that built it (it spawns on its
    // centre); a robot whose home is gone adopts the nearest.
    std::map<int32_t, int> factory_index;
    for (size_t i = 0; i < s.factories[player].size(); ++i) {
      factory_index[s.factories[player][i].id] = static_cast<int>(i);
    }
    for (const lux::Unit& u : s.units[player]) {
      auto known = home_of_.find(u.id);
      if (known == home_of_.end() || factory_index.count(known->second) == 0) {
        const int nearest = NearestFactory(s, player, u.pos);
        if (nearest < 0) continue;
        known = home_of_.insert_or_assign(
                            u.id, s.factories[player][static_cast<size_t>(nearest)].id)
                    .first;
      }
      const int home = factory_index.at(known->second);
      ++robots_of[static_cast<size_t>(home)];
      const lux::Factory& f = s.factories[player][static_cast<size_t>(home)];
      const std::optional<lux::UnitAction> next =
          PlanRobot(game, u, f, claimed_ice);
      if (!next.has_value()) continue;
      if (!u.action_queue.empty() && SameIntent(u.action_queue.front(), *next)) {
        continue;  // re-sending a queue costs power
      }
      action.main.entries.push_back(lux::MakeQueueEntry(u.id, {*next}));
    }
    const lux::UnitConfig& heavy = s.config.Robot(lux::UnitType::kHeavy);
    const int remaining =
        s.config.max_episode_length - std::max(0, s.real_env_steps());
    for (size_t i = 0; i < s.factories[player].size(); ++i) {
      const lux::Factory& f = s.factories[player][i];
      if (robots_of[i] == 0 && f.cargo.metal >= heavy.metal_cost &&
          f.power >= heavy.power_cost && game.UnitAt(f.pos.x, f.pos.y) == nullptr) {
        action.main.entries.push_back(
            lux::MakeFactoryEntry(f.id, lux::FactoryAction::kBuildHeavy));
        continue;
      }
      const int factor = s.config.lichen_watering_cost_factor;
      const int cost =
          (static_cast<int>(f.grow_lichen_positions.size()) + factor - 1) /
          factor;
      if (f.cargo.water - cost >=
          (remaining + 1) * s.config.factory_water_consumption + 1) {
        action.main.entries.push_back(
            lux::MakeFactoryEntry(f.id, lux::FactoryAction::kWater));
      }
    }
    return action;
  }

 private:
  static int Key(lux::Pos p) { return p.x * 4096 + p.y; }
  static int Manhattan(lux::Pos a, lux::Pos b) {
    return std::abs(a.x - b.x) + std::abs(a.y - b.y);
  }
  static bool OnFactory(lux::Pos p, const lux::Factory& f) {
    return std::abs(p.x - f.pos.x) <= 1 && std::abs(p.y - f.pos.y) <= 1;
  }
  // The nearest factory tile to p.
  static lux::Pos NearestFactoryTile(lux::Pos p, const lux::Factory& f) {
    return {std::clamp(p.x, f.pos.x - 1, f.pos.x + 1),
            std::clamp(p.y, f.pos.y - 1, f.pos.y + 1)};
  }
  static int NearestFactory(const lux::State& s, int player, lux::Pos p) {
    int best = -1, best_d = std::numeric_limits<int>::max();
    for (size_t i = 0; i < s.factories[player].size(); ++i) {
      const int d = Manhattan(p, s.factories[player][i].pos);
      if (d < best_d) {
        best_d = d;
        best = static_cast<int>(i);
      }
    }
    return best;
  }
  static bool SameIntent(const lux::UnitAction& queued,
                         const lux::UnitAction& next) {
    return queued.type == next.type && queued.direction == next.direction &&
           queued.resource == next.resource;
  }

  // The ice tile nearest to the factory not claimed by another robot.
  std::optional<lux::Pos> TargetIce(const lux::State& s, const lux::Factory& f,
                                    std::set<int>& claimed) const {
    const lux::Board& b = s.board;
    std::optional<lux::Pos> best;
    int best_d = std::numeric_limits<int>::max();
    for (int x = 0; x < b.size; ++x) {
      for (int y = 0; y < b.size; ++y) {
        if (b.ice[static_cast<size_t>(x * b.size + y)] == 0) continue;
        const lux::Pos p{x, y};
        if (claimed.count(Key(p)) != 0 || blocked_.count(Key(p)) != 0) continue;
        const int d = Manhattan(p, NearestFactoryTile(p, f));
        if (d < best_d) {
          best_d = d;
          best = p;
        }
      }
    }
    if (best.has_value()) claimed.insert(Key(*best));
    return best;
  }

  // One step toward `to`: the free neighbour that gets closer with the
  // least rubble; nullopt when none (wait).
  std::optional<int> StepToward(const lux::State& s, lux::Pos from,
                                lux::Pos to) {
    std::optional<int> best;
    int best_rubble = std::numeric_limits<int>::max();
    const int d0 = Manhattan(from, to);
    for (int dir = 1; dir <= 4; ++dir) {
      const lux::Pos n{from.x + lux::kDeltaX[dir], from.y + lux::kDeltaY[dir]};
      if (!s.board.OnMap(n.x, n.y) || Manhattan(n, to) >= d0) continue;
      if (occupied_.count(Key(n)) != 0 || blocked_.count(Key(n)) != 0) continue;
      const int rubble = s.board.rubble[static_cast<size_t>(n.x * s.board.size + n.y)];
      if (rubble < best_rubble) {
        best_rubble = rubble;
        best = dir;
      }
    }
    if (best.has_value()) {
      // The tile is taken for this turn; the robot's own tile frees up.
      occupied_.erase(Key(from));
      occupied_.insert(Key({from.x + lux::kDeltaX[*best],
                            from.y + lux::kDeltaY[*best]}));
    }
    return best;
  }

  std::optional<lux::UnitAction> PlanRobot(const lux::Game& game,
                                           const lux::Unit& u,
                                           const lux::Factory& f,
                                           std::set<int>& claimed) {
    const lux::State& s = game.state();
    const lux::UnitConfig& cfg = s.config.Robot(u.type);
    const std::optional<lux::Pos> ice = TargetIce(s, f, claimed);
    const lux::Pos home = NearestFactoryTile(u.pos, f);
    const int back = Manhattan(u.pos, home);
    // Enough for the way home over average rubble and a queue update.
    const int reserve = back * (cfg.move_cost + 20) + 3 * cfg.action_queue_power_cost;
    if (OnFactory(u.pos, f)) {
      if (u.cargo.ice > 0) {
        return lux::MakeTransfer(0, /*resource=*/0, u.cargo.ice);
      }
      const int want = cfg.battery_capacity / 2 - u.power;
      if (want > 0 && f.power > 0) {
        return lux::MakePickup(/*resource=*/4, std::min(want, f.power));
      }
    } else if (u.cargo.ice >= cfg.cargo_space / 2 || u.power < reserve + cfg.dig_cost) {
      if (std::optional<int> dir = StepToward(s, u.pos, home)) {
        return lux::MakeMove(*dir);
      }
      return std::nullopt;
    }
    if (!ice.has_value()) return std::nullopt;
    if (u.pos == *ice) {
      return u.power >= cfg.dig_cost + cfg.action_queue_power_cost
                 ? std::optional<lux::UnitAction>(lux::MakeDig(0, 50))
                 : std::nullopt;
    }
    if (std::optional<int> dir = StepToward(s, u.pos, *ice)) {
      return lux::MakeMove(*dir);
    }
    return std::nullopt;
  }

  const std::string name_ = "ice_miner";
  std::set<int> occupied_, blocked_;
  std::map<int32_t, int32_t> home_of_;  // robot id -> factory id
};

}  // namespace

std::optional<lux::PlayerAction> BidOrPlacement(
    const lux::Game& game, int player, const rl::PlacementConfig& placement) {
  if (game.phase() == lux::Phase::kBid) return lux::MakeBid(0, 0);
  if (game.phase() == lux::Phase::kPlacement) {
    if (!game.IsPlacementTurn(player)) return lux::PlayerAction{};
    return rl::ChoosePlacement(game, player, placement);
  }
  return std::nullopt;
}

const std::vector<std::string>& ScriptedAgentNames() {
  static const auto* names = new std::vector<std::string>{"random", "idle",
                                                         "ice_miner"};
  return *names;
}

absl::StatusOr<std::unique_ptr<Agent>> MakeScriptedAgent(const std::string& name,
                                                        uint64_t seed) {
  if (name == "random") return std::make_unique<RandomAgent>(seed);
  if (name == "idle") return std::make_unique<IdleAgent>();
  if (name == "ice_miner") return std::make_unique<IceMinerAgent>();
  return absl::InvalidArgumentError(
      absl::StrCat("unknown scripted agent \"", name, "\" (known: ",
                   absl::StrJoin(ScriptedAgentNames(), ", "), ")"));
}

}  // namespace luxrl::agents
