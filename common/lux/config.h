// Game constants of Lux AI Season 2 (luxai_s2 2.1.9 `EnvConfig`), defaults =
// the Kaggle rules.
//
// A plain value type: copy it freely. `EnvConfigFromJson` reads the engine's
// own `dataclasses.asdict(EnvConfig())` JSON (as stored in trace headers and
// Kaggle replays); unknown keys and wrong types are errors, missing keys keep
// their defaults.
#ifndef LUXRL_COMMON_LUX_CONFIG_H_
#define LUXRL_COMMON_LUX_CONFIG_H_

#include <array>
#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"

namespace luxrl::lux {

enum class UnitType : uint8_t { kLight = 0, kHeavy = 1 };

// "LIGHT" / "HEAVY", as in observations.
std::string_view UnitTypeName(UnitType type);

struct UnitConfig {
  int metal_cost = 0;
  int power_cost = 0;
  int cargo_space = 0;
  int battery_capacity = 0;
  int charge = 0;
  int init_power = 0;
  int move_cost = 0;
  double rubble_movement_cost = 0;
  int dig_cost = 0;
  int dig_rubble_removed = 0;
  int dig_resource_gain = 0;
  int dig_lichen_removed = 0;
  int self_destruct_cost = 0;
  int rubble_after_destruction = 0;
  int action_queue_power_cost = 0;

  static UnitConfig Light();
  static UnitConfig Heavy();
};

struct EnvConfig {
  int max_episode_length = 1000;
  int map_size = 48;
  int verbose = 1;  // Logging only; kept so that configs round-trip.
  bool validate_action_space = true;
  int max_transfer_amount = 3000;
  int min_factories = 2;
  int max_factories = 5;
  int cycle_length = 50;
  int day_length = 30;
  int unit_action_queue_size = 20;
  int max_rubble = 100;
  int factory_rubble_after_destruction = 50;
  int init_water_metal_per_factory = 150;
  int init_power_per_factory = 1000;
  int min_lichen_to_spread = 20;
  int lichen_lost_without_water =
      1;  // Unused by the reference engine (decay is -1).
  int lichen_gained_with_water =
      1;  // Unused by the reference engine (watering is +2).
  int max_lichen_per_tile = 100;
  int power_per_connected_lichen_tile = 1;
  int lichen_watering_cost_factor = 10;
  bool bidding_system = true;  // Only `true` (the Kaggle flow) is supported.
  int factory_processing_rate_water = 100;
  int ice_water_ratio = 4;
  int factory_processing_rate_metal = 50;
  int ore_metal_ratio = 5;
  int factory_charge = 50;
  int factory_water_consumption = 1;
  double power_loss_factor = 0.5;
  std::array<UnitConfig, 2> robots = {UnitConfig::Light(), UnitConfig::Heavy()};

  const UnitConfig& Robot(UnitType type) const {
    return robots[static_cast<int>(type)];
  }
};

// Parses the engine's env_cfg JSON object (text). Validates ranges that the
// engine relies on (positive map size, queue size >= 1, factors > 0, ...).
absl::StatusOr<EnvConfig> EnvConfigFromJson(std::string_view json_text);

// The env_cfg JSON object, keys in the reference engine's order.
std::string EnvConfigToJson(const EnvConfig& config);

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_CONFIG_H_
