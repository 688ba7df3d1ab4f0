// Replays every public conformance trace (shared/conformance/lux/traces)
// through the engine and compares the complete state after every step with the
// official engine's recording, and checks that the traces on disk are the ones
// the folder's index.json lists. Skips with a message when the shared folder is
// absent (a user's clone), fails instead with LUXRL_REQUIRE_SHARED=1; set
// LUXRL_SHARED_DIR to point elsewhere.
#include "common/lux/conformance.h"

#include <algorithm>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <iterator>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <system_error>
#include <vector>

#include "common/lux/trace.h"
#include "common/util/status_matchers.h"
#include "common/util/testing/shared_data.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::lux {
namespace {

using ::testing::HasSubstr;

// The trace families the conformance test replays, one test each.
constexpr const char* kFamilies[] = {"miner", "random", "brawler", "faults"};

std::string TracesDir() {
  return shared_data::SharedPath("conformance/lux/traces");
}

std::string IndexFile() { return TracesDir() + "/index.json"; }

bool IsTraceName(const std::string& name) {
  return name.size() > 9 && name.substr(name.size() - 9) == ".jsonl.gz";
}

// File names (not paths) of the traces in TracesDir() named "<prefix>-*"
// (every trace when `prefix` is empty), sorted.
std::vector<std::string> TraceNames(const std::string& prefix) {
  std::vector<std::string> names;
  std::error_code ec;
  if (!std::filesystem::is_directory(TracesDir(), ec)) return names;
  for (const auto& e : std::filesystem::directory_iterator(TracesDir(), ec)) {
    const std::string name = e.path().filename().string();
    if (IsTraceName(name) &&
        (prefix.empty() || name.rfind(prefix + "-", 0) == 0)) {
      names.push_back(name);
    }
  }
  std::sort(names.begin(), names.end());
  return names;
}

std::vector<std::string> TraceFiles(const std::string& prefix) {
  std::vector<std::string> files;
  for (const std::string& name : TraceNames(prefix)) {
    files.push_back(TracesDir() + "/" + name);
  }
  return files;
}

// index.json (one row per trace: file, policy, bytes, ...), or nullopt when
// the folder has none. An index that does not parse as a JSON array fails
// the test and reads as empty.
std::optional<nlohmann::json> ReadIndex() {
  std::error_code ec;
  if (!std::filesystem::exists(IndexFile(), ec)) return std::nullopt;
  std::ifstream in(IndexFile());
  nlohmann::json index = nlohmann::json::parse(in, nullptr, false);
  if (index.is_discarded() || !index.is_array()) {
    ADD_FAILURE() << IndexFile() << " is not a JSON array";
    return nlohmann::json::array();
  }
  return index;
}

// The file names the index lists for policy `family` (all when empty), sorted.
std::vector<std::string> IndexedNames(const nlohmann::json& index,
                                      const std::string& family) {
  std::vector<std::string> names;
  for (const nlohmann::json& row : index) {
    if (family.empty() || row.value("policy", "") == family) {
      names.push_back(row.value("file", ""));
    }
  }
  std::sort(names.begin(), names.end());
  return names;
}

// The names in sorted `a` that sorted `b` lacks, comma-separated.
std::string Missing(const std::vector<std::string>& a,
                    const std::vector<std::string>& b) {
  std::vector<std::string> d;
  std::set_difference(a.begin(), a.end(), b.begin(), b.end(),
                      std::back_inserter(d));
  std::string out;
  for (const std::string& s : d) out += (out.empty() ? "" : ", ") + s;
  return out.empty() ? "none" : out;
}

// Fails unless `found` (on disk) and `indexed` (in index.json) name the same
// traces.
void ExpectSameTraces(const std::vector<std::string>& found,
                      const std::vector<std::string>& indexed,
                      const std::string& what) {
  EXPECT_TRUE(found == indexed)
      << what << ": " << found.size() << " traces in " << TracesDir()
      << ", index.json lists " << indexed.size() << "; missing "
      << Missing(indexed, found) << "; not in the index "
      << Missing(found, indexed);
}

class ConformanceTest : public ::testing::TestWithParam<std::string> {};

TEST_P(ConformanceTest, EveryStepMatchesTheOfficialEngine) {
  const std::vector<std::string> files = TraceFiles(GetParam());
  const std::optional<nlohmann::json> index = ReadIndex();
  LUXRL_SKIP_OR_FAIL_IF(files.empty() && !index.has_value(),
                        "no " + GetParam() + " traces in " + TracesDir());
  if (index.has_value()) {
    ExpectSameTraces(TraceNames(GetParam()), IndexedNames(*index, GetParam()),
                     GetParam());
  }
  if (!index.has_value() && shared_data::SharedDataRequired()) {
    ADD_FAILURE() << shared_data::MissingSharedDataMessage(
        "trace index " + IndexFile() + " not found");
  }
  int steps = 0;
  for (const std::string& file : files) {
    ASSERT_OK_AND_ASSIGN(Trace trace, ReadTrace(file));
    const TraceCheckResult r = CheckTrace(trace);
    EXPECT_TRUE(r.ok) << file << ": " << r.mismatch;
    if (r.ok) {
      EXPECT_EQ(r.steps_checked, static_cast<int>(trace.steps.size())) << file;
    }
    steps += r.steps_checked;
  }
  RecordProperty("traces_checked", static_cast<int>(files.size()));
  RecordProperty("steps_checked", steps);
}

INSTANTIATE_TEST_SUITE_P(Families, ConformanceTest,
                         ::testing::ValuesIn(std::vector<std::string>(
                             std::begin(kFamilies), std::end(kFamilies))),
                         [](const auto& info) { return info.param; });

// The folder holds exactly the traces index.json lists, at the listed sizes,
// and every listed policy is a family ConformanceTest replays.
TEST(ConformanceDataTest, TracesMatchTheIndex) {
  LUXRL_SKIP_OR_FAIL_IF_MISSING(IndexFile(), "conformance trace index");
  const std::optional<nlohmann::json> index = ReadIndex();
  ASSERT_TRUE(index.has_value());
  ASSERT_FALSE(index->empty()) << IndexFile() << " lists no traces";
  ExpectSameTraces(TraceNames(""), IndexedNames(*index, ""), "all families");
  const std::set<std::string> families(std::begin(kFamilies),
                                       std::end(kFamilies));
  for (const nlohmann::json& row : *index) {
    const std::string file = row.value("file", "");
    EXPECT_TRUE(families.count(row.value("policy", "")))
        << file << ": policy " << row.value("policy", "")
        << " is not replayed by ConformanceTest";
    std::error_code ec;
    const auto bytes = std::filesystem::file_size(TracesDir() + "/" + file, ec);
    if (ec) continue;  // reported as missing above
    EXPECT_EQ(static_cast<int64_t>(bytes), row.value("bytes", int64_t{-1}))
        << file << ": size differs from index.json (truncated or replaced?)";
  }
}

// The checker must notice a difference: tamper with a recorded trace and expect
// the first mismatch to name the step and the field.
TEST(ConformanceCheckerTest, ReportsTheFirstTamperedStepAndField) {
  const std::vector<std::string> files = TraceFiles("miner");
  LUXRL_SKIP_OR_FAIL_IF(files.empty(), "no miner traces in " + TracesDir());
  ASSERT_OK_AND_ASSIGN(Trace trace, ReadTrace(files.front()));
  ASSERT_GT(trace.steps.size(), 40u);

  Trace reward = trace;
  reward.steps[30].rewards[1] += 1;
  TraceCheckResult r = CheckTrace(reward);
  EXPECT_FALSE(r.ok);
  EXPECT_THAT(r.mismatch, HasSubstr("t=31"));
  EXPECT_THAT(r.mismatch, HasSubstr("rewards.player_1"));
  EXPECT_EQ(r.steps_checked, 30);

  // A changed action changes the state the engine reaches: find a step with a
  // unit queue update and drop it.
  Trace action = trace;
  size_t k = 0;
  for (; k < action.steps.size(); ++k) {
    auto& a = action.steps[k].actions["player_0"];
    bool dropped = false;
    for (auto it = a.begin(); it != a.end(); ++it) {
      if (it.key().rfind("unit_", 0) == 0) {
        a.erase(it.key());
        dropped = true;
        break;
      }
    }
    if (dropped) break;
  }
  ASSERT_LT(k, action.steps.size());
  r = CheckTrace(action);
  EXPECT_FALSE(r.ok);
  EXPECT_THAT(r.mismatch, HasSubstr("units.player_0.unit_"));
  EXPECT_LE(r.steps_checked, static_cast<int>(k));

  Trace board = trace;
  board.steps[10].delta_obs["board"]["rubble"]["0,0"] = 77;
  r = CheckTrace(board);
  EXPECT_FALSE(r.ok);
  EXPECT_THAT(r.mismatch, HasSubstr("board.rubble[0][0]"));
}

TEST(TraceReaderTest, RejectsMissingAndCorruptFiles) {
  EXPECT_THAT(ReadTrace("/nonexistent/trace.jsonl.gz"),
              StatusIs(absl::StatusCode::kNotFound));
  const std::string path = ::testing::TempDir() + "/corrupt.jsonl";
  FILE* f = std::fopen(path.c_str(), "w");
  ASSERT_NE(f, nullptr);
  std::fputs("{\"format\": \"lux-s2-trace/1\"\nnot json\n", f);
  std::fclose(f);
  EXPECT_FALSE(ReadTrace(path).ok());
}

}  // namespace
}  // namespace luxrl::lux
