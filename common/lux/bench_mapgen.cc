// bench_mapgen [--seeds N] [--first S] [--progress auto|bar|lines|off]:
// generates the maps of N consecutive seeds (default 2000 from 0)
// single-threaded and prints resets/s and ms per map, per map type and in
// total. The seed-independent noise fields are computed once per process;
// their one-off cost is printed separately ("first map"). Progress goes to
// stderr (common/util/progress.h), outside the timed calls.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <string>

#include "common/lux/mapgen.h"
#include "common/util/progress.h"

int main(int argc, char** argv) {
  using luxrl::lux::MapType;
  int64_t seeds = 2000;
  int64_t first = 0;
  luxrl::util::ProgressMode progress_mode = luxrl::util::ProgressMode::kAuto;
  std::string error;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (luxrl::util::ConsumeProgressFlag(argc, argv, i, &progress_mode,
                                         &error) &&
        error.empty()) {
      continue;
    }
    if (a == "--seeds" && i + 1 < argc) {
      seeds = std::atoll(argv[++i]);
    } else if (a == "--first" && i + 1 < argc) {
      first = std::atoll(argv[++i]);
    } else {
      if (!error.empty()) {
        std::fprintf(stderr, "bench_mapgen: %s\n", error.c_str());
      }
      std::printf("usage: %s [--seeds N] [--first S] [--progress MODE]\n  %s\n",
                  argv[0], luxrl::util::kProgressFlagHelp);
      return a == "--help" || a == "-h" ? 0 : 2;
    }
  }
  if (seeds <= 0) return 2;
  using Clock = std::chrono::steady_clock;
  const luxrl::lux::EnvConfig config;
  const auto c0 = Clock::now();
  auto warm = luxrl::lux::GenerateMap(config, first);
  const double first_ms =
      std::chrono::duration<double, std::milli>(Clock::now() - c0).count();
  if (!warm.ok()) {
    std::fprintf(stderr, "bench_mapgen: %s\n",
                 std::string(warm.status().message()).c_str());
    return 1;
  }
  double seconds[2] = {0, 0};
  int64_t count[2] = {0, 0};
  int64_t checksum = 0;
  luxrl::util::Progress progress("bench_mapgen", seeds, "maps", progress_mode);
  for (int64_t s = first; s < first + seeds; progress.Add(1), ++s) {
    const auto t0 = Clock::now();
    auto m = luxrl::lux::GenerateMap(config, s);
    const double dt = std::chrono::duration<double>(Clock::now() - t0).count();
    if (!m.ok()) continue;  // the rare seed whose board seed is 0
    const int type = static_cast<int>(m->map_type);
    seconds[type] += dt;
    count[type] += 1;
    checksum += m->board.rubble[0];
  }
  progress.Finish();
  std::printf("first map (noise fields computed once): %.2f ms\n", first_ms);
  std::printf("%-10s %8s %12s %10s\n", "type", "maps", "resets/s", "ms/map");
  for (int t = 0; t < 2; ++t) {
    if (count[t] == 0) continue;
    std::printf("%-10s %8lld %12.0f %10.4f\n", t == 0 ? "Cave" : "Mountain",
                static_cast<long long>(count[t]), count[t] / seconds[t],
                1e3 * seconds[t] / count[t]);
  }
  const double total = seconds[0] + seconds[1];
  const int64_t n = count[0] + count[1];
  std::printf("%-10s %8lld %12.0f %10.4f%s\n", "TOTAL",
              static_cast<long long>(n), n / total, 1e3 * total / n,
              checksum == -1 ? " " : "");
  return 0;
}
