// Throughput of PolicyNet (forward, forward + backward) and of the masked
// action distributions, on CPU and, when torch sees one, on CUDA.
//
//   bench_nn [--presets small,unet,paper] [--batches 8,64] [--iters N]
//            [--warmup N] [--dist_batches 64,256] [--size 48] [--planes 17]
//            [--devices cpu,cuda] [--threads N] [--retain_memory 0|1]
//            [--mkldnn 0|1] [--progress auto|bar|lines|off]
//
// Each row is the median over --iters timed iterations (default: 5 for
// small; for paper on CPU 2 at batch < 32, else 1; 20 on CUDA) after --warmup
// untimed ones. The default run takes under two minutes on 2 CPU cores.
// Progress (rows done) goes to stderr between rows (common/util/progress.h).
#include <algorithm>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <functional>
#include <string>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/nn/distributions.h"
#include "common/nn/model_shape.h"
#include "common/nn/policy_net.h"
#include "common/rl/spec.h"
#include "common/util/progress.h"
#include "proto/config.pb.h"
#include "torch/torch.h"

namespace luxrl::nn {
namespace {

struct Flags {
  std::vector<std::string> presets = {"small", "unet", "paper"};
  std::vector<int> batches = {8, 64};
  std::vector<int> dist_batches = {64, 256};
  std::vector<std::string> devices = {"cpu", "cuda"};
  int iters = 0;  // 0: per-preset default
  int warmup = 1;
  int size = 48;
  int planes = 17;
  int threads = 0;        // 0: torch's default
  int mkldnn = -1;        // -1: torch's default, 0: off, 1: on
  int retain_memory = 1;  // RetainFreedCpuMemory()
  util::ProgressMode progress = util::ProgressMode::kAuto;
  bool help = false;
};

constexpr char kUsage[] =
    "usage: bench_nn [--presets small,unet,paper] [--batches 8,64]\n"
    "                [--iters N] [--warmup N] [--dist_batches 64,256]\n"
    "                [--size 48] [--planes 17]\n"
    "                [--devices cpu,cuda] [--threads N] [--retain_memory 0|1]\n"
    "                [--mkldnn 0|1] [--progress MODE]\n";

bool ParseInts(const std::string& text, std::vector<int>& out) {
  out.clear();
  for (absl::string_view part : absl::StrSplit(text, ',', absl::SkipEmpty())) {
    int value = 0;
    if (!absl::SimpleAtoi(part, &value) || value < 0) return false;
    out.push_back(value);
  }
  return true;
}

bool ParseFlags(int argc, char** argv, Flags& flags) {
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    std::string error;
    if (arg == "--help" || arg == "-h") {
      flags.help = true;
      return true;
    }
    if (util::ConsumeProgressFlag(argc, argv, i, &flags.progress, &error)) {
      if (!error.empty()) {
        std::fprintf(stderr, "%s\n", error.c_str());
        return false;
      }
      continue;
    }
    const size_t eq = arg.find('=');
    std::string name = arg.substr(0, eq);
    std::string value;
    if (eq != std::string::npos) {
      value = arg.substr(eq + 1);
    } else if (i + 1 < argc) {
      value = argv[++i];
    } else {
      std::fprintf(stderr, "missing value for %s\n", name.c_str());
      return false;
    }
    std::vector<int> ints;
    bool ok = true;
    if (name == "--presets") {
      flags.presets = absl::StrSplit(value, ',', absl::SkipEmpty());
    } else if (name == "--devices") {
      flags.devices = absl::StrSplit(value, ',', absl::SkipEmpty());
    } else if (name == "--batches") {
      ok = ParseInts(value, flags.batches);
    } else if (name == "--dist_batches") {
      ok = ParseInts(value, flags.dist_batches);
    } else if (int* target = name == "--iters"           ? &flags.iters
                             : name == "--warmup"        ? &flags.warmup
                             : name == "--size"          ? &flags.size
                             : name == "--planes"        ? &flags.planes
                             : name == "--threads"       ? &flags.threads
                             : name == "--mkldnn"        ? &flags.mkldnn
                             : name == "--retain_memory" ? &flags.retain_memory
                                                         : nullptr;
               target != nullptr) {
      ok = ParseInts(value, ints) && ints.size() == 1;
      if (ok) *target = ints[0];
    } else {
      std::fprintf(stderr, "unknown flag %s\n", name.c_str());
      return false;
    }
    if (!ok) {
      std::fprintf(stderr, "bad value for %s: %s\n", name.c_str(),
                   value.c_str());
      return false;
    }
  }
  return true;
}

void Sync(const torch::Device& device) {
  if (device.is_cuda()) torch::cuda::synchronize();
}

// Median seconds per call of `fn` over `iters` timed calls, after `warmup`
// untimed ones (the median, since the CPU may be shared).
double TimeIt(const torch::Device& device, int warmup, int iters,
              const std::function<void()>& fn) {
  for (int i = 0; i < warmup; ++i) fn();
  Sync(device);
  std::vector<double> times;
  for (int i = 0; i < std::max(1, iters); ++i) {
    const auto start = std::chrono::steady_clock::now();
    fn();
    Sync(device);
    times.push_back(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count());
  }
  std::sort(times.begin(), times.end());
  const size_t n = times.size();
  return n % 2 == 1 ? times[n / 2] : 0.5 * (times[n / 2 - 1] + times[n / 2]);
}

// Also counts the row in `progress` (on stderr, drawn between rows only).
void PrintRow(util::Progress& progress, const char* device,
              const std::string& what, int64_t params, double gmac, int batch,
              const char* mode, double seconds) {
  const double macs_per_s = gmac * batch / seconds;  // GMAC/s
  progress.Clear();  // the row on a line of its own on a terminal
  std::printf("%-5s %-6s %9lld %7.3f %6d  %-8s %10.2f %11.1f %8.1f %4d\n",
              device, what.c_str(), static_cast<long long>(params), gmac, batch,
              mode, seconds * 1e3, batch / seconds,
              std::string(mode) == "fwd+bwd" ? 3 * macs_per_s : macs_per_s,
              torch::get_num_threads());
  std::fflush(stdout);
  progress.Add(1);
}

void BenchNets(const Flags& flags, const torch::Device& device,
               util::Progress& progress) {
  const char* dev = device.is_cuda() ? "cuda" : "cpu";
  for (const std::string& preset : flags.presets) {
    proto::ModelConfig config;
    config.set_preset(preset);
    absl::StatusOr<ModelShape> shape =
        ResolveModelShape(config, flags.planes, flags.size, flags.size);
    if (!shape.ok()) {
      std::fprintf(stderr, "%s\n", shape.status().ToString().c_str());
      continue;
    }
    torch::manual_seed(0);
    PolicyNet net(*shape);
    net->to(device);
    const int64_t params = ParameterCount(*shape);
    const double gmac = MacsPerForward(*shape) * 1e-9;
    // The paper net is ~45x the small one: fewer iterations on CPU.
    const bool heavy = !device.is_cuda() && gmac > 1.0;
    for (int batch : flags.batches) {
      int iters = flags.iters;
      if (iters == 0) {
        iters = device.is_cuda() ? 20 : !heavy ? 5 : batch >= 32 ? 1 : 2;
      }
      progress.SetItem(absl::StrCat(dev, " ", preset, " batch ", batch));
      const torch::Tensor obs =
          torch::randn({batch, flags.planes, flags.size, flags.size},
                       torch::TensorOptions().device(device));
      auto train_step = [&] {
        net->zero_grad();
        PolicyOutput out = net->forward(obs);
        (out.robot_logits.mean() + out.factory_logits.mean() + out.value.mean())
            .backward();
      };
      // Warm up with the larger memory footprint first: the allocator then
      // serves the forward rows from memory it already holds.
      for (int i = 0; i < flags.warmup; ++i) train_step();
      // The training-step warm-up ran the forward too; a separate forward
      // warm-up only where it is cheap.
      const double fwd = TimeIt(device, heavy ? 0 : flags.warmup, iters, [&] {
        torch::NoGradGuard no_grad;
        PolicyOutput out = net->forward(obs);
      });
      PrintRow(progress, dev, preset, params, gmac, batch, "fwd", fwd);
      const double fwd_bwd = TimeIt(device, flags.warmup, iters, [&] {
        net->zero_grad();
        PolicyOutput out = net->forward(obs);
        (out.robot_logits.mean() + out.factory_logits.mean() + out.value.mean())
            .backward();
      });
      PrintRow(progress, dev, preset, params, gmac, batch, "fwd+bwd", fwd_bwd);
    }
  }
}

void BenchDistributions(const Flags& flags, const torch::Device& device,
                        util::Progress& progress) {
  const char* dev = device.is_cuda() ? "cuda" : "cpu";
  const int64_t cells = int64_t{flags.size} * flags.size;
  const int iters = flags.iters > 0 ? flags.iters : device.is_cuda() ? 20 : 3;
  for (int batch : flags.dist_batches) {
    progress.SetItem(absl::StrCat(dev, " distributions batch ", batch));
    torch::manual_seed(0);
    const auto opts = torch::TensorOptions().device(device);
    const torch::Tensor robot_logits =
        torch::randn({batch, rl::kRobotLogits, flags.size, flags.size}, opts);
    const torch::Tensor factory_logits =
        torch::randn({batch, rl::kFactoryLogits, flags.size, flags.size}, opts);
    torch::Tensor robot_mask =
        torch::randint(0, int64_t{1} << rl::kRobotLogits, {batch, cells},
                       opts.dtype(torch::kLong));
    robot_mask.masked_fill_(torch::rand({batch, cells}, opts) < 0.9, 0);
    torch::Tensor factory_mask =
        torch::randint(0, 16, {batch, cells}, opts.dtype(torch::kLong));
    factory_mask.masked_fill_(torch::rand({batch, cells}, opts) < 0.99, 0);
    const SampledActions actions = SampleActions(
        robot_logits, factory_logits, robot_mask, factory_mask, false);

    const double sample = TimeIt(device, flags.warmup, iters, [&] {
      SampledActions a = SampleActions(robot_logits, factory_logits, robot_mask,
                                       factory_mask, false);
    });
    PrintRow(progress, dev, "sample", 0, 0, batch, "fwd", sample);
    const torch::Tensor robot = robot_logits.clone().requires_grad_(true);
    const torch::Tensor factory = factory_logits.clone().requires_grad_(true);
    const double evaluate = TimeIt(device, flags.warmup, iters, [&] {
      ActionEvaluation e =
          EvaluateActions(robot, factory, robot_mask, factory_mask, actions);
      (e.log_prob.sum() + e.entropy.sum()).backward();
    });
    PrintRow(progress, dev, "eval", 0, 0, batch, "fwd+bwd", evaluate);
  }
}

int Main(int argc, char** argv) {
  const auto start = std::chrono::steady_clock::now();
  Flags flags;
  if (!ParseFlags(argc, argv, flags)) return 2;
  if (flags.help) {
    std::printf("%s  %s\n", kUsage, util::kProgressFlagHelp);
    return 0;
  }
  const bool retained = flags.retain_memory != 0 && RetainFreedCpuMemory();
  if (flags.threads > 0) torch::set_num_threads(flags.threads);
  if (flags.mkldnn >= 0) at::globalContext().setUserEnabledMkldnn(flags.mkldnn);
  std::printf(
      "bench_nn: %dx%d maps, %d planes, warmup %d, torch threads %d, "
      "malloc retains freed memory: %s\n",
      flags.size, flags.size, flags.planes, flags.warmup,
      torch::get_num_threads(), retained ? "yes" : "no");
  std::printf("%-5s %-6s %9s %7s %6s  %-8s %10s %11s %8s %4s\n", "dev", "what",
              "params", "GMAC/s.", "batch", "mode", "ms/batch", "samples/s",
              "GMAC/s", "thr");
  // Two rows (fwd, fwd+bwd or sample, eval) per batch.
  int64_t rows = 0;
  for (const std::string& name : flags.devices) {
    if (name == "cpu" || (name == "cuda" && torch::cuda::is_available())) {
      rows +=
          2 * static_cast<int64_t>(flags.presets.size() * flags.batches.size() +
                                   flags.dist_batches.size());
    }
  }
  util::Progress progress("bench_nn", rows, "rows", flags.progress);
  for (const std::string& name : flags.devices) {
    if (name == "cuda" && !torch::cuda::is_available()) {
      std::printf("cuda: CUDA is not available\n");
      continue;
    }
    if (name != "cpu" && name != "cuda") {
      progress.Stop();
      std::fprintf(stderr, "unknown device %s\n", name.c_str());
      return 2;
    }
    const torch::Device device(name == "cuda" ? torch::kCUDA : torch::kCPU);
    BenchNets(flags, device, progress);
    BenchDistributions(flags, device, progress);
  }
  progress.Finish();
  std::printf(
      "GMAC/s. = GMAC per sample (forward); GMAC/s counts fwd+bwd as 3x "
      "forward; sample/eval: masked distributions at 10%% robot, 1%% factory "
      "cells; bench time %.0f s\n",
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count());
  return 0;
}

}  // namespace
}  // namespace luxrl::nn

int main(int argc, char** argv) { return luxrl::nn::Main(argc, argv); }
