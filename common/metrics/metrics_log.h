// The metrics of a run, one row per update (or per game): a CSV file
// (common/util/csv_log.h) and, when asked, TensorBoard scalars of the same
// row (event_writer.h), tagged by TensorBoardTag(column) and stepped by one
// of the columns (the update).
//
// Thread-safety: none (one writer).
#ifndef LUXRL_COMMON_METRICS_METRICS_LOG_H_
#define LUXRL_COMMON_METRICS_METRICS_LOG_H_

#include <cstddef>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/metrics/event_writer.h"
#include "common/util/csv_log.h"
#include "common/util/file_system.h"

namespace luxrl::metrics {

// "group/name" for a metrics column, so that TensorBoard shows related
// curves together: episode/ (returns, lengths, win rate vs the pool,
// ice/water), eval/ (win rates vs each scripted anchor), ppo/ (losses,
// entropy, KL, clipping), throughput/ (steps/s, seconds per phase),
// actors/ (policy lag, queue, live actors), dropped/ (segments dropped, per
// reason), league/ (pool size, ratings), bc/ (behaviour cloning's
// bc_* columns), progress/ (update, env steps, epoch);
// anything else metrics/<column>.
std::string TensorBoardTag(std::string_view column);

struct MetricsLogOptions {
  std::string csv_path;
  std::vector<std::string> columns;
  // Resuming: rows go after those of a CSV with the same columns.
  bool append = false;
  // Folder of the TensorBoard event files; "" = CSV only.
  std::string tensorboard_dir;
  // The column whose value is each row's TensorBoard step.
  std::string step_column = "update";
  util::FileSystem* files = nullptr;  // null = POSIX; for the rename
};

class MetricsLog {
 public:
  // Opens the CSV (a CSV with other columns, from another build, is moved
  // to csv_path + ".old" and a new one started; `*note` then says so, else
  // it is cleared) and a new event file. InvalidArgument when step_column
  // is not a column; file errors name the path.
  static absl::StatusOr<std::unique_ptr<MetricsLog>> Open(
      const MetricsLogOptions& options, std::string* note);

  // One row (values.size() == columns().size()): a CSV line, then one
  // Event with every finite value, at the step column's value (rounded,
  // clamped to [0, 2^53]; NaN = 0). The CSV is the record: a failed CSV
  // write is the error returned; a failed event write turns the event file
  // off with a line in `*warning` (if not null) and the run goes on.
  absl::Status Append(const std::vector<double>& values,
                      std::string* warning = nullptr);

  const std::vector<std::string>& columns() const { return csv_->columns(); }
  // The event file, or null.
  const EventWriter* events() const { return events_.get(); }

 private:
  MetricsLog() = default;

  std::unique_ptr<util::CsvLog> csv_;
  std::unique_ptr<EventWriter> events_;
  std::vector<std::string> tags_;
  size_t step_index_ = 0;
};

}  // namespace luxrl::metrics

#endif  // LUXRL_COMMON_METRICS_METRICS_LOG_H_
