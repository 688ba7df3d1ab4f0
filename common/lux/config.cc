#include "common/lux/config.h"

#include <functional>
#include <map>
#include <nlohmann/json.hpp>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace luxrl::lux {
namespace {

using Json = nlohmann::ordered_json;

// One table drives parsing and printing, so the two cannot drift apart.
template <typename Config>
struct Field {
  const char* key;
  enum Kind { kInt, kBool, kDouble } kind;
  int Config::*int_field;
  bool Config::*bool_field;
  double Config::*double_field;
};

template <typename C>
Field<C> IntField(const char* key, int C::*f) {
  return {key, Field<C>::kInt, f, nullptr, nullptr};
}
template <typename C>
Field<C> BoolField(const char* key, bool C::*f) {
  return {key, Field<C>::kBool, nullptr, f, nullptr};
}
template <typename C>
Field<C> DoubleField(const char* key, double C::*f) {
  return {key, Field<C>::kDouble, nullptr, nullptr, f};
}

const std::vector<Field<EnvConfig>>& EnvFields() {
  using E = EnvConfig;
  static const auto* fields = new std::vector<Field<E>>{
      IntField<E>("max_episode_length", &E::max_episode_length),
      IntField<E>("map_size", &E::map_size),
      IntField<E>("verbose", &E::verbose),
      BoolField<E>("validate_action_space", &E::validate_action_space),
      IntField<E>("max_transfer_amount", &E::max_transfer_amount),
      IntField<E>("MIN_FACTORIES", &E::min_factories),
      IntField<E>("MAX_FACTORIES", &E::max_factories),
      IntField<E>("CYCLE_LENGTH", &E::cycle_length),
      IntField<E>("DAY_LENGTH", &E::day_length),
      IntField<E>("UNIT_ACTION_QUEUE_SIZE", &E::unit_action_queue_size),
      IntField<E>("MAX_RUBBLE", &E::max_rubble),
      IntField<E>("FACTORY_RUBBLE_AFTER_DESTRUCTION",
                  &E::factory_rubble_after_destruction),
      IntField<E>("INIT_WATER_METAL_PER_FACTORY",
                  &E::init_water_metal_per_factory),
      IntField<E>("INIT_POWER_PER_FACTORY", &E::init_power_per_factory),
      IntField<E>("MIN_LICHEN_TO_SPREAD", &E::min_lichen_to_spread),
      IntField<E>("LICHEN_LOST_WITHOUT_WATER", &E::lichen_lost_without_water),
      IntField<E>("LICHEN_GAINED_WITH_WATER", &E::lichen_gained_with_water),
      IntField<E>("MAX_LICHEN_PER_TILE", &E::max_lichen_per_tile),
      IntField<E>("POWER_PER_CONNECTED_LICHEN_TILE",
                  &E::power_per_connected_lichen_tile),
      IntField<E>("LICHEN_WATERING_COST_FACTOR",
                  &E::lichen_watering_cost_factor),
      BoolField<E>("BIDDING_SYSTEM", &E::bidding_system),
      IntField<E>("FACTORY_PROCESSING_RATE_WATER",
                  &E::factory_processing_rate_water),
      IntField<E>("ICE_WATER_RATIO", &E::ice_water_ratio),
      IntField<E>("FACTORY_PROCESSING_RATE_METAL",
                  &E::factory_processing_rate_metal),
      IntField<E>("ORE_METAL_RATIO", &E::ore_metal_ratio),
      IntField<E>("FACTORY_CHARGE", &E::factory_charge),
      IntField<E>("FACTORY_WATER_CONSUMPTION", &E::factory_water_consumption),
      DoubleField<E>("POWER_LOSS_FACTOR", &E::power_loss_factor),
  };
  return *fields;
}

const std::vector<Field<UnitConfig>>& UnitFields() {
  using U = UnitConfig;
  static const auto* fields = new std::vector<Field<U>>{
      IntField<U>("METAL_COST", &U::metal_cost),
      IntField<U>("POWER_COST", &U::power_cost),
      IntField<U>("CARGO_SPACE", &U::cargo_space),
      IntField<U>("BATTERY_CAPACITY", &U::battery_capacity),
      IntField<U>("CHARGE", &U::charge),
      IntField<U>("INIT_POWER", &U::init_power),
      IntField<U>("MOVE_COST", &U::move_cost),
      DoubleField<U>("RUBBLE_MOVEMENT_COST", &U::rubble_movement_cost),
      IntField<U>("DIG_COST", &U::dig_cost),
      IntField<U>("DIG_RUBBLE_REMOVED", &U::dig_rubble_removed),
      IntField<U>("DIG_RESOURCE_GAIN", &U::dig_resource_gain),
      IntField<U>("DIG_LICHEN_REMOVED", &U::dig_lichen_removed),
      IntField<U>("SELF_DESTRUCT_COST", &U::self_destruct_cost),
      IntField<U>("RUBBLE_AFTER_DESTRUCTION", &U::rubble_after_destruction),
      IntField<U>("ACTION_QUEUE_POWER_COST", &U::action_queue_power_cost),
  };
  return *fields;
}

absl::Status ReadValue(const Json& value, const std::string& name, bool is_int,
                       bool is_bool, int* int_out, bool* bool_out,
                       double* double_out) {
  if (is_int) {
    if (!value.is_number_integer()) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, " must be an integer"));
    }
    const int64_t v = value.get<int64_t>();
    if (v < INT32_MIN || v > INT32_MAX) {
      return absl::InvalidArgumentError(absl::StrCat(name, " is out of range"));
    }
    *int_out = static_cast<int>(v);
  } else if (is_bool) {
    if (!value.is_boolean()) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, " must be a boolean"));
    }
    *bool_out = value.get<bool>();
  } else {
    if (!value.is_number()) {
      return absl::InvalidArgumentError(
          absl::StrCat(name, " must be a number"));
    }
    *double_out = value.get<double>();
  }
  return absl::OkStatus();
}

template <typename C>
absl::Status ParseFields(
    const Json& obj, const std::vector<Field<C>>& fields,
    const std::string& where, C& out,
    const std::function<absl::Status(const std::string&, const Json&)>& extra) {
  if (!obj.is_object())
    return absl::InvalidArgumentError(where + " is not a JSON object");
  for (const auto& [key, value] : obj.items()) {
    const Field<C>* field = nullptr;
    for (const Field<C>& f : fields) {
      if (key == f.key) field = &f;
    }
    if (field == nullptr) {
      if (extra) {
        absl::Status s = extra(key, value);
        if (!s.ok()) return s;
        continue;
      }
      return absl::InvalidArgumentError(
          absl::StrCat("unknown key ", where, ".", key));
    }
    const std::string name = absl::StrCat(where, ".", key);
    absl::Status s = ReadValue(
        value, name, field->kind == Field<C>::kInt,
        field->kind == Field<C>::kBool,
        field->int_field ? &(out.*(field->int_field)) : nullptr,
        field->bool_field ? &(out.*(field->bool_field)) : nullptr,
        field->double_field ? &(out.*(field->double_field)) : nullptr);
    if (!s.ok()) return s;
  }
  return absl::OkStatus();
}

template <typename C>
Json PrintFields(const C& config, const std::vector<Field<C>>& fields) {
  Json out = Json::object();
  for (const Field<C>& f : fields) {
    switch (f.kind) {
      case Field<C>::kInt:
        out[f.key] = config.*(f.int_field);
        break;
      case Field<C>::kBool:
        out[f.key] = config.*(f.bool_field);
        break;
      case Field<C>::kDouble:
        out[f.key] = config.*(f.double_field);
        break;
    }
  }
  return out;
}

absl::Status Validate(const EnvConfig& c) {
  auto positive = [](int v, const char* name) -> absl::Status {
    if (v <= 0)
      return absl::InvalidArgumentError(absl::StrCat(name, " must be > 0"));
    return absl::OkStatus();
  };
  for (auto [v, name] : std::initializer_list<std::pair<int, const char*>>{
           {c.map_size, "map_size"},
           {c.cycle_length, "CYCLE_LENGTH"},
           {c.unit_action_queue_size, "UNIT_ACTION_QUEUE_SIZE"},
           {c.lichen_watering_cost_factor, "LICHEN_WATERING_COST_FACTOR"},
           {c.ice_water_ratio, "ICE_WATER_RATIO"},
           {c.ore_metal_ratio, "ORE_METAL_RATIO"},
           {c.max_episode_length, "max_episode_length"}}) {
    absl::Status s = positive(v, name);
    if (!s.ok()) return s;
  }
  if (c.map_size < 5 || c.map_size > 1024) {
    return absl::InvalidArgumentError("map_size must be in 5..1024");
  }
  if (c.min_factories < 0 || c.max_factories < c.min_factories) {
    return absl::InvalidArgumentError(
        "need 0 <= MIN_FACTORIES <= MAX_FACTORIES");
  }
  if (!c.bidding_system) {
    return absl::UnimplementedError(
        "BIDDING_SYSTEM=false (the non-Kaggle turn-0 flow) is not supported");
  }
  return absl::OkStatus();
}

}  // namespace

std::string_view UnitTypeName(UnitType type) {
  return type == UnitType::kLight ? "LIGHT" : "HEAVY";
}

UnitConfig UnitConfig::Light() {
  UnitConfig c;
  c.metal_cost = 10;
  c.power_cost = 50;
  c.cargo_space = 100;
  c.battery_capacity = 150;
  c.charge = 1;
  c.init_power = 50;
  c.move_cost = 1;
  c.rubble_movement_cost = 0.05;
  c.dig_cost = 5;
  c.dig_rubble_removed = 2;
  c.dig_resource_gain = 2;
  c.dig_lichen_removed = 10;
  c.self_destruct_cost = 10;
  c.rubble_after_destruction = 1;
  c.action_queue_power_cost = 1;
  return c;
}

UnitConfig UnitConfig::Heavy() {
  UnitConfig c;
  c.metal_cost = 100;
  c.power_cost = 500;
  c.cargo_space = 1000;
  c.battery_capacity = 3000;
  c.charge = 10;
  c.init_power = 500;
  c.move_cost = 20;
  c.rubble_movement_cost = 1;
  c.dig_cost = 60;
  c.dig_rubble_removed = 20;
  c.dig_resource_gain = 20;
  c.dig_lichen_removed = 100;
  c.self_destruct_cost = 100;
  c.rubble_after_destruction = 10;
  c.action_queue_power_cost = 10;
  return c;
}

absl::StatusOr<EnvConfig> EnvConfigFromJson(std::string_view json_text) {
  Json j = Json::parse(json_text, nullptr, /*allow_exceptions=*/false);
  if (j.is_discarded())
    return absl::InvalidArgumentError("env_cfg is not valid JSON");
  EnvConfig config;
  auto robots = [&config](const std::string& key,
                          const Json& value) -> absl::Status {
    if (key != "ROBOTS")
      return absl::InvalidArgumentError("unknown key env_cfg." + key);
    if (!value.is_object())
      return absl::InvalidArgumentError("env_cfg.ROBOTS is not an object");
    for (const auto& [name, unit] : value.items()) {
      int index = name == "LIGHT" ? 0 : name == "HEAVY" ? 1 : -1;
      if (index < 0)
        return absl::InvalidArgumentError("unknown robot type ROBOTS." + name);
      absl::Status s =
          ParseFields<UnitConfig>(unit, UnitFields(), "env_cfg.ROBOTS." + name,
                                  config.robots[index], nullptr);
      if (!s.ok()) return s;
    }
    return absl::OkStatus();
  };
  absl::Status s =
      ParseFields<EnvConfig>(j, EnvFields(), "env_cfg", config, robots);
  if (!s.ok()) return s;
  s = Validate(config);
  if (!s.ok()) return s;
  return config;
}

std::string EnvConfigToJson(const EnvConfig& config) {
  Json out = PrintFields(config, EnvFields());
  out["ROBOTS"] = Json::object();
  out["ROBOTS"]["LIGHT"] = PrintFields(config.robots[0], UnitFields());
  out["ROBOTS"]["HEAVY"] = PrintFields(config.robots[1], UnitFields());
  return out.dump();
}

}  // namespace luxrl::lux
