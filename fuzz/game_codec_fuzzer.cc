// Fuzz target: the Game snapshot decoder (lux::DecodeGame), as the learner
// runs it on every segment's start state. The input is tried as a snapshot,
// and, as mutations rarely keep zlib's checksum intact, also as the raw
// (uncompressed) encoding wrapped the way EncodeGame wraps it, so that the
// field decoding behind the compression gets fuzzed too. A snapshot that
// decodes must be a game the engine can step, and encode to bytes that
// decode to the same state.
#include <zlib.h>

#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "common/lux/action.h"
#include "common/lux/config.h"
#include "common/lux/game.h"
#include "common/lux/game_codec.h"
#include "common/util/check.h"

namespace {

// EncodeGame's frame: the raw size as a zigzag varint, then zlib.
std::string Wrap(std::string_view raw) {
  std::string out;
  uint64_t n = static_cast<uint64_t>(raw.size()) << 1;  // zigzag of n >= 0
  while (n >= 0x80) {
    out.push_back(static_cast<char>((n & 0x7f) | 0x80));
    n >>= 7;
  }
  out.push_back(static_cast<char>(n));
  uLongf size = compressBound(static_cast<uLong>(raw.size()));
  std::string body(size, '\0');
  if (compress2(reinterpret_cast<Bytef*>(body.data()), &size,
                reinterpret_cast<const Bytef*>(raw.data()),
                static_cast<uLong>(raw.size()), 1) != Z_OK) {
    return std::string();
  }
  body.resize(size);
  return out + body;
}

void Check(std::string_view snapshot) {
  const luxrl::lux::EnvConfig config;
  absl::StatusOr<luxrl::lux::Game> game =
      luxrl::lux::DecodeGame(snapshot, config);
  if (!game.ok()) return;
  const std::string again = luxrl::lux::EncodeGame(*game);
  absl::StatusOr<luxrl::lux::Game> back = luxrl::lux::DecodeGame(again, config);
  LUXRL_CHECK(back.ok());
  LUXRL_CHECK(luxrl::lux::GameHash(*back) == luxrl::lux::GameHash(*game));
  for (int step = 0; step < 3 && !game->done(); ++step) {
    game->Step(luxrl::lux::JointAction{});
  }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view input(reinterpret_cast<const char*>(data), size);
  Check(input);
  if (size > 0) Check(Wrap(input));
  return 0;
}
