// Fuzz target: observations as the runner sends them. The input is JSON
// text taken (a) as a full observation (lux::StateFromObservation, the way
// lux_agent loads step 0), whose game, when it loads, is stepped, and (b) as
// a delta applied to the full observation of a main-phase game
// (lux::ApplyChangeObservation, every later step), whose result is loaded
// the same way.
#include <cstddef>
#include <cstdint>

#include <nlohmann/json.hpp>

#include "common/lux/game.h"
#include "common/lux/obs_json.h"
#include "fuzz/fuzz_games.h"

namespace {

void LoadAndStep(const nlohmann::ordered_json& full) {
  const luxrl::lux::EnvConfig config;
  absl::StatusOr<luxrl::lux::Game> game =
      luxrl::lux::GameFromObservation(full, config);
  if (!game.ok()) return;
  for (int step = 0; step < 2 && !game->done(); ++step) {
    game->Step(luxrl::lux::JointAction{});
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const nlohmann::ordered_json json = nlohmann::ordered_json::parse(
      data, data + size, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded()) return 0;
  LoadAndStep(json);
  static const nlohmann::ordered_json* const base = new nlohmann::ordered_json(
      luxrl::lux::FullObservation(luxrl::fuzz::Games().main.state()));
  absl::StatusOr<nlohmann::ordered_json> applied =
      luxrl::lux::ApplyChangeObservation(*base, json, 48);
  if (applied.ok()) LoadAndStep(*applied);
  return 0;
}
