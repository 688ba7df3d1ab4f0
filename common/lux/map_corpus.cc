#include "common/lux/map_corpus.h"

#include <algorithm>
#include <nlohmann/json.hpp>
#include <utility>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/lux/json_fields.h"
#include "common/lux/trace.h"
#include "common/util/status_macros.h"

namespace luxrl::lux {
namespace {

using Json = nlohmann::ordered_json;

absl::StatusOr<std::string> BitsField(const Json& record, const char* key) {
  ASSIGN_OR_RETURN(std::string bits,
                   JsonStringMember(record, /*place=*/{}, key));
  if (bits.find_first_not_of("01") != std::string::npos) {
    return absl::InvalidArgumentError(
        absl::StrCat(key, " holds a character other than '0' and '1'"));
  }
  return bits;
}

absl::StatusOr<std::vector<int64_t>> IntsField(const Json& record,
                                               const char* key) {
  ASSIGN_OR_RETURN(const Json* value, JsonMember(record, /*place=*/{}, key));
  if (!value->is_array()) {
    return absl::InvalidArgumentError(
        absl::StrCat(key, " is not an array: ", ShortJson(*value)));
  }
  std::vector<int64_t> out;
  out.reserve(value->size());
  for (size_t i = 0; i < value->size(); ++i) {
    const Json& cell = (*value)[i];
    if (!cell.is_number_integer()) {
      return absl::InvalidArgumentError(
          absl::StrCat(key, "[", i, "] is not an integer: ", ShortJson(cell)));
    }
    out.push_back(cell.get<int64_t>());
  }
  return out;
}

// Cells where `recorded` and `ours` differ, or "size N" when the counts
// differ; "" when equal.
template <typename Recorded, typename Same>
std::string LayerDifference(const char* name, const Recorded& recorded,
                            size_t cells, const Same& same) {
  if (recorded.size() != cells) {
    return absl::StrCat(name, ":size ", recorded.size());
  }
  int differing = 0;
  for (size_t i = 0; i < cells; ++i) differing += !same(i);
  return differing == 0 ? "" : absl::StrCat(name, ":", differing);
}

template <typename Layer>
std::string BitsDifference(const char* name, const std::string& recorded,
                           const Layer& ours) {
  return LayerDifference(name, recorded, ours.size(), [&](size_t i) {
    return (recorded[i] == '1') == (ours[i] != 0);
  });
}

}  // namespace

absl::StatusOr<MapRecord> ParseMapRecord(std::string_view line) {
  const Json record = Json::parse(line, nullptr, /*allow_exceptions=*/false);
  if (record.is_discarded() || !record.is_object()) {
    return absl::InvalidArgumentError("not a JSON object");
  }
  MapRecord out;
  ASSIGN_OR_RETURN(out.seed, JsonIntMember(record, /*place=*/{}, "seed"));
  ASSIGN_OR_RETURN(out.board_seed,
                   JsonIntMember(record, /*place=*/{}, "board_seed"));
  ASSIGN_OR_RETURN(out.map_type,
                   JsonStringMember(record, /*place=*/{}, "map_type"));
  ASSIGN_OR_RETURN(
      out.map_distribution_type,
      JsonStringMember(record, /*place=*/{}, "map_distribution_type"));
  ASSIGN_OR_RETURN(out.symmetry,
                   JsonStringMember(record, /*place=*/{}, "symmetry"));
  ASSIGN_OR_RETURN(out.factories_per_team,
                   JsonIntMember(record, /*place=*/{}, "factories_per_team"));
  ASSIGN_OR_RETURN(out.rubble, IntsField(record, "rubble"));
  ASSIGN_OR_RETURN(out.ice, BitsField(record, "ice"));
  ASSIGN_OR_RETURN(out.ore, BitsField(record, "ore"));
  ASSIGN_OR_RETURN(out.valid_spawns_mask,
                   BitsField(record, "valid_spawns_mask"));
  return out;
}

absl::StatusOr<std::vector<MapRecord>> ReadMapCorpus(const std::string& path) {
  ASSIGN_OR_RETURN(const std::vector<std::string> lines, ReadGzipLines(path));
  std::vector<MapRecord> records;
  records.reserve(lines.size());
  for (size_t i = 0; i < lines.size(); ++i) {
    absl::StatusOr<MapRecord> record = ParseMapRecord(lines[i]);
    if (!record.ok()) {
      return absl::Status(
          record.status().code(),
          absl::StrCat(path, " line ", i + 1, ": ", record.status().message()));
    }
    records.push_back(*std::move(record));
  }
  return records;
}

std::string MapDifference(const MapRecord& record, const GeneratedMap& map) {
  const Board& b = map.board;
  std::vector<std::string> items = {
      LayerDifference(
          "rubble", record.rubble, b.rubble.size(),
          [&](size_t i) { return record.rubble[i] == b.rubble[i]; }),
      BitsDifference("ice", record.ice, b.ice),
      BitsDifference("ore", record.ore, b.ore),
      BitsDifference("valid_spawns_mask", record.valid_spawns_mask,
                     b.valid_spawns_mask),
  };
  if (record.factories_per_team != b.factories_per_team) {
    items.push_back(absl::StrCat("factories_per_team:", b.factories_per_team,
                                 "!=", record.factories_per_team));
  }
  if (record.board_seed != static_cast<int64_t>(map.board_seed)) {
    items.push_back("board_seed");
  }
  if (record.map_type != MapTypeName(map.map_type)) items.push_back("map_type");
  if (record.map_distribution_type != MapDistributionName(map.distribution)) {
    items.push_back("map_distribution_type");
  }
  if (record.symmetry != SymmetryName(map.symmetry))
    items.push_back("symmetry");
  items.erase(std::remove(items.begin(), items.end(), ""), items.end());
  return absl::StrJoin(items, " ");
}

}  // namespace luxrl::lux
