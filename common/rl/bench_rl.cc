// bench_rl [TRACES_DIR] [--envs E] [--steps N] [--threads T,...] [--reps R]
// [--part a|b|c|...] [--progress auto|bar|lines|off]
//
// (a) Featurize + masks per player-step: replays the miner conformance traces
// (default
//     $LUXRL_SHARED_DIR/conformance/lux/traces, else ../shared/...) and times
//     rl::WritePlanes + rl::ComputeMasks for both players on every main-phase
//     state (the default 17 planes).
// (b) Batched env: game-steps/s of BatchedEnv::Step (engine + features + masks
// + decode +
//     auto-reset) with random masked choices (drawn outside the timed region),
//     E envs, for each thread count. Prints a small table of both.
// (c) Placement, decode and encoding: rl::ChoosePlacement (both policies) on
//     20 generated maps; on the busiest main-phase state of the miner traces,
//     ComputeMasks (with and without the owned-lichen scan), DecodeActions with
//     random masked choices, and WritePlanes / EncodePlanes / DecodePlanes with
//     their sizes. Best of 10 batches (the machine is shared).
// Progress (traces, thread counts and (c)'s two parts done) goes to stderr
// between timed parts only (common/util/progress.h).
#include <algorithm>
#include <chrono>
#include <cstdarg>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/lux/action_json.h"
#include "common/lux/game.h"
#include "common/lux/mapgen.h"
#include "common/lux/obs_json.h"
#include "common/lux/trace.h"
#include "common/rl/actions.h"
#include "common/rl/batched_env.h"
#include "common/rl/features.h"
#include "common/rl/placement.h"
#include "common/rl/spec.h"
#include "common/util/progress.h"

namespace {

using Clock = std::chrono::steady_clock;
using luxrl::lux::Game;
using luxrl::lux::Phase;
namespace rl = luxrl::rl;

double Seconds(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

struct FeatureTiming {
  int64_t player_steps = 0;
  double planes_s = 0;
  double masks_s = 0;
  double both_s = 0;
  double units_per_state = 0;
};

// Replays one trace and calls `fn` on every main-phase state.
absl::Status ForEachMainState(const std::string& file, int map_size,
                              const std::function<void(const Game&)>& fn) {
  absl::StatusOr<luxrl::lux::Trace> trace = luxrl::lux::ReadTrace(file);
  if (!trace.ok()) return trace.status();
  if (trace->config.map_size != map_size) {
    return absl::InvalidArgumentError(file +
                                      ": map size differs from the spec");
  }
  absl::StatusOr<Game> game =
      luxrl::lux::GameFromObservation(trace->initial_obs, trace->config);
  if (!game.ok()) return game.status();
  for (const luxrl::lux::TraceStep& step : trace->steps) {
    if (game->done()) break;
    const Phase phase = game->phase();
    if (phase == Phase::kMain) fn(*game);
    absl::StatusOr<luxrl::lux::JointAction> actions =
        luxrl::lux::JointActionFromJson(step.actions, phase, trace->config);
    if (!actions.ok()) return actions.status();
    game->Step(*actions);
  }
  if (!game->done() && game->phase() == Phase::kMain) fn(*game);
  return absl::OkStatus();
}

// Times the feature and mask functions on every main-phase state of one trace,
// `reps` times per state (each rep is one full pass over both players).
absl::Status TimeTrace(const std::string& file, const rl::Spec& spec, int reps,
                       FeatureTiming& out) {
  std::vector<float> planes(spec.obs_floats());
  rl::ActionMasks masks;
  float sink = 0;
  int64_t states = 0;
  double units = 0;
  auto time_state = [&](const Game& g) {
    // Planes alone, masks alone, then both (the figure that counts).
    auto t0 = Clock::now();
    for (int r = 0; r < reps; ++r) {
      for (int p = 0; p < 2; ++p) rl::WritePlanes(spec, g, p, planes.data());
    }
    auto t1 = Clock::now();
    for (int r = 0; r < reps; ++r) {
      for (int p = 0; p < 2; ++p) rl::ComputeMasks(spec, g, p, masks);
    }
    auto t2 = Clock::now();
    for (int r = 0; r < reps; ++r) {
      for (int p = 0; p < 2; ++p) {
        rl::WritePlanes(spec, g, p, planes.data());
        rl::ComputeMasks(spec, g, p, masks);
      }
    }
    auto t3 = Clock::now();
    sink +=
        planes[static_cast<size_t>(states) % planes.size()] + masks.robot[0];
    out.planes_s += Seconds(t0, t1);
    out.masks_s += Seconds(t1, t2);
    out.both_s += Seconds(t2, t3);
    out.player_steps += 2 * reps;
    units += g.state().units[0].size() + g.state().units[1].size();
    ++states;
  };
  if (absl::Status s = ForEachMainState(file, spec.map_size(), time_state);
      !s.ok()) {
    return s;
  }
  out.units_per_state = states ? units / states : 0;
  if (sink == 12345.678f) std::printf(" ");
  return absl::OkStatus();
}

// xorshift64*: cheap, deterministic.
struct Rng {
  uint64_t s;
  uint32_t Next() {
    s ^= s >> 12;
    s ^= s << 25;
    s ^= s >> 27;
    return static_cast<uint32_t>((s * 0x2545F4914F6CDD1DULL) >> 32);
  }
};

int8_t PickAllowed(uint32_t mask, int offset, int size, Rng& rng) {
  int allowed[8];
  int n = 0;
  for (int i = 0; i < size; ++i) {
    if (mask >> (offset + i) & 1u) allowed[n++] = i;
  }
  return n == 0 ? 0 : static_cast<int8_t>(allowed[rng.Next() % n]);
}

void RandomChoices(const std::vector<uint32_t>& robot_mask,
                   const std::vector<uint8_t>& factory_mask, Rng& rng,
                   std::vector<rl::RobotChoice>& robot,
                   std::vector<int8_t>& factory) {
  robot.assign(robot_mask.size(), rl::RobotChoice{});
  factory.assign(factory_mask.size(), 0);
  for (size_t i = 0; i < robot_mask.size(); ++i) {
    if (const uint32_t m = robot_mask[i]) {
      rl::RobotChoice& c = robot[i];
      c.type = PickAllowed(m, rl::kRobotComponentOffset[0],
                           rl::kRobotComponentSize[0], rng);
      c.move_direction = PickAllowed(m, rl::kRobotComponentOffset[1],
                                     rl::kRobotComponentSize[1], rng);
      c.transfer_direction = PickAllowed(m, rl::kRobotComponentOffset[2],
                                         rl::kRobotComponentSize[2], rng);
      c.amount = PickAllowed(m, rl::kRobotComponentOffset[3],
                             rl::kRobotComponentSize[3], rng);
      c.resource = PickAllowed(m, rl::kRobotComponentOffset[4],
                               rl::kRobotComponentSize[4], rng);
    }
    if (const uint8_t m = factory_mask[i]) {
      factory[i] = PickAllowed(m, 0, rl::kFactoryActions, rng);
    }
  }
}

struct EnvTiming {
  int threads = 0;
  int64_t game_steps = 0;
  double step_s = 0;
  double reset_s = 0;
  int64_t finished = 0;
  double robots_per_game = 0;
};

absl::Status TimeBatchedEnv(int envs, int threads, int steps, EnvTiming& out) {
  rl::BatchedEnvConfig config;
  config.num_envs = envs;
  config.num_threads = threads;
  config.seed = 2024;
  absl::StatusOr<std::unique_ptr<rl::BatchedEnv>> env =
      rl::BatchedEnv::Create(config);
  if (!env.ok()) return env.status();
  rl::BatchedStep step;
  // The first Reset also touches the output buffers for the first time; time
  // the second.
  if (absl::Status s = (*env)->Reset({}, step); !s.ok()) return s;
  auto t0 = Clock::now();
  if (absl::Status s = (*env)->Reset({}, step); !s.ok()) return s;
  out.reset_s = Seconds(t0, Clock::now());
  Rng rng{0x9E3779B97F4A7C15ULL};
  std::vector<rl::RobotChoice> robot;
  std::vector<int8_t> factory;
  double robots = 0;
  for (int t = 0; t < steps; ++t) {
    RandomChoices(step.robot_mask, step.factory_mask, rng, robot, factory);
    auto a = Clock::now();
    if (absl::Status s = (*env)->Step(robot, factory, step); !s.ok()) return s;
    out.step_s += Seconds(a, Clock::now());
    out.finished += static_cast<int64_t>(step.finished.size());
    for (int e = 0; e < envs; ++e) {
      robots += (*env)->game(e).state().units[0].size() +
                (*env)->game(e).state().units[1].size();
    }
  }
  out.threads = threads;
  out.game_steps = static_cast<int64_t>(envs) * steps;
  out.robots_per_game = robots / std::max<int64_t>(out.game_steps, 1);
  return absl::OkStatus();
}

// Microseconds per call of `fn(i)`: the best of 10 batches of `calls` calls.
double BestMicros(int calls, const std::function<void(int)>& fn) {
  double best = 1e30;
  for (int batch = 0; batch < 10; ++batch) {
    const auto t0 = Clock::now();
    for (int i = 0; i < calls; ++i) fn(i);
    best = std::min(best, Seconds(t0, Clock::now()) * 1e6 / calls);
  }
  return best;
}

// (c), placement: ChoosePlacement on maps 200..219 right after the bid.
absl::Status TimePlacement() {
  const luxrl::lux::EnvConfig config;
  std::vector<Game> games;
  for (int64_t seed = 200; seed < 220; ++seed) {
    absl::StatusOr<Game> g = luxrl::lux::ResetGame(config, seed);
    if (!g.ok()) return g.status();
    g->Step({luxrl::lux::MakeBid(0, 0), luxrl::lux::MakeBid(0, 0)});
    games.push_back(*std::move(g));
  }
  for (rl::PlacementPolicy policy :
       {rl::PlacementPolicy::kPublished, rl::PlacementPolicy::kImproved}) {
    rl::PlacementConfig pc;
    pc.policy = policy;
    int64_t sink = 0;
    const double us = BestMicros(static_cast<int>(games.size()), [&](int i) {
      sink += rl::ChoosePlacement(games[i], 0, pc).placement.spawn_x;
    });
    std::printf(
        "    ChoosePlacement (%s): %.1f us per placement on %dx%d "
        "(target < 1000 us)%s\n",
        policy == rl::PlacementPolicy::kPublished ? "published" : "improved",
        us, config.map_size, config.map_size, sink == -1 ? " " : "");
  }
  return absl::OkStatus();
}

// A copy of `game` with every factory's water set to `water`.
absl::StatusOr<Game> WithFactoryWater(const Game& game, int water) {
  luxrl::lux::State s = game.state();
  for (auto& factories : s.factories) {
    for (luxrl::lux::Factory& f : factories) f.cargo.water = water;
  }
  return Game::FromState(std::move(s));
}

// (c), decode and encoding on the main-phase state with the most robots.
absl::Status TimeBusiestState(const std::vector<std::string>& files) {
  std::optional<Game> busiest;
  std::string busiest_file;
  auto robots = [](const Game& g) {
    return g.state().units[0].size() + g.state().units[1].size();
  };
  for (const std::string& file : files) {
    absl::Status s = ForEachMainState(file, 48, [&](const Game& g) {
      if (!busiest.has_value() || robots(g) > robots(*busiest)) {
        busiest = g;
        busiest_file = std::filesystem::path(file).filename().string();
      }
    });
    if (!s.ok()) return s;
  }
  if (!busiest.has_value()) {
    return absl::NotFoundError("no main-phase state in the miner traces");
  }
  const Game& game = *busiest;
  std::printf(
      "    busiest state: %s turn %d, %zu robots, %zu factories\n",
      busiest_file.c_str(), game.state().real_env_steps(), robots(game),
      game.state().factories[0].size() + game.state().factories[1].size());
  // Plenty of water skips the owned-lichen scan, 100 per factory runs it.
  absl::StatusOr<Game> topped = WithFactoryWater(game, 1000);
  if (!topped.ok()) return topped.status();
  absl::StatusOr<Game> low = WithFactoryWater(game, 100);
  if (!low.ok()) return low.status();
  const absl::StatusOr<rl::Spec> default_spec =
      rl::Spec::Create(48, rl::DefaultFeatureNames());
  if (!default_spec.ok()) return default_spec.status();
  const rl::Spec& spec = *default_spec;
  rl::ActionMasks masks;
  uint64_t sink = 0;
  const double masks_us = BestMicros(1000, [&](int i) {
    rl::ComputeMasks(spec, *topped, i & 1, masks);
    sink += masks.robot[i % masks.robot.size()];
  });
  const double scan_us = BestMicros(1000, [&](int i) {
    rl::ComputeMasks(spec, *low, i & 1, masks);
    sink += masks.factory[i % masks.factory.size()];
  });
  // Random masked choices for both players, drawn before the timing.
  Rng rng{0x9E3779B97F4A7C15ULL};
  std::vector<rl::RobotChoice> robot[2];
  std::vector<int8_t> factory[2];
  for (int p = 0; p < 2; ++p) {
    rl::ComputeMasks(spec, *topped, p, masks);
    RandomChoices(masks.robot, masks.factory, rng, robot[p], factory[p]);
  }
  const double decode_us = BestMicros(1000, [&](int i) {
    const int p = i & 1;
    sink +=
        rl::DecodeActions(spec, *topped, p, robot[p].data(), factory[p].data())
            .main.entries.size();
  });
  std::printf(
      "    ComputeMasks %.2f us, with the lichen scan %.2f us, "
      "DecodeActions %.2f us per player-step%s\n",
      masks_us, scan_us, decode_us, sink == 1 ? " " : "");
  for (const bool published : {false, true}) {
    const absl::StatusOr<rl::Spec> named =
        rl::Spec::Create(48, published ? rl::PublishedFeatureNames()
                                       : rl::DefaultFeatureNames());
    if (!named.ok()) return named.status();
    std::vector<float> out(named->obs_floats());
    const rl::EncodedPlanes enc = rl::EncodePlanes(*named, game, 0);
    bool decode_ok = true;
    const double write_us = BestMicros(
        100, [&](int i) { rl::WritePlanes(*named, game, i & 1, out.data()); });
    const double encode_us =
        BestMicros(100, [&](int i) { rl::EncodePlanes(*named, game, i & 1); });
    const double planes_decode_us = BestMicros(100, [&](int) {
      decode_ok &= rl::DecodePlanes(*named, enc, out.data()).ok();
    });
    if (!decode_ok) return absl::InternalError("DecodePlanes failed");
    std::printf(
        "    %d planes: float %zu B, encoded %zu B; WritePlanes %.1f "
        "us, EncodePlanes %.1f us, DecodePlanes %.1f us\n",
        named->num_planes(), named->obs_floats() * sizeof(float),
        enc.ByteSize(), write_us, encode_us, planes_decode_us);
  }
  return absl::OkStatus();
}

std::vector<int> ParseList(const std::string& s) {
  std::vector<int> out;
  size_t start = 0;
  while (start <= s.size()) {
    size_t end = s.find(',', start);
    if (end == std::string::npos) end = s.size();
    if (end > start)
      out.push_back(std::atoi(s.substr(start, end - start).c_str()));
    start = end + 1;
  }
  return out;
}

// std::printf after erasing the bar, so that a terminal shows both.
__attribute__((format(printf, 2, 3))) void Print(
    luxrl::util::Progress& progress, const char* format, ...) {
  progress.Clear();
  va_list args;
  va_start(args, format);
  std::vprintf(format, args);
  va_end(args);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  std::string traces_dir;
  int envs = 64;
  int steps = 300;
  int reps = 3;
  std::vector<int> thread_counts = {1, 2};
  std::string part = "abc";
  luxrl::util::ProgressMode progress_mode = luxrl::util::ProgressMode::kAuto;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    std::string error;
    if (luxrl::util::ConsumeProgressFlag(argc, argv, i, &progress_mode,
                                         &error)) {
      if (!error.empty()) {
        std::fprintf(stderr, "bench_rl: %s\n", error.c_str());
        return 2;
      }
    } else if (a == "--envs" && i + 1 < argc) {
      envs = std::atoi(argv[++i]);
    } else if (a == "--steps" && i + 1 < argc) {
      steps = std::atoi(argv[++i]);
    } else if (a == "--reps" && i + 1 < argc) {
      reps = std::max(1, std::atoi(argv[++i]));
    } else if (a == "--threads" && i + 1 < argc) {
      thread_counts = ParseList(argv[++i]);
    } else if (a == "--part" && i + 1 < argc) {
      part = argv[++i];
    } else if (a == "--help" || a == "-h") {
      std::printf(
          "usage: %s [TRACES_DIR] [--envs E] [--steps N] [--threads T,...] "
          "[--reps R] [--part a|b|c|abc] [--progress MODE]\n  %s\n",
          argv[0], luxrl::util::kProgressFlagHelp);
      return 0;
    } else {
      traces_dir = a;
    }
  }
  if (traces_dir.empty()) {
    const char* shared = std::getenv("LUXRL_SHARED_DIR");
    traces_dir =
        std::string(shared ? shared : "../shared") + "/conformance/lux/traces";
  }

  absl::StatusOr<rl::Spec> spec =
      rl::Spec::Create(48, rl::DefaultFeatureNames());
  if (!spec.ok()) {
    std::fprintf(stderr, "bench_rl: %s\n",
                 std::string(spec.status().message()).c_str());
    return 1;
  }

  // (a) Featurize + masks on the miner traces.
  std::vector<std::string> files;
  std::error_code ec;
  if ((part.find('a') != std::string::npos ||
       part.find('c') != std::string::npos) &&
      std::filesystem::is_directory(traces_dir, ec)) {
    for (const auto& e : std::filesystem::directory_iterator(traces_dir)) {
      const std::string name = e.path().filename().string();
      if (name.rfind("miner-", 0) == 0 && name.size() > 9 &&
          name.compare(name.size() - 9, 9, ".jsonl.gz") == 0) {
        files.push_back(e.path().string());
      }
    }
  }
  std::sort(files.begin(), files.end());
  const bool part_a = part.find('a') != std::string::npos;
  const bool part_b = part.find('b') != std::string::npos;
  const bool part_c = part.find('c') != std::string::npos;
  luxrl::util::Progress progress(
      "bench_rl",
      (part_a ? static_cast<int64_t>(files.size()) : 0) +
          (part_b ? static_cast<int64_t>(thread_counts.size()) : 0) +
          (part_c ? 2 : 0),
      "parts", progress_mode);
  if (part_a) {
    Print(progress,
          "(a) featurize + masks, %d planes, %dx%d, per player-step\n",
          spec->num_planes(), spec->map_size(), spec->map_size());
    if (files.empty()) {
      Print(progress, "    no miner traces in %s: skipped\n",
            traces_dir.c_str());
    } else {
      Print(progress, "    %-20s %8s %8s %10s %10s %12s\n", "trace", "states",
            "units", "planes us", "masks us", "planes+masks");
      FeatureTiming total;
      for (const std::string& file : files) {
        progress.SetItem(std::filesystem::path(file).filename().string());
        FeatureTiming t;
        if (absl::Status s = TimeTrace(file, *spec, reps, t); !s.ok()) {
          progress.Stop();
          std::fprintf(stderr, "bench_rl: %s\n",
                       std::string(s.message()).c_str());
          return 1;
        }
        const double n =
            static_cast<double>(std::max<int64_t>(t.player_steps, 1));
        progress.Add(1);
        Print(progress, "    %-20s %8lld %8.1f %10.2f %10.2f %12.2f\n",
              std::filesystem::path(file).filename().string().c_str(),
              static_cast<long long>(t.player_steps / (2 * reps)),
              t.units_per_state, t.planes_s * 1e6 / n, t.masks_s * 1e6 / n,
              t.both_s * 1e6 / n);
        total.player_steps += t.player_steps;
        total.planes_s += t.planes_s;
        total.masks_s += t.masks_s;
        total.both_s += t.both_s;
      }
      const double n =
          static_cast<double>(std::max<int64_t>(total.player_steps, 1));
      Print(progress,
            "    %-20s %8lld %8s %10.2f %10.2f %12.2f   (target <= 20 us)\n",
            "TOTAL", static_cast<long long>(total.player_steps / (2 * reps)),
            "", total.planes_s * 1e6 / n, total.masks_s * 1e6 / n,
            total.both_s * 1e6 / n);
    }
  }
  if (part_b) {
    // (b) Batched env.
    Print(progress,
          "\n(b) batched env, E=%d, %d steps, random masked choices\n", envs,
          steps);
    Print(progress, "    %-8s %12s %14s %14s %12s %10s %8s %14s\n", "threads",
          "game-steps", "game-steps/s", "per thread/s", "us/game-step",
          "finished", "robots", "Reset ms/env");
    for (int threads : thread_counts) {
      progress.SetItem(absl::StrCat("(b) ", threads, " threads"));
      EnvTiming t;
      if (absl::Status s = TimeBatchedEnv(envs, threads, steps, t); !s.ok()) {
        progress.Stop();
        std::fprintf(stderr, "bench_rl: %s\n",
                     std::string(s.message()).c_str());
        return 1;
      }
      const double rate = t.game_steps / t.step_s;
      progress.Add(1);
      Print(progress,
            "    %-8d %12lld %14.0f %14.0f %12.2f %10lld %8.1f %14.3f\n",
            threads, static_cast<long long>(t.game_steps), rate, rate / threads,
            t.step_s * 1e6 / t.game_steps, static_cast<long long>(t.finished),
            t.robots_per_game, t.reset_s * 1e3 * threads / envs);
    }
    Print(progress,
          "    (game-steps/s counts Step only: engine + decode + features + "
          "masks +\n"
          "     auto-resets; robots = mean living robots per game; Reset "
          "ms/env =\n"
          "     a second Reset()'s wall time x threads / E: map generation + "
          "bid +\n"
          "     placement + features + masks)\n"
          "    (target >= 20000 game-steps/s per core; the machine has %u "
          "hardware threads)\n",
          std::thread::hardware_concurrency());
  }

  // (c) Placement, decode and encoding.
  if (part_c) {
    // These print as they go: no bar while they run.
    Print(progress,
          "\n(c) placement, decode and encoding (best of 10 batches)\n");
    if (absl::Status s = TimePlacement(); !s.ok()) {
      progress.Stop();
      std::fprintf(stderr, "bench_rl: %s\n", std::string(s.message()).c_str());
      return 1;
    }
    progress.Add(1);
    progress.Clear();
    if (files.empty()) {
      Print(progress,
            "    no miner traces in %s: busiest-state figures skipped\n",
            traces_dir.c_str());
    } else if (absl::Status s = TimeBusiestState(files); !s.ok()) {
      progress.Stop();
      std::fprintf(stderr, "bench_rl: %s\n", std::string(s.message()).c_str());
      return 1;
    }
    progress.Add(1);
  }
  progress.Finish();
  return 0;
}
