// Writes TensorBoard event files: TFRecord framing (per record: the length
// as uint64 little-endian, its masked CRC-32C, the serialized Event, the
// Event's masked CRC-32C) of `tensorboard.Event` messages, the first one
// carrying file_version "brain.Event:2". `tensorboard --logdir DIR` shows
// the scalars written here.
//
// Each writer makes a new file in its folder, named like TensorFlow's
// writers: events.out.tfevents.<unix seconds>.<host>.<pid>.<n>. A resumed
// run adds a file beside the old ones; TensorBoard reads them all as one
// run. Every record is written with one append, so a crash loses at most
// the record being written (readers stop at a torn last record).
//
// Thread-safety: none (one writer). The FileSystem must outlive the writer.
#ifndef LUXRL_COMMON_METRICS_EVENT_WRITER_H_
#define LUXRL_COMMON_METRICS_EVENT_WRITER_H_

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/util/file_system.h"

namespace luxrl::metrics {

// One TFRecord: the framing around `data`.
std::string FrameTfRecord(std::string_view data);

// Seconds since the Unix epoch, as Event.wall_time holds them.
double WallTimeSeconds();

class EventWriter {
 public:
  // Creates `dir` (and parents) and a new event file in it. `files` null =
  // the POSIX file system. Errors name the path.
  static absl::StatusOr<std::unique_ptr<EventWriter>> Open(
      const std::string& dir, util::FileSystem* files = nullptr);

  // One Event at `step` with a simple_value per (tag, value); non-finite
  // values are left out (TensorBoard cannot plot them) and nothing is
  // written when none is left. wall_time < 0 = now.
  absl::Status WriteScalars(
      int64_t step, const std::vector<std::pair<std::string, double>>& scalars,
      double wall_time = -1);

  const std::string& path() const { return path_; }
  int64_t events_written() const { return events_written_; }

 private:
  EventWriter(std::string path, std::unique_ptr<util::AppendFile> file)
      : path_(std::move(path)), file_(std::move(file)) {}
  absl::Status WriteEvent(const std::string& serialized);

  std::string path_;
  std::unique_ptr<util::AppendFile> file_;
  int64_t events_written_ = 0;
};

}  // namespace luxrl::metrics

#endif  // LUXRL_COMMON_METRICS_EVENT_WRITER_H_
