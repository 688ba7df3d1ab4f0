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
#include "common/util/file_system.h"
#include "common/util/status_matchers.h"
#include "common/util/testing/file_systems.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::metrics {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::Pair;

// --- The independent reader. ---

uint32_t BitwiseCrc32c(std::string_view data) {
  uint32_t crc = 0xffffffffu;
  for (const char ch : data) {
    crc ^= static_cast<uint8_t>(ch);
    for (int bit = 0; bit < 8; ++bit) {
      crc = (crc & 1u) != 0 ? (crc >> 1) ^ 0x82F63B78u : crc >> 1;
    }
  }
  return crc ^ 0xffffffffu;
}

uint32_t Masked(uint32_t crc) {
  const uint32_t rotated = (crc >> 15) | (crc << 17);
  return rotated + 0xa282ead8u;
}

uint64_t LittleEndian(std::string_view bytes) {
  uint64_t value = 0;
  for (size_t i = bytes.size(); i-- > 0;) {
    value = (value << 8) | static_cast<uint8_t>(bytes[i]);
  }
  return value;
}

struct Records {
  std::vector<std::string> records;
  bool torn_tail = false;  // trailing bytes that are not a whole record
};

// Fails the test on a CRC mismatch.
Records ReadTfRecords(const std::string& bytes) {
  Records out;
  size_t at = 0;
  while (at < bytes.size()) {
    if (bytes.size() - at < 12) {
      out.torn_tail = true;
      break;
    }
    const std::string_view header(bytes.data() + at, 8);
    const uint64_t length = LittleEndian(header);
    EXPECT_EQ(LittleEndian(std::string_view(bytes.data() + at + 8, 4)),
              Masked(BitwiseCrc32c(header)))
        << "length CRC at byte " << at;
    if (bytes.size() - at - 12 < length + 4) {
      out.torn_tail = true;
      break;
    }
    const std::string data = bytes.substr(at + 12, length);
    EXPECT_EQ(
        LittleEndian(std::string_view(bytes.data() + at + 12 + length, 4)),
        Masked(BitwiseCrc32c(data)))
        << "data CRC at byte " << at;
    out.records.push_back(data);
    at += 12 + length + 4;
  }
  return out;
}

struct WireField {
  int number = 0;
  int wire_type = 0;
  uint64_t varint = 0;  // types 0, 1 (the 8 bytes), 5 (the 4 bytes)
  std::string bytes;    // type 2
};

std::vector<WireField> ParseWire(std::string_view data) {
  std::vector<WireField> fields;
  size_t at = 0;
  auto varint = [&](uint64_t* value) {
    *value = 0;
    for (int shift = 0; shift < 64 && at < data.size(); shift += 7) {
      const uint8_t b = static_cast<uint8_t>(data[at++]);
      *value |= static_cast<uint64_t>(b & 0x7f) << shift;
      if ((b & 0x80) == 0) return true;
    }
    return false;
  };
  while (at < data.size()) {
    uint64_t key = 0;
    if (!varint(&key)) {
      ADD_FAILURE() << "bad key varint";
      break;
    }
    WireField f;
    f.number = static_cast<int>(key >> 3);
    f.wire_type = static_cast<int>(key & 7);
    if (f.wire_type == 0) {
      EXPECT_TRUE(varint(&f.varint));
    } else if (f.wire_type == 1 || f.wire_type == 5) {
      const size_t n = f.wire_type == 1 ? 8 : 4;
      if (data.size() - at < n) {
        ADD_FAILURE() << "truncated fixed field";
        break;
      }
      f.varint = LittleEndian(data.substr(at, n));
      at += n;
    } else if (f.wire_type == 2) {
      uint64_t n = 0;
      if (!varint(&n) || data.size() - at < n) {
        ADD_FAILURE() << "bad length-delimited field";
        break;
      }
      f.bytes = std::string(data.substr(at, n));
      at += n;
    } else {
      ADD_FAILURE() << "unexpected wire type " << f.wire_type;
      break;
    }
    fields.push_back(std::move(f));
  }
  return fields;
}

// An Event as TensorFlow's event.proto/summary.proto number its fields.
struct DecodedEvent {
  double wall_time = 0;
  int64_t step = 0;
  std::optional<std::string> file_version;
  std::vector<std::pair<std::string, float>> scalars;
};

DecodedEvent DecodeEvent(std::string_view data) {
  DecodedEvent e;
  for (const WireField& f : ParseWire(data)) {
    if (f.number == 1 && f.wire_type == 1) {
      std::memcpy(&e.wall_time, &f.varint, sizeof(double));
    } else if (f.number == 2 && f.wire_type == 0) {
      e.step = static_cast<int64_t>(f.varint);
    } else if (f.number == 3 && f.wire_type == 2) {
      e.file_version = f.bytes;
    } else if (f.number == 5 && f.wire_type == 2) {
      for (const WireField& v : ParseWire(f.bytes)) {
        EXPECT_EQ(v.number, 1);  // Summary.value
        std::string tag;
        std::optional<float> simple;
        for (const WireField& g : ParseWire(v.bytes)) {
          if (g.number == 1 && g.wire_type == 2) tag = g.bytes;
          if (g.number == 2 && g.wire_type == 5) {
            const uint32_t bits = static_cast<uint32_t>(g.varint);
            float value = 0;
            std::memcpy(&value, &bits, sizeof(value));
            simple = value;
          }
        }
        EXPECT_TRUE(simple.has_value()) << tag;
        e.scalars.emplace_back(tag, simple.value_or(0));
      }
    } else {
      ADD_FAILURE() << "unexpected Event field " << f.number;
    }
  }
  return e;
}

std::string ReadAll(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

std::string TempDir(const std::string& name) {
  const std::string dir =
      absl::StrCat(::testing::TempDir(), "/metrics_test_", name, "_", getpid());
  EXPECT_OK(util::PosixFileSystem()->DeleteRecursively(dir));
  return dir;
}

std::vector<DecodedEvent> ReadEvents(const std::string& path) {
  const Records records = ReadTfRecords(ReadAll(path));
  EXPECT_FALSE(records.torn_tail);
  std::vector<DecodedEvent> events;
  for (const std::string& r : records.records) events.push_back(DecodeEvent(r));
  return events;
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
  EXPECT_EQ(MaskCrc32c(0x12345678u), Masked(0x12345678u));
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
