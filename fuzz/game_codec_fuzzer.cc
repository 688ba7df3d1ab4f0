// Fuzz target: the Game snapshot decoder (lux::DecodeGame), as the learner
// runs it on every segment's start state. A snapshot that decodes must be a
// game the engine can step, and encode to bytes that decode to the same
// state.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "common/lux/action.h"
#include "common/lux/config.h"
#include "common/lux/game.h"
#include "common/lux/game_codec.h"
#include "common/util/check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const luxrl::lux::EnvConfig config;
  absl::StatusOr<luxrl::lux::Game> game = luxrl::lux::DecodeGame(
      std::string_view(reinterpret_cast<const char*>(data), size), config);
  if (!game.ok()) return 0;
  const std::string again = luxrl::lux::EncodeGame(*game);
  absl::StatusOr<luxrl::lux::Game> back = luxrl::lux::DecodeGame(again, config);
  LUXRL_CHECK(back.ok());
  LUXRL_CHECK(luxrl::lux::GameHash(*back) == luxrl::lux::GameHash(*game));
  for (int step = 0; step < 3 && !game->done(); ++step) {
    game->Step(luxrl::lux::JointAction{});
  }
  return 0;
}
