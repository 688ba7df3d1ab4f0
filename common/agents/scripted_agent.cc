#include "common/agents/scripted_agent.h"

#include <algorithm>
#include <cmath>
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

// Geometry and queue helpers both miners share.
int Manhattan(lux::Pos a, lux::Pos b) {
  return std::abs(a.x - b.x) + std::abs(a.y - b.y);
}
bool OnFactory(lux::Pos p, const lux::Factory& f) {
  return std::abs(p.x - f.pos.x) <= 1 && std::abs(p.y - f.pos.y) <= 1;
}
// The factory tile nearest to p.
lux::Pos NearestFactoryTile(lux::Pos p, const lux::Factory& f) {
  return {std::clamp(p.x, f.pos.x - 1, f.pos.x + 1),
          std::clamp(p.y, f.pos.y - 1, f.pos.y + 1)};
}
int DistToFactory(lux::Pos p, const lux::Factory& f) {
  return Manhattan(p, NearestFactoryTile(p, f));
}
// The own factory whose centre is nearest to p (index; ties to the lower
// index), -1 when there is none.
int NearestFactory(const lux::State& s, int player, lux::Pos p) {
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
// Whether a queued action already does what `next` would (amounts aside).
bool SameIntent(const lux::UnitAction& queued, const lux::UnitAction& next) {
  return queued.type == next.type && queued.direction == next.direction &&
         queued.resource == next.resource;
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


// lichen_grower: grows lichen on an economy of ice, ore and cleared rubble.
// Every decision is derived from the state of the turn (no memory; the
// lichen sets are recomputed from the board, since observations lack the
// engine's caches), so an agent rebuilt from the observations each turn
// plays the same game:
//   * placement: the improved heuristic (rubble and enemy distance count);
//   * a robot's home is its nearest own factory (centre, Manhattan; ties to
//     the older factory); a factory mines its own resource tiles (those
//     nearest to it) within reach, else the nearest ones;
//   * heavies: the first opens on ore when ore is near (for a second heavy),
//     then mines ice, or ore while the water is plentiful; the second mines
//     ore; the third ice. Another heavy is built only on spare power (power,
//     not metal, limits how many can dig) and leaves the first its refill;
//   * lights (built from the metal while there is rubble to clear, as many
//     as the base power and the lichen's power keep busy): one mines ore when
//     no heavy does, the others dig away the rubble on the edge of the area
//     the factory's lichen can reach, so that it can spread; with nothing
//     left to clear they mine; idle, they keep off the factory tiles, which
//     the miners need;
//   * a factory waters while its water stays above a buffer (kWaterBuffer
//     turns of upkeep, the remaining turns' upkeep near the end, or always
//     all of it when no heavy mines ice for it).
class LichenGrowerAgent final : public Agent {
 public:
  const std::string& name() const override { return name_; }

  lux::PlayerAction Act(const lux::Game& game, int player) override {
    rl::PlacementConfig placement;
    placement.policy = rl::PlacementPolicy::kImproved;
    if (std::optional<lux::PlayerAction> a =
            BidOrPlacement(game, player, placement)) {
      return *a;
    }
    Prepare(game, player);
    lux::PlayerAction action;
    const lux::State& s = game.state();
    const std::vector<lux::Factory>& factories = s.factories[player];
    if (factories.empty()) return action;

    // Factory builds first: a build reserves the centre tile (it always is,
    // see Prepare), so nothing plans to move there.
    for (size_t i = 0; i < factories.size(); ++i) {
      if (std::optional<lux::FactoryAction> fa = PlanFactory(game, player, i)) {
        action.main.entries.push_back(
            lux::MakeFactoryEntry(factories[i].id, *fa));
      }
    }
    // Robots: stationary ones (digging at their target, picking up) are
    // planned first so that the movers route around them.
    std::vector<Plan> plans;
    for (size_t i = 0; i < factories.size(); ++i) {
      PlanHome(game, player, i, plans);
    }
    for (const Plan& p : plans) {
      const lux::Unit& u = *p.unit;
      if (!p.action.has_value()) {
        // Staying: a move left in the queue (one that lacked power) must not
        // run into a tile that another robot was given.
        if (!u.action_queue.empty() &&
            u.action_queue.front().action_type() == lux::ActionType::kMove &&
            u.action_queue.front().direction != 0 &&
            u.power >= s.config.Robot(u.type).action_queue_power_cost) {
          action.main.entries.push_back(lux::MakeQueueEntry(u.id, {}));
        }
        continue;
      }
      if (!u.action_queue.empty() && SameIntent(u.action_queue.front(), *p.action)) {
        continue;  // re-sending a queue costs power
      }
      action.main.entries.push_back(lux::MakeQueueEntry(u.id, {*p.action}));
    }
    return action;
  }

 private:
  enum class Role { kIce, kOre, kRubble };
  struct Plan {
    const lux::Unit* unit = nullptr;
    std::optional<lux::UnitAction> action;
  };

  // Tunables.
  static constexpr int kMaxHeavies = 3;
  static constexpr int kMaxLights = 8;
  static constexpr int kOreMaxDistance = 12;    // from the factory footprint
  static constexpr int kClearMaxDistance = 8;   // from the factory footprint
  static constexpr int kWaterBuffer = 100;       // turns of upkeep kept
  static constexpr int kLightPowerKeep = 400;   // factory power lights leave
  static constexpr int kOpeningOreDistance = 6;  // from the footprint
  static constexpr int kLightOreMaxDistance = 8;
  // A factory mines its own resource tiles (those nearest to it) up to this
  // far, else the nearest ones.
  static constexpr int kOwnResourceDistance = 10;
  // A lone heavy mines ore above the high water mark, and keeps at it down
  // to the low one.
  static constexpr int kOreWaterHigh = 300;
  static constexpr int kOreWaterLow = 150;
  // Power a factory has beyond a heavy's cost before it builds another one,
  // and the power that the other heavies leave to the first one.
  static constexpr int kSecondHeavyPower = 1000;
  static constexpr int kSecondaryPowerKeep = 500;

  int HomeIndex(const lux::State& s, const lux::Factory& f) const {
    return home_tile_[s.board.Index(f.pos)];
  }

  // Whether the factory's first heavy opens the game on ore: while it is the
  // only heavy, the factory cannot pay for a second one yet (counting the ore
  // on hand and carried), ore is near, the water lasts and it is early.
  bool OpensWithOre(const lux::State& s, int player, size_t home) const {
    const lux::Factory& f = s.factories[player][home];
    if (heavies_[home].size() != 1 || s.real_env_steps() >= 100 ||
        f.cargo.water < 80) {
      return false;
    }
    int ore = f.cargo.ore;
    for (const lux::Unit* u : heavies_[home]) ore += u->cargo.ore;
    if (f.cargo.metal + ore / s.config.ore_metal_ratio >=
        s.config.Robot(lux::UnitType::kHeavy).metal_cost) {
      return false;
    }
    for (int t = 0; t < s.board.NumCells(); ++t) {
      if (s.board.ore[t] != 0 && home_tile_[t] == static_cast<int>(home) &&
          DistToFactory(PosOf(t), f) <= kOpeningOreDistance) {
        return true;
      }
    }
    return false;
  }

  lux::Pos PosOf(int tile) const { return {tile / size_, tile % size_}; }


  void Prepare(const lux::Game& game, int player) {
    const lux::State& s = game.state();
    const lux::Board& b = s.board;
    size_ = b.size;
    const int n = b.NumCells();
    occupied_.assign(static_cast<size_t>(n), 0);
    blocked_.assign(static_cast<size_t>(n), 0);
    claimed_.assign(static_cast<size_t>(n), 0);
    for (int p = 0; p < lux::kNumPlayers; ++p) {
      for (const lux::Unit& u : s.units[p]) occupied_[b.Index(u.pos)] = 1;
    }
    for (const lux::Factory& f : s.factories[1 - player]) {
      for (int dx = -1; dx <= 1; ++dx) {
        for (int dy = -1; dy <= 1; ++dy) {
          blocked_[b.Index(f.pos.x + dx, f.pos.y + dy)] = 1;
        }
      }
    }
    // Own factory centres stay free for builds.
    for (const lux::Factory& f : s.factories[player]) {
      occupied_[b.Index(f.pos)] = 1;
    }
    // Home of every tile (for resource ownership and robots).
    home_tile_.assign(static_cast<size_t>(n), -1);
    for (int t = 0; t < n; ++t) home_tile_[t] = NearestFactory(s, player, PosOf(t));

    // The area own lichen can reach: a flood from the seed tiles (the ring
    // next to each own factory) over rubble-free tiles without resources,
    // factories or enemy lichen. Rubble tiles next to it are the frontier
    // that the lights clear.
    std::set<int32_t> own_strains;
    for (const lux::Factory& f : s.factories[player]) own_strains.insert(f.id);
    auto open_tile = [&](int t) {
      return b.rubble[t] == 0 && b.ice[t] == 0 && b.ore[t] == 0 &&
             b.factory_occupancy[t] < 0 &&
             (b.lichen_strains[t] < 0 || own_strains.count(b.lichen_strains[t]) != 0);
    };
    auto clearable = [&](int t) {
      return b.rubble[t] > 0 && b.ice[t] == 0 && b.ore[t] == 0 &&
             b.factory_occupancy[t] < 0;
    };
    reach_.assign(static_cast<size_t>(n), 0);
    frontier_.assign(static_cast<size_t>(n), 0);
    std::vector<int> queue;
    for (const lux::Factory& f : s.factories[player]) {
      for (int d = -1; d <= 1; ++d) {
        const lux::Pos seeds[4] = {{f.pos.x - 2, f.pos.y + d},
                                   {f.pos.x + 2, f.pos.y + d},
                                   {f.pos.x + d, f.pos.y - 2},
                                   {f.pos.x + d, f.pos.y + 2}};
        for (const lux::Pos& q : seeds) {
          if (!b.OnMap(q.x, q.y)) continue;
          const int t = b.Index(q);
          if (open_tile(t)) {
            if (reach_[t] == 0) {
              reach_[t] = 1;
              queue.push_back(t);
            }
          } else if (clearable(t)) {
            frontier_[t] = 1;
          }
        }
      }
    }
    for (size_t head = 0; head < queue.size(); ++head) {
      const lux::Pos p = PosOf(queue[head]);
      for (int dir = 1; dir <= 4; ++dir) {
        const int nx = p.x + lux::kDeltaX[dir], ny = p.y + lux::kDeltaY[dir];
        if (!b.OnMap(nx, ny)) continue;
        const int t = b.Index(nx, ny);
        if (reach_[t] != 0) continue;
        if (open_tile(t)) {
          reach_[t] = 1;
          queue.push_back(t);
        } else if (clearable(t)) {
          frontier_[t] = 1;
        }
      }
    }
    for (int t = 0; t < n; ++t) {
      if (frontier_[t] == 0) continue;
      const int h = home_tile_[t];
      if (h < 0 || DistToFactory(PosOf(t), s.factories[player][h]) >
                       kClearMaxDistance) {
        frontier_[t] = 0;
      }
    }
    // The factories' lichen sets, from the board: the engine's caches are
    // not in observations (a game rebuilt from them has them empty).
    min_spread_ = s.config.min_lichen_to_spread;
    grow_.assign(s.factories[player].size(), 0);
    connected_.assign(s.factories[player].size(), 0);
    for (size_t i = 0; i < s.factories[player].size(); ++i) {
      LichenSets(b, s.factories[player][i], grow_[i], connected_[i]);
    }
    // Robots by home, in id order.
    heavies_.assign(s.factories[player].size(), {});
    lights_.assign(s.factories[player].size(), {});
    for (const lux::Unit& u : s.units[player]) {
      const int h = home_tile_[b.Index(u.pos)];
      if (h < 0) continue;
      (u.type == lux::UnitType::kHeavy ? heavies_ : lights_)[h].push_back(&u);
    }
  }

  // The sizes of the factory's grow and connected lichen sets as the engine
  // computes them (docs/lux-s2-rules.md §2.5).
  void LichenSets(const lux::Board& b, const lux::Factory& f, int& grow,
                  int& connected) {
    const int own = f.id;
    auto forbidden = [&](int t) {
      return b.rubble[t] > 0 || b.factory_occupancy[t] >= 0 || b.ice[t] != 0 ||
             b.ore[t] != 0;
    };
    seen_.assign(static_cast<size_t>(b.NumCells()), 0);
    std::vector<int>& queue = lichen_queue_;
    queue.clear();
    for (int d = -1; d <= 1; ++d) {
      const lux::Pos seeds[4] = {{f.pos.x - 2, f.pos.y + d},
                                 {f.pos.x + 2, f.pos.y + d},
                                 {f.pos.x + d, f.pos.y - 2},
                                 {f.pos.x + d, f.pos.y + 2}};
      for (const lux::Pos& q : seeds) {
        if (!b.OnMap(q.x, q.y)) continue;
        const int t = b.Index(q);
        if (seen_[t] == 0) {
          seen_[t] = 1;
          queue.push_back(t);
        }
      }
    }
    grow = connected = 0;
    for (size_t head = 0; head < queue.size(); ++head) {
      const int t = queue[head];
      if (forbidden(t)) continue;
      const int lichen = b.lichen[t], strain = b.lichen_strains[t];
      const lux::Pos p = PosOf(t);
      bool can_grow = true;
      for (int dir = 1; dir <= 4; ++dir) {
        const int nx = p.x + lux::kDeltaX[dir], ny = p.y + lux::kDeltaY[dir];
        if (!b.OnMap(nx, ny)) continue;
        const int n = b.Index(nx, ny);
        const int ns = b.lichen_strains[n];
        if ((ns != -1 && ns != own) ||
            (b.factory_occupancy[n] >= 0 && b.factory_occupancy[n] != own)) {
          can_grow = false;
        }
        if (seen_[n] == 0 &&
            ((ns == -1 && lichen >= min_spread_) || (ns == own && strain == own))) {
          seen_[n] = 1;
          queue.push_back(n);
        }
      }
      if (can_grow || strain == own) ++grow;
      if (strain == own) ++connected;
    }
  }

  // The nearest unclaimed tile of `resource` (board array) owned by factory
  // `home`, within max_d of its footprint; claims it.
  std::optional<int> TargetResource(const lux::State& s, int player, int home,
                                    const std::vector<int32_t>& resource,
                                    int max_d) {
    const lux::Factory& f = s.factories[player][home];
    std::optional<int> best;
    int best_d = std::numeric_limits<int>::max();
    for (int t = 0; t < static_cast<int>(resource.size()); ++t) {
      if (resource[t] == 0 || claimed_[t] != 0 || blocked_[t] != 0) continue;
      if (home_tile_[t] != home) continue;
      const int d = DistToFactory(PosOf(t), f);
      if (d <= std::min(max_d, kOwnResourceDistance) && d < best_d) {
        best_d = d;
        best = t;
      }
    }
    if (!best.has_value()) {
      // None of its own in reach: the nearest one of another factory's.
      for (int t = 0; t < static_cast<int>(resource.size()); ++t) {
        if (resource[t] == 0 || claimed_[t] != 0 || blocked_[t] != 0) continue;
        const int d = DistToFactory(PosOf(t), f);
        if (d <= max_d && d < best_d) {
          best_d = d;
          best = t;
        }
      }
    }
    if (best.has_value()) claimed_[*best] = 1;
    return best;
  }

  // The unclaimed frontier tile of `home` best for a light at p: little
  // rubble, near the factory, near the light. Claims it.
  std::optional<int> TargetRubble(const lux::State& s, int player, int home,
                                  lux::Pos p) {
    const lux::Factory& f = s.factories[player][home];
    std::optional<int> best;
    int best_score = std::numeric_limits<int>::max();
    for (int t = 0; t < static_cast<int>(frontier_.size()); ++t) {
      if (frontier_[t] == 0 || claimed_[t] != 0 || home_tile_[t] != home) {
        continue;
      }
      const lux::Pos q = PosOf(t);
      const int score = s.board.rubble[t] + 4 * DistToFactory(q, f) +
                        2 * Manhattan(p, q);
      if (score < best_score) {
        best_score = score;
        best = t;
      }
    }
    if (best.has_value()) claimed_[*best] = 1;
    return best;
  }

  // One step toward `to` onto a free tile that gets closer, least rubble
  // first; reserves it. nullopt when none is free (wait).
  std::optional<int> StepToward(const lux::State& s, const lux::Unit& u,
                                lux::Pos to) {
    const lux::Board& b = s.board;
    const lux::UnitConfig& cfg = s.config.Robot(u.type);
    std::optional<int> best;
    int best_rubble = std::numeric_limits<int>::max();
    const int d0 = Manhattan(u.pos, to);
    for (int dir = 1; dir <= 4; ++dir) {
      const int nx = u.pos.x + lux::kDeltaX[dir], ny = u.pos.y + lux::kDeltaY[dir];
      if (!b.OnMap(nx, ny) || Manhattan({nx, ny}, to) >= d0) continue;
      const int t = b.Index(nx, ny);
      if (occupied_[t] != 0 || blocked_[t] != 0) continue;
      const int cost = static_cast<int>(std::floor(
          cfg.move_cost + cfg.rubble_movement_cost * b.rubble[t]));
      if (u.power < cost + cfg.action_queue_power_cost) continue;
      if (b.rubble[t] < best_rubble) {
        best_rubble = b.rubble[t];
        best = dir;
      }
    }
    if (best.has_value()) {
      occupied_[b.Index(u.pos)] = 0;
      occupied_[b.Index(u.pos.x + lux::kDeltaX[*best],
                        u.pos.y + lux::kDeltaY[*best])] = 1;
    }
    return best;
  }

  std::optional<lux::UnitAction> Move(const lux::State& s, const lux::Unit& u,
                                      lux::Pos to) {
    if (std::optional<int> dir = StepToward(s, u, to)) {
      return lux::MakeMove(*dir);
    }
    if (std::optional<int> dir = DetourStep(s, u, to)) {
      return lux::MakeMove(*dir);
    }
    return std::nullopt;
  }

  // When every closer tile is taken: the first step of a shortest path
  // around the taken tiles (a BFS of bounded size), so that robots do not
  // wait forever behind one that digs.
  std::optional<int> DetourStep(const lux::State& s, const lux::Unit& u,
                                lux::Pos to) {
    const lux::Board& b = s.board;
    const lux::UnitConfig& cfg = s.config.Robot(u.type);
    constexpr int kMaxNodes = 600;
    std::vector<std::pair<int, int>> nodes;  // tile, first direction
    std::set<int> seen;
    const int start = b.Index(u.pos);
    const int goal = b.Index(to);
    nodes.push_back({start, 0});
    seen.insert(start);
    for (size_t head = 0; head < nodes.size() && nodes.size() < kMaxNodes;
         ++head) {
      const lux::Pos p = PosOf(nodes[head].first);
      for (int dir = 1; dir <= 4; ++dir) {
        const int nx = p.x + lux::kDeltaX[dir], ny = p.y + lux::kDeltaY[dir];
        if (!b.OnMap(nx, ny)) continue;
        const int t = b.Index(nx, ny);
        if (seen.count(t) != 0 || blocked_[t] != 0) continue;
        if (occupied_[t] != 0 && t != goal) continue;
        seen.insert(t);
        const int first = head == 0 ? dir : nodes[head].second;
        if (t == goal) {
          const int fx = u.pos.x + lux::kDeltaX[first];
          const int fy = u.pos.y + lux::kDeltaY[first];
          const int ft = b.Index(fx, fy);
          const int cost = static_cast<int>(std::floor(
              cfg.move_cost + cfg.rubble_movement_cost * b.rubble[ft]));
          if (occupied_[ft] != 0 ||
              u.power < cost + cfg.action_queue_power_cost) {
            return std::nullopt;
          }
          occupied_[start] = 0;
          occupied_[ft] = 1;
          return first;
        }
        nodes.push_back({t, first});
      }
    }
    return std::nullopt;
  }

  // Off the factory onto a free tile next to it (the way with least rubble).
  std::optional<lux::UnitAction> StepOff(const lux::State& s, const lux::Unit& u,
                                         const lux::Factory& f) {
    std::optional<lux::Pos> best;
    int best_d = std::numeric_limits<int>::max();
    for (int dx = -2; dx <= 2; ++dx) {
      for (int dy = -2; dy <= 2; ++dy) {
        const lux::Pos q{f.pos.x + dx, f.pos.y + dy};
        if (OnFactory(q, f) || !s.board.OnMap(q.x, q.y)) continue;
        const int t = s.board.Index(q);
        if (occupied_[t] != 0 || blocked_[t] != 0) continue;
        const int d = Manhattan(u.pos, q) * 100 + s.board.rubble[t];
        if (d < best_d) {
          best_d = d;
          best = q;
        }
      }
    }
    if (!best.has_value()) return std::nullopt;
    return Move(s, u, *best);
  }

  // Toward the nearest free tile of the factory (never its centre, kept for
  // builds).
  std::optional<lux::UnitAction> GoHome(const lux::State& s, const lux::Unit& u,
                                        const lux::Factory& f) {
    std::optional<lux::Pos> best;
    int best_d = std::numeric_limits<int>::max();
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        const lux::Pos q{f.pos.x + dx, f.pos.y + dy};
        if (q == f.pos || occupied_[s.board.Index(q)] != 0) continue;
        const int d = Manhattan(u.pos, q);
        if (d < best_d) {
          best_d = d;
          best = q;
        }
      }
    }
    return Move(s, u, best.value_or(NearestFactoryTile(u.pos, f)));
  }

  // Power a robot keeps for the way home and a few queue updates.
  static int Reserve(const lux::State& s, const lux::Unit& u,
                     const lux::Factory& f) {
    const lux::UnitConfig& cfg = s.config.Robot(u.type);
    const int per_step =
        cfg.move_cost + static_cast<int>(cfg.rubble_movement_cost * 40);
    return DistToFactory(u.pos, f) * per_step + 3 * cfg.action_queue_power_cost +
           cfg.dig_cost;
  }

  void PlanHome(const lux::Game& game, int player, size_t home,
                std::vector<Plan>& plans) {
    const lux::State& s = game.state();
    const lux::Factory& f = s.factories[player][home];
    // Heavy roles: the first opens with ore until the factory's metal (with
    // the ore on hand and on the way) pays for a second heavy; the second
    // mines ice; the third ore; any more ice.
    // Heavy roles: the first opens with ore (see OpensWithOre), else mines
    // ice, turning to ore while the factory has water to spare and no other
    // heavy mines ore; the second mines ore; any more ice.
    const bool open_with_ore = OpensWithOre(s, player, home);
    const int water = f.cargo.water;
    std::vector<std::pair<const lux::Unit*, Role>> roles;
    for (size_t k = 0; k < heavies_[home].size(); ++k) {
      const lux::Unit& u = *heavies_[home][k];
      Role r = Role::kIce;
      if (k == 0) {
        const bool on_ore = u.cargo.ore > 0 || s.board.ore[s.board.Index(u.pos)] != 0;
        const bool spare = heavies_[home].size() == 1 &&
                           (water > kOreWaterHigh ||
                            (water > kOreWaterLow && on_ore));
        if (open_with_ore || spare) r = Role::kOre;
      } else if (k == 1) {
        r = Role::kOre;
      }
      roles.push_back({&u, r});
    }
    // A light mines ore when no heavy does.
    bool heavy_on_ore = false;
    for (const auto& [u, r] : roles) heavy_on_ore |= r == Role::kOre;
    for (size_t k = 0; k < lights_[home].size(); ++k) {
      roles.push_back({lights_[home][k], k == 0 && !heavy_on_ore &&
                                                 s.real_env_steps() < 800
                                             ? Role::kOre
                                             : Role::kRubble});
    }


    // Targets: mining targets by role order; lights already digging their
    // frontier tile keep it, the others pick after them.
    std::vector<std::optional<int>> target(roles.size());
    for (size_t k = 0; k < roles.size(); ++k) {
      if (roles[k].second == Role::kRubble) continue;
      const bool ice = roles[k].second == Role::kIce;
      const int max_d = ice ? 2 * size_
                        : roles[k].first->type == lux::UnitType::kLight
                            ? kLightOreMaxDistance
                            : kOreMaxDistance;
      target[k] = TargetResource(s, player, static_cast<int>(home),
                                 ice ? s.board.ice : s.board.ore, max_d);
      if (!target[k].has_value() && !ice) {
        if (roles[k].first->type == lux::UnitType::kLight) {
          roles[k].second = Role::kRubble;
          continue;
        }
        roles[k].second = Role::kIce;
        target[k] = TargetResource(s, player, static_cast<int>(home),
                                   s.board.ice, 2 * size_);
      }
    }
    for (size_t k = 0; k < roles.size(); ++k) {
      if (roles[k].second != Role::kRubble) continue;
      const int t = s.board.Index(roles[k].first->pos);
      if (frontier_[t] != 0 && claimed_[t] == 0 && home_tile_[t] == static_cast<int>(home)) {
        claimed_[t] = 1;
        target[k] = t;
      }
    }
    for (size_t k = 0; k < roles.size(); ++k) {
      if (roles[k].second != Role::kRubble || target[k].has_value()) continue;
      target[k] = TargetRubble(s, player, static_cast<int>(home),
                               roles[k].first->pos);
      if (target[k].has_value()) continue;
      // No rubble left to clear: the light mines, ice first (water is what
      // the lichen needs), else ore.
      for (const Role r : {Role::kIce, Role::kOre}) {
        target[k] = TargetResource(s, player, static_cast<int>(home),
                                   r == Role::kIce ? s.board.ice : s.board.ore,
                                   kLightOreMaxDistance);
        if (target[k].has_value()) {
          roles[k].second = r;
          break;
        }
      }
    }
    // Stationary robots first (their tiles stay occupied), then movers.
    std::vector<std::optional<lux::UnitAction>> actions(roles.size());
    std::vector<bool> done(roles.size(), false);
    for (int pass = 0; pass < 2; ++pass) {
      for (size_t k = 0; k < roles.size(); ++k) {
        if (done[k]) continue;
        const lux::Unit& u = *roles[k].first;
        std::optional<lux::UnitAction> a =
            roles[k].second == Role::kRubble
                ? PlanLight(s, u, f, target[k], pass == 0)
                : PlanMiner(s, u, f, target[k], roles[k].second,
                            /*keep=*/k == 0 ? 0 : kSecondaryPowerKeep,
                            pass == 0);
        if (pass == 0 && a.has_value() &&
            a->action_type() == lux::ActionType::kMove) {
          continue;  // a mover: plan it in the second pass
        }
        if (pass == 0 && !a.has_value() && !stationary_) continue;
        done[k] = true;
        actions[k] = a;
        plans.push_back({&u, a});
      }
    }
  }

  // Miners (heavies): dig the target, bring the resource home (or hand it
  // over from a tile next to the factory), refill power at home. With
  // `dry_run`, moves are only reported (a move action with direction 0), so
  // the caller can plan stationary robots first.
  std::optional<lux::UnitAction> PlanMiner(const lux::State& s,
                                           const lux::Unit& u,
                                           const lux::Factory& f,
                                           std::optional<int> target, Role role,
                                           int keep, bool dry_run) {
    stationary_ = true;
    const lux::UnitConfig& cfg = s.config.Robot(u.type);
    const int reserve = Reserve(s, u, f);
    const int carried = u.cargo.ice + u.cargo.ore;
    if (OnFactory(u.pos, f)) {
      if (u.cargo.ice > 0) return lux::MakeTransfer(0, 0, u.cargo.ice);
      if (u.cargo.ore > 0) return lux::MakeTransfer(0, 1, u.cargo.ore);
      // All but the first heavy leave `keep` power for it.
      const int want = std::min(cfg.battery_capacity, 2500) - u.power;
      const int avail = f.power - keep;
      if (want > cfg.battery_capacity / 10 && avail > 0 &&
          (u.power < cfg.battery_capacity / 4 || avail >= want)) {
        return lux::MakePickup(4, std::min(want, avail));
      }
      if (u.power < cfg.battery_capacity / 10) return std::nullopt;  // wait
    }
    // Short of water, the ice comes home at once.
    const bool low_water = f.cargo.water < 40 + 2 * DistToFactory(u.pos, f);
    const int full = low_water && role == Role::kIce ? cfg.cargo_space / 10
                                                     : cfg.cargo_space * 6 / 10;
    const bool adjacent = DistToFactory(u.pos, f) == 1;
    if (!OnFactory(u.pos, f) && (carried >= full || u.power < reserve + cfg.dig_cost)) {
      if (adjacent && carried > 0) {
        // Hand the cargo over without a trip.
        const lux::Pos home = NearestFactoryTile(u.pos, f);
        int dir = 0;
        for (int d = 1; d <= 4; ++d) {
          if (u.pos.x + lux::kDeltaX[d] == home.x &&
              u.pos.y + lux::kDeltaY[d] == home.y) {
            dir = d;
          }
        }
        return lux::MakeTransfer(dir, u.cargo.ice > 0 ? 0 : 1,
                                 u.cargo.ice > 0 ? u.cargo.ice : u.cargo.ore);
      }
      stationary_ = false;
      if (dry_run) return lux::MakeMove(0);
      return GoHome(s, u, f);
    }
    if (!target.has_value()) return std::nullopt;
    const lux::Pos tp = PosOf(*target);
    if (u.pos == tp) {
      if (u.power < cfg.dig_cost + cfg.action_queue_power_cost) return std::nullopt;
      const int digs = std::max(1, (u.power - reserve) / cfg.dig_cost);
      return lux::MakeDig(0, std::min(digs, 50));
    }
    stationary_ = false;
    if (dry_run) return lux::MakeMove(0);
    return Move(s, u, tp);
  }

  // Lights: dig the target frontier tile clear, refill power at home.
  std::optional<lux::UnitAction> PlanLight(const lux::State& s,
                                           const lux::Unit& u,
                                           const lux::Factory& f,
                                           std::optional<int> target,
                                           bool dry_run) {
    stationary_ = true;
    const lux::UnitConfig& cfg = s.config.Robot(u.type);
    const int reserve = Reserve(s, u, f);
    if (OnFactory(u.pos, f)) {
      if (u.cargo.ice > 0) return lux::MakeTransfer(0, 0, u.cargo.ice);
      if (u.cargo.ore > 0) return lux::MakeTransfer(0, 1, u.cargo.ore);
      // Heavies come first: lights take only what leaves the factory a
      // heavy's refill.
      const int want = cfg.battery_capacity - u.power;
      const int keep = heavies_[static_cast<size_t>(HomeIndex(s, f))].empty()
                           ? 0
                           : kLightPowerKeep;
      if (want > 20 && f.power - keep >= want) {
        return lux::MakePickup(4, want);
      }
      if (u.power < 3 * cfg.dig_cost + reserve) return std::nullopt;  // wait
    }
    if (!target.has_value()) {
      // Nothing to do: wait off the factory, whose tiles the miners need.
      if (!OnFactory(u.pos, f)) return std::nullopt;
      stationary_ = false;
      if (dry_run) return lux::MakeMove(0);
      return StepOff(s, u, f);
    }
    const lux::Pos tp = PosOf(*target);
    const int reserve_there = DistToFactory(tp, f) * 4 + 3 * cfg.action_queue_power_cost;
    if (u.pos == tp) {
      if (u.power < reserve + cfg.dig_cost + cfg.action_queue_power_cost) {
        if (OnFactory(u.pos, f)) return std::nullopt;
        stationary_ = false;
        if (dry_run) return lux::MakeMove(0);
        return GoHome(s, u, f);
      }
      const int need = (s.board.rubble[*target] + cfg.dig_rubble_removed - 1) /
                       cfg.dig_rubble_removed;
      const int can = (u.power - reserve) / cfg.dig_cost;
      return lux::MakeDig(0, std::max(1, std::min(need, can)));
    }
    if (!OnFactory(u.pos, f) && u.power < reserve + 2 * cfg.dig_cost) {
      stationary_ = false;
      if (dry_run) return lux::MakeMove(0);
      return GoHome(s, u, f);
    }
    if (u.power < reserve_there + Manhattan(u.pos, tp) * 4 + 2 * cfg.dig_cost &&
        !OnFactory(u.pos, f)) {
      stationary_ = false;
      if (dry_run) return lux::MakeMove(0);
      return GoHome(s, u, f);
    }
    stationary_ = false;
    if (dry_run) return lux::MakeMove(0);
    return Move(s, u, tp);
  }

  std::optional<lux::FactoryAction> PlanFactory(const lux::Game& game,
                                                int player, size_t i) {
    const lux::State& s = game.state();
    const lux::Factory& f = s.factories[player][i];
    const lux::UnitConfig& heavy = s.config.Robot(lux::UnitType::kHeavy);
    const lux::UnitConfig& light = s.config.Robot(lux::UnitType::kLight);
    const int turn = s.real_env_steps();
    const int remaining = s.config.max_episode_length - std::max(0, turn);
    const bool centre_free = game.UnitAt(f.pos.x, f.pos.y) == nullptr;
    const int heavies = static_cast<int>(heavies_[i].size());
    const int lights = static_cast<int>(lights_[i].size());
    if (centre_free && remaining > 50) {
      // A heavy beyond the first only on power to spare: power, not metal,
      // limits how many heavies dig.
      const int spare = heavies == 0 ? 0
                        : heavies == 1
                            ? kSecondHeavyPower
                            : kSecondHeavyPower +
                                  std::max(0, 40 - static_cast<int>(
                                                       connected_[i])) *
                                      100;
      if (heavies < kMaxHeavies && f.cargo.metal >= heavy.metal_cost &&
          f.power >= heavy.power_cost + spare) {
        return lux::FactoryAction::kBuildHeavy;
      }
      // Metal beyond a heavy-in-waiting goes to lights while there is rubble
      // to clear.
      int frontier = 0;
      for (int t = 0; t < static_cast<int>(frontier_.size()); ++t) {
        frontier += frontier_[t] != 0 && home_tile_[t] == static_cast<int>(i);
      }
      // While the opening saves metal for the second heavy, no lights; later
      // as many as the power income (base + lichen) keeps busy.
      const int keep_metal = OpensWithOre(s, player, i) ? heavy.metal_cost : 0;
      const int light_cap = std::min(
          {kMaxLights, frontier,
           2 + connected_[i] / 10});
      if (heavies >= 1 && lights < light_cap &&
          f.cargo.metal >= light.metal_cost + keep_metal &&
          f.power >= light.power_cost + (heavies > 0 ? kLightPowerKeep : 0)) {
        return lux::FactoryAction::kBuildLight;
      }
    }
    // Water while the water stays above the buffer: the upkeep of the
    // remaining turns when no heavy mines ice for this factory, else a
    // fixed number of turns (capped by the remaining ones).
    // (The first heavy mines ice unless it opens on ore.)
    const bool ice_income =
        heavies >= 2 || (heavies == 1 && !OpensWithOre(s, player, i));
    const int factor = s.config.lichen_watering_cost_factor;
    const int cost =
        (grow_[i] + factor - 1) / factor;
    const int buffer = ice_income ? std::min(remaining + 1, kWaterBuffer)
                                  : remaining + 1;
    if (f.cargo.water - cost >= buffer * s.config.factory_water_consumption + 1) {
      return lux::FactoryAction::kWater;
    }
    return std::nullopt;
  }

  const std::string name_ = "lichen_grower";
  int size_ = 0;
  bool stationary_ = true;
  std::vector<uint8_t> occupied_, blocked_, claimed_, reach_, frontier_;
  std::vector<int> home_tile_, grow_, connected_, lichen_queue_;
  std::vector<uint8_t> seen_;
  int min_spread_ = 20;
  std::vector<std::vector<const lux::Unit*>> heavies_, lights_;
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
  static const auto* names = new std::vector<std::string>{
      "random", "idle", "ice_miner", "lichen_grower"};
  return *names;
}

absl::StatusOr<std::unique_ptr<Agent>> MakeScriptedAgent(const std::string& name,
                                                        uint64_t seed) {
  if (name == "random") return std::make_unique<RandomAgent>(seed);
  if (name == "idle") return std::make_unique<IdleAgent>();
  if (name == "ice_miner") return std::make_unique<IceMinerAgent>();
  if (name == "lichen_grower") return std::make_unique<LichenGrowerAgent>();
  return absl::InvalidArgumentError(
      absl::StrCat("unknown scripted agent \"", name, "\" (known: ",
                   absl::StrJoin(ScriptedAgentNames(), ", "), ")"));
}

}  // namespace luxrl::agents
