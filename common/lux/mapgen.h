// Seed-exact map generation: for every seed, the board of the official engine's
// `LuxAI_S2.reset(seed)` (luxai_s2 2.1.9): rubble, ice, ore, valid_spawns_mask
// and factories_per_team. A port of the official generator (Cave and Mountain
// maps, see lux-s2-rules.md section 5), including numpy's legacy RandomState,
// the float32 simplex noise, scipy's convolutions and maximum filter, numpy's
// percentile and the DCT-I Poisson solve. Pure functions; thread-safe (the
// seed-independent noise fields are cached once).
#ifndef LUXRL_COMMON_LUX_MAPGEN_H_
#define LUXRL_COMMON_LUX_MAPGEN_H_

#include <cstdint>
#include <string_view>

#include "absl/status/statusor.h"
#include "common/lux/config.h"
#include "common/lux/game.h"
#include "common/lux/simplex_noise.h"
#include "common/lux/state.h"

namespace luxrl::lux {

enum class MapType : uint8_t { kCave = 0, kMountain = 1 };
enum class MapDistribution : uint8_t {
  kHighIceHighOre = 0,
  kHighIceLowOre = 1,
  kLowIceHighOre = 2,
  kLowIceLowOre = 3,
};

std::string_view MapTypeName(MapType type);  // "Cave" / "Mountain"
std::string_view MapDistributionName(
    MapDistribution dist);                         // "high_ice_high_ore", ...
std::string_view SymmetryName(Symmetry symmetry);  // "horizontal" / "vertical"

struct GeneratedMap {
  int64_t seed = 0;
  uint32_t board_seed = 0;  // RandomState(seed).randint(0, 2**32 - 1)
  MapType map_type = MapType::kCave;
  MapDistribution distribution = MapDistribution::kHighIceHighOre;
  Symmetry symmetry = Symmetry::kHorizontal;
  // rubble, ice, ore, valid_spawns_mask and factories_per_team set; lichen 0,
  // strains and factory occupancy -1.
  Board board;
};

// The board of `reset(seed)`. Errors for a seed outside [0, 2^32 - 1] (numpy
// refuses it) and for the one board seed (0) for which the reference draws from
// numpy's unseeded global generator, so that no map exists to reproduce.
absl::StatusOr<GeneratedMap> GenerateMap(const EnvConfig& config, int64_t seed);

// `LuxAI_S2.reset(seed)`: a game on the seed's map, before the bid step.
// (`Game::FromBoard` stays the way to start from a recorded board.)
absl::StatusOr<Game> ResetGame(const EnvConfig& config, int64_t seed);

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_MAPGEN_H_
