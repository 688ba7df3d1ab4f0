// bench_engine [TRACES_DIR_OR_FILES...] [--min-seconds S] [--filter SUBSTR]
//              [--progress auto|bar|lines|off]
//
// Replays the recorded actions of conformance traces through the C++ engine,
// single-threaded, with action-space validation on (as in competition). Actions
// are parsed into typed actions before timing; only main-phase steps are timed
// (the bid and placement steps are replayed untimed to reach turn 0). Prints
// main-phase steps/s and ns per step per trace and in total, and the speed-up
// over the Python engine when reference_speed.txt sits beside the traces.
// Progress goes to stderr (common/util/progress.h), between timed loops only.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <sstream>
#include <string>
#include <vector>

#include "common/lux/action_json.h"
#include "common/lux/game.h"
#include "common/lux/obs_json.h"
#include "common/lux/trace.h"
#include "common/util/progress.h"

namespace {

using luxrl::lux::Game;
using luxrl::lux::JointAction;
using luxrl::lux::Phase;

struct Prepared {
  std::string name;
  int factories_per_team = 0;
  Game start_of_main;  // the game at main turn 0
  std::vector<JointAction> main_actions;
  double units_per_turn = 0;
};

// Reference ms per main-phase step by trace file name, from
// reference_speed.txt.
std::map<std::string, double> ReadReference(const std::filesystem::path& file) {
  std::map<std::string, double> out;
  std::ifstream in(file);
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    std::vector<std::string> cols;
    std::string c;
    while (ss >> c) cols.push_back(c);
    if (cols.size() >= 10 && cols[0].find(".jsonl.gz") != std::string::npos) {
      out[cols[0]] = std::atof(cols[9].c_str());  // ms/main-step
    }
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::string> inputs;
  double min_seconds = 0.3;
  std::string filter;
  luxrl::util::ProgressMode progress_mode = luxrl::util::ProgressMode::kAuto;
  std::string error;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (luxrl::util::ConsumeProgressFlag(argc, argv, i, &progress_mode,
                                         &error)) {
      if (!error.empty()) {
        std::fprintf(stderr, "bench_engine: %s\n", error.c_str());
        return 2;
      }
    } else if (a == "--min-seconds" && i + 1 < argc) {
      min_seconds = std::atof(argv[++i]);
    } else if (a == "--filter" && i + 1 < argc) {
      filter = argv[++i];
    } else if (a == "--help" || a == "-h") {
      std::printf(
          "usage: %s [DIR|FILE...] [--min-seconds S] [--filter SUBSTR] "
          "[--progress MODE]\n  %s\n",
          argv[0], luxrl::util::kProgressFlagHelp);
      return 0;
    } else {
      inputs.push_back(a);
    }
  }
  if (inputs.empty()) {
    const char* shared = std::getenv("LUXRL_SHARED_DIR");
    inputs.push_back(std::string(shared ? shared : "../shared") +
                     "/conformance/lux/traces");
  }
  std::vector<std::string> files;
  std::map<std::string, double> reference;
  for (const std::string& in : inputs) {
    std::error_code ec;
    if (std::filesystem::is_directory(in, ec)) {
      for (const auto& e : std::filesystem::directory_iterator(in)) {
        if (e.path().string().size() > 9 &&
            e.path().string().rfind(".jsonl.gz") ==
                e.path().string().size() - 9) {
          files.push_back(e.path().string());
        }
      }
      const auto ref =
          std::filesystem::path(in).parent_path() / "reference_speed.txt";
      if (std::filesystem::exists(ref)) reference = ReadReference(ref);
    } else {
      files.push_back(in);
    }
  }
  std::sort(files.begin(), files.end());
  if (files.empty()) {
    std::fprintf(stderr,
                 "bench_engine: no trace files found in the given paths\n");
    return 2;
  }

  auto reading = std::make_unique<luxrl::util::Progress>(
      "bench_engine reading", static_cast<int64_t>(files.size()), "traces",
      progress_mode);
  std::vector<Prepared> prepared;
  // Every file counts, skipped ones too ("continue" runs the increment).
  for (size_t f = 0; f < files.size(); ++f, reading->Add(1)) {
    const std::string& file = files[f];
    const std::string name = std::filesystem::path(file).filename().string();
    if (!filter.empty() && name.find(filter) == std::string::npos) continue;
    reading->SetItem(name);
    absl::StatusOr<luxrl::lux::Trace> trace = luxrl::lux::ReadTrace(file);
    if (!trace.ok()) {
      reading->Stop();
      std::fprintf(stderr, "bench_engine: %s\n",
                   std::string(trace.status().message()).c_str());
      return 1;
    }
    absl::StatusOr<Game> game =
        luxrl::lux::GameFromObservation(trace->initial_obs, trace->config);
    if (!game.ok()) {
      reading->Stop();
      std::fprintf(stderr, "bench_engine: %s: %s\n", file.c_str(),
                   std::string(game.status().message()).c_str());
      return 1;
    }
    Prepared p{name, game->state().board.factories_per_team, *game, {}, 0};
    size_t k = 0;
    // Untimed: bid and placement.
    for (; k < trace->steps.size() && game->phase() != Phase::kMain &&
           !game->done();
         ++k) {
      auto actions = luxrl::lux::JointActionFromJson(
          trace->steps[k].actions, game->phase(), trace->config);
      if (!actions.ok()) return 1;
      game->Step(*actions);
    }
    if (game->done() || game->phase() != Phase::kMain)
      continue;  // no main phase recorded
    p.start_of_main = *game;
    double units = 0;
    for (; k < trace->steps.size(); ++k) {
      auto actions = luxrl::lux::JointActionFromJson(
          trace->steps[k].actions, Phase::kMain, trace->config);
      if (!actions.ok()) return 1;
      p.main_actions.push_back(*std::move(actions));
    }
    // Units per turn, measured on an untimed replay.
    Game g = p.start_of_main;
    for (const JointAction& a : p.main_actions) {
      g.Step(a);
      units += g.state().units[0].size() + g.state().units[1].size();
    }
    p.units_per_turn =
        p.main_actions.empty() ? 0 : units / p.main_actions.size();
    prepared.push_back(std::move(p));
  }
  reading.reset();  // its summary before the table

  std::printf("%-24s %2s %6s %9s %12s %9s %10s\n", "trace", "N", "main",
              "units/t", "steps/s", "ns/step", "vs python");
  double total_seconds = 0;
  int64_t total_steps = 0;
  std::map<std::string, std::pair<double, int64_t>> by_family;
  std::fflush(stdout);  // the header before the bar
  luxrl::util::Progress timing("bench_engine timing",
                               static_cast<int64_t>(prepared.size()), "traces",
                               progress_mode);
  for (const Prepared& p : prepared) {
    timing.SetItem(p.name);
    using Clock = std::chrono::steady_clock;
    std::vector<double> per_rep;
    double spent = 0;
    int64_t checksum = 0;
    while (spent < min_seconds || per_rep.size() < 3) {
      Game g = p.start_of_main;
      const auto t0 = Clock::now();
      for (const JointAction& a : p.main_actions)
        checksum += g.Step(a).rewards[0];
      const double s = std::chrono::duration<double>(Clock::now() - t0).count();
      per_rep.push_back(s);
      spent += s;
    }
    std::sort(per_rep.begin(), per_rep.end());
    const double median = per_rep[per_rep.size() / 2];
    const int64_t steps = static_cast<int64_t>(p.main_actions.size());
    total_seconds += median;
    total_steps += steps;
    const std::string family = p.name.substr(0, p.name.find('-'));
    by_family[family].first += median;
    by_family[family].second += steps;
    const double ns = median * 1e9 / std::max<int64_t>(steps, 1);
    char vs[32] = "";
    auto ref = reference.find(p.name);
    if (ref != reference.end() && ref->second > 0) {
      std::snprintf(vs, sizeof(vs), "x%.0f", ref->second * 1e6 / ns);
    }
    timing.Clear();  // the row on a line of its own on a terminal
    std::printf("%-24s %2d %6lld %9.1f %12.0f %9.0f %10s%s\n", p.name.c_str(),
                p.factories_per_team, static_cast<long long>(steps),
                p.units_per_turn, steps / median, ns, vs,
                checksum == 42 ? " " : "");
    std::fflush(stdout);
    timing.Add(1);
  }
  timing.Finish();
  std::printf("\n%-10s %10s %12s %9s\n", "family", "main", "steps/s",
              "ns/step");
  for (const auto& [family, v] : by_family) {
    std::printf("%-10s %10lld %12.0f %9.0f\n", family.c_str(),
                static_cast<long long>(v.second), v.second / v.first,
                v.first * 1e9 / v.second);
  }
  std::printf("%-10s %10lld %12.0f %9.0f\n", "TOTAL",
              static_cast<long long>(total_steps), total_steps / total_seconds,
              total_seconds * 1e9 / total_steps);
  return 0;
}
