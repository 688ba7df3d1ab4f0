// Test support: an event-file reader written from the format's description
// (TFRecord framing, the protobuf wire format of TensorFlow's Event and
// Summary), sharing no code with event_writer.{h,cc} or the generated
// classes, so that tests check the files as another program would read
// them. Reading problems (a CRC mismatch, a bad wire field) are gtest
// failures. Thread-safety: pure functions.
#ifndef LUXRL_COMMON_METRICS_TESTING_EVENT_FILE_READER_H_
#define LUXRL_COMMON_METRICS_TESTING_EVENT_FILE_READER_H_

#include <cstdint>
#include <map>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace luxrl::metrics::testing {

// CRC-32C bit by bit, and TFRecord's mask.
uint32_t BitwiseCrc32c(std::string_view data);
uint32_t MaskedCrc(uint32_t crc);

// The records of a TFRecord file.
struct Records {
  std::vector<std::string> records;
  bool torn_tail = false;  // trailing bytes that are not a whole record
};

Records ReadTfRecords(const std::string& bytes);

// One protobuf field on the wire.
struct WireField {
  int number = 0;
  int wire_type = 0;
  uint64_t varint = 0;  // types 0, 1 (the 8 bytes), 5 (the 4 bytes)
  std::string bytes;    // type 2
};

std::vector<WireField> ParseWire(std::string_view data);

// An Event as TensorFlow's event.proto/summary.proto number its fields.
struct DecodedEvent {
  double wall_time = 0;
  int64_t step = 0;
  std::optional<std::string> file_version;
  std::vector<std::pair<std::string, float>> scalars;
};

DecodedEvent DecodeEvent(std::string_view data);

// The file's bytes ("" when it cannot be read).
std::string ReadAll(const std::string& path);

// Every event of one file (a torn tail is a failure).
std::vector<DecodedEvent> ReadEvents(const std::string& path);

// The events.out.tfevents.* files in `dir`, by name.
std::vector<std::string> EventFiles(const std::string& dir);

// (step, value) per tag over the scalar events of every event file in `dir`.
std::map<std::string, std::vector<std::pair<int64_t, float>>> ScalarsInFolder(
    const std::string& dir);

}  // namespace luxrl::metrics::testing

#endif  // LUXRL_COMMON_METRICS_TESTING_EVENT_FILE_READER_H_
