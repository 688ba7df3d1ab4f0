// Replays every public conformance trace (shared/conformance/lux/traces)
// through the engine and compares the complete state after every step with the
// official engine's recording. Skips with a message when the shared folder is
// absent (a user's clone); set LUXRL_SHARED_DIR to point elsewhere.
#include "common/lux/conformance.h"

#include <algorithm>
#include <cstdlib>
#include <filesystem>
#include <string>
#include <vector>

#include "common/lux/trace.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::lux {
namespace {

using ::testing::HasSubstr;

std::string TracesDir() {
  const char* env = std::getenv("LUXRL_SHARED_DIR");
  return std::string(env != nullptr ? env : LUXRL_SHARED_DIR_DEFAULT) +
         "/conformance/lux/traces";
}

std::vector<std::string> TraceFiles(const std::string& prefix) {
  std::vector<std::string> files;
  std::error_code ec;
  if (!std::filesystem::is_directory(TracesDir(), ec)) return files;
  for (const auto& e : std::filesystem::directory_iterator(TracesDir())) {
    const std::string name = e.path().filename().string();
    if (name.rfind(prefix + "-", 0) == 0 && name.size() > 9 &&
        name.substr(name.size() - 9) == ".jsonl.gz") {
      files.push_back(e.path().string());
    }
  }
  std::sort(files.begin(), files.end());
  return files;
}

class ConformanceTest : public ::testing::TestWithParam<std::string> {};

TEST_P(ConformanceTest, EveryStepMatchesTheOfficialEngine) {
  const std::vector<std::string> files = TraceFiles(GetParam());
  if (files.empty()) {
    GTEST_SKIP() << "no " << GetParam() << " traces in " << TracesDir()
                 << " (conformance data absent; set LUXRL_SHARED_DIR)";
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
  RecordProperty("steps_checked", steps);
}

INSTANTIATE_TEST_SUITE_P(Families, ConformanceTest,
                         ::testing::Values("miner", "random", "brawler",
                                           "faults"),
                         [](const auto& info) { return info.param; });

// The checker must notice a difference: tamper with a recorded trace and expect
// the first mismatch to name the step and the field.
TEST(ConformanceCheckerTest, ReportsTheFirstTamperedStepAndField) {
  const std::vector<std::string> files = TraceFiles("miner");
  if (files.empty())
    GTEST_SKIP() << "conformance data absent in " << TracesDir();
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
