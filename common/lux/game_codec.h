// A compact, versioned binary snapshot of a game, for lockstep replay: a
// process that has the snapshot, the same EnvConfig and both players' actions
// rebuilds every later state exactly (the engine is deterministic).
//
// The snapshot holds the whole State except the config, which both sides
// already have: it carries the config's hash instead and DecodeGame refuses
// another config. Layout (before compression): magic "LXGS", format version,
// config hash, then every State field in declaration order as zigzag varints
// (board layers, units with queues, factories with queues and lichen caches,
// teams, statistics); then zlib-compressed behind the uncompressed size.
// Nothing of the encoding depends on the host (little-endian varints).
//
// Thread-safety: pure functions.
#ifndef LUXRL_COMMON_LUX_GAME_CODEC_H_
#define LUXRL_COMMON_LUX_GAME_CODEC_H_

#include <cstdint>
#include <string>
#include <string_view>

#include "absl/status/statusor.h"
#include "common/lux/config.h"
#include "common/lux/game.h"

namespace luxrl::lux {

inline constexpr uint32_t kGameCodecVersion = 1;

// The snapshot of `game` (compressed). A finished game encodes too but
// decodes as a running one (done() is not part of the state).
std::string EncodeGame(const Game& game);

// The game a snapshot describes, validated as Game::FromState validates.
// InvalidArgument when it was made under another EnvConfig (the hashes are
// named) or by another codec version; DataLoss for anything malformed
// (truncated, bad compression, counts past the board's bounds, trailing
// bytes).
absl::StatusOr<Game> DecodeGame(std::string_view snapshot,
                                const EnvConfig& config);

// 64-bit FNV-1a of the uncompressed encoding: equal for equal states, for a
// segment's end-of-replay check.
uint64_t GameHash(const Game& game);

// FNV-1a 64 of EnvConfigToJson(config).
uint64_t EnvConfigHash(const EnvConfig& config);

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_GAME_CODEC_H_
