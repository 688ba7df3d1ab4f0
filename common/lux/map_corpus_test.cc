#include "common/lux/map_corpus.h"

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/lux/mapgen.h"
#include "common/lux/testing/gzip_files.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::lux {
namespace {

using Json = nlohmann::ordered_json;
using ::luxrl::lux::testing::GzipLines;
using ::luxrl::lux::testing::ScopedTestFolder;
using ::testing::AllOf;
using ::testing::HasSubstr;

template <typename Layer>
std::string Bits(const Layer& layer) {
  std::string out;
  for (auto v : layer) out.push_back(v != 0 ? '1' : '0');
  return out;
}

// The corpus line of `map`, as the recorder writes it (fields it has beyond
// the parsed ones included).
Json RecordOf(const GeneratedMap& map) {
  Json j = Json::object();
  j["seed"] = map.seed;
  j["board_seed"] = map.board_seed;
  j["map_type"] = std::string(MapTypeName(map.map_type));
  j["map_distribution_type"] =
      std::string(MapDistributionName(map.distribution));
  j["symmetry"] = std::string(SymmetryName(map.symmetry));
  j["factories_per_team"] = map.board.factories_per_team;
  j["map_size"] = map.board.size;
  j["rubble"] = map.board.rubble;
  j["ice"] = Bits(map.board.ice);
  j["ore"] = Bits(map.board.ore);
  j["valid_spawns_mask"] = Bits(map.board.valid_spawns_mask);
  j["rubble_sum"] = 0;
  return j;
}

GeneratedMap Map(int64_t seed) {
  absl::StatusOr<GeneratedMap> map = GenerateMap(EnvConfig{}, seed);
  EXPECT_OK(map.status());
  return *std::move(map);
}

TEST(MapCorpusTest, ARecordOfTheSameMapMatches) {
  const GeneratedMap map = Map(5);
  ASSERT_OK_AND_ASSIGN(MapRecord record, ParseMapRecord(RecordOf(map).dump()));
  EXPECT_EQ(record.seed, 5);
  EXPECT_EQ(record.rubble.size(), map.board.rubble.size());
  EXPECT_EQ(MapDifference(record, map), "");
}

TEST(MapCorpusTest, DifferencesAreCountedPerLayerAndNamedPerField) {
  const GeneratedMap map = Map(5);
  Json j = RecordOf(map);
  j["rubble"][0] = map.board.rubble[0] + 1;
  j["rubble"][7] = map.board.rubble[7] + 1;
  std::string ice = j["ice"];
  ice[3] = ice[3] == '1' ? '0' : '1';
  j["ice"] = ice;
  j["ore"] = "0101";
  j["factories_per_team"] = map.board.factories_per_team + 1;
  j["symmetry"] = "diagonal";
  ASSERT_OK_AND_ASSIGN(MapRecord record, ParseMapRecord(j.dump()));
  EXPECT_EQ(MapDifference(record, map),
            absl::StrCat("rubble:2 ice:1 ore:size 4 factories_per_team:",
                         map.board.factories_per_team,
                         "!=", map.board.factories_per_team + 1, " symmetry"));
}

// Wrong-typed fields are errors naming the field (lux_map --check aborted
// on an uncaught nlohmann::json type error before).
TEST(MapCorpusTest, WrongTypedFieldsAreErrorsNamingTheField) {
  const Json good = RecordOf(Map(5));
  const std::vector<std::pair<std::string, Json>> cases = {
      {"seed", "x"},
      {"board_seed", 1.5},
      {"map_type", 3},
      {"map_distribution_type", nullptr},
      {"symmetry", Json::array()},
      {"factories_per_team", "2"},
      {"rubble", "0"},
      {"rubble", Json::array({0, "1"})},
      {"ice", 5},
      {"ore", Json::array({"0", "1"})},
      {"valid_spawns_mask", "01x"},
  };
  for (const auto& [key, value] : cases) {
    Json bad = good;
    bad[key] = value;
    EXPECT_THAT(ParseMapRecord(bad.dump()),
                StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr(key)))
        << key << " = " << value.dump();
    bad.erase(key);
    EXPECT_THAT(
        ParseMapRecord(bad.dump()),
        StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("no " + key)));
  }
  for (const char* line : {"[1]", "5", "{", ""}) {
    EXPECT_THAT(ParseMapRecord(line),
                StatusIs(absl::StatusCode::kInvalidArgument,
                         HasSubstr("not a JSON object")));
  }
}

TEST(MapCorpusTest, ReadMapCorpusNamesFileAndLine) {
  ScopedTestFolder folder;
  Json bad = RecordOf(Map(6));
  bad["ice"] = 5;
  const std::string path = folder.Write(
      "maps.jsonl.gz", GzipLines({RecordOf(Map(5)).dump(), bad.dump()}));
  EXPECT_THAT(
      ReadMapCorpus(path),
      StatusIs(absl::StatusCode::kInvalidArgument,
               AllOf(HasSubstr(path + " line 2: ice is not a string"))));
}

TEST(MapCorpusTest, ReadMapCorpusRefusesATruncatedFile) {
  ScopedTestFolder folder;
  std::vector<size_t> ends;
  const std::string gz =
      GzipLines({RecordOf(Map(5)).dump(), RecordOf(Map(6)).dump()}, &ends);
  ASSERT_OK_AND_ASSIGN(std::vector<MapRecord> both,
                       ReadMapCorpus(folder.Write("maps.jsonl.gz", gz)));
  EXPECT_EQ(both.size(), 2u);
  const std::string cut = folder.Write("cut.jsonl.gz", gz.substr(0, ends[0]));
  EXPECT_THAT(ReadMapCorpus(cut),
              StatusIs(absl::StatusCode::kDataLoss, HasSubstr("truncated")));
}

}  // namespace
}  // namespace luxrl::lux
