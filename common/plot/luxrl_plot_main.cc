// luxrl_plot RUN_DIR [-o curves.png] [--width W] [--height H]
//            [--x update|env_steps]
// Renders the training curves of a run's metrics.csv as one PNG (see
// common/plot/curves.h). Exit 0 when written, 1 when the input cannot be read
// or the picture not written, 2 for a usage error.
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "common/plot/curves.h"
#include "common/util/file_system.h"

namespace {

constexpr char kUsage[] =
    "usage: luxrl_plot RUN_DIR|metrics.csv [-o FILE] [--width W] [--height H]\n"
    "                  [--x update|env_steps]\n"
    "Draws the training curves of a run's metrics.csv as a PNG grid: episode\n"
    "return and length, win rates (rollouts and every eval anchor), ice and\n"
    "water, losses, entropy, KL, clip fraction, speed, learning rate, and the\n"
    "distributed learner's policy lag and dropped segments when present.\n"
    "RUN_DIR is a run folder with metrics.csv or learner/metrics.csv (a\n"
    "deploy/launch.sh run), or the csv file itself.\n"
    "  -o FILE        the picture (default RUN_DIR/curves.png, or curves.png\n"
    "                 next to the csv)\n"
    "  --width W      pixels (default 1500)\n"
    "  --height H     pixels (default 1000)\n"
    "  --x AXIS       env_steps (default when present) or update\n";

int UsageError(const std::string& message) {
  std::fprintf(stderr, "luxrl_plot: %s\n%s", message.c_str(), kUsage);
  return 2;
}

int Fail(const std::string& message) {
  std::fprintf(stderr, "luxrl_plot: %s\n", message.c_str());
  return 1;
}

}  // namespace

int main(int argc, char** argv) {
  using luxrl::plot::CurveOptions;
  using luxrl::plot::XAxis;
  std::string input, output;
  CurveOptions options;
  std::vector<std::string> args(argv + 1, argv + argc);
  for (size_t i = 0; i < args.size(); ++i) {
    std::string arg = args[i], value;
    const bool valued = arg == "-o" || arg == "--output" || arg == "--width" ||
                        arg == "--height" || arg == "--x";
    const size_t eq = arg.find('=');
    if (arg.rfind("--", 0) == 0 && eq != std::string::npos) {
      value = arg.substr(eq + 1);
      arg = arg.substr(0, eq);
    } else if (valued) {
      if (i + 1 >= args.size()) return UsageError(arg + " needs a value");
      value = args[++i];
    }
    if (arg == "--help" || arg == "-h") {
      std::fputs(kUsage, stdout);
      return 0;
    } else if (arg == "-o" || arg == "--output") {
      output = value;
    } else if (arg == "--width" || arg == "--height") {
      int pixels = 0;
      if (!absl::SimpleAtoi(value, &pixels)) {
        return UsageError(arg + " needs a number, got \"" + value + "\"");
      }
      (arg == "--width" ? options.width : options.height) = pixels;
    } else if (arg == "--x") {
      if (value == "update") {
        options.x_axis = XAxis::kUpdate;
      } else if (value == "env_steps") {
        options.x_axis = XAxis::kEnvSteps;
      } else {
        return UsageError("--x is update or env_steps, got \"" + value + "\"");
      }
    } else if (arg.size() > 1 && arg[0] == '-') {
      return UsageError("unknown option " + arg);
    } else if (input.empty()) {
      input = arg;
    } else {
      return UsageError("one RUN_DIR only (got " + input + " and " + arg + ")");
    }
  }
  if (input.empty()) return UsageError("no RUN_DIR");

  const absl::StatusOr<std::string> csv = luxrl::plot::FindMetricsCsv(input);
  if (!csv.ok()) return Fail(std::string(csv.status().message()));
  if (output.empty()) {
    const bool is_dir = std::filesystem::is_directory(input);
    const std::filesystem::path folder =
        is_dir ? std::filesystem::path(input)
               : std::filesystem::path(*csv).parent_path();
    output =
        (folder.empty() ? std::filesystem::path(".") : folder) / "curves.png";
  }
  const absl::StatusOr<luxrl::plot::MetricsTable> table =
      luxrl::plot::ReadMetricsCsv(*csv);
  if (!table.ok()) return Fail(std::string(table.status().message()));
  options.title = input;
  const absl::StatusOr<luxrl::plot::Canvas> canvas =
      luxrl::plot::RenderCurves(*table, options);
  if (!canvas.ok()) return Fail(std::string(canvas.status().message()));
  // Atomically (written aside, then renamed), so that a viewer reloading
  // the picture while `deploy/launch.sh status` redraws it never reads half.
  if (const absl::Status written =
          luxrl::util::PosixFileSystem()->WriteFileAtomic(output,
                                                          canvas->EncodePng());
      !written.ok()) {
    return Fail(std::string(written.message()));
  }
  std::string skipped;
  if (table->skipped_lines > 0) {
    skipped = absl::StrCat(", skipped ", table->skipped_lines,
                           " unparsable line(s), first ", table->first_skipped);
  }
  std::printf("luxrl_plot: wrote %s (%lld rows from %s%s)\n", output.c_str(),
              static_cast<long long>(table->rows), csv->c_str(),
              skipped.c_str());
  return 0;
}
