// learner: the distributed PPO learner (learner/distributed_learner.h).
//
//   learner [--config FILE.textproto] [--set FIELD=VALUE]... [--resume]
//           [--print_config]
//
// Binds cluster.segment_endpoint, cluster.parameter_endpoint and
// cluster.parameter_request_endpoint (port 0 = any free port; the bound ones
// go to <logging.run_dir>/learner.endpoints), registers snapshots with the
// league server at league.endpoint, and prints one progress line per update.
// SIGINT/SIGTERM stop it after the update in progress (or while it waits for
// segments) with a checkpoint; --resume continues the run (same run id).
// Exit codes: 0 done or stopped, 1 runtime error, 2 bad arguments or config.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <string>

#include "common/config/run_args.h"
#include "common/config/run_config.h"
#include "common/config/text_config.h"
#include "common/nn/policy_net.h"
#include "learner/distributed_learner.h"

namespace {

std::atomic<luxrl::learner::DistributedLearner*> g_learner{nullptr};
// Set by a signal that came before there was anything to stop.
volatile std::sig_atomic_t g_stop_requested = 0;

void HandleSignal(int) {
  g_stop_requested = 1;
  if (luxrl::learner::DistributedLearner* p = g_learner.load()) p->Stop();
}

void Usage(std::FILE* out) {
  std::fputs(
      "Usage: learner [--config FILE.textproto] [--set FIELD=VALUE]...\n"
      "               [--resume] [--print_config]\n"
      "  --config FILE   run config in protobuf text format (deploy/configs/)\n"
      "  --set F=V       override one config field, e.g. "
      "cluster.segment_endpoint=tcp://127.0.0.1:0\n"
      "  --resume        continue the run in logging.run_dir (same run id)\n"
      "  --print_config  print the resolved config and exit\n",
      out);
}

}  // namespace

int main(int argc, char** argv) {
  luxrl::config::RunArgs args;
  luxrl::learner::DistributedLearnerOptions options;
  bool print_config = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    std::string error;
    if (luxrl::config::ConsumeRunArg(argc, argv, i, args, &error)) {
      if (!error.empty()) {
        std::fprintf(stderr, "learner: %s\n", error.c_str());
        return 2;
      }
    } else if (arg == "--resume") {
      options.resume = true;
    } else if (arg == "--print_config") {
      print_config = true;
    } else if (arg == "-h" || arg == "--help") {
      Usage(stdout);
      return 0;
    } else {
      std::fprintf(stderr, "learner: unknown argument \"%s\"\n", arg.c_str());
      Usage(stderr);
      return 2;
    }
  }
  absl::StatusOr<luxrl::proto::RunConfig> config =
      luxrl::config::LoadRunConfig(args.config_path, args.overrides);
  if (!config.ok()) {
    std::fprintf(stderr, "learner: %s\n", config.status().ToString().c_str());
    return 2;
  }
  if (print_config) {
    std::cout << luxrl::config::ToTextConfig(*config);
    return 0;
  }
  options.config = *config;
  options.console = &std::cout;
  luxrl::nn::RetainFreedCpuMemory();
  // Installed before the sockets exist: a stop request during start-up is
  // then honoured at the first wait.
  std::signal(SIGINT, HandleSignal);
  std::signal(SIGTERM, HandleSignal);
  absl::StatusOr<std::unique_ptr<luxrl::learner::DistributedLearner>> learner =
      luxrl::learner::DistributedLearner::Create(options);
  if (!learner.ok()) {
    std::fprintf(stderr, "learner: %s\n", learner.status().ToString().c_str());
    return absl::IsInvalidArgument(learner.status()) ? 2 : 1;
  }
  g_learner = learner->get();
  if (g_stop_requested) (*learner)->Stop();  // a signal during start-up
  const absl::Status status = (*learner)->Run();
  g_learner = nullptr;
  if (!status.ok()) {
    std::fprintf(stderr, "learner: %s\n", status.ToString().c_str());
    return 1;
  }
  const luxrl::learner::TrainerState& state = (*learner)->state();
  std::printf("learner: done: %lld updates, %lld env steps, %lld episodes\n",
              static_cast<long long>(state.update),
              static_cast<long long>(state.env_steps),
              static_cast<long long>(state.episodes));
  return 0;
}
