// Typed form of everything an agent can submit to the Lux engine in one step.
//
// The reference engine receives Python objects, and how it treats malformed
// input depends on their Python types (a float inside an action vector is
// truncated, a float factory action fails the agent, a string bid raises after
// the team was created, ...). These structs record the outcome of every such
// type-dependent decision, so the engine itself only makes the decisions that
// depend on the game state. `action_json.h` builds them from JSON exactly as
// the reference engine would treat the same JSON; RL code builds them directly
// (see `MakeQueueEntry` etc.).
#ifndef LUXRL_COMMON_LUX_ACTION_H_
#define LUXRL_COMMON_LUX_ACTION_H_

#include <array>
#include <cstdint>
#include <vector>

namespace luxrl::lux {

enum class ActionType : uint8_t {
  kMove = 0,
  kTransfer = 1,
  kPickup = 2,
  kDig = 3,
  kSelfDestruct = 4,
  kRecharge = 5,
};
inline constexpr int kNumActionTypes = 6;
inline constexpr int kNumDirections =
    5;  // 0 center, 1 up, 2 right, 3 down, 4 left.
inline constexpr int kNumResources =
    5;  // 0 ice, 1 ore, 2 water, 3 metal, 4 power.
inline constexpr std::array<int, 5> kDeltaX = {0, 0, 1, 0, -1};
inline constexpr std::array<int, 5> kDeltaY = {0, -1, 0, 1, 0};

// One robot action as the engine stores it: fields that do not apply to the
// type are 0 (the reference engine's normalisation), `n` is the remaining
// count. Fields are int64 because a failing agent's queue is stored as
// submitted (n = 0, repeat = -1, direction 5, ...).
struct UnitAction {
  int64_t type = 0;
  int64_t direction = 0;
  int64_t resource = 0;
  int64_t amount = 0;
  int64_t repeat = 0;
  int64_t n = 1;

  ActionType action_type() const { return static_cast<ActionType>(type); }
  bool operator==(const UnitAction& o) const {
    return type == o.type && direction == o.direction &&
           resource == o.resource && amount == o.amount && repeat == o.repeat &&
           n == o.n;
  }
  bool operator!=(const UnitAction& o) const { return !(*this == o); }
};

// Builds a normalised action from a raw 6-vector whose type is in 0..5
// (`format_action_vec`).
UnitAction FormatUnitAction(const std::array<int64_t, 6>& vec);

// True when the raw 6-vector lies inside the engine's action space (gym Box
// bounds): 0<=type<=5, 0<=dir<=4, 0<=res<=4, 0<=amount<=max_transfer_amount+1,
// 0<=repeat<=9999, 1<=n<=9999.
bool UnitVectorInSpace(const std::array<int64_t, 6>& vec,
                       int max_transfer_amount);

enum class FactoryAction : int8_t {
  kBuildLight = 0,
  kBuildHeavy = 1,
  kWater = 2
};

// One key/value pair of a main-phase action object, in submitted order.
struct ActionEntry {
  enum class Target : uint8_t {
    kFactory,  // the key contains "factory"
    kUnit,     // else the key contains "unit"
    kOther,    // neither: ignored when applied, but not in the action space
  };
  Target target = Target::kOther;
  // Global id of "factory_<id>" / "unit_<id>"; -1 when the key is not exactly
  // of that form (the engine then finds no such actor).
  int32_t id = -1;
  // Whether the raw submitted value has the types and bounds of the action
  // space, including fields the normalisation drops (a move with resource 7).
  // The engine itself also checks the key, the queue length and the bounds of
  // the stored actions.
  bool value_in_space = true;

  // Factory: the action that `format_factory_action` makes of the value, or -1
  // when it raises (a value not equal to 0, 1 or 2: the rest of the agent's
  // object is then abandoned).
  int8_t factory_action = -1;

  // Unit: whether the value is a list (anything else fails the agent), whether
  // formatting the first `UNIT_ACTION_QUEUE_SIZE` vectors raises (abandoning
  // the rest of the object), and the formatted queue when it does not.
  bool unit_value_is_list = true;
  bool unit_format_raises = false;
  std::vector<UnitAction> queue;
};

// Main phase: the player's action object. `kind == kNull` is a missing / null
// action and `kNotObject` any other non-object value; both fail the agent and
// apply nothing.
struct MainAction {
  enum class Kind : uint8_t { kObject, kNull, kNotObject };
  Kind kind = Kind::kObject;
  std::vector<ActionEntry> entries;
};

// A number as submitted in JSON (bids are echoed back exactly as sent).
struct JsonNumber {
  enum class Kind : uint8_t { kInt, kFloat, kBool };
  Kind kind = Kind::kInt;
  int64_t int_value = 0;   // kInt and kBool (0/1)
  double float_value = 0;  // kFloat

  double AsDouble() const {
    return kind == Kind::kFloat ? float_value : static_cast<double>(int_value);
  }
  static JsonNumber Int(int64_t v) { return {Kind::kInt, v, 0.0}; }
  static JsonNumber Float(double v) { return {Kind::kFloat, 0, v}; }
  bool operator==(const JsonNumber& o) const {
    return kind == o.kind && int_value == o.int_value &&
           float_value == o.float_value;
  }
};

// Bid step: `{"faction": name, "bid": number}`.
struct BidAction {
  enum class Kind : uint8_t {
    kValid,         // team created, bid is a number
    kFailNoTeam,    // null, not a dict, a key missing, or an unknown faction
    kFailWithTeam,  // team created (bid 0), then the bid value raised (string,
                    // null, list)
  };
  Kind kind = Kind::kValid;
  int faction = 0;  // index into kFactionNames
  JsonNumber bid;
};

inline constexpr std::array<const char*, 4> kFactionNames = {
    "AlphaStrike", "MotherMars", "TheBuilders", "FirstMars"};

// Placement step: `{"spawn": [x, y], "water": w, "metal": m}`.
struct PlacementAction {
  enum class Kind : uint8_t {
    kSkip,    // a dict (or other container) without all three keys
    kPlace,   // all three keys present
    kNull,    // null: the agent fails
    kRaises,  // a value that makes the engine raise when it looks at the keys
              // (e.g. a number)
  };
  Kind kind = Kind::kSkip;
  // kPlace: whether each value is usable; evaluated lazily by the engine in the
  // reference order (a value that is never looked at cannot fail the agent).
  bool water_is_number = true;
  bool metal_is_number = true;
  JsonNumber water;
  JsonNumber metal;
  bool spawn_is_int_pair =
      true;  // a list of exactly two integers (bools count as integers)
  int64_t spawn_x = 0;
  int64_t spawn_y = 0;
};

// What one player submits in one step; the engine reads the member that matches
// its phase. A member that does not match the phase (e.g. a MainAction during
// placement) is never read: callers set the one for the current phase
// (`Game::phase()`).
struct PlayerAction {
  BidAction bid;
  PlacementAction placement;
  MainAction main;
};

using JointAction = std::array<PlayerAction, 2>;

// Helpers for code that builds actions directly.
ActionEntry MakeQueueEntry(int32_t unit_id, std::vector<UnitAction> queue);
ActionEntry MakeFactoryEntry(int32_t factory_id, FactoryAction action);
UnitAction MakeMove(int direction, int64_t repeat = 0, int64_t n = 1);
UnitAction MakeTransfer(int direction, int resource, int64_t amount,
                        int64_t repeat = 0, int64_t n = 1);
UnitAction MakePickup(int resource, int64_t amount, int64_t repeat = 0,
                      int64_t n = 1);
UnitAction MakeDig(int64_t repeat = 0, int64_t n = 1);
UnitAction MakeSelfDestruct(int64_t repeat = 0, int64_t n = 1);
UnitAction MakeRecharge(int64_t target_power, int64_t repeat = 0,
                        int64_t n = 1);
PlayerAction MakeBid(int faction, int64_t bid);
PlayerAction MakePlacement(int x, int y, int64_t water, int64_t metal);

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_ACTION_H_
