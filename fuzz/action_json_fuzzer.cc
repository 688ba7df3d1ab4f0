// Fuzz target: actions as the kits send them (lux::JointActionFromJson) in
// every phase, then the engine step on them. The input is JSON text for
// {"player_0": ..., "player_1": ...}; whatever it holds, parsing returns an
// action and stepping never fails (lux-s2-rules.md: bad actions fail the
// agent or are skipped).
#include <cstddef>
#include <cstdint>

#include <nlohmann/json.hpp>

#include "common/lux/action_json.h"
#include "common/lux/game.h"
#include "fuzz/fuzz_games.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const nlohmann::ordered_json json = nlohmann::ordered_json::parse(
      data, data + size, nullptr, /*allow_exceptions=*/false);
  if (json.is_discarded()) return 0;
  const luxrl::fuzz::FuzzGames& games = luxrl::fuzz::Games();
  for (const luxrl::lux::Game* base :
       {&games.bid, &games.placement, &games.main}) {
    absl::StatusOr<luxrl::lux::JointAction> actions =
        luxrl::lux::JointActionFromJson(json, base->phase(), base->config());
    if (!actions.ok()) continue;  // not an object
    luxrl::lux::Game game = *base;
    game.Step(*actions);
  }
  return 0;
}
