// Observations as JSON, exactly like the reference engine: the full observation
// (`State.get_obs`), the delta observation (`State.get_change_obs`), and the
// reverse, a game built from a full observation. Keys are written in the
// reference engine's order.
#ifndef LUXRL_COMMON_LUX_OBS_JSON_H_
#define LUXRL_COMMON_LUX_OBS_JSON_H_

#include <nlohmann/json_fwd.hpp>

#include "absl/status/statusor.h"
#include "common/lux/config.h"
#include "common/lux/game.h"
#include "common/lux/state.h"

namespace luxrl::lux {

nlohmann::ordered_json FullObservation(const State& state);

// `get_change_obs(previous_full)`: the compressed observation with rubble,
// lichen and lichen_strains as sparse {"x,y": value} objects holding the cells
// that differ from `previous_full`; ice and ore are dropped, valid_spawns_mask
// is dropped once the main phase starts.
nlohmann::ordered_json ChangeObservation(
    const State& state, const nlohmann::ordered_json& previous_full);
// The same, from the state's full observation (`FullObservation(state)`), which
// it consumes.
nlohmann::ordered_json ChangeObservationFromFull(
    nlohmann::ordered_json full, const nlohmann::ordered_json& previous_full);

// Applies a delta observation to the previous full observation (the client-side
// rebuild of the Lux kit and the trace README §3.6, including the
// valid_spawns_mask rule of the last placement step).
absl::StatusOr<nlohmann::ordered_json> ApplyChangeObservation(
    nlohmann::ordered_json previous_full, const nlohmann::ordered_json& delta,
    int map_size);

// Builds a state from a full observation. Lichen and strains are loaded (the
// reference `from_obs` forgets them); lichen caches start empty. Validates
// shapes, ranges and ids.
absl::StatusOr<State> StateFromObservation(const nlohmann::ordered_json& obs,
                                           const EnvConfig& config);
absl::StatusOr<Game> GameFromObservation(const nlohmann::ordered_json& obs,
                                         const EnvConfig& config);

// The engine's per-player statistics in the shape of the reference
// `state.stats[player]`.
nlohmann::ordered_json StatsToJson(const Stats& stats);

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_OBS_JSON_H_
