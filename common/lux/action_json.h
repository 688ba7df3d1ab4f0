// Builds typed actions (action.h) from JSON, treating every JSON shape exactly
// as the reference engine treats the Python object that the same JSON decodes
// to (see lux-s2-rules.md §3.3, §4 and §7b): floats inside action vectors
// truncate toward zero, numeric strings pass, `true` is a factory action 1, a
// float factory action fails the agent, and so on. Never throws.
#ifndef LUXRL_COMMON_LUX_ACTION_JSON_H_
#define LUXRL_COMMON_LUX_ACTION_JSON_H_

#include <nlohmann/json_fwd.hpp>

#include "absl/status/statusor.h"
#include "common/lux/action.h"
#include "common/lux/config.h"
#include "common/lux/game.h"

namespace luxrl::lux {

// A submitted number as JSON again (integers, floats and booleans keep their
// JSON type).
nlohmann::ordered_json JsonNumberToJson(const JsonNumber& number);

BidAction BidActionFromJson(const nlohmann::ordered_json& value);
PlacementAction PlacementActionFromJson(const nlohmann::ordered_json& value);
MainAction MainActionFromJson(const nlohmann::ordered_json& value,
                              const EnvConfig& config);

// Parses `{"player_0": A0, "player_1": A1}` for the given phase. A missing
// player is treated as a null action (the agent fails, as a crashed Kaggle
// agent does). Errors only when `actions` is not a JSON object.
absl::StatusOr<JointAction> JointActionFromJson(
    const nlohmann::ordered_json& actions, Phase phase,
    const EnvConfig& config);

// A well-formed action (as agents build them: MakeBid, placements of kPlace
// or kSkip, main entries of factories and units) as the JSON a kit sends for
// `phase`: {"faction", "bid"}, {"spawn", "metal", "water"} or {} when
// skipping, {"factory_<id>": a, "unit_<id>": [[6 ints]...]}. Entries that
// cannot be written as a kit would (a kOther key, a malformed value) are
// left out. JointActionFromJson of the result gives the action back.
nlohmann::ordered_json PlayerActionToJson(const PlayerAction& action,
                                          Phase phase);

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_ACTION_JSON_H_
