#include "common/plot/curves.h"

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <set>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "common/plot/font.h"
#include "common/util/file_system.h"

namespace luxrl::plot {
namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// A whole field as a number ("nan", "inf" included); false for anything
// else, including an empty field.
bool ParseNumber(const std::string& field, double* value) {
  const std::string text(absl::StripAsciiWhitespace(field));
  if (text.empty()) return false;
  char* end = nullptr;
  *value = std::strtod(text.c_str(), &end);
  return end == text.c_str() + text.size();
}

std::vector<std::string> SplitLines(const std::string& text) {
  std::vector<std::string> lines = absl::StrSplit(text, '\n');
  for (std::string& line : lines) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
  }
  return lines;
}

// The multiples of `step` in [lo, hi].
std::vector<double> TickValues(double lo, double hi, double step) {
  std::vector<double> values;
  // The epsilon keeps end points that are multiples up to rounding.
  const double epsilon = step * 1e-9;
  const double first = std::ceil((lo - epsilon) / step);
  const double last = std::floor((hi + epsilon) / step);
  for (double k = first; k <= last && values.size() < 1000; ++k) {
    // k / 5 rather than k * 0.2: 3 * 0.2 is 0.6000000000000001.
    const double value = step < 1 ? k / std::round(1 / step) : k * step;
    // -0 and 1e-17 would print as "-0" and "1e-17".
    values.push_back(std::fabs(value) < epsilon ? 0.0 : value);
  }
  return values;
}

}  // namespace

const std::vector<double>* MetricsTable::Column(const std::string& name) const {
  for (size_t i = 0; i < columns.size(); ++i) {
    if (columns[i] == name) return &values[i];
  }
  return nullptr;
}

absl::StatusOr<MetricsTable> ParseMetricsCsv(const std::string& text,
                                             const std::string& source) {
  const std::vector<std::string> lines = SplitLines(text);
  if (lines.empty() || absl::StripAsciiWhitespace(lines[0]).empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": empty, no header line of column names"));
  }
  MetricsTable table;
  std::set<std::string> seen;
  for (absl::string_view raw : absl::StrSplit(lines[0], ',')) {
    const std::string name(absl::StripAsciiWhitespace(raw));
    const int column = static_cast<int>(table.columns.size()) + 1;
    double number;
    if (name.empty()) {
      return absl::InvalidArgumentError(absl::StrCat(
          source, ": the header's column ", column, " has no name"));
    }
    if (ParseNumber(name, &number)) {
      return absl::InvalidArgumentError(absl::StrCat(
          source, ": the first line is not a header of column names (column ",
          column, " is the number ", name, ")"));
    }
    if (!seen.insert(name).second) {
      return absl::InvalidArgumentError(absl::StrCat(
          source, ": the header names column \"", name, "\" twice"));
    }
    table.columns.push_back(name);
  }
  table.values.resize(table.columns.size());

  std::vector<double> row(table.columns.size());
  // CsvLog ends every row with a newline, so a last line without one was
  // cut short, perhaps inside a number ("0.65" read as "0.6").
  const bool last_line_cut = !text.empty() && text.back() != '\n';
  for (size_t i = 1; i < lines.size(); ++i) {
    if (absl::StripAsciiWhitespace(lines[i]).empty()) continue;
    const std::vector<std::string> fields = absl::StrSplit(lines[i], ',');
    std::string problem;
    if (i + 1 == lines.size() && last_line_cut) {
      problem = "no line end (a partial last line)";
    } else if (fields.size() != table.columns.size()) {
      problem =
          absl::StrCat(fields.size(), " of ", table.columns.size(), " values");
    } else {
      for (size_t c = 0; c < fields.size() && problem.empty(); ++c) {
        if (!ParseNumber(fields[c], &row[c])) {
          problem = absl::StrCat("\"", fields[c], "\" is not a number");
        }
      }
    }
    if (!problem.empty()) {
      // A crash leaves a partial last line; a run resumed after one appends
      // to it. Either way the other rows are good.
      if (table.skipped_lines++ == 0) {
        table.first_skipped = absl::StrCat("line ", i + 1, ": ", problem);
      }
      continue;
    }
    for (size_t c = 0; c < row.size(); ++c) table.values[c].push_back(row[c]);
    ++table.rows;
  }
  if (table.rows == 0 && table.skipped_lines > 0) {
    return absl::InvalidArgumentError(
        absl::StrCat(source, ": no line after the header parses (",
                     table.first_skipped, ")"));
  }
  return table;
}

absl::StatusOr<MetricsTable> ReadMetricsCsv(const std::string& path) {
  absl::StatusOr<std::string> text = util::PosixFileSystem()->ReadFile(path);
  if (!text.ok()) return text.status();
  return ParseMetricsCsv(*text, path);
}

absl::StatusOr<std::string> FindMetricsCsv(const std::string& path) {
  namespace fs = std::filesystem;
  std::error_code error;
  if (fs::is_regular_file(path, error)) return path;
  if (!fs::is_directory(path, error)) {
    return absl::NotFoundError(absl::StrCat(path, ": no such file or folder"));
  }
  const std::string candidates[] = {path + "/metrics.csv",
                                    path + "/learner/metrics.csv"};
  for (const std::string& candidate : candidates) {
    if (fs::is_regular_file(candidate, error)) return candidate;
  }
  return absl::NotFoundError(
      absl::StrCat(path, " has no metrics.csv (looked for ", candidates[0],
                   " and ", candidates[1], ")"));
}

Ticks NiceTicks(double lo, double hi, int target_count) {
  Ticks ticks;
  const double span = hi - lo;
  if (!(span > 0) || !std::isfinite(span)) {
    ticks.values = {lo};
    return ticks;
  }
  const double raw = span / std::max(1, target_count);
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double normalized = raw / magnitude;
  const double nice = normalized <= 1.0   ? 1.0
                      : normalized <= 2.0 ? 2.0
                      : normalized <= 5.0 ? 5.0
                                          : 10.0;
  ticks.step = nice * magnitude;
  if (!(ticks.step > 0) || !std::isfinite(ticks.step)) {
    // A span in the denormals (or overflowing): one tick, no division by 0.
    ticks.step = 0;
    ticks.values = {lo};
    return ticks;
  }
  ticks.values = TickValues(lo, hi, ticks.step);
  return ticks;
}

std::string FormatTick(double value, double step) {
  if (!std::isfinite(value)) return absl::StrCat(value);
  step = std::fabs(step);
  if (step == 0 || !std::isfinite(step)) step = std::max(std::fabs(value), 1.0);
  if (std::fabs(value) < step * 1e-6) return "0";
  const double magnitude = std::fabs(value);
  double scale = 1;
  const char* suffix = "";
  if (magnitude >= 1e9) {
    scale = 1e9, suffix = "B";
  } else if (magnitude >= 1e6) {
    scale = 1e6, suffix = "M";
  } else if (magnitude >= 1e3) {
    scale = 1e3, suffix = "k";
  }
  const int decimals = std::max(
      0, static_cast<int>(std::ceil(-std::log10(step / scale) - 1e-9)));
  std::string text;
  if (decimals > 4 && magnitude < 1e-3) {
    // 0.000015: scientific, with the digits the step needs (so that ticks
    // 1.5e-5 apart near 1e-4 still differ).
    const int digits =
        std::clamp(static_cast<int>(std::floor(std::log10(magnitude)) -
                                    std::floor(std::log10(step))),
                   0, 6);
    text = absl::StrFormat("%.*e", digits, value);
    // "1.50e-05" -> "1.5e-5".
    const size_t e = text.find('e');
    std::string mantissa = text.substr(0, e), exponent = text.substr(e + 1);
    if (mantissa.find('.') != std::string::npos) {
      while (mantissa.back() == '0') mantissa.pop_back();
      if (mantissa.back() == '.') mantissa.pop_back();
    }
    const bool negative = exponent[0] == '-';
    exponent = exponent.substr(1);
    while (exponent.size() > 1 && exponent[0] == '0') exponent.erase(0, 1);
    return absl::StrCat(mantissa, "e", negative ? "-" : "", exponent);
  }
  // Fixed notation with every decimal the step needs: ticks 2e-5 apart
  // around 0.5 read 0.50002, 0.50004, ... (at most 10 decimals).
  text = absl::StrFormat("%.*f", std::min(decimals, 10), value / scale);
  if (text.find('.') != std::string::npos) {
    while (text.back() == '0') text.pop_back();
    if (text.back() == '.') text.pop_back();
  }
  if (text == "-0") text = "0";
  return absl::StrCat(text, suffix);
}

namespace {

SeriesSpec Series(const std::string& column, const std::string& label = "") {
  SeriesSpec series;
  series.column = column;
  series.label = label.empty() ? column : label;
  return series;
}

PanelSpec Panel(const std::string& title, std::vector<SeriesSpec> series = {},
                bool unit_range = false, bool clip_outliers = false) {
  PanelSpec panel;
  panel.title = title;
  panel.series = std::move(series);
  panel.unit_range = unit_range;
  panel.clip_outliers = clip_outliers;
  return panel;
}

}  // namespace

std::vector<PanelSpec> ChoosePanels(const MetricsTable& table) {
  auto has = [&table](const std::string& column) {
    return table.Column(column) != nullptr;
  };
  // Whether the column holds a number (other than 0 with `nonzero`).
  auto any_value = [&table](const std::string& column, bool nonzero) {
    const std::vector<double>* values = table.Column(column);
    if (values == nullptr) return false;
    for (double v : *values) {
      if (std::isfinite(v) && (!nonzero || v != 0)) return true;
    }
    return false;
  };
  std::vector<PanelSpec> panels;
  auto add = [&](PanelSpec panel) {
    std::vector<SeriesSpec> present;
    for (SeriesSpec& s : panel.series) {
      if (!has(s.low_column) || !has(s.high_column)) {
        s.low_column.clear();
        s.high_column.clear();
      }
      if (has(s.column)) present.push_back(std::move(s));
    }
    panel.series = std::move(present);
    if (!panel.series.empty()) panels.push_back(std::move(panel));
  };

  constexpr bool kClip = true;
  add(Panel("Episode return", {Series("episode_return")}));
  add(Panel("Episode length", {Series("episode_length")}));
  {
    PanelSpec win = Panel("Win rate", {Series("win_rate", "rollouts")},
                          /*unit_range=*/true);
    // eval_<anchor>_win_rate, in the file's order.
    for (const std::string& column : table.columns) {
      if (!absl::StartsWith(column, "eval_") ||
          !absl::EndsWith(column, "_win_rate")) {
        continue;
      }
      const std::string stem = column.substr(0, column.size() - 8);
      SeriesSpec series =
          Series(column, "vs " + stem.substr(5, stem.size() - 6));
      series.low_column = stem + "low";
      series.high_column = stem + "high";
      win.series.push_back(std::move(series));
    }
    add(std::move(win));
  }
  add(Panel("Ice, water / episode", {Series("ice_dug", "ice dug"),
                                     Series("water_made", "water made")}));
  add(Panel("Policy loss", {Series("policy_loss")}, false, kClip));
  add(Panel("Value loss", {Series("value_loss")}, false, kClip));
  add(Panel("Entropy", {Series("entropy")}));
  add(Panel("Approx KL", {Series("approx_kl")}, false, kClip));
  add(Panel("Clip fraction", {Series("clip_fraction")}));
  add(Panel("Expl. variance", {Series("explained_variance")}, false, kClip));
  add(Panel("Grad norm", {Series("grad_norm")}, false, kClip));
  add(Panel("Steps / second", {Series("sps")}));
  add(Panel("Learning rate", {Series("learning_rate")}));
  add(Panel("Policy lag", {Series("lag_p50", "p50"), Series("lag_p95", "p95"),
                           Series("lag_max", "max")}));
  {
    // Only the reasons that happened: most runs drop nothing.
    PanelSpec dropped = Panel("Dropped segments");
    for (const std::string& column : table.columns) {
      if (absl::StartsWith(column, "dropped_") &&
          any_value(column, /*nonzero=*/true)) {
        dropped.series.push_back(Series(column, column.substr(8)));
      }
    }
    add(std::move(dropped));
  }
  // The league's expose (mu - 3 sigma): its best non-anchor entry and the
  // learner's newest snapshot that has played; the pool size (train_local:
  // pool_size).
  add(Panel("League rating (mu-3sd)",
            {Series("league_top_expose", "best"),
             Series("league_learner_expose", "learner")}));
  add(Panel("League pool", {Series("league_pool_size", "entries"),
                            Series("pool_size", "entries")}));
  // Behaviour cloning (metrics_bc.csv, learner/bc.h).
  add(Panel("BC loss", {Series("bc_train_loss", "train"),
                        Series("bc_heldout_loss", "held out")}));
  add(Panel("BC type accuracy",
            {Series("bc_heldout_type_accuracy", "held out")},
            /*unit_range=*/true));
  add(Panel("DAgger student survival", {Series("bc_student_survival")},
            /*unit_range=*/true));
  add(Panel("DAgger student turns", {Series("bc_student_turns")}));
  // Validation games (bc.validation_games): the iterate's and, with
  // bc.ema_decay, the average's; columns that are all nan (validation off)
  // draw nothing.
  for (const auto& [title, suffix] : {std::pair<const char*, const char*>{
                                          "BC validation win rate", "win_rate"},
                                      {"BC validation survival", "survival"}}) {
    std::vector<SeriesSpec> series;
    const std::string weights = absl::StrCat("bc_validation_", suffix);
    const std::string average = absl::StrCat("bc_average_validation_", suffix);
    if (any_value(weights, false)) series.push_back(Series(weights, "weights"));
    if (any_value(average, false)) series.push_back(Series(average, "average"));
    add(Panel(title, std::move(series), /*unit_range=*/true));
  }
  return panels;
}

Rgb SeriesColor(int index) {
  // Tableau 10: distinct, and readable on white.
  static constexpr Rgb kPalette[] = {
      {31, 119, 180},  {255, 127, 14}, {44, 160, 44},   {214, 39, 40},
      {148, 103, 189}, {140, 86, 75},  {227, 119, 194}, {127, 127, 127},
      {188, 189, 34},  {23, 190, 207}};
  constexpr int kCount = sizeof(kPalette) / sizeof(kPalette[0]);
  return kPalette[((index % kCount) + kCount) % kCount];
}

namespace {

constexpr Rgb kBackground{255, 255, 255};
constexpr Rgb kText{40, 40, 40};
constexpr Rgb kMutedText{110, 110, 110};
constexpr Rgb kAxis{120, 120, 120};
constexpr Rgb kGrid{230, 230, 230};
constexpr Rgb kPanelBorder{215, 215, 215};

struct Point {
  double x, y;
};

struct BandPoint {
  double x, low, high;
};

struct SeriesData {
  std::string label;
  Rgb color;
  std::vector<Point> points;
  std::vector<BandPoint> band;
};

// The x value of each row, and the rows to plot: a resumed run that went
// back to an earlier checkpoint appends rows whose x repeats earlier ones,
// and those later rows replace the earlier ones.
struct XData {
  std::string name;           // "env steps", "update", "row"
  std::vector<double> x;      // per table row
  std::vector<int64_t> rows;  // rows to plot, x increasing
  double lo = 0, hi = 1;
};

absl::StatusOr<XData> ChooseX(const MetricsTable& table, XAxis axis) {
  auto has_values = [&table](const std::string& column) {
    const std::vector<double>* values = table.Column(column);
    if (values == nullptr) return false;
    for (double v : *values) {
      if (std::isfinite(v)) return true;
    }
    return false;
  };
  XData data;
  std::string column;
  if (axis == XAxis::kEnvSteps ||
      (axis == XAxis::kAuto && has_values("env_steps"))) {
    column = "env_steps";
    data.name = "env steps";
  } else if (axis == XAxis::kUpdate ||
             (axis == XAxis::kAuto && has_values("update"))) {
    column = "update";
    data.name = "update";
  } else if (axis == XAxis::kAuto && has_values("epoch")) {
    column = "epoch";  // metrics_bc.csv
    data.name = "epoch";
  } else {
    data.name = "row";
  }
  if (!column.empty()) {
    const std::vector<double>* values = table.Column(column);
    if (values == nullptr) {
      return absl::InvalidArgumentError(absl::StrCat(
          "the x axis column \"", column, "\" is not in the file"));
    }
    data.x = *values;
  } else {
    for (int64_t r = 0; r < table.rows; ++r) data.x.push_back(r + 1);
  }
  for (int64_t r = 0; r < table.rows; ++r) {
    const double x = data.x[r];
    if (!std::isfinite(x)) continue;
    while (!data.rows.empty() && data.x[data.rows.back()] >= x) {
      data.rows.pop_back();
    }
    data.rows.push_back(r);
  }
  if (!data.rows.empty()) {
    data.lo = data.x[data.rows.front()];
    data.hi = data.x[data.rows.back()];
  }
  if (!(data.hi > data.lo)) {
    const double pad = std::max(1.0, std::fabs(data.lo) * 0.05);
    data.lo -= pad;
    data.hi += pad;
  }
  return data;
}

// The exponential moving average, debiased at the start (as TensorBoard
// does) so that the first values are not pulled towards 0.
std::vector<Point> Smooth(const std::vector<Point>& points) {
  const double window =
      std::clamp(static_cast<double>(points.size()) / 30.0, 2.0, 500.0);
  const double keep = 1.0 - 2.0 / (window + 1.0);
  std::vector<Point> smooth;
  double sum = 0, weight = 0;
  for (const Point& p : points) {
    sum = keep * sum + (1 - keep) * p.y;
    weight = keep * weight + (1 - keep);
    smooth.push_back({p.x, sum / weight});
  }
  return smooth;
}

// At most ~4 points per pixel column (the first, lowest, highest and last
// of each, in order), which draws the same picture as all of them.
template <typename ToPixel>
std::vector<Point> Downsample(const std::vector<Point>& points, int columns,
                              ToPixel to_pixel) {
  if (static_cast<int>(points.size()) <= 2 * columns) return points;
  std::vector<Point> out;
  size_t i = 0;
  while (i < points.size()) {
    const long column = std::lround(to_pixel(points[i].x));
    size_t end = i, low = i, high = i;
    while (end < points.size() &&
           std::lround(to_pixel(points[end].x)) == column) {
      if (points[end].y < points[low].y) low = end;
      if (points[end].y > points[high].y) high = end;
      ++end;
    }
    std::vector<size_t> keep = {i, low, high, end - 1};
    std::sort(keep.begin(), keep.end());
    keep.erase(std::unique(keep.begin(), keep.end()), keep.end());
    for (size_t k : keep) out.push_back(points[k]);
    i = end;
  }
  return out;
}

// Series of this many points get a smoothed line over the raw one.
constexpr size_t kSmoothFrom = 20;

// The value a panel reports: the smoothed one where the panel smooths.
double Newest(const std::vector<Point>& points) {
  return points.size() >= kSmoothFrom ? Smooth(points).back().y
                                      : points.back().y;
}

// 3 significant digits, compact: "5.26", "151", "12.3k", "2.1e-3"; "0"
// below `resolution` (an EMA decaying to 0 after a spike is not 2.9e-10).
std::string FormatValue(double value, double resolution) {
  const double magnitude = std::fabs(value);
  if (magnitude < resolution || magnitude == 0) return "0";
  if (magnitude < 0.01) {
    return FormatTick(value,
                      std::pow(10, std::floor(std::log10(magnitude)) - 2));
  }
  if (magnitude < 1000) return absl::StrFormat("%.3g", value);
  return FormatTick(value, std::pow(10, std::floor(std::log10(magnitude)) - 2));
}

// `text` cut to fit `width` pixels ("..." at the end when cut).
std::string Fit(const std::string& text, int width, int scale) {
  if (TextWidth(text, scale) <= width) return text;
  std::string cut = text;
  while (!cut.empty() && TextWidth(cut + "..", scale) > width) cut.pop_back();
  return cut.empty() ? "" : cut + "..";
}

class PanelPainter {
 public:
  PanelPainter(Canvas& canvas, const MetricsTable& table, const XData& x,
               int scale)
      : canvas_(canvas), table_(table), x_(x), s_(scale) {}

  void Paint(const Rect& box, const PanelSpec& spec);

 private:
  std::vector<SeriesData> Collect(const PanelSpec& spec) const;
  double PixelX(double x) const {
    return plot_.x + (x - x_.lo) / (x_.hi - x_.lo) * (plot_.width - 1);
  }
  double PixelY(double y) const {
    return plot_.bottom() - 1 -
           (y - y_lo_) / (y_hi_ - y_lo_) * (plot_.height - 1);
  }
  // Sets y_lo_/y_hi_ (before tick rounding); true when outliers fall outside.
  bool ChooseYRange(const PanelSpec& spec, const std::vector<SeriesData>& data);
  void DrawSeries(const SeriesData& series);
  void DrawLegend(const std::vector<const SeriesData*>& shown);

  Canvas& canvas_;
  const MetricsTable& table_;
  const XData& x_;
  const int s_;
  Rect plot_;
  double y_lo_ = 0, y_hi_ = 1;
  double resolution_ = 0;  // of the numbers shown: 1/1000 of the y range
};

std::vector<SeriesData> PanelPainter::Collect(const PanelSpec& spec) const {
  std::vector<SeriesData> data;
  for (size_t i = 0; i < spec.series.size(); ++i) {
    const SeriesSpec& s = spec.series[i];
    SeriesData series{s.label, SeriesColor(static_cast<int>(i)), {}, {}};
    const std::vector<double>& y = *table_.Column(s.column);
    const std::vector<double>* low =
        s.low_column.empty() ? nullptr : table_.Column(s.low_column);
    const std::vector<double>* high =
        s.high_column.empty() ? nullptr : table_.Column(s.high_column);
    for (int64_t r : x_.rows) {
      if (std::isfinite(y[r])) series.points.push_back({x_.x[r], y[r]});
      if (low != nullptr && high != nullptr && std::isfinite((*low)[r]) &&
          std::isfinite((*high)[r])) {
        series.band.push_back({x_.x[r], (*low)[r], (*high)[r]});
      }
    }
    data.push_back(std::move(series));
  }
  return data;
}

bool PanelPainter::ChooseYRange(const PanelSpec& spec,
                                const std::vector<SeriesData>& data) {
  std::vector<double> ys;
  for (const SeriesData& series : data) {
    for (const Point& p : series.points) ys.push_back(p.y);
    for (const BandPoint& b : series.band) {
      ys.push_back(b.low);
      ys.push_back(b.high);
    }
  }
  double lo = *std::min_element(ys.begin(), ys.end());
  double hi = *std::max_element(ys.begin(), ys.end());
  bool clipped = false;
  if (spec.unit_range) {
    y_lo_ = std::min(0.0, lo);
    y_hi_ = std::max(1.0, hi);
    return false;
  }
  if (spec.clip_outliers && ys.size() >= 8) {
    // Far outside the interquartile range: e.g. the value loss of the first
    // updates, 1000x what follows, would flatten the rest to a line.
    std::vector<double> sorted = ys;
    std::sort(sorted.begin(), sorted.end());
    const double q1 = sorted[sorted.size() / 4];
    const double q3 = sorted[sorted.size() * 3 / 4];
    const double iqr = q3 - q1;
    if (iqr > 0) {
      const double fence_lo = q1 - 5 * iqr, fence_hi = q3 + 5 * iqr;
      if (lo < fence_lo || hi > fence_hi) clipped = true;
      double in_lo = hi, in_hi = lo;
      for (double y : sorted) {
        if (y < fence_lo || y > fence_hi) continue;
        in_lo = std::min(in_lo, y);
        in_hi = std::max(in_hi, y);
      }
      lo = in_lo;
      hi = in_hi;
    }
  }
  // Values beyond +-1e300 would make the span infinite.
  lo = std::clamp(lo, -1e300, 1e300);
  hi = std::clamp(hi, -1e300, 1e300);
  const double span = hi - lo;
  if (span <= 1e-4 * std::max(std::fabs(lo), std::fabs(hi)) || span < 1e-300) {
    // Constant, or as good as (a learning rate decaying 1e-6 of itself): a
    // band around it, never a zero division, and labels that differ.
    const double mid = (lo + hi) / 2;
    const double pad = mid != 0 ? std::fabs(mid) * 0.05 : 0.5;
    lo = mid - pad;
    hi = mid + pad;
  } else {
    lo -= span * 0.03;
    hi += span * 0.03;
  }
  y_lo_ = lo;
  y_hi_ = hi;
  return clipped;
}

void PanelPainter::DrawSeries(const SeriesData& series) {
  const Rgb color = series.color;
  // The uncertainty band first, faint, so the lines stay on top.
  for (size_t i = 0; i < series.band.size(); ++i) {
    const BandPoint& a = series.band[i];
    const BandPoint& b = i + 1 < series.band.size() ? series.band[i + 1] : a;
    const int xa = static_cast<int>(std::lround(PixelX(a.x)));
    const int xb = static_cast<int>(std::lround(PixelX(b.x)));
    const int end = i + 1 < series.band.size() ? xb : xa + 1;
    for (int px = xa; px < std::max(end, xa + 1); ++px) {
      const double t = xb == xa ? 0 : static_cast<double>(px - xa) / (xb - xa);
      const double low = a.low + (b.low - a.low) * t;
      const double high = a.high + (b.high - a.high) * t;
      const int top = static_cast<int>(std::lround(PixelY(high)));
      const int bottom = static_cast<int>(std::lround(PixelY(low)));
      canvas_.BlendRect({px, top, 1, bottom - top + 1}, color, 0.15);
    }
  }
  const std::vector<Point>& raw = series.points;
  if (raw.empty()) return;
  auto pixel_x = [this](double x) { return PixelX(x); };
  const bool smooth = raw.size() >= kSmoothFrom;
  const int thick = std::max(1, s_);
  const std::vector<Point> drawn = Downsample(raw, plot_.width, pixel_x);
  const Rgb raw_color = smooth ? Lighten(color, 0.65) : color;
  for (size_t i = 1; i < drawn.size(); ++i) {
    canvas_.DrawLine(PixelX(drawn[i - 1].x), PixelY(drawn[i - 1].y),
                     PixelX(drawn[i].x), PixelY(drawn[i].y), raw_color,
                     smooth ? 1 : thick);
  }
  // Few points (or one): a marker at each, so none is invisible.
  if (static_cast<int>(raw.size()) * 6 * s_ <= plot_.width) {
    const int r = s_ + 1;
    for (const Point& p : raw) {
      const int px = static_cast<int>(std::lround(PixelX(p.x)));
      const int py = static_cast<int>(std::lround(PixelY(p.y)));
      canvas_.FillRect({px - r, py - r, 2 * r + 1, 2 * r + 1}, color);
    }
  }
  // Points beyond a clipped axis: a mark on its edge.
  for (const Point& p : drawn) {
    if (p.y >= y_lo_ && p.y <= y_hi_) continue;
    const int px = static_cast<int>(std::lround(PixelX(p.x)));
    const bool above = p.y > y_hi_;
    for (int row = 0; row < 2 * s_; ++row) {
      const int half = above ? row / 2 : (2 * s_ - 1 - row) / 2;
      const int py = above ? plot_.y + row : plot_.bottom() - 2 - row;
      canvas_.FillRect({px - half, py, 2 * half + 1, 1}, color);
    }
  }
  if (smooth) {
    const std::vector<Point> line =
        Downsample(Smooth(raw), plot_.width, pixel_x);
    for (size_t i = 1; i < line.size(); ++i) {
      canvas_.DrawLine(PixelX(line[i - 1].x), PixelY(line[i - 1].y),
                       PixelX(line[i].x), PixelY(line[i].y), color, thick);
    }
  }
}

void PanelPainter::DrawLegend(const std::vector<const SeriesData*>& shown) {
  const int line_h = TextHeight(s_) + 2 * s_;
  const int swatch = 4 * kCellWidth * s_ / 2;
  const int pad = 3 * s_;
  // "label newest": the label is what gets cut when the box is too narrow.
  std::vector<std::string> values;
  int label_w = 0;
  for (const SeriesData* series : shown) {
    values.push_back(
        series->points.empty()
            ? ""
            : " " + FormatValue(Newest(series->points), resolution_));
    label_w = std::max(label_w, TextWidth(series->label + values.back(), s_));
  }
  const int w =
      std::min(plot_.width - 2 * pad, pad + swatch + 4 * s_ + label_w + pad);
  const int h = pad + static_cast<int>(shown.size()) * line_h;
  // The corner with the fewest data points under it.
  const int inset = 2 * s_;
  const Rect corners[4] = {
      {plot_.x + inset, plot_.y + inset, w, h},
      {plot_.right() - inset - w, plot_.y + inset, w, h},
      {plot_.x + inset, plot_.bottom() - inset - h, w, h},
      {plot_.right() - inset - w, plot_.bottom() - inset - h, w, h}};
  int best = 0;
  long best_count = -1;
  for (int c = 0; c < 4; ++c) {
    long count = 0;
    for (const SeriesData* series : shown) {
      for (const Point& p : series->points) {
        const double px = PixelX(p.x), py = PixelY(p.y);
        if (px >= corners[c].x && px < corners[c].right() &&
            py >= corners[c].y && py < corners[c].bottom()) {
          ++count;
        }
      }
    }
    if (best_count < 0 || count < best_count) {
      best = c;
      best_count = count;
    }
  }
  const Rect box = corners[best];
  canvas_.BlendRect(box, kBackground, 0.85);
  canvas_.StrokeRect(box, kPanelBorder);
  int y = box.y + pad;
  const int text_x = box.x + pad + swatch + 4 * s_;
  for (size_t i = 0; i < shown.size(); ++i) {
    const int mid = y + TextHeight(s_) / 2 - s_;
    canvas_.FillRect({box.x + pad, mid - s_ / 2, swatch, std::max(2, s_)},
                     shown[i]->color);
    const int value_w = TextWidth(values[i], s_);
    const std::string label =
        Fit(shown[i]->label, box.right() - pad - text_x - value_w, s_);
    canvas_.DrawText(text_x, y, label, kText, s_);
    canvas_.DrawText(text_x + TextWidth(label + " ", s_) - TextWidth(" ", s_),
                     y, values[i], kMutedText, s_);
    y += line_h;
  }
}

void PanelPainter::Paint(const Rect& box, const PanelSpec& spec) {
  const int pad = 4 * s_;
  const int text_h = TextHeight(s_);
  const int tick_len = 2 * s_;
  const std::vector<SeriesData> data = Collect(spec);
  std::vector<const SeriesData*> shown;
  for (const SeriesData& series : data) {
    if (!series.points.empty() || !series.band.empty())
      shown.push_back(&series);
  }

  // Vertical layout first: the plot's height decides the y ticks, whose
  // labels decide the left margin.
  const int plot_top = box.y + pad + text_h + pad;
  const int plot_bottom = box.bottom() - pad - text_h - tick_len - s_;
  const int plot_h = std::max(1, plot_bottom - plot_top);
  bool clipped = false;
  std::vector<double> y_ticks;
  double y_step = 1;
  if (!shown.empty()) {
    clipped = ChooseYRange(spec, data);
    resolution_ = (y_hi_ - y_lo_) / 1000;
    const int target = std::clamp(plot_h / (text_h * 3), 2, 8);
    y_step = NiceTicks(y_lo_, y_hi_, target).step;
    if (!spec.unit_range) {
      // Round an end out to a tick when that adds little (a curve from 0
      // starts at the axis' "0"), else leave the margin as it is.
      const double near = (y_hi_ - y_lo_) * 0.1;
      const double lo = std::floor(y_lo_ / y_step + 1e-9) * y_step;
      const double hi = std::ceil(y_hi_ / y_step - 1e-9) * y_step;
      if (y_lo_ - lo <= near) y_lo_ = lo;
      if (hi - y_hi_ <= near) y_hi_ = hi;
    }
    y_ticks = TickValues(y_lo_, y_hi_, y_step);
  }
  std::vector<std::string> y_labels;
  int label_w = TextWidth("0", s_);
  for (double v : y_ticks) {
    y_labels.push_back(FormatTick(v, y_step));
    label_w = std::max(label_w, TextWidth(y_labels.back(), s_));
  }
  const int plot_left = box.x + pad + label_w + tick_len + s_;
  plot_ = {plot_left, plot_top, std::max(1, box.right() - pad - plot_left),
           plot_h};

  // Title, and the newest value at the right (in the legend when there
  // are several series).
  std::string newest;
  // A legend for several series, or one with a name of its own.
  const bool legend =
      shown.size() > 1 ||
      (shown.size() == 1 && shown[0]->label != spec.series[0].column);
  if (!legend && shown.size() == 1 && !shown[0]->points.empty()) {
    newest = FormatValue(Newest(shown[0]->points), resolution_);
  }
  const int newest_w = TextWidth(newest, s_);
  const int title_w = box.width - 2 * pad - newest_w - kCellWidth * s_;
  std::string title = spec.title;
  if (clipped && TextWidth(title + " (y clipped)", s_) <= title_w) {
    title += " (y clipped)";
  }
  canvas_.DrawText(box.x + pad, box.y + pad, Fit(title, title_w, s_), kText,
                   s_);
  if (!newest.empty()) {
    canvas_.DrawText(box.right() - pad - newest_w, box.y + pad, newest,
                     kMutedText, s_);
  }

  canvas_.FillRect(plot_, kBackground);
  if (shown.empty()) {
    canvas_.StrokeRect(plot_, kPanelBorder);
    const std::string text = "no data";
    canvas_.DrawText(plot_.x + (plot_.width - TextWidth(text, s_)) / 2,
                     plot_.y + (plot_.height - text_h) / 2, text, kMutedText,
                     s_);
    return;
  }

  // Grid and y ticks.
  for (size_t i = 0; i < y_ticks.size(); ++i) {
    const int py = static_cast<int>(std::lround(PixelY(y_ticks[i])));
    canvas_.FillRect({plot_.x, py, plot_.width, 1}, kGrid);
    canvas_.FillRect({plot_.x - tick_len, py, tick_len, 1}, kAxis);
    const int w = TextWidth(y_labels[i], s_);
    canvas_.DrawText(
        plot_.x - tick_len - s_ - w,
        std::clamp(py - text_h / 2 + s_, box.y, box.bottom() - text_h),
        y_labels[i], kText, s_);
  }
  // x ticks: as many as fit with two characters' gap between the labels.
  Ticks x_ticks;
  std::vector<int> x_label_at;
  for (int target = 8; target >= 1; --target) {
    x_ticks = NiceTicks(x_.lo, x_.hi, target);
    x_label_at.clear();
    int end = box.x - 2 * kCellWidth * s_;
    for (double v : x_ticks.values) {
      const int w = TextWidth(FormatTick(v, x_ticks.step), s_);
      const int px = static_cast<int>(std::lround(PixelX(v)));
      const int lx = std::clamp(px - w / 2, box.x, box.right() - w);
      if (lx < end + 2 * kCellWidth * s_) break;
      x_label_at.push_back(lx);
      end = lx + w;
    }
    if (x_label_at.size() == x_ticks.values.size()) break;
  }
  for (size_t i = 0; i < x_ticks.values.size(); ++i) {
    const int px = static_cast<int>(std::lround(PixelX(x_ticks.values[i])));
    canvas_.FillRect({px, plot_.y, 1, plot_.height}, kGrid);
    canvas_.FillRect({px, plot_.bottom(), 1, tick_len}, kAxis);
    if (i >= x_label_at.size()) continue;
    canvas_.DrawText(x_label_at[i], plot_.bottom() + tick_len + s_,
                     FormatTick(x_ticks.values[i], x_ticks.step), kText, s_);
  }
  // Axis lines: left and bottom.
  canvas_.FillRect({plot_.x, plot_.y, 1, plot_.height}, kAxis);
  canvas_.FillRect({plot_.x, plot_.bottom() - 1, plot_.width, 1}, kAxis);

  canvas_.SetClip({plot_.x + 1, plot_.y, plot_.width - 1, plot_.height - 1});
  for (const SeriesData* series : shown) DrawSeries(*series);
  if (legend) DrawLegend(shown);
  canvas_.ResetClip();
}

}  // namespace

absl::StatusOr<Canvas> RenderCurves(const MetricsTable& table,
                                    const CurveOptions& options) {
  if (options.width < 320 || options.height < 200 || options.width > 8000 ||
      options.height > 8000) {
    return absl::InvalidArgumentError(
        absl::StrCat("picture size ", options.width, "x", options.height,
                     " is outside 320x200 .. 8000x8000"));
  }
  absl::StatusOr<XData> x = ChooseX(table, options.x_axis);
  if (!x.ok()) return x.status();
  const std::vector<PanelSpec> panels = ChoosePanels(table);

  Canvas canvas(options.width, options.height, kBackground);
  // Text grows with the picture: 2x at the default 1500x1000.
  const int scale =
      std::clamp(std::min(options.width / 700, options.height / 450), 1, 4);
  const int pad = 4 * scale;
  const int header_h = TextHeight(scale) + 2 * pad;
  const std::string right = absl::StrCat(table.rows, " rows - x: ", x->name,
                                         " - numbers: newest (smoothed)");
  const int right_w = TextWidth(right, scale);
  canvas.DrawText(
      pad, pad,
      Fit(options.title,
          options.width - 3 * pad - right_w - 2 * kCellWidth * scale, scale),
      kText, scale);
  canvas.DrawText(options.width - pad - right_w, pad, right, kMutedText, scale);
  if (panels.empty()) {
    const std::string text = "no known metrics columns";
    canvas.DrawText((options.width - TextWidth(text, scale)) / 2,
                    options.height / 2, text, kMutedText, scale);
    return canvas;
  }

  const int n = static_cast<int>(panels.size());
  const int cols = n <= 1 ? 1 : n <= 4 ? 2 : n <= 9 ? 3 : n <= 12 ? 4 : 5;
  const int rows = (n + cols - 1) / cols;
  const int grid_w = options.width - pad;
  const int grid_h = options.height - header_h - pad;
  PanelPainter painter(canvas, table, *x, scale);
  for (int i = 0; i < n; ++i) {
    const int c = i % cols, r = i / cols;
    const int x0 = pad + grid_w * c / cols;
    const int x1 = pad + grid_w * (c + 1) / cols;
    const int y0 = header_h + grid_h * r / rows;
    const int y1 = header_h + grid_h * (r + 1) / rows;
    const Rect box{x0, y0, x1 - x0 - pad, y1 - y0 - pad};
    canvas.StrokeRect(box, kPanelBorder);
    painter.Paint(box, panels[i]);
  }
  return canvas;
}

}  // namespace luxrl::plot
