#include "common/lux/trace.h"

#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/lux/testing/gzip_files.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::lux {
namespace {

using ::luxrl::lux::testing::GzipLines;
using ::luxrl::lux::testing::ScopedTestFolder;
using ::testing::AllOf;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;

constexpr char kHeader[] =
    R"({"format": "lux-s2-trace/1", "env_cfg": {}, "seed": 3, "steps": 1})";
constexpr char kInitial[] = R"({"t": 0, "obs": {}})";
constexpr char kStep[] =
    R"({"t": 1, "actions": {}, "obs": {}, "rewards": {"player_0": 0,)"
    R"( "player_1": 0}, "dones": {"player_0": false, "player_1": false}})";

TEST(ReadTraceTest, ReadsAWellFormedTrace) {
  ScopedTestFolder folder;
  const std::string path =
      folder.Write("ok.jsonl.gz", GzipLines({kHeader, kInitial, kStep}));
  ASSERT_OK_AND_ASSIGN(Trace trace, ReadTrace(path));
  EXPECT_EQ(trace.seed, 3);
  ASSERT_EQ(trace.steps.size(), 1u);
  EXPECT_EQ(trace.steps[0].t, 1);
}

struct MalformedTrace {
  std::string name;
  std::vector<std::string> lines;
  absl::StatusCode code;
  std::string message;  // besides the path, which every error names
};

void PrintTo(const MalformedTrace& c, std::ostream* os) { *os << c.name; }

class ReadTraceMalformedTest : public ::testing::TestWithParam<MalformedTrace> {
};

// Wrong-typed fields are errors naming the file, line and field: no
// nlohmann::json exception escapes (it would abort the tools).
TEST_P(ReadTraceMalformedTest, IsAnErrorNamingFileLineAndField) {
  const MalformedTrace& c = GetParam();
  ScopedTestFolder folder;
  const std::string path =
      folder.Write(c.name + ".jsonl.gz", GzipLines(c.lines));
  EXPECT_THAT(ReadTrace(path),
              StatusIs(c.code, AllOf(HasSubstr(path), HasSubstr(c.message))));
}

const std::string kStepPrefix = R"({"t": 1, "actions": {}, "obs": {}, )";

INSTANTIATE_TEST_SUITE_P(
    WrongTypes, ReadTraceMalformedTest,
    ::testing::Values(
        MalformedTrace{"format_number",
                       {R"({"format": 5, "env_cfg": {}, "seed": 3})", kInitial},
                       absl::StatusCode::kInvalidArgument,
                       "line 1: format is 5, not \"lux-s2-trace/1\""},
        MalformedTrace{"format_missing",
                       {R"({"env_cfg": {}, "seed": 3})", kInitial},
                       absl::StatusCode::kInvalidArgument,
                       "line 1: no format"},
        MalformedTrace{
            "seed_string",
            {R"({"format": "lux-s2-trace/1", "env_cfg": {}, "seed": "x"})",
             kInitial},
            absl::StatusCode::kInvalidArgument,
            "line 1: seed is not an integer: \"x\""},
        MalformedTrace{
            "env_cfg_field",
            {R"({"format": "lux-s2-trace/1", "env_cfg": {"map_size": "48"},)"
             R"( "seed": 3})",
             kInitial},
            absl::StatusCode::kInvalidArgument,
            "line 1: env_cfg.map_size must be an integer"},
        MalformedTrace{
            "env_cfg_array",
            {R"({"format": "lux-s2-trace/1", "env_cfg": [1], "seed": 3})",
             kInitial},
            absl::StatusCode::kInvalidArgument,
            "line 1: env_cfg is not a JSON object"},
        MalformedTrace{
            "steps_string",
            {R"({"format": "lux-s2-trace/1", "env_cfg": {}, "seed": 3,)"
             R"( "steps": "1"})",
             kInitial, kStep},
            absl::StatusCode::kInvalidArgument,
            "line 1: steps is not an integer: \"1\""},
        MalformedTrace{"t_string",
                       {kHeader, kInitial,
                        R"({"t": "1", "actions": {}, "obs": {}, "rewards": {},)"
                        R"( "dones": {}})"},
                       absl::StatusCode::kInvalidArgument,
                       "line 3: t is not an integer: \"1\""},
        MalformedTrace{
            "reward_string",
            {kHeader, kInitial,
             kStepPrefix + R"("rewards": {"player_0": "0", "player_1": 0},)"
                           R"( "dones": {}})"},
            absl::StatusCode::kInvalidArgument,
            "line 3: rewards.player_0 is not an integer: \"0\""},
        MalformedTrace{"rewards_array",
                       {kHeader, kInitial,
                        kStepPrefix + R"("rewards": [0, 0], "dones": {}})"},
                       absl::StatusCode::kInvalidArgument,
                       "line 3: rewards is not an object"},
        MalformedTrace{
            "done_number",
            {kHeader, kInitial,
             kStepPrefix + R"("rewards": {"player_0": 0, "player_1": 0},)"
                           R"( "dones": {"player_0": 0, "player_1": false}})"},
            absl::StatusCode::kInvalidArgument,
            "line 3: dones.player_0 is not a boolean: 0"},
        MalformedTrace{"line_array",
                       {kHeader, "[1, 2]"},
                       absl::StatusCode::kDataLoss,
                       "line 2: not a JSON object"},
        MalformedTrace{"one_line",
                       {kHeader},
                       absl::StatusCode::kDataLoss,
                       "fewer than 2 lines"}),
    [](const ::testing::TestParamInfo<MalformedTrace>& info) {
      return info.param.name;
    });

// A gzip stream cut where a line ends decompresses to whole lines; only
// zlib's end-of-stream error shows the file is incomplete.
TEST(ReadGzipLinesTest, StreamCutAtALineBoundaryIsDataLoss) {
  ScopedTestFolder folder;
  std::vector<size_t> ends;
  const std::string gz = GzipLines({"one", "two", "three"}, &ends);
  ASSERT_EQ(ends.size(), 3u);
  ASSERT_EQ(ends.back(), gz.size());
  const std::string whole = folder.Write("whole.gz", gz);
  ASSERT_OK_AND_ASSIGN(std::vector<std::string> lines, ReadGzipLines(whole));
  EXPECT_THAT(lines, ElementsAre("one", "two", "three"));

  for (size_t k : {0, 1}) {
    const std::string cut =
        folder.Write("cut" + std::to_string(k) + ".gz", gz.substr(0, ends[k]));
    EXPECT_THAT(ReadGzipLines(cut),
                StatusIs(absl::StatusCode::kDataLoss,
                         AllOf(HasSubstr(cut), HasSubstr("truncated"))))
        << "cut after line " << k + 1;
  }
}

TEST(ReadGzipLinesTest, StreamCutInsideALineOrTrailerIsDataLoss) {
  ScopedTestFolder folder;
  std::vector<size_t> ends;
  const std::string gz = GzipLines({"one", "two"}, &ends);
  // Inside the second line's data, and inside the 8-byte CRC/size trailer.
  for (size_t size : {ends[0] + 2, gz.size() - 4}) {
    const std::string cut = folder.Write("cut.gz", gz.substr(0, size));
    EXPECT_THAT(ReadGzipLines(cut),
                StatusIs(absl::StatusCode::kDataLoss, HasSubstr(cut)))
        << size << " of " << gz.size() << " bytes";
  }
}

TEST(ReadGzipLinesTest, PlainAndEmptyFilesStillRead) {
  ScopedTestFolder folder;
  ASSERT_OK_AND_ASSIGN(std::vector<std::string> plain,
                       ReadGzipLines(folder.Write("plain.txt", "a\nb\n")));
  EXPECT_THAT(plain, ElementsAre("a", "b"));
  ASSERT_OK_AND_ASSIGN(std::vector<std::string> empty,
                       ReadGzipLines(folder.Write("empty.txt", "")));
  EXPECT_THAT(empty, IsEmpty());
  ASSERT_OK_AND_ASSIGN(std::vector<std::string> empty_gz,
                       ReadGzipLines(folder.Write("empty.gz", GzipLines({}))));
  EXPECT_THAT(empty_gz, IsEmpty());
}

TEST(ReadGzipLinesTest, MissingFileIsNotFound) {
  EXPECT_THAT(ReadGzipLines(::testing::TempDir() + "/no/such/file.gz"),
              StatusIs(absl::StatusCode::kNotFound));
}

}  // namespace
}  // namespace luxrl::lux
