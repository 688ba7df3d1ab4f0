// The event files are checked with a reader written here from the format's
// description (TFRecord framing, protobuf wire format of Event/Summary), not
// with the writer's own code or generated classes: a bitwise CRC-32C and a
// hand-rolled wire decoder.
#include "common/metrics/event_writer.h"

#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/metrics/crc32c.h"
#include "common/metrics/metrics_log.h"
#include "common/metrics/testing/event_file_reader.h"
#include "common/util/file_system.h"
#include "common/util/status_matchers.h"
#include "common/util/testing/file_systems.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::metrics {
namespace {

using testing::BitwiseCrc32c;
using testing::DecodedEvent;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::Pair;
using testing::ReadAll;
using testing::ReadEvents;
using testing::ReadTfRecords;

std::string TempDir(const std::string& name) {
  const std::string dir =
      absl::StrCat(::testing::TempDir(), "/metrics_test_", name, "_", getpid());
  EXPECT_OK(util::PosixFileSystem()->DeleteRecursively(dir));
  return dir;
}

// --- Tests. ---

TEST(Crc32cTest, MatchesTheStandardCheckValueAndTheBitwiseForm) {
  EXPECT_EQ(Crc32c("123456789"), 0xE3069283u);  // the CRC-32C check value
  EXPECT_EQ(Crc32c(""), 0u);
  std::string bytes;
  for (int i = 0; i < 1000; ++i) bytes.push_back(static_cast<char>(i * 37));
  EXPECT_EQ(Crc32c(bytes), BitwiseCrc32c(bytes));
  EXPECT_EQ(Crc32cExtend(Crc32c(bytes.substr(0, 333)), bytes.substr(333)),
            Crc32c(bytes));
  EXPECT_EQ(MaskCrc32c(0x12345678u), testing::MaskedCrc(0x12345678u));
}

TEST(EventWriterTest, FileDecodesWithVersionThenScalars) {
  const std::string dir = TempDir("decode");
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<EventWriter> writer,
                       EventWriter::Open(dir + "/tb"));
  EXPECT_TRUE(
      absl::StartsWith(writer->path(), dir + "/tb/events.out.tfevents."))
      << writer->path();
  ASSERT_OK(writer->WriteScalars(7, {{"episode/return", 1.5}, {"ppo/kl", 0.25}},
                                 /*wall_time=*/1700000000.5));
  ASSERT_OK(writer->WriteScalars(
      8, {{"a/nan", std::nan("")},
          {"a/inf", std::numeric_limits<double>::infinity()},
          {"a/big", 1e39},  // beyond float: infinite, left out
          {"a/x", -3.0}}));
  // Nothing finite: no event.
  ASSERT_OK(writer->WriteScalars(9, {{"a/nan", std::nan("")}}));
  EXPECT_EQ(writer->events_written(), 3);

  const std::vector<DecodedEvent> events = ReadEvents(writer->path());
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[0].file_version, "brain.Event:2");
  EXPECT_GT(events[0].wall_time, 1.6e9);
  EXPECT_EQ(events[1].step, 7);
  EXPECT_DOUBLE_EQ(events[1].wall_time, 1700000000.5);
  EXPECT_FALSE(events[1].file_version.has_value());
  EXPECT_THAT(events[1].scalars,
              ElementsAre(Pair("episode/return", 1.5f), Pair("ppo/kl", 0.25f)));
  EXPECT_EQ(events[2].step, 8);
  EXPECT_THAT(events[2].scalars, ElementsAre(Pair("a/x", -3.0f)));
}

TEST(EventWriterTest, TwoWritersInOneFolderMakeTwoFiles) {
  const std::string dir = TempDir("two");
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<EventWriter> a, EventWriter::Open(dir));
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<EventWriter> b, EventWriter::Open(dir));
  EXPECT_NE(a->path(), b->path());
  ASSERT_OK_AND_ASSIGN(std::vector<std::string> names,
                       util::PosixFileSystem()->List(dir));
  EXPECT_EQ(names.size(), 2u);
}

TEST(EventWriterTest, FailedWritesNameTheFileAndKeepWholeRecords) {
  const std::string dir = TempDir("crash");
  // CreateDir, NewAppendFile, the version event, one row; the next fails.
  util::testing::CrashingFileSystem files(/*operations_before_crash=*/4);
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<EventWriter> writer,
                       EventWriter::Open(dir, &files));
  ASSERT_OK(writer->WriteScalars(1, {{"a/b", 1.0}}));
  const absl::Status failed = writer->WriteScalars(2, {{"a/b", 2.0}});
  EXPECT_FALSE(failed.ok());
  EXPECT_THAT(failed.message(), HasSubstr(writer->path()));
  const std::vector<DecodedEvent> events = ReadEvents(writer->path());
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[1].step, 1);

  // A record cut short (a crash mid-write on a real disk) is seen as a torn
  // tail after the whole ones.
  const std::string bytes = ReadAll(writer->path());
  EXPECT_TRUE(ReadTfRecords(bytes.substr(0, bytes.size() - 3)).torn_tail);
  EXPECT_EQ(ReadTfRecords(bytes.substr(0, bytes.size() - 3)).records.size(),
            1u);
}

TEST(EventWriterTest, UnwritableFolderIsAnError) {
  const std::string dir = TempDir("blocked");
  ASSERT_OK(util::PosixFileSystem()->WriteFileAtomic(dir + "_file", "x"));
  EXPECT_FALSE(EventWriter::Open(dir + "_file/tb").ok());
}

TEST(TensorBoardTagTest, GroupsTheMetricsColumns) {
  EXPECT_EQ(TensorBoardTag("episode_return"), "episode/episode_return");
  EXPECT_EQ(TensorBoardTag("win_rate"), "episode/win_rate");
  EXPECT_EQ(TensorBoardTag("water_made"), "episode/water_made");
  EXPECT_EQ(TensorBoardTag("eval_ice_miner_win_rate"),
            "eval/ice_miner_win_rate");
  EXPECT_EQ(TensorBoardTag("policy_loss"), "ppo/policy_loss");
  EXPECT_EQ(TensorBoardTag("approx_kl"), "ppo/approx_kl");
  EXPECT_EQ(TensorBoardTag("sps"), "throughput/sps");
  EXPECT_EQ(TensorBoardTag("update_seconds"), "throughput/update_seconds");
  EXPECT_EQ(TensorBoardTag("lag_p95"), "actors/lag_p95");
  EXPECT_EQ(TensorBoardTag("queue_depth"), "actors/queue_depth");
  EXPECT_EQ(TensorBoardTag("dropped_stale"), "dropped/stale");
  EXPECT_EQ(TensorBoardTag("pool_size"), "league/pool_size");
  EXPECT_EQ(TensorBoardTag("league_top_expose"), "league/top_expose");
  EXPECT_EQ(TensorBoardTag("env_steps"), "progress/env_steps");
  EXPECT_EQ(TensorBoardTag("something_new"), "metrics/something_new");
  EXPECT_EQ(TensorBoardTag("bc_heldout_loss"), "bc/heldout_loss");
  EXPECT_EQ(TensorBoardTag("epoch"), "progress/epoch");
  EXPECT_EQ(TensorBoardTag("eval_"), "metrics/eval_");
}

TEST(MetricsLogTest, RowsGoToTheCsvAndTheEventFile) {
  const std::string dir = TempDir("log");
  MetricsLogOptions options;
  options.csv_path = dir + "/metrics.csv";
  options.columns = {"update", "sps", "eval_random_win_rate"};
  options.tensorboard_dir = dir + "/tb";
  ASSERT_OK(util::PosixFileSystem()->CreateDir(dir));
  std::string note = "stale";
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<MetricsLog> log,
                       MetricsLog::Open(options, &note));
  EXPECT_EQ(note, "");
  ASSERT_OK(log->Append({1, 100.5, std::nan("")}));
  ASSERT_OK(log->Append({2, 99, 0.75}));
  EXPECT_FALSE(log->Append({3, 1}).ok());  // wrong width

  EXPECT_EQ(ReadAll(options.csv_path),
            "update,sps,eval_random_win_rate\n1,100.5,nan\n2,99,0.75\n");
  ASSERT_NE(log->events(), nullptr);
  const std::vector<DecodedEvent> events = ReadEvents(log->events()->path());
  ASSERT_EQ(events.size(), 3u);
  EXPECT_EQ(events[1].step, 1);
  EXPECT_THAT(events[1].scalars, ElementsAre(Pair("progress/update", 1.0f),
                                             Pair("throughput/sps", 100.5f)));
  EXPECT_EQ(events[2].step, 2);
  EXPECT_THAT(
      events[2].scalars,
      ElementsAre(Pair("progress/update", 2.0f), Pair("throughput/sps", 99.0f),
                  Pair("eval/random_win_rate", 0.75f)));
}

TEST(MetricsLogTest, OtherColumnsAreMovedAsideAndAResumeAppends) {
  const std::string dir = TempDir("resume");
  ASSERT_OK(util::PosixFileSystem()->CreateDir(dir));
  MetricsLogOptions options;
  options.csv_path = dir + "/metrics.csv";
  options.columns = {"update", "x"};
  options.append = true;
  ASSERT_OK(util::PosixFileSystem()->WriteFileAtomic(options.csv_path,
                                                     "update,old\n1,2\n"));
  std::string note;
  {
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<MetricsLog> log,
                         MetricsLog::Open(options, &note));
    EXPECT_THAT(note, HasSubstr("moved to " + options.csv_path + ".old"));
    EXPECT_EQ(log->events(), nullptr);
    ASSERT_OK(log->Append({1, 5}));
  }
  EXPECT_EQ(ReadAll(options.csv_path + ".old"), "update,old\n1,2\n");
  {
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<MetricsLog> log,
                         MetricsLog::Open(options, &note));
    EXPECT_EQ(note, "");
    ASSERT_OK(log->Append({2, 6}));
  }
  EXPECT_EQ(ReadAll(options.csv_path), "update,x\n1,5\n2,6\n");
}

TEST(MetricsLogTest, AFailedEventWriteTurnsEventsOffAndTheCsvGoesOn) {
  const std::string dir = TempDir("events_off");
  ASSERT_OK(util::PosixFileSystem()->CreateDir(dir));
  // CreateDir, NewAppendFile and the version event; then the disk "fails".
  util::testing::CrashingFileSystem files(/*operations_before_crash=*/3);
  MetricsLogOptions options;
  options.csv_path = dir + "/metrics.csv";
  options.columns = {"update", "x"};
  options.tensorboard_dir = dir + "/tb";
  options.files = &files;
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<MetricsLog> log,
                       MetricsLog::Open(options, nullptr));
  std::string warning;
  ASSERT_OK(log->Append({1, 5}, &warning));
  EXPECT_THAT(warning, HasSubstr("TensorBoard event file turned off"));
  EXPECT_EQ(log->events(), nullptr);
  warning.clear();
  ASSERT_OK(log->Append({2, 6}, &warning));
  EXPECT_EQ(warning, "");
  EXPECT_EQ(ReadAll(options.csv_path), "update,x\n1,5\n2,6\n");
}

TEST(MetricsLogTest, StepsAreRoundedAndClamped) {
  const std::string dir = TempDir("steps");
  ASSERT_OK(util::PosixFileSystem()->CreateDir(dir));
  MetricsLogOptions options;
  options.csv_path = dir + "/games.csv";
  options.columns = {"x", "game"};
  options.step_column = "game";
  options.tensorboard_dir = dir + "/tb";
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<MetricsLog> log,
                       MetricsLog::Open(options, nullptr));
  for (double game : {2.6, -5.0, std::nan(""), 1e300}) {
    ASSERT_OK(log->Append({1, game}));
  }
  const std::vector<DecodedEvent> events = ReadEvents(log->events()->path());
  ASSERT_EQ(events.size(), 5u);
  EXPECT_EQ(events[1].step, 3);
  EXPECT_EQ(events[2].step, 0);
  EXPECT_EQ(events[3].step, 0);
  EXPECT_EQ(events[4].step, int64_t{1} << 53);
  EXPECT_THAT(events[4].scalars, ElementsAre(Pair("metrics/x", 1.0f)));
}

TEST(MetricsLogTest, StepColumnMustBeAColumn) {
  MetricsLogOptions options;
  options.csv_path = TempDir("step") + ".csv";
  options.columns = {"game", "x"};
  const absl::StatusOr<std::unique_ptr<MetricsLog>> log =
      MetricsLog::Open(options, nullptr);
  EXPECT_TRUE(absl::IsInvalidArgument(log.status()));
  EXPECT_THAT(log.status().message(), HasSubstr("\"update\""));
}

}  // namespace
}  // namespace luxrl::metrics
