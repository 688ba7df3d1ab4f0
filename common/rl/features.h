// Observation planes: a game state from one player's point of view as
// channel-first [C, H, W] floats (C = spec.num_planes()), written into caller
// memory; plus a compact integer encoding for transport that decodes to exactly
// the same floats. Pure functions; thread-safe for distinct output buffers.
#ifndef LUXRL_COMMON_RL_FEATURES_H_
#define LUXRL_COMMON_RL_FEATURES_H_

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "common/lux/game.h"
#include "common/rl/spec.h"

namespace luxrl::rl {

// Writes spec.obs_floats() floats to `out`: plane p, row y, column x at
// out[(p * H + y) * W + x], where x, y are the engine's board coordinates.
// Precondition: the game's map size equals spec.map_size(); player is 0 or 1.
void WritePlanes(const Spec& spec, const lux::Game& game, int player,
                 float* out);

// Transport form: every plane value is k / scale for a small integer k (see
// PlaneTable), so a plane is sent as int16 numerators, zero runs collapsed.
// `DecodePlanes` reproduces the exact floats that `WritePlanes` wrote.
struct EncodedPlanes {
  int32_t num_planes = 0;
  int32_t num_cells = 0;
  std::vector<int16_t> values;  // run-length coded numerators (see features.cc)
  size_t ByteSize() const {
    return values.size() * sizeof(int16_t) + 2 * sizeof(int32_t);
  }
};
EncodedPlanes EncodePlanes(const Spec& spec, const lux::Game& game, int player);
// Errors when the encoding does not fit the spec (corrupt or foreign data).
absl::Status DecodePlanes(const Spec& spec, const EncodedPlanes& encoded,
                          float* out);

}  // namespace luxrl::rl

#endif  // LUXRL_COMMON_RL_FEATURES_H_
