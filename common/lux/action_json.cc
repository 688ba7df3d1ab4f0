#include "common/lux/action_json.h"

#include <cctype>
#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "absl/status/status.h"

namespace luxrl::lux {
namespace {

using Json = nlohmann::ordered_json;

bool IsPyInt(const Json& j) { return j.is_number_integer() || j.is_boolean(); }
bool IsPyNumber(const Json& j) { return j.is_number() || j.is_boolean(); }

std::optional<int64_t> JsonInt(const Json& j) {
  if (j.is_boolean()) return j.get<bool>() ? 1 : 0;
  if (j.is_number_unsigned()) {
    const uint64_t u = j.get<uint64_t>();
    if (u > static_cast<uint64_t>(INT64_MAX)) return std::nullopt;
    return static_cast<int64_t>(u);
  }
  if (j.is_number_integer()) return j.get<int64_t>();
  return std::nullopt;
}

JsonNumber ToJsonNumber(const Json& j) {
  if (j.is_boolean())
    return {JsonNumber::Kind::kBool, j.get<bool>() ? 1 : 0, 0.0};
  if (std::optional<int64_t> i = JsonInt(j)) return JsonNumber::Int(*i);
  return JsonNumber::Float(j.get<double>());
}

// Python's int(str): optional surrounding whitespace, a sign, decimal digits
// with single underscores between them.
std::optional<int64_t> ParsePythonIntLiteral(const std::string& s) {
  size_t b = 0;
  size_t e = s.size();
  while (b < e && std::isspace(static_cast<unsigned char>(s[b]))) ++b;
  while (e > b && std::isspace(static_cast<unsigned char>(s[e - 1]))) --e;
  bool negative = false;
  if (b < e && (s[b] == '+' || s[b] == '-')) negative = s[b++] == '-';
  if (b == e || !std::isdigit(static_cast<unsigned char>(s[b])))
    return std::nullopt;
  int64_t value = 0;
  bool last_underscore = false;
  for (size_t i = b; i < e; ++i) {
    const char c = s[i];
    if (c == '_') {
      if (last_underscore) return std::nullopt;
      last_underscore = true;
      continue;
    }
    if (!std::isdigit(static_cast<unsigned char>(c))) return std::nullopt;
    last_underscore = false;
    if (value > (INT64_MAX - (c - '0')) / 10) return std::nullopt;
    value = value * 10 + (c - '0');
  }
  if (last_underscore) return std::nullopt;
  return negative ? -value : value;
}

// numpy's `np.array(vec).astype(int)` (and `np.asarray(vec, dtype=int64)`):
// numbers and bools convert (floats truncate toward zero); if any element is a
// string the whole array is a string array and every element must then be an
// integer literal. Anything else raises (nullopt).
std::optional<std::vector<int64_t>> ConvertVector(const Json& vec) {
  if (!vec.is_array()) return std::nullopt;
  bool any_string = false;
  for (const Json& el : vec) any_string = any_string || el.is_string();
  std::vector<int64_t> out;
  out.reserve(vec.size());
  for (const Json& el : vec) {
    if (any_string) {
      if (el.is_string()) {
        std::optional<int64_t> v = ParsePythonIntLiteral(el.get<std::string>());
        if (!v) return std::nullopt;
        out.push_back(*v);
      } else if (el.is_number_integer()) {
        std::optional<int64_t> v = JsonInt(el);
        if (!v) return std::nullopt;
        out.push_back(*v);
      } else {
        return std::nullopt;  // str(2.5) or "True" is no integer literal
      }
    } else if (el.is_number_float()) {
      const double f = std::trunc(el.get<double>());
      if (!(f > -9.2e18 && f < 9.2e18)) return std::nullopt;
      out.push_back(static_cast<int64_t>(f));
    } else if (IsPyInt(el)) {
      std::optional<int64_t> v = JsonInt(el);
      if (!v) return std::nullopt;
      out.push_back(*v);
    } else {
      return std::nullopt;  // null, nested list, object
    }
  }
  return out;
}

// Parses "<prefix><decimal id>" exactly as Python would compare it with
// f"{prefix}{id}".
int32_t ParseId(const std::string& key, const char* prefix) {
  const std::string p(prefix);
  if (key.size() <= p.size() || key.compare(0, p.size(), p) != 0) return -1;
  const std::string digits = key.substr(p.size());
  if (digits.size() > 9) return -1;
  if (digits.size() > 1 && digits[0] == '0') return -1;
  int32_t v = 0;
  for (char c : digits) {
    if (!std::isdigit(static_cast<unsigned char>(c))) return -1;
    v = v * 10 + (c - '0');
  }
  return v;
}

ActionEntry EntryFromJson(const std::string& key, const Json& value,
                          const EnvConfig& config) {
  ActionEntry e;
  if (key.find("factory") != std::string::npos) {
    e.target = ActionEntry::Target::kFactory;
    e.id = ParseId(key, "factory_");
    // format_factory_action compares with ==, so 1.0 and true are 1; gym's
    // Discrete only accepts Python ints (bools included).
    if (IsPyNumber(value)) {
      const double v = value.is_boolean() ? (value.get<bool>() ? 1 : 0)
                                          : value.get<double>();
      if (v == 0 || v == 1 || v == 2) e.factory_action = static_cast<int8_t>(v);
    }
    e.value_in_space = IsPyInt(value) && e.factory_action >= 0;
    return e;
  }
  if (key.find("unit") != std::string::npos) {
    e.target = ActionEntry::Target::kUnit;
    e.id = ParseId(key, "unit_");
  } else {
    e.target = ActionEntry::Target::kOther;
    e.value_in_space = false;
    return e;
  }
  if (!value.is_array()) {
    e.unit_value_is_list = false;
    e.value_in_space = false;
    return e;
  }
  const size_t limit = static_cast<size_t>(config.unit_action_queue_size);
  e.value_in_space = value.size() <= limit;
  for (size_t i = 0; i < value.size(); ++i) {
    std::optional<std::vector<int64_t>> v = ConvertVector(value[i]);
    std::array<int64_t, 6> vec{};
    const bool convertible = v.has_value() && v->size() >= 6;
    if (convertible) std::copy(v->begin(), v->begin() + 6, vec.begin());
    if (!(convertible && v->size() == 6 &&
          UnitVectorInSpace(vec, config.max_transfer_amount))) {
      e.value_in_space = false;
    }
    if (i >= limit || e.unit_format_raises) continue;
    if (!convertible || vec[0] < 0 || vec[0] >= kNumActionTypes) {
      e.unit_format_raises = true;
      e.queue.clear();
      continue;
    }
    e.queue.push_back(FormatUnitAction(vec));
  }
  return e;
}

}  // namespace

Json JsonNumberToJson(const JsonNumber& n) {
  switch (n.kind) {
    case JsonNumber::Kind::kInt:
      return n.int_value;
    case JsonNumber::Kind::kFloat:
      return n.float_value;
    case JsonNumber::Kind::kBool:
      return n.int_value != 0;
  }
  return nullptr;
}

BidAction BidActionFromJson(const Json& value) {
  BidAction a;
  a.kind = BidAction::Kind::kFailNoTeam;
  if (!value.is_object() || !value.contains("faction") ||
      !value.contains("bid"))
    return a;
  const Json& faction = value["faction"];
  if (!faction.is_string()) return a;
  for (int i = 0; i < static_cast<int>(kFactionNames.size()); ++i) {
    if (faction.get<std::string>() == kFactionNames[i]) {
      a.faction = i;
      a.kind = BidAction::Kind::kValid;
    }
  }
  if (a.kind != BidAction::Kind::kValid) return a;
  const Json& bid = value["bid"];
  if (!IsPyNumber(bid)) {
    a.kind = BidAction::Kind::kFailWithTeam;
    return a;
  }
  a.bid = ToJsonNumber(bid);
  return a;
}

PlacementAction PlacementActionFromJson(const Json& value) {
  PlacementAction a;
  static const char* kKeys[3] = {"spawn", "water", "metal"};
  if (value.is_null()) {
    a.kind = PlacementAction::Kind::kNull;
    return a;
  }
  if (value.is_number() ||
      value.is_boolean()) {  // `"spawn" in 5` raises TypeError
    a.kind = PlacementAction::Kind::kRaises;
    return a;
  }
  if (!value.is_object()) {
    // `in` on a list tests membership, on a string substrings; a["spawn"] then
    // raises.
    bool all = true;
    for (const char* k : kKeys) {
      bool found = false;
      if (value.is_array()) {
        for (const Json& el : value)
          found = found || (el.is_string() && el == k);
      } else if (value.is_string()) {
        found = value.get<std::string>().find(k) != std::string::npos;
      }
      all = all && found;
    }
    a.kind =
        all ? PlacementAction::Kind::kRaises : PlacementAction::Kind::kSkip;
    return a;
  }
  for (const char* k : kKeys) {
    if (!value.contains(k)) return a;  // kSkip
  }
  a.kind = PlacementAction::Kind::kPlace;
  const Json& water = value["water"];
  const Json& metal = value["metal"];
  a.water_is_number = IsPyNumber(water);
  a.metal_is_number = IsPyNumber(metal);
  if (a.water_is_number) a.water = ToJsonNumber(water);
  if (a.metal_is_number) a.metal = ToJsonNumber(metal);
  const Json& spawn = value["spawn"];
  a.spawn_is_int_pair = spawn.is_array() && spawn.size() == 2 &&
                        IsPyInt(spawn[0]) && IsPyInt(spawn[1]) &&
                        JsonInt(spawn[0]) && JsonInt(spawn[1]);
  if (a.spawn_is_int_pair) {
    a.spawn_x = *JsonInt(spawn[0]);
    a.spawn_y = *JsonInt(spawn[1]);
  }
  return a;
}

MainAction MainActionFromJson(const Json& value, const EnvConfig& config) {
  MainAction a;
  if (value.is_null()) {
    a.kind = MainAction::Kind::kNull;
    return a;
  }
  if (!value.is_object()) {
    a.kind = MainAction::Kind::kNotObject;
    return a;
  }
  a.entries.reserve(value.size());
  for (const auto& [key, v] : value.items())
    a.entries.push_back(EntryFromJson(key, v, config));
  return a;
}

absl::StatusOr<JointAction> JointActionFromJson(const Json& actions,
                                                Phase phase,
                                                const EnvConfig& config) {
  if (!actions.is_object()) {
    return absl::InvalidArgumentError(
        "actions must be an object keyed by player_0/player_1");
  }
  JointAction joint;
  static const Json kNull = nullptr;
  for (int p = 0; p < 2; ++p) {
    const std::string name = p == 0 ? "player_0" : "player_1";
    const Json& a = actions.contains(name) ? actions[name] : kNull;
    switch (phase) {
      case Phase::kBid:
        joint[p].bid = BidActionFromJson(a);
        break;
      case Phase::kPlacement:
        joint[p].placement = PlacementActionFromJson(a);
        break;
      case Phase::kMain:
        joint[p].main = MainActionFromJson(a, config);
        break;
    }
  }
  return joint;
}

nlohmann::ordered_json PlayerActionToJson(const PlayerAction& action,
                                          Phase phase) {
  nlohmann::ordered_json j = nlohmann::ordered_json::object();
  if (phase == Phase::kBid) {
    j["faction"] = kFactionNames[static_cast<size_t>(action.bid.faction)];
    j["bid"] = JsonNumberToJson(action.bid.bid);
  } else if (phase == Phase::kPlacement) {
    const PlacementAction& p = action.placement;
    if (p.kind == PlacementAction::Kind::kPlace) {
      j["spawn"] = {p.spawn_x, p.spawn_y};
      j["metal"] = JsonNumberToJson(p.metal);
      j["water"] = JsonNumberToJson(p.water);
    }
  } else {
    for (const ActionEntry& e : action.main.entries) {
      if (e.id < 0) continue;
      if (e.target == ActionEntry::Target::kFactory && e.factory_action >= 0) {
        j["factory_" + std::to_string(e.id)] = static_cast<int>(e.factory_action);
      } else if (e.target == ActionEntry::Target::kUnit &&
                 e.unit_value_is_list && !e.unit_format_raises) {
        nlohmann::ordered_json queue = nlohmann::ordered_json::array();
        for (const UnitAction& a : e.queue) {
          queue.push_back({a.type, a.direction, a.resource, a.amount, a.repeat,
                           a.n});
        }
        j["unit_" + std::to_string(e.id)] = std::move(queue);
      }
    }
  }
  return j;
}

}  // namespace luxrl::lux
