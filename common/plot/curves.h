// Training curves from a run's metrics.csv (written by common/util/csv_log.h):
// reading the file into columns, choosing panels from the columns present
// (train_local's and the distributed learner's sets, plus eval_<anchor>_*,
// lag_*, dropped_* and league_* columns when there), and rendering them as a
// grid of line charts with titles, nice ticks, a light grid, legends and an
// EMA-smoothed line over the raw one.
#ifndef LUXRL_COMMON_PLOT_CURVES_H_
#define LUXRL_COMMON_PLOT_CURVES_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/plot/canvas.h"

namespace luxrl::plot {

// A metrics.csv by column. Values are NaN where the file says "nan".
struct MetricsTable {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> values;  // values[column][row]
  int64_t rows = 0;
  // Lines left out because they do not parse (a crash's partial last line,
  // or one a resumed run appended to); `first_skipped` says which ("line 7").
  int skipped_lines = 0;
  std::string first_skipped;

  // The column's values, or nullptr when the file has no such column.
  const std::vector<double>* Column(const std::string& name) const;
};

// Parses the contents of a metrics.csv; `source` names it in errors.
// InvalidArgument when the file is empty, its header is not a list of
// distinct non-numeric names, or no line after it parses while some do not.
absl::StatusOr<MetricsTable> ParseMetricsCsv(const std::string& text,
                                             const std::string& source);
// Reads and parses `path` (NotFound / errno-based errors naming it).
absl::StatusOr<MetricsTable> ReadMetricsCsv(const std::string& path);

// The metrics.csv `path` means: `path` itself when it is a file, else
// path/metrics.csv, else path/learner/metrics.csv (a deploy/launch.sh run).
// NotFound naming the places looked.
absl::StatusOr<std::string> FindMetricsCsv(const std::string& path);

// Tick values on [lo, hi]: multiples of a step of 1, 2 or 5 x 10^k chosen so
// that there are about `target_count` (>= 1) of them. `lo` < `hi`, finite.
struct Ticks {
  double step = 1;
  std::vector<double> values;
};
Ticks NiceTicks(double lo, double hi, int target_count);

// A compact label for tick `value` of a scale with `step`: "0", "0.25", "12k",
// "3.4M", "1.5e-5" (as many decimals as the step needs).
std::string FormatTick(double value, double step);

struct SeriesSpec {
  std::string column;
  std::string label;
  // Optional columns bounding a shaded band (e.g. a Wilson interval).
  std::string low_column, high_column;
};

struct PanelSpec {
  std::string title;
  std::vector<SeriesSpec> series;  // those whose column the table has
  bool unit_range = false;         // y axis [0, 1] (rates)
  // The y range leaves out far outliers (e.g. the first update's loss): they
  // are marked on the axis edge, and the title says "(y clipped)" where it
  // fits.
  bool clip_outliers = false;
};

// The panels for the table's columns, in display order; a panel none of
// whose columns are present is left out.
std::vector<PanelSpec> ChoosePanels(const MetricsTable& table);

enum class XAxis { kAuto, kUpdate, kEnvSteps };

struct CurveOptions {
  int width = 1500;
  int height = 1000;
  // kAuto: env_steps when the table has it with some value, else update,
  // else epoch (metrics_bc.csv), else the row number.
  XAxis x_axis = XAxis::kAuto;
  std::string title;  // the header line's left part
};

// The colour of the i-th series of a panel.
Rgb SeriesColor(int index);

// The curves as a picture. InvalidArgument for a size outside 320x200 ..
// 8000x8000, or an x column the table lacks. A table without rows still
// renders (every panel says "no data").
absl::StatusOr<Canvas> RenderCurves(const MetricsTable& table,
                                    const CurveOptions& options);

}  // namespace luxrl::plot

#endif  // LUXRL_COMMON_PLOT_CURVES_H_
