// The map corpus recorded with the official engine (gzip JSON lines, one
// board per seed; shared/conformance/lux/README.md section 8): its records,
// read with every field's type checked, and how a generated map differs from
// one.
#ifndef LUXRL_COMMON_LUX_MAP_CORPUS_H_
#define LUXRL_COMMON_LUX_MAP_CORPUS_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "common/lux/mapgen.h"

namespace luxrl::lux {

// One corpus line. The board layers are flat, in the order of Board's
// vectors; fields of the line not listed here are ignored.
struct MapRecord {
  int64_t seed = 0;
  int64_t board_seed = 0;
  std::string map_type;               // "Cave" / "Mountain"
  std::string map_distribution_type;  // "high_ice_high_ore", ...
  std::string symmetry;               // "horizontal" / "vertical"
  int64_t factories_per_team = 0;
  std::vector<int64_t> rubble;
  std::string ice;                // one '0' or '1' per cell
  std::string ore;                // one '0' or '1' per cell
  std::string valid_spawns_mask;  // one '0' or '1' per cell
};

// Parses one line. InvalidArgument naming the field when the line is not a
// JSON object, or a field above is missing or of the wrong type (rubble: an
// array of integers; ice, ore, valid_spawns_mask: strings of '0' and '1').
absl::StatusOr<MapRecord> ParseMapRecord(std::string_view line);

// Every record of a corpus file. Errors name the file and the line
// (ParseMapRecord's, with "PATH line N: " in front), or are ReadGzipLines'
// (NotFound, DataLoss for a damaged or truncated file).
absl::StatusOr<std::vector<MapRecord>> ReadMapCorpus(const std::string& path);

// How `map` differs from `record`: "" when it matches exactly, otherwise
// space-separated items in this order: "<layer>:<differing cells>" for
// rubble, ice, ore and valid_spawns_mask ("<layer>:size <recorded>" when the
// recorded layer has another number of cells), "factories_per_team:<ours>!=
// <recorded>", then the names of differing board_seed, map_type,
// map_distribution_type, symmetry. The seed is not compared.
std::string MapDifference(const MapRecord& record, const GeneratedMap& map);

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_MAP_CORPUS_H_
