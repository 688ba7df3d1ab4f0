// The observable state of a Lux AI S2 game (luxai_s2 2.1.9 `State`), as plain
// value types.
//
// Boards are flat arrays indexed `x * size + y` (the observation's
// `board[x][y]` order). Units and factories are kept per player in creation
// order (the order the engine processes them in); ids come from one global
// counter shared by both kinds and both players.
#ifndef LUXRL_COMMON_LUX_STATE_H_
#define LUXRL_COMMON_LUX_STATE_H_

#include <array>
#include <cstdint>
#include <vector>

#include "common/lux/action.h"
#include "common/lux/config.h"

namespace luxrl::lux {

inline constexpr int kNumPlayers = 2;

struct Pos {
  int x = 0;
  int y = 0;
  bool operator==(const Pos& o) const { return x == o.x && y == o.y; }
  bool operator!=(const Pos& o) const { return !(*this == o); }
};

struct Cargo {
  int ice = 0;
  int ore = 0;
  int water = 0;
  int metal = 0;
  bool operator==(const Cargo& o) const {
    return ice == o.ice && ore == o.ore && water == o.water && metal == o.metal;
  }
};

struct Board {
  int size = 0;
  int factories_per_team = 0;
  std::vector<int32_t> rubble;
  std::vector<int32_t> ice;  // 0/1
  std::vector<int32_t> ore;  // 0/1
  std::vector<int32_t> lichen;
  std::vector<int32_t> lichen_strains;     // -1 = none
  std::vector<int32_t> factory_occupancy;  // -1 or the factory's id
  std::vector<uint8_t> valid_spawns_mask;  // 0/1

  // An empty board: no rubble or resources, every spawn valid except the
  // border.
  static Board Empty(int size, int factories_per_team);
  int Index(int x, int y) const { return x * size + y; }
  int Index(Pos p) const { return p.x * size + p.y; }
  bool OnMap(int x, int y) const {
    return x >= 0 && y >= 0 && x < size && y < size;
  }
  int NumCells() const { return size * size; }
  // Recomputes valid_spawns_mask from ice/ore as reset does: false within
  // Chebyshev distance 1 of a resource and on the border.
  void ComputeInitialSpawnMask();
};

struct Unit {
  int32_t id = 0;
  int team = 0;
  UnitType type = UnitType::kLight;
  Pos pos;
  int power = 0;
  Cargo cargo;
  std::vector<UnitAction> action_queue;
};

struct Factory {
  int32_t id = 0;  // also its strain id
  int team = 0;
  Pos pos;  // centre of the 3x3 footprint
  int power = 0;
  Cargo cargo;
  std::vector<int8_t> action_queue;  // FactoryAction values; popped every turn
  // Lichen caches from the last main-phase step (tile indices, unordered).
  // Stale values are used for the next turn's water validation, as in the
  // reference engine.
  std::vector<int32_t> grow_lichen_positions;
  std::vector<int32_t> connected_lichen_positions;
};

struct Team {
  bool exists = false;  // false until the bid step creates it (or when the bid
                        // failed early)
  int team_id = 0;
  int faction = 0;     // index into kFactionNames
  int init_water = 0;  // remaining placement pool ("water" in observations)
  int init_metal = 0;
  int factories_to_place = 0;
  std::vector<int32_t>
      factory_strains;  // every strain ever placed; never shrinks
  bool place_first = false;
  JsonNumber bid;
};

// Per-player statistics, the fields of the reference engine's `state.stats`
// (collect_stats).
struct UnitTypeCounts {
  int64_t light = 0;
  int64_t heavy = 0;
  int64_t& operator[](UnitType t) {
    return t == UnitType::kLight ? light : heavy;
  }
};
struct Stats {
  int64_t action_queue_updates_total = 0;
  int64_t action_queue_updates_success = 0;
  struct {
    UnitTypeCounts power;       // power spent by robots (moves, digs)
    int64_t factory_power = 0;  // power spent by factories (builds)
    int64_t water = 0;          // water spent (watering + upkeep)
    int64_t metal = 0;          // metal spent on robots
    int64_t ice = 0;            // ice refined
    int64_t ore = 0;            // ore refined
  } consumption;
  struct {
    int64_t factory = 0;
    UnitTypeCounts robots;  // own robots lost
    UnitTypeCounts rubble;  // rubble removed by digging
    UnitTypeCounts lichen;  // lichen removed by digging (any strain)
  } destroyed;
  struct {
    UnitTypeCounts power;  // solar charge of robots
    int64_t factory_power = 0;
    int64_t water = 0;   // refined
    int64_t metal = 0;   // refined
    UnitTypeCounts ice;  // dug
    UnitTypeCounts ore;  // dug
    int64_t lichen = 0;  // lichen added by watering
    UnitTypeCounts built;
  } generation;
  std::array<int64_t, kNumResources> pickup = {};  // by resource index
  std::array<int64_t, kNumResources> transfer =
      {};  // by resource index (delivered amount)
};

struct State {
  EnvConfig config;
  int env_steps = 0;
  int32_t global_id = 0;
  Board board;
  std::array<std::vector<Unit>, kNumPlayers> units;
  std::array<std::vector<Factory>, kNumPlayers> factories;
  std::array<Team, kNumPlayers> teams;
  std::array<Stats, kNumPlayers> stats;

  int real_env_steps() const {
    return env_steps - (2 * board.factories_per_team + 1);
  }
};

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_STATE_H_
