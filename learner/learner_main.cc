// learner: the distributed PPO learner (learner/distributed_learner.h).
//
//   learner [--config FILE.textproto] [--set FIELD=VALUE]... [--resume]
//           [--print_config] [--rank R --world_size W [--local_rank L]
//           [--master_addr A] [--master_port P]]
//
// Data-parallel ranks (learner/distributed_learner.h) take their rendezvous
// from the flags, else torchrun's or Slurm's environment
// (common/config/rendezvous.h); one rank without either.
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

#include "absl/strings/numbers.h"
#include "common/config/rendezvous.h"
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
      "               [--resume] [--print_config] [--rank R --world_size W]\n"
      "  --config FILE   run config in protobuf text format (deploy/configs/)\n"
      "  --set F=V       override one config field, e.g. "
      "cluster.segment_endpoint=tcp://127.0.0.1:0\n"
      "  --resume        continue the run in logging.run_dir (same run id)\n"
      "  --print_config  print the resolved config and exit\n"
      "  --rank R --world_size W --local_rank L\n"
      "                  this process as rank R of W data-parallel ranks (else\n"
      "                  RANK/WORLD_SIZE/LOCAL_RANK or SLURM_PROCID/SLURM_NTASKS/\n"
      "                  SLURM_LOCALID from the environment)\n"
      "  --master_addr A --master_port P\n"
      "                  rank 0's rendezvous store (else MASTER_ADDR/MASTER_PORT,\n"
      "                  the first host of SLURM_JOB_NODELIST; port 0 on rank 0:\n"
      "                  any free port, written to <run_dir>/learner.rendezvous)\n",
      out);
}

}  // namespace

int main(int argc, char** argv) {
  luxrl::config::RunArgs args;
  luxrl::learner::DistributedLearnerOptions options;
  bool print_config = false;
  luxrl::config::RendezvousFlags rendezvous_flags;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    std::string error, value;
    const auto number_flag = [&](const char* name,
                                 std::optional<int>* out) -> bool {
      if (!luxrl::config::ConsumeFlag(argc, argv, i, name, &value, &error)) {
        return false;
      }
      int n = 0;
      if (error.empty() && !absl::SimpleAtoi(value, &n)) {
        error = std::string(name) + " needs an integer, got \"" +
                value + "\"";
      }
      *out = n;
      return true;
    };
    if (luxrl::config::ConsumeRunArg(argc, argv, i, args, &error) ||
        number_flag("--rank", &rendezvous_flags.rank) ||
        number_flag("--world_size", &rendezvous_flags.world_size) ||
        number_flag("--local_rank", &rendezvous_flags.local_rank) ||
        number_flag("--master_port", &rendezvous_flags.master_port)) {
      if (!error.empty()) {
        std::fprintf(stderr, "learner: %s\n", error.c_str());
        return 2;
      }
    } else if (luxrl::config::ConsumeFlag(argc, argv, i, "--master_addr", &value,
                                          &error)) {
      if (!error.empty()) {
        std::fprintf(stderr, "learner: %s\n", error.c_str());
        return 2;
      }
      rendezvous_flags.master_addr = value;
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
  absl::StatusOr<luxrl::config::Rendezvous> rendezvous =
      luxrl::config::ResolveRendezvousFromEnvironment(rendezvous_flags);
  if (!rendezvous.ok()) {
    std::fprintf(stderr, "learner: %s\n",
                 rendezvous.status().ToString().c_str());
    return 2;
  }
  options.config = *config;
  options.rendezvous = *rendezvous;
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
