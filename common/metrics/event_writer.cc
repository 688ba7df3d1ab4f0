#include "common/metrics/event_writer.h"

#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/metrics/crc32c.h"
#include "common/util/file_system.h"
#include "common/util/status_macros.h"
#include "proto/tensorboard.pb.h"

namespace luxrl::metrics {
namespace {

void AppendLittleEndian(uint64_t value, int bytes, std::string* out) {
  for (int i = 0; i < bytes; ++i) {
    out->push_back(static_cast<char>((value >> (8 * i)) & 0xffu));
  }
}

// Host names become part of a file name: keep them to safe characters.
std::string FileNameSafeHostName() {
  char host[256] = {};
  if (gethostname(host, sizeof(host) - 1) != 0 || host[0] == '\0') {
    return "localhost";
  }
  std::string safe;
  for (const char* p = host; *p != '\0'; ++p) {
    const char c = *p;
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') ||
                    (c >= '0' && c <= '9') || c == '-' || c == '.' || c == '_';
    safe.push_back(ok ? c : '_');
  }
  return safe;
}

}  // namespace

std::string FrameTfRecord(std::string_view data) {
  std::string header;
  AppendLittleEndian(data.size(), 8, &header);
  std::string record = header;
  AppendLittleEndian(MaskCrc32c(Crc32c(header)), 4, &record);
  record.append(data.data(), data.size());
  AppendLittleEndian(MaskCrc32c(Crc32c(data)), 4, &record);
  return record;
}

double WallTimeSeconds() {
  return std::chrono::duration<double>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

absl::StatusOr<std::unique_ptr<EventWriter>> EventWriter::Open(
    const std::string& dir, util::FileSystem* files) {
  if (files == nullptr) files = util::PosixFileSystem();
  RETURN_IF_ERROR(files->CreateDir(dir));
  // Two writers of one process in one second (tests, a restarted learner)
  // get distinct names from the counter.
  static std::atomic<int64_t> next_file{0};
  const double now = WallTimeSeconds();
  const std::string path = absl::StrFormat(
      "%s/events.out.tfevents.%010d.%s.%d.%d", dir,
      static_cast<int64_t>(std::floor(now)), FileNameSafeHostName(),
      static_cast<int>(getpid()), next_file.fetch_add(1));
  ASSIGN_OR_RETURN(std::unique_ptr<util::AppendFile> file,
                   files->NewAppendFile(path));
  std::unique_ptr<EventWriter> writer(new EventWriter(path, std::move(file)));
  tensorboard::Event version;
  version.set_wall_time(now);
  version.set_file_version("brain.Event:2");
  RETURN_IF_ERROR(writer->WriteEvent(version.SerializeAsString()));
  return writer;
}

absl::Status EventWriter::WriteScalars(
    int64_t step, const std::vector<std::pair<std::string, double>>& scalars,
    double wall_time) {
  tensorboard::Event event;
  event.set_wall_time(wall_time < 0 ? WallTimeSeconds() : wall_time);
  event.set_step(step);
  tensorboard::Summary* summary = event.mutable_summary();
  for (const auto& [tag, value] : scalars) {
    const float as_float = static_cast<float>(value);
    if (!std::isfinite(as_float)) continue;
    tensorboard::Summary::Value* v = summary->add_value();
    v->set_tag(tag);
    v->set_simple_value(as_float);
  }
  if (summary->value_size() == 0) return absl::OkStatus();
  return WriteEvent(event.SerializeAsString());
}

absl::Status EventWriter::WriteEvent(const std::string& serialized) {
  absl::Status status = file_->Append(FrameTfRecord(serialized));
  if (!status.ok()) {
    return absl::Status(status.code(), absl::StrCat("event file ", path_, ": ",
                                                    status.message()));
  }
  ++events_written_;
  return absl::OkStatus();
}

}  // namespace luxrl::metrics
