#include "common/lux/game.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/util/check.h"

namespace luxrl::lux {
namespace {

int64_t FloorAbs(const JsonNumber& n) {
  if (n.kind != JsonNumber::Kind::kFloat) {
    // |INT64_MIN| does not fit; it exceeds any pool either way.
    if (n.int_value == INT64_MIN) return INT64_MAX;
    return n.int_value < 0 ? -n.int_value : n.int_value;
  }
  double f = std::floor(std::fabs(n.float_value));
  // Bids beyond int64 only ever fail (they exceed any pool); saturate instead
  // of overflowing.
  if (!(f < 9.2e18)) return INT64_MAX;
  return static_cast<int64_t>(f);
}

// Python's floor() of a (non-negative, already clipped) placement amount.
int64_t FloorNumber(const JsonNumber& n) {
  if (n.kind != JsonNumber::Kind::kFloat) return n.int_value;
  return static_cast<int64_t>(std::floor(n.float_value));
}

bool NumberLess(const JsonNumber& a, double b) { return a.AsDouble() < b; }

}  // namespace

void Board::ComputeInitialSpawnMask() {
  valid_spawns_mask.assign(NumCells(), 1);
  for (int x = 0; x < size; ++x) {
    for (int y = 0; y < size; ++y) {
      if (x == 0 || y == 0 || x == size - 1 || y == size - 1) {
        valid_spawns_mask[Index(x, y)] = 0;
      }
      if (ice[Index(x, y)] == 0 && ore[Index(x, y)] == 0) continue;
      for (int dx = -1; dx <= 1; ++dx) {
        for (int dy = -1; dy <= 1; ++dy) {
          if (OnMap(x + dx, y + dy))
            valid_spawns_mask[Index(x + dx, y + dy)] = 0;
        }
      }
    }
  }
}

Board Board::Empty(int size, int factories_per_team) {
  Board b;
  b.size = size;
  b.factories_per_team = factories_per_team;
  const int n = size * size;
  b.rubble.assign(n, 0);
  b.ice.assign(n, 0);
  b.ore.assign(n, 0);
  b.lichen.assign(n, 0);
  b.lichen_strains.assign(n, -1);
  b.factory_occupancy.assign(n, -1);
  b.ComputeInitialSpawnMask();
  return b;
}

Game::Game(State state) : state_(std::move(state)) { RebuildIndexes(); }

absl::StatusOr<Game> Game::FromBoard(const EnvConfig& config, Board board) {
  State state;
  state.config = config;
  state.board = std::move(board);
  return FromState(std::move(state));
}

absl::StatusOr<Game> Game::FromState(State state) {
  const Board& b = state.board;
  const int n = b.size * b.size;
  if (b.size != state.config.map_size) {
    return absl::InvalidArgumentError(absl::StrCat(
        "board size ", b.size, " != map_size ", state.config.map_size));
  }
  if (static_cast<int>(b.rubble.size()) != n ||
      static_cast<int>(b.ice.size()) != n ||
      static_cast<int>(b.ore.size()) != n ||
      static_cast<int>(b.lichen.size()) != n ||
      static_cast<int>(b.lichen_strains.size()) != n ||
      static_cast<int>(b.factory_occupancy.size()) != n ||
      static_cast<int>(b.valid_spawns_mask.size()) != n) {
    return absl::InvalidArgumentError(
        "board arrays do not match the board size");
  }
  if (b.factories_per_team < 0)
    return absl::InvalidArgumentError("factories_per_team < 0");
  if (state.global_id < 0) return absl::InvalidArgumentError("global_id < 0");
  for (int p = 0; p < kNumPlayers; ++p) {
    for (const Unit& u : state.units[p]) {
      if (u.id < 0 || u.id >= state.global_id) {
        return absl::InvalidArgumentError(
            absl::StrCat("unit id ", u.id, " out of range"));
      }
      if (!b.OnMap(u.pos.x, u.pos.y)) {
        return absl::InvalidArgumentError(
            absl::StrCat("unit_", u.id, " is off the map"));
      }
      if (u.team != p) return absl::InvalidArgumentError("unit team mismatch");
    }
    for (const Factory& f : state.factories[p]) {
      if (f.id < 0 || f.id >= state.global_id) {
        return absl::InvalidArgumentError(
            absl::StrCat("factory id ", f.id, " out of range"));
      }
      if (!b.OnMap(f.pos.x - 1, f.pos.y - 1) ||
          !b.OnMap(f.pos.x + 1, f.pos.y + 1)) {
        return absl::InvalidArgumentError(
            absl::StrCat("factory_", f.id, " is off the map"));
      }
      if (f.team != p)
        return absl::InvalidArgumentError("factory team mismatch");
    }
  }
  // Ids must be unique across kinds and players.
  std::vector<uint8_t> used(state.global_id, 0);
  for (int p = 0; p < kNumPlayers; ++p) {
    for (const Unit& u : state.units[p]) {
      if (used[u.id]++)
        return absl::InvalidArgumentError(absl::StrCat("duplicate id ", u.id));
    }
    for (const Factory& f : state.factories[p]) {
      if (used[f.id]++)
        return absl::InvalidArgumentError(absl::StrCat("duplicate id ", f.id));
    }
  }
  std::vector<int32_t> unit_tile(n, -1);
  for (int p = 0; p < kNumPlayers; ++p) {
    for (const Unit& u : state.units[p]) {
      int t = b.Index(u.pos);
      if (unit_tile[t] != -1) {
        return absl::InvalidArgumentError(
            absl::StrCat("two units on tile ", u.pos.x, ",", u.pos.y));
      }
      unit_tile[t] = u.id;
    }
  }
  return Game(std::move(state));
}

void Game::RebuildIndexes() {
  const Board& b = state_.board;
  const int n = b.NumCells();
  slots_.assign(state_.global_id, Slot{});
  unit_at_.assign(n, -1);
  strain_owner_.assign(state_.global_id, -1);
  dead_.assign(state_.global_id, 0);
  any_dead_ = false;
  for (int p = 0; p < kNumPlayers; ++p) {
    for (int i = 0; i < static_cast<int>(state_.units[p].size()); ++i) {
      const Unit& u = state_.units[p][i];
      slots_[u.id] = Slot{SlotKind::kUnit, static_cast<int8_t>(p), i};
      unit_at_[b.Index(u.pos)] = u.id;
    }
    for (int i = 0; i < static_cast<int>(state_.factories[p].size()); ++i) {
      slots_[state_.factories[p][i].id] =
          Slot{SlotKind::kFactory, static_cast<int8_t>(p), i};
    }
    if (state_.teams[p].exists) {
      for (int32_t s : state_.teams[p].factory_strains) {
        if (s >= 0 && s < state_.global_id)
          strain_owner_[s] = static_cast<int8_t>(p);
      }
    }
  }
  tile_head_.assign(n, -1);
  tile_tail_.assign(n, -1);
  tile_count_.assign(n, 0);
  tile_heavy_in_.assign(n, 0);
  tile_light_in_.assign(n, 0);
  seen_stamp_.assign(n, 0);
  stamp_ = 0;
  lichen_tiles_.clear();
  in_lichen_tiles_.assign(n, 0);
  for (int t = 0; t < n; ++t) {
    if (b.lichen[t] != 0 || b.lichen_strains[t] != -1) TrackLichenTile(t);
  }
  neighbors_.resize(n);
  for (int x = 0; x < b.size; ++x) {
    for (int y = 0; y < b.size; ++y) {
      for (int d = 1; d < kNumDirections; ++d) {
        const int nx = x + kDeltaX[d];
        const int ny = y + kDeltaY[d];
        neighbors_[b.Index(x, y)][d - 1] =
            b.OnMap(nx, ny) ? b.Index(nx, ny) : -1;
      }
    }
  }
}

void Game::TrackLichenTile(int tile) {
  if (in_lichen_tiles_[tile]) return;
  in_lichen_tiles_[tile] = 1;
  lichen_tiles_.push_back(tile);
}

Phase Game::phase() const {
  if (state_.env_steps == 0) return Phase::kBid;
  if (state_.real_env_steps() < 0) return Phase::kPlacement;
  return Phase::kMain;
}

bool Game::IsPlacementTurn(int player) const {
  const bool place_first = state_.teams[player].place_first;
  return place_first ? state_.env_steps % 2 == 1 : state_.env_steps % 2 == 0;
}

const Unit* Game::FindUnit(int player, int32_t id) const {
  if (id < 0 || id >= static_cast<int32_t>(slots_.size())) return nullptr;
  const Slot& s = slots_[id];
  if (s.kind != SlotKind::kUnit || s.team != player) return nullptr;
  return &state_.units[player][s.index];
}

const Factory* Game::FindFactory(int player, int32_t id) const {
  if (id < 0 || id >= static_cast<int32_t>(slots_.size())) return nullptr;
  const Slot& s = slots_[id];
  if (s.kind != SlotKind::kFactory || s.team != player) return nullptr;
  return &state_.factories[player][s.index];
}

Unit* Game::MutableUnit(int player, int32_t id) {
  return const_cast<Unit*>(FindUnit(player, id));
}
Factory* Game::MutableFactory(int player, int32_t id) {
  return const_cast<Factory*>(FindFactory(player, id));
}

const Unit* Game::UnitAt(int x, int y) const {
  if (!state_.board.OnMap(x, y)) return nullptr;
  int32_t id = unit_at_[state_.board.Index(x, y)];
  if (id < 0) return nullptr;
  const Slot& s = slots_[id];
  return &state_.units[s.team][s.index];
}

int Game::FactoryOwnerAt(int tile) const {
  int32_t id = state_.board.factory_occupancy[tile];
  if (id < 0 || id >= static_cast<int32_t>(slots_.size())) return -1;
  const Slot& s = slots_[id];
  return s.kind == SlotKind::kFactory ? s.team : -1;
}

StepResult Game::Step(const JointAction& actions) {
  std::array<bool, 2> failed = {false, false};
  switch (phase()) {
    case Phase::kBid:
      StepBid(actions, failed);
      break;
    case Phase::kPlacement:
      StepPlacement(actions, failed);
      break;
    case Phase::kMain:
      StepMain(actions, failed);
      break;
  }
  return FinishStep(failed);
}

// ---------------------------------------------------------------------------------------------
// Bid and placement (env.py _handle_bid, _handle_factory_placement_step).

void Game::StepBid(const JointAction& actions, std::array<bool, 2>& failed) {
  const int pool = state_.config.init_water_metal_per_factory *
                   state_.board.factories_per_team;
  int64_t highest_bid = -1;
  int highest_agent = -1;
  for (int p = 0; p < kNumPlayers; ++p) {
    const BidAction& a = actions[p].bid;
    if (a.kind == BidAction::Kind::kFailNoTeam) {
      failed[p] = true;
      continue;
    }
    Team& team = state_.teams[p];
    team = Team{};
    team.exists = true;
    team.team_id = p;
    team.faction = a.faction;
    team.init_water = pool;
    team.init_metal = pool;
    team.factories_to_place = state_.board.factories_per_team;
    if (a.kind == BidAction::Kind::kFailWithTeam) {
      failed[p] = true;
      continue;
    }
    team.bid = a.bid;
    const int64_t b = FloorAbs(a.bid);
    if (b > team.init_water) {
      failed[p] = true;
      continue;
    }
    if (b > highest_bid) {
      highest_bid = b;
      highest_agent = p;
    }
  }
  if (failed[0] || failed[1]) return;
  LUXRL_CHECK(highest_agent >= 0);
  Team& winner = state_.teams[highest_agent];
  Team& loser = state_.teams[1 - highest_agent];
  winner.init_water -= static_cast<int>(highest_bid);
  winner.init_metal -= static_cast<int>(highest_bid);
  winner.place_first = !(winner.bid.AsDouble() < 0);
  loser.place_first = !winner.place_first;
}

void Game::StepPlacement(const JointAction& actions,
                         std::array<bool, 2>& failed) {
  for (int p = 0; p < kNumPlayers; ++p) {
    const PlacementAction& a = actions[p].placement;
    if (a.kind == PlacementAction::Kind::kNull) {
      failed[p] = true;
      continue;
    }
    Team& team = state_.teams[p];
    if (!team.exists) {  // Only reachable when stepping a game that already
                         // ended.
      failed[p] = true;
      continue;
    }
    if (!IsPlacementTurn(p)) continue;
    if (a.kind == PlacementAction::Kind::kRaises) {
      failed[p] = true;
      continue;
    }
    if (a.kind != PlacementAction::Kind::kPlace) continue;
    if (team.factories_to_place <= 0) continue;
    if (!a.water_is_number || !a.metal_is_number) {
      failed[p] = true;
      continue;
    }
    if (NumberLess(a.water, 0) || NumberLess(a.metal, 0)) continue;
    int64_t water = a.water.AsDouble() > team.init_water ? team.init_water
                                                         : FloorNumber(a.water);
    int64_t metal = a.metal.AsDouble() > team.init_metal ? team.init_metal
                                                         : FloorNumber(a.metal);
    if (!a.spawn_is_int_pair) {
      failed[p] = true;
      continue;
    }
    bool raises = false;
    const bool placed = PlaceFactory(p, a.spawn_x, a.spawn_y, raises);
    if (raises) {
      failed[p] = true;
      continue;
    }
    if (!placed) continue;
    Factory& f = state_.factories[p].back();
    f.cargo.water = static_cast<int>(water);
    f.cargo.metal = static_cast<int>(metal);
    f.power = state_.config.init_power_per_factory;
    team.factories_to_place -= 1;
    team.init_water -= static_cast<int>(water);
    team.init_metal -= static_cast<int>(metal);
  }
}

bool Game::PlaceFactory(int team, int64_t x, int64_t y, bool& raises) {
  Board& b = state_.board;
  const int64_t size = b.size;
  // numpy indexing: negative indices wrap once, anything else out of range
  // raises.
  if (x >= size || y >= size || x < -size || y < -size) {
    raises = true;
    return false;
  }
  if (x < 0) x += size;
  if (y < 0) y += size;
  const Pos pos{static_cast<int>(x), static_cast<int>(y)};
  if (!b.valid_spawns_mask[b.Index(pos)]) return false;
  if (!b.OnMap(pos.x - 1, pos.y - 1) || !b.OnMap(pos.x + 1, pos.y + 1))
    return false;
  for (int dx = -1; dx <= 1; ++dx) {
    for (int dy = -1; dy <= 1; ++dy) {
      if (b.factory_occupancy[b.Index(pos.x + dx, pos.y + dy)] != -1)
        return false;
    }
  }
  Factory f;
  f.id = state_.global_id++;
  f.team = team;
  f.pos = pos;
  slots_.push_back(Slot{SlotKind::kFactory, static_cast<int8_t>(team),
                        static_cast<int32_t>(state_.factories[team].size())});
  strain_owner_.push_back(static_cast<int8_t>(team));
  dead_.push_back(0);
  state_.teams[team].factory_strains.push_back(f.id);
  for (int dx = -1; dx <= 1; ++dx) {
    for (int dy = -1; dy <= 1; ++dy) {
      const int t = b.Index(pos.x + dx, pos.y + dy);
      b.factory_occupancy[t] = f.id;
      b.rubble[t] = 0;
      b.ice[t] = 0;
      b.ore[t] = 0;
    }
  }
  for (int dx = -6; dx <= 6; ++dx) {
    const int r = 6 - std::abs(dx);
    for (int dy = -r; dy <= r; ++dy) {
      if (b.OnMap(pos.x + dx, pos.y + dy))
        b.valid_spawns_mask[b.Index(pos.x + dx, pos.y + dy)] = 0;
    }
  }
  state_.factories[team].push_back(std::move(f));
  return true;
}

// ---------------------------------------------------------------------------------------------
// Main phase (env.py step, §2.4 of lux-s2-rules.md).

bool Game::ActionSpaceContains(int team, const MainAction& action) const {
  if (action.kind != MainAction::Kind::kObject) return false;
  for (const ActionEntry& e : action.entries) {
    if (!e.value_in_space) return false;
    switch (e.target) {
      case ActionEntry::Target::kFactory:
        if (FindFactory(team, e.id) == nullptr) return false;
        if (e.factory_action < 0 || e.factory_action > 2) return false;
        break;
      case ActionEntry::Target::kUnit:
        if (FindUnit(team, e.id) == nullptr) return false;
        if (!e.unit_value_is_list || e.unit_format_raises) return false;
        if (static_cast<int>(e.queue.size()) >
            state_.config.unit_action_queue_size)
          return false;
        for (const UnitAction& a : e.queue) {
          if (!UnitVectorInSpace(
                  {a.type, a.direction, a.resource, a.amount, a.repeat, a.n},
                  state_.config.max_transfer_amount)) {
            return false;
          }
        }
        break;
      case ActionEntry::Target::kOther:
        return false;
    }
  }
  return true;
}

void Game::ApplyQueueUpdates(int team, const MainAction& action, bool& failed) {
  if (action.kind != MainAction::Kind::kObject) {
    failed = true;
    return;
  }
  Stats& stats = state_.stats[team];
  for (const ActionEntry& e : action.entries) {
    if (e.target == ActionEntry::Target::kFactory) {
      Factory* f = MutableFactory(team, e.id);
      if (f == nullptr ||
          e.factory_action < 0) {  // KeyError / ValueError: abandon the rest.
        failed = true;
        return;
      }
      f->action_queue.push_back(e.factory_action);
    } else if (e.target == ActionEntry::Target::kUnit) {
      Unit* u = MutableUnit(team, e.id);
      if (u == nullptr) {
        failed = true;
        return;
      }
      const int cost = state_.config.Robot(u->type).action_queue_power_cost;
      stats.action_queue_updates_total += 1;
      if (u->power < cost) continue;
      if (!e.unit_value_is_list) {
        failed = true;
        continue;
      }
      if (e.unit_format_raises) {
        failed = true;
        return;
      }
      u->power -= cost;
      const size_t keep =
          std::min(e.queue.size(),
                   static_cast<size_t>(state_.config.unit_action_queue_size));
      u->action_queue.assign(e.queue.begin(), e.queue.begin() + keep);
      stats.action_queue_updates_success += 1;
    }
  }
}

int Game::WaterCost(const Factory& factory) const {
  const int n = static_cast<int>(factory.grow_lichen_positions.size());
  const int f = state_.config.lichen_watering_cost_factor;
  return (n + f - 1) / f;
}

void Game::CollectAndValidate(const std::array<bool, 2>& failed) {
  moves_.clear();
  transfers_.clear();
  pickups_.clear();
  digs_.clear();
  self_destructs_.clear();
  recharges_.clear();
  builds_.clear();
  waters_.clear();
  const Board& b = state_.board;
  for (int p = 0; p < kNumPlayers; ++p) {
    if (failed[p]) continue;
    auto& units = state_.units[p];
    for (int i = 0; i < static_cast<int>(units.size()); ++i) {
      const Unit& u = units[i];
      if (u.action_queue.empty()) continue;
      const UnitAction& a = u.action_queue.front();
      const UnitConfig& uc = state_.config.Robot(u.type);
      const int tile = b.Index(u.pos);
      switch (a.action_type()) {
        case ActionType::kMove: {
          if (a.direction < 0 || a.direction >= kNumDirections) break;
          if (a.direction == 0) {
            moves_.push_back({p, i, 0});
            break;
          }
          const int tx = u.pos.x + kDeltaX[a.direction];
          const int ty = u.pos.y + kDeltaY[a.direction];
          if (!b.OnMap(tx, ty)) break;
          const int target = b.Index(tx, ty);
          const int owner = FactoryOwnerAt(target);
          if (owner != -1 && owner != p) break;
          const int cost = static_cast<int>(std::floor(
              uc.move_cost + uc.rubble_movement_cost * b.rubble[target]));
          if (u.power < cost) break;
          moves_.push_back({p, i, cost});
          break;
        }
        case ActionType::kTransfer: {
          if (a.resource < 0 || a.resource >= kNumResources) break;
          if (a.direction < 0 || a.direction >= kNumDirections) break;
          if (!b.OnMap(u.pos.x + kDeltaX[a.direction],
                       u.pos.y + kDeltaY[a.direction]))
            break;
          transfers_.push_back({p, i});
          break;
        }
        case ActionType::kPickup:
          if (a.resource < 0 || a.resource >= kNumResources) break;
          if (b.factory_occupancy[tile] == -1) break;
          pickups_.push_back({p, i});
          break;
        case ActionType::kDig:
          if (u.power < uc.dig_cost) break;
          if (b.factory_occupancy[tile] != -1) break;
          digs_.push_back({p, i});
          break;
        case ActionType::kSelfDestruct:
          if (u.power < uc.self_destruct_cost) break;
          self_destructs_.push_back({p, i});
          break;
        case ActionType::kRecharge:
          recharges_.push_back({p, i});
          break;
        default:
          break;  // Only reachable with validate_action_space = false.
      }
    }
    auto& factories = state_.factories[p];
    for (int i = 0; i < static_cast<int>(factories.size()); ++i) {
      Factory& f = factories[i];
      if (f.action_queue.empty()) continue;
      const int8_t action = f.action_queue.front();
      f.action_queue.erase(f.action_queue.begin());
      if (action == static_cast<int8_t>(FactoryAction::kWater)) {
        if (WaterCost(f) > f.cargo.water) continue;
        waters_.push_back({p, i, action});
      } else {
        const UnitConfig& uc =
            state_.config.Robot(static_cast<UnitType>(action));
        if (f.cargo.metal < uc.metal_cost || f.power < uc.power_cost) continue;
        builds_.push_back({p, i, action});
      }
    }
  }
}

void Game::RepeatAction(Unit& unit) {
  UnitAction a = unit.action_queue.front();
  // numpy int64 arithmetic wraps (n = INT64_MIN can be stored when validation
  // is off).
  a.n = static_cast<int64_t>(static_cast<uint64_t>(a.n) - 1);
  if (a.n <= 0) {
    unit.action_queue.erase(unit.action_queue.begin());
    if (a.repeat > 0) {
      a.n = a.repeat;
      unit.action_queue.push_back(a);
    }
  } else {
    unit.action_queue.front().n = a.n;
  }
}

void Game::RunDigs() {
  Board& b = state_.board;
  for (const ActorRef& r : digs_) {
    Unit& u = state_.units[r.team][r.index];
    const UnitConfig& uc = state_.config.Robot(u.type);
    Stats& stats = state_.stats[r.team];
    const int t = b.Index(u.pos);
    if (b.rubble[t] > 0) {
      const int removed = std::min(b.rubble[t], uc.dig_rubble_removed);
      b.rubble[t] -= removed;
      stats.destroyed.rubble[u.type] += removed;
    } else if (b.lichen[t] > 0) {
      const int removed = std::min(b.lichen[t], uc.dig_lichen_removed);
      b.lichen[t] -= removed;
      stats.destroyed.lichen[u.type] += removed;
      if (b.lichen[t] == 0) b.rubble[t] = uc.dig_resource_gain;
    } else if (b.ice[t] > 0) {
      const int gained = AddResource(u, 0, uc.dig_resource_gain);
      stats.generation.ice[u.type] += gained;
    } else if (b.ore[t] > 0) {
      const int gained = AddResource(u, 1, uc.dig_resource_gain);
      stats.generation.ore[u.type] += gained;
    }
    u.power -= uc.dig_cost;
    stats.consumption.power[u.type] += uc.dig_cost;
    RepeatAction(u);
  }
}

void Game::DestroyUnit(Unit& unit) {
  Board& b = state_.board;
  const int t = b.Index(unit.pos);
  const UnitConfig& uc = state_.config.Robot(unit.type);
  b.rubble[t] = std::min(b.rubble[t] + uc.rubble_after_destruction,
                         state_.config.max_rubble);
  b.lichen[t] = 0;
  b.lichen_strains[t] = -1;
  if (unit_at_[t] == unit.id) unit_at_[t] = -1;
  dead_[unit.id] = 1;
  any_dead_ = true;
  state_.stats[unit.team].destroyed.robots[unit.type] += 1;
}

void Game::RunSelfDestructs() {
  for (const ActorRef& r : self_destructs_) {
    DestroyUnit(state_.units[r.team][r.index]);
  }
}

int32_t Game::AddUnit(int team, UnitType type, Pos pos) {
  Unit u;
  u.id = state_.global_id++;
  u.team = team;
  u.type = type;
  u.pos = pos;
  u.power = state_.config.Robot(type).init_power;
  slots_.push_back(Slot{SlotKind::kUnit, static_cast<int8_t>(team),
                        static_cast<int32_t>(state_.units[team].size())});
  strain_owner_.push_back(-1);
  dead_.push_back(0);
  state_.units[team].push_back(std::move(u));
  return state_.global_id - 1;
}

void Game::RunFactoryBuilds() {
  for (const FactoryRef& r : builds_) {
    Factory& f = state_.factories[r.team][r.index];
    const UnitType type = static_cast<UnitType>(r.action);
    const UnitConfig& uc = state_.config.Robot(type);
    if (f.cargo.metal < uc.metal_cost || f.power < uc.power_cost) continue;
    f.cargo.metal -= uc.metal_cost;
    f.power -= uc.power_cost;
    Stats& stats = state_.stats[r.team];
    stats.consumption.metal += uc.metal_cost;
    stats.consumption.factory_power += uc.power_cost;
    stats.generation.built[type] += 1;
    // The new unit is not entered in unit_at_: it is a stationary unit of the
    // movement phase (it is appended after the units already standing there, as
    // in units_map).
    AddUnit(r.team, type, f.pos);
  }
}

void Game::RunMovesAndCollisions() {
  Board& b = state_.board;
  const int num_units0 = static_cast<int>(state_.units[0].size());
  moved_.assign(num_units0 + state_.units[1].size(), 0);
  tile_entries_.clear();
  touched_tiles_.clear();
  auto push = [&](int tile, ActorRef ref, bool entered) {
    const int32_t k = static_cast<int32_t>(tile_entries_.size());
    tile_entries_.push_back({ref, entered, -1});
    if (tile_head_[tile] == -1) {
      tile_head_[tile] = k;
      touched_tiles_.push_back(tile);
    } else {
      tile_entries_[tile_tail_[tile]].next = k;
    }
    tile_tail_[tile] = k;
    tile_count_[tile] += 1;
  };

  for (const MoveRef& m : moves_) {
    Unit& u = state_.units[m.team][m.index];
    const int64_t dir = u.action_queue.front().direction;
    if (dir != 0) {
      const int from = b.Index(u.pos);
      if (unit_at_[from] == u.id) unit_at_[from] = -1;
      u.pos.x += kDeltaX[dir];
      u.pos.y += kDeltaY[dir];
      u.power -= m.cost;
      state_.stats[m.team].consumption.power[u.type] += m.cost;
      const int to = b.Index(u.pos);
      push(to, {m.team, m.index}, true);
      if (u.type == UnitType::kHeavy) {
        tile_heavy_in_[to] += 1;
      } else {
        tile_light_in_[to] += 1;
      }
      moved_[m.team * num_units0 + m.index] = 1;
    }
    RepeatAction(u);
  }
  for (int p = 0; p < kNumPlayers; ++p) {
    auto& units = state_.units[p];
    for (int i = 0; i < static_cast<int>(units.size()); ++i) {
      if (moved_[p * num_units0 + i] || dead_[units[i].id]) continue;
      push(b.Index(units[i].pos), {p, i}, false);
    }
  }

  auto unit_of = [&](int32_t k) -> Unit& {
    const ActorRef& r = tile_entries_[k].unit;
    return state_.units[r.team][r.index];
  };
  // utils.get_top_two_power_units, bug included: the second-best threshold is
  // not updated when a new best is found.
  auto top_two = [&](int32_t head, UnitType type, int32_t& best,
                     int32_t& second) {
    best = head;
    second = tile_entries_[head].next;
    int best_power = -1;
    int second_power = -1;
    for (int32_t k = head; k != -1; k = tile_entries_[k].next) {
      const Unit& u = unit_of(k);
      if (u.type != type) continue;
      if (u.power > best_power) {
        second = best;
        best = k;
        best_power = u.power;
      } else if (u.power >= second_power) {
        second = k;
        second_power = u.power;
      }
    }
  };
  const double loss_factor = state_.config.power_loss_factor;
  for (int tile : touched_tiles_) {
    const int32_t head = tile_head_[tile];
    int32_t survivor = -1;
    if (tile_count_[tile] == 1) {
      survivor = head;
    } else if (tile_heavy_in_[tile] > 1) {
      int32_t best, second;
      top_two(head, UnitType::kHeavy, best, second);
      if (unit_of(best).power != unit_of(second).power) {
        survivor = best;
        unit_of(best).power -=
            static_cast<int>(std::ceil(unit_of(second).power * loss_factor));
      }
    } else if (tile_heavy_in_[tile] == 1) {
      for (int32_t k = head; k != -1; k = tile_entries_[k].next) {
        if (tile_entries_[k].entered && unit_of(k).type == UnitType::kHeavy) {
          survivor = k;
          break;
        }
      }
    } else {
      int32_t stationary_heavy = -1;
      for (int32_t k = head; k != -1; k = tile_entries_[k].next) {
        if (unit_of(k).type != UnitType::kHeavy) continue;
        if (stationary_heavy != -1) {
          stationary_heavy = -1;
          break;
        }
        stationary_heavy = k;
      }
      if (stationary_heavy != -1) {
        survivor = stationary_heavy;
      } else if (tile_light_in_[tile] > 1) {
        int32_t best, second;
        top_two(head, UnitType::kLight, best, second);
        if (unit_of(best).power != unit_of(second).power) {
          survivor = best;
          unit_of(best).power -=
              static_cast<int>(std::ceil(unit_of(second).power * loss_factor));
        }
      } else if (tile_light_in_[tile] == 1) {
        for (int32_t k = head; k != -1; k = tile_entries_[k].next) {
          if (tile_entries_[k].entered && unit_of(k).type == UnitType::kLight) {
            survivor = k;
            break;
          }
        }
      }
    }
    unit_at_[tile] = -1;
    for (int32_t k = head; k != -1; k = tile_entries_[k].next) {
      Unit& u = unit_of(k);
      if (k == survivor) {
        unit_at_[tile] = u.id;
      } else {
        DestroyUnit(u);
      }
    }
    tile_head_[tile] = -1;
    tile_tail_[tile] = -1;
    tile_count_[tile] = 0;
    tile_heavy_in_[tile] = 0;
    tile_light_in_[tile] = 0;
  }
}

void Game::RunRecharges() {
  for (const ActorRef& r : recharges_) {
    Unit& u = state_.units[r.team][r.index];
    if (u.power >= u.action_queue.front().amount) RepeatAction(u);
  }
}

void Game::ComputeWaterInfo(Factory& factory) {
  const Board& b = state_.board;
  const int strain = factory.id;
  const int min_spread = state_.config.min_lichen_to_spread;
  factory.grow_lichen_positions.clear();
  factory.connected_lichen_positions.clear();
  if (++stamp_ == 0) {  // Wrapped: clear the stamps once every 2^32 searches.
    std::fill(seen_stamp_.begin(), seen_stamp_.end(), 0);
    stamp_ = 1;
  }
  bfs_queue_.clear();
  static constexpr int kSeedDx[12] = {-2, -2, -2, 2, 2, 2, -1, 0, 1, -1, 0, 1};
  static constexpr int kSeedDy[12] = {-1, 0, 1, -1, 0, 1, -2, -2, -2, 2, 2, 2};
  for (int s = 0; s < 12; ++s) {
    const int x = factory.pos.x + kSeedDx[s];
    const int y = factory.pos.y + kSeedDy[s];
    // Off-map seeds are skipped when popped in the reference; they can never be
    // reached again.
    if (!b.OnMap(x, y)) continue;
    const int t = b.Index(x, y);
    if (seen_stamp_[t] == stamp_) continue;
    seen_stamp_[t] = stamp_;
    bfs_queue_.push_back(t);
  }
  const int32_t* rubble = b.rubble.data();
  const int32_t* occupancy = b.factory_occupancy.data();
  const int32_t* ice = b.ice.data();
  const int32_t* ore = b.ore.data();
  const int32_t* strains = b.lichen_strains.data();
  for (size_t head = 0; head < bfs_queue_.size(); ++head) {
    const int t = bfs_queue_[head];
    if (rubble[t] > 0 || occupancy[t] != -1 || ice[t] || ore[t]) continue;
    const bool spreads = b.lichen[t] >= min_spread;
    const int own = strains[t];
    bool can_grow = true;
    for (const int32_t nt : neighbors_[t]) {
      if (nt < 0) continue;
      const int adj_strain = strains[nt];
      const int adj_factory = occupancy[nt];
      if ((adj_strain != -1 && adj_strain != strain) ||
          (adj_factory != -1 && adj_factory != strain)) {
        can_grow = false;
      }
      if (seen_stamp_[nt] == stamp_) continue;
      if ((adj_strain == -1 && spreads) ||
          (adj_strain == strain && own == strain)) {
        seen_stamp_[nt] = stamp_;
        bfs_queue_.push_back(nt);
      }
    }
    if (can_grow || own == strain) factory.grow_lichen_positions.push_back(t);
    if (own == strain) factory.connected_lichen_positions.push_back(t);
  }
}

void Game::ComputeLichenCaches() {
  for (int p = 0; p < kNumPlayers; ++p) {
    for (Factory& f : state_.factories[p]) ComputeWaterInfo(f);
  }
}

void Game::RunWatering() {
  Board& b = state_.board;
  for (const FactoryRef& r : waters_) {
    Factory& f = state_.factories[r.team][r.index];
    const int cost = WaterCost(f);
    if (cost > f.cargo.water) continue;
    f.cargo.water -= cost;
    Stats& stats = state_.stats[r.team];
    stats.consumption.water += cost;
    for (int32_t t : f.grow_lichen_positions) {
      b.lichen[t] += 2;
      b.lichen_strains[t] = f.id;
      TrackLichenTile(t);
    }
    stats.generation.lichen +=
        2 * static_cast<int64_t>(f.grow_lichen_positions.size());
  }
}

int Game::AddResource(Unit& unit, int64_t resource, int64_t amount) {
  if (amount < 0) amount = 0;
  const UnitConfig& uc = state_.config.Robot(unit.type);
  int* field = nullptr;
  int capacity = uc.cargo_space;
  switch (resource) {
    case 0:
      field = &unit.cargo.ice;
      break;
    case 1:
      field = &unit.cargo.ore;
      break;
    case 2:
      field = &unit.cargo.water;
      break;
    case 3:
      field = &unit.cargo.metal;
      break;
    case 4:
      field = &unit.power;
      capacity = uc.battery_capacity;
      break;
    default:
      return 0;
  }
  const int64_t room = std::max<int64_t>(0, capacity - *field);
  const int added = static_cast<int>(std::min(room, amount));
  *field += added;
  return added;
}

namespace {
int* CargoField(Cargo& cargo, int* power, int64_t resource) {
  switch (resource) {
    case 0:
      return &cargo.ice;
    case 1:
      return &cargo.ore;
    case 2:
      return &cargo.water;
    case 3:
      return &cargo.metal;
    case 4:
      return power;
    default:
      return nullptr;
  }
}
}  // namespace

int Game::SubResource(Unit& unit, int64_t resource, int64_t amount) {
  int* field = CargoField(unit.cargo, &unit.power, resource);
  if (field == nullptr) return 0;
  const int taken =
      static_cast<int>(std::min<int64_t>(*field, std::max<int64_t>(amount, 0)));
  *field -= taken;
  return taken;
}

void Game::RunTransfers() {
  Board& b = state_.board;
  // Pass 1: take from every sender, so the outcome does not depend on the list
  // order.
  transfer_amounts_.clear();
  for (const ActorRef& r : transfers_) {
    Unit& u = state_.units[r.team][r.index];
    const UnitAction& a = u.action_queue.front();
    transfer_amounts_.push_back(SubResource(u, a.resource, a.amount));
  }
  for (size_t k = 0; k < transfers_.size(); ++k) {
    const ActorRef& r = transfers_[k];
    const int amount = transfer_amounts_[k];
    Unit& u = state_.units[r.team][r.index];
    const UnitAction& a = u.action_queue.front();
    const int t =
        b.Index(u.pos.x + kDeltaX[a.direction], u.pos.y + kDeltaY[a.direction]);
    int delivered = 0;
    if (FactoryOwnerAt(t) == r.team) {
      Factory& f =
          state_.factories[r.team][slots_[b.factory_occupancy[t]].index];
      *CargoField(f.cargo, &f.power, a.resource) += amount;
      delivered = amount;
    } else if (unit_at_[t] != -1) {
      const Slot& s = slots_[unit_at_[t]];
      delivered =
          AddResource(state_.units[s.team][s.index], a.resource, amount);
    }
    state_.stats[r.team].transfer[a.resource] += delivered;
    RepeatAction(u);
  }
}

void Game::RunPickups() {
  Board& b = state_.board;
  for (const ActorRef& r : pickups_) {
    Unit& u = state_.units[r.team][r.index];
    const UnitAction& a = u.action_queue.front();
    const int32_t fid = b.factory_occupancy[b.Index(u.pos)];
    const Slot& s = slots_[fid];
    Factory& f = state_.factories[s.team][s.index];
    int* field = CargoField(f.cargo, &f.power, a.resource);
    const int taken = static_cast<int>(
        std::min<int64_t>(*field, std::max<int64_t>(a.amount, 0)));
    *field -= taken;
    const int got = AddResource(u, a.resource, taken);
    state_.stats[r.team].pickup[a.resource] += got;
    RepeatAction(u);
  }
}

void Game::DecayLichen() {
  Board& b = state_.board;
  const int max_lichen = state_.config.max_lichen_per_tile;
  for (size_t i = 0; i < lichen_tiles_.size();) {
    const int t = lichen_tiles_[i];
    const int v = std::clamp(b.lichen[t] - 1, 0, max_lichen);
    b.lichen[t] = v;
    if (v != 0) {
      ++i;
      continue;
    }
    b.lichen_strains[t] = -1;
    in_lichen_tiles_[t] = 0;
    lichen_tiles_[i] = lichen_tiles_.back();
    lichen_tiles_.pop_back();
  }
}

void Game::DestroyFactory(int team, int index) {
  Board& b = state_.board;
  const Factory& f = state_.factories[team][index];
  for (int dx = -1; dx <= 1; ++dx) {
    for (int dy = -1; dy <= 1; ++dy) {
      const int t = b.Index(f.pos.x + dx, f.pos.y + dy);
      b.rubble[t] =
          std::min(b.rubble[t] + state_.config.factory_rubble_after_destruction,
                   state_.config.max_rubble);
      b.factory_occupancy[t] = -1;
    }
  }
  state_.stats[team].destroyed.factory += 1;
  slots_[f.id] = Slot{};
}

void Game::RefineAndConsume() {
  const EnvConfig& c = state_.config;
  for (int p = 0; p < kNumPlayers; ++p) {
    auto& factories = state_.factories[p];
    Stats& stats = state_.stats[p];
    bool any_destroyed = false;
    for (Factory& f : factories) {
      const int ice_used =
          std::min(f.cargo.ice, c.factory_processing_rate_water);
      const int ore_used =
          std::min(f.cargo.ore, c.factory_processing_rate_metal);
      const int water = ice_used / c.ice_water_ratio;
      const int metal = ore_used / c.ore_metal_ratio;
      f.cargo.ice -= water * c.ice_water_ratio;
      f.cargo.ore -= metal * c.ore_metal_ratio;
      f.cargo.water += water;
      f.cargo.metal += metal;
      stats.consumption.ice += water * c.ice_water_ratio;
      stats.consumption.ore += metal * c.ore_metal_ratio;
      stats.generation.water += water;
      stats.generation.metal += metal;
      f.cargo.water -= c.factory_water_consumption;
      stats.consumption.water += c.factory_water_consumption;
      if (f.cargo.water < 0) any_destroyed = true;
    }
    if (!any_destroyed) continue;
    for (int i = 0; i < static_cast<int>(factories.size()); ++i) {
      if (factories[i].cargo.water < 0) DestroyFactory(p, i);
    }
    factories.erase(
        std::remove_if(factories.begin(), factories.end(),
                       [](const Factory& f) { return f.cargo.water < 0; }),
        factories.end());
    for (int i = 0; i < static_cast<int>(factories.size()); ++i) {
      slots_[factories[i].id].index = i;
    }
  }
}

void Game::ChargeRobots() {
  const int real_step = state_.real_env_steps();
  if (real_step % state_.config.cycle_length >= state_.config.day_length)
    return;
  for (int p = 0; p < kNumPlayers; ++p) {
    for (Unit& u : state_.units[p]) {
      if (dead_[u.id]) continue;
      const UnitConfig& uc = state_.config.Robot(u.type);
      const int before = u.power;
      u.power = std::min(u.power + uc.charge, uc.battery_capacity);
      state_.stats[p].generation.power[u.type] += u.power - before;
    }
  }
}

void Game::ChargeFactories() {
  const EnvConfig& c = state_.config;
  for (int p = 0; p < kNumPlayers; ++p) {
    for (Factory& f : state_.factories[p]) {
      const int gain = c.factory_charge +
                       static_cast<int>(f.connected_lichen_positions.size()) *
                           c.power_per_connected_lichen_tile;
      f.power += gain;
      state_.stats[p].generation.factory_power += gain;
    }
  }
}

void Game::RemoveDeadUnits() {
  if (!any_dead_) return;
  for (int p = 0; p < kNumPlayers; ++p) {
    auto& units = state_.units[p];
    for (const Unit& u : units) {
      if (dead_[u.id]) slots_[u.id] = Slot{};
    }
    units.erase(std::remove_if(units.begin(), units.end(),
                               [&](const Unit& u) { return dead_[u.id] != 0; }),
                units.end());
    for (int i = 0; i < static_cast<int>(units.size()); ++i)
      slots_[units[i].id].index = i;
  }
  std::fill(dead_.begin(), dead_.end(), 0);
  any_dead_ = false;
}

void Game::StepMain(const JointAction& actions, std::array<bool, 2>& failed) {
  for (int p = 0; p < kNumPlayers; ++p) {
    if (state_.config.validate_action_space &&
        !ActionSpaceContains(p, actions[p].main)) {
      failed[p] = true;
    }
  }
  for (int p = 0; p < kNumPlayers; ++p) {
    bool apply_failed = false;
    ApplyQueueUpdates(p, actions[p].main, apply_failed);
    failed[p] = failed[p] || apply_failed;
  }
  CollectAndValidate(failed);
  RunDigs();
  RunSelfDestructs();
  RunFactoryBuilds();
  RunMovesAndCollisions();
  RunRecharges();
  ComputeLichenCaches();
  RunWatering();
  RunTransfers();
  RunPickups();
  DecayLichen();
  RemoveDeadUnits();
  RefineAndConsume();
  ChargeRobots();
  ChargeFactories();
}

std::array<int64_t, kNumPlayers> Game::LichenScores() const {
  const Board& b = state_.board;
  std::array<int64_t, kNumPlayers> lichen = {0, 0};
  for (const int32_t t : lichen_tiles_) {
    const int32_t s = b.lichen_strains[t];
    if (s < 0 || s >= static_cast<int32_t>(strain_owner_.size())) continue;
    const int owner = strain_owner_[s];
    if (owner >= 0) lichen[owner] += b.lichen[t];
  }
  return lichen;
}

StepResult Game::FinishStep(std::array<bool, 2> failed) {
  Board& b = state_.board;
  for (int p = 0; p < kNumPlayers; ++p) {
    for (const Factory& f : state_.factories[p]) {
      for (int dx = -1; dx <= 1; ++dx) {
        for (int dy = -1; dy <= 1; ++dy)
          b.rubble[b.Index(f.pos.x + dx, f.pos.y + dy)] = 0;
      }
    }
  }
  StepResult result;
  const bool main_phase = state_.real_env_steps() >= 0;
  const std::array<int64_t, 2> lichen = LichenScores();
  for (int p = 0; p < kNumPlayers; ++p) {
    if (!state_.teams[p].exists) {
      failed[p] = true;
    } else if (main_phase && state_.factories[p].empty()) {
      failed[p] = true;
    }
    result.rewards[p] = failed[p] ? -1000 : lichen[p];
  }
  result.failed = failed;
  state_.env_steps += 1;
  result.done = state_.real_env_steps() >= state_.config.max_episode_length ||
                failed[0] || failed[1];
  done_ = result.done;
  return result;
}

}  // namespace luxrl::lux
