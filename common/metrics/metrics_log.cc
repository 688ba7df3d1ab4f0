#include "common/metrics/metrics_log.h"

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/metrics/event_writer.h"
#include "common/util/csv_log.h"
#include "common/util/status_macros.h"

namespace luxrl::metrics {
namespace {

bool OneOf(std::string_view column,
           std::initializer_list<std::string_view> names) {
  return std::find(names.begin(), names.end(), column) != names.end();
}

}  // namespace

std::string TensorBoardTag(std::string_view column) {
  const std::string name(column);
  // Prefixes that name the group themselves; the rest of the name stays.
  struct Prefix {
    std::string_view prefix, group;
  };
  for (const Prefix& p :
       {Prefix{"eval_", "eval"}, Prefix{"dropped_", "dropped"},
        Prefix{"league_", "league"}, Prefix{"lag_", "actors"},
        Prefix{"bc_", "bc"}}) {
    if (absl::StartsWith(name, std::string(p.prefix)) &&
        name.size() > p.prefix.size()) {
      const std::string_view rest = column.substr(p.prefix.size());
      return absl::StrCat(std::string(p.group), "/",
                          p.group == "actors" ? name : std::string(rest));
    }
  }
  std::string group = "metrics";
  if (absl::StartsWith(name, "episode") ||
      OneOf(column, {"win_rate", "ice_dug", "water_made", "draw_rate",
                     "loss_rate", "turns"})) {
    group = "episode";
  } else if (OneOf(column,
                   {"policy_loss", "value_loss", "entropy", "approx_kl",
                    "clip_fraction", "grad_norm", "explained_variance",
                    "learning_rate", "value_norm_mean", "value_norm_std"})) {
    group = "ppo";
  } else if (OneOf(column, {"sps", "segments_per_s", "bytes_per_step",
                            "replay_us_per_step"}) ||
             absl::EndsWith(name, "_seconds")) {
    group = "throughput";
  } else if (OneOf(column, {"queue_depth", "actors", "actors_live"})) {
    group = "actors";
  } else if (OneOf(column, {"pool_size", "learner_entry"})) {
    group = "league";
  } else if (OneOf(column,
                   {"update", "env_steps", "sparse", "game", "epoch"})) {
    group = "progress";
  }
  return absl::StrCat(group, "/", name);
}

absl::StatusOr<std::unique_ptr<MetricsLog>> MetricsLog::Open(
    const MetricsLogOptions& options, std::string* note) {
  if (note != nullptr) note->clear();
  const auto step = std::find(options.columns.begin(), options.columns.end(),
                              options.step_column);
  if (step == options.columns.end()) {
    return absl::InvalidArgumentError(
        absl::StrCat("metrics log ", options.csv_path, ": the step column \"",
                     options.step_column, "\" is not one of its columns"));
  }
  util::FileSystem* files =
      options.files != nullptr ? options.files : util::PosixFileSystem();
  absl::StatusOr<std::unique_ptr<util::CsvLog>> csv =
      util::CsvLog::Open(options.csv_path, options.columns, options.append);
  if (absl::IsFailedPrecondition(csv.status())) {
    // A run from a build with other columns: its rows stay beside the new
    // log rather than the run refusing to resume.
    const std::string aside = options.csv_path + ".old";
    RETURN_IF_ERROR(files->Rename(options.csv_path, aside));
    if (note != nullptr) {
      *note = absl::StrCat(options.csv_path, " had other columns; moved to ",
                           aside);
    }
    csv = util::CsvLog::Open(options.csv_path, options.columns,
                             /*append=*/false);
  }
  RETURN_IF_ERROR(csv.status());
  std::unique_ptr<MetricsLog> log(new MetricsLog());
  log->csv_ = *std::move(csv);
  log->step_index_ = static_cast<size_t>(step - options.columns.begin());
  for (const std::string& column : options.columns) {
    log->tags_.push_back(TensorBoardTag(column));
  }
  if (!options.tensorboard_dir.empty()) {
    ASSIGN_OR_RETURN(log->events_,
                     EventWriter::Open(options.tensorboard_dir, files));
  }
  return log;
}

absl::Status MetricsLog::Append(const std::vector<double>& values,
                                std::string* warning) {
  RETURN_IF_ERROR(csv_->Append(values));
  if (events_ == nullptr) return absl::OkStatus();
  std::vector<std::pair<std::string, double>> scalars;
  scalars.reserve(values.size());
  for (size_t i = 0; i < values.size(); ++i) {
    scalars.emplace_back(tags_[i], values[i]);
  }
  const double step = values[step_index_];
  const int64_t event_step = std::isnan(step)
                                 ? 0
                                 : static_cast<int64_t>(std::llround(std::clamp(
                                       step, 0.0, 9007199254740992.0)));
  const absl::Status written = events_->WriteScalars(event_step, scalars);
  if (!written.ok()) {
    // A full disk or a removed folder must not stop training: metrics.csv
    // has the row.
    if (warning != nullptr) {
      *warning = absl::StrCat("TensorBoard event file turned off (",
                              written.message(), "); metrics.csv goes on");
    }
    events_.reset();
  }
  return absl::OkStatus();
}

}  // namespace luxrl::metrics
