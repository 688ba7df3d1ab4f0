// actor: plays games and streams trajectory segments to the learner
// (actor/actor.h).
//
//   actor [--config FILE.textproto] [--set FIELD=VALUE]... [--actor_id N]
//         [--max_steps N]
//
// The learner's endpoints come from the config (cluster.*; deploy/launch.sh
// passes the bound ones from the learner's run folder), the league's from
// league.endpoint. SIGINT/SIGTERM stop it after the current step (open
// segments flushed and sent, results reported), exit 0. Exit codes: 0 done
// or stopped, 1 runtime error, 2 bad arguments or config.
#include <atomic>
#include <csignal>
#include <cstdio>
#include <iostream>
#include <string>

#include "absl/strings/numbers.h"
#include "actor/actor.h"
#include "common/config/run_args.h"
#include "common/config/run_config.h"
#include "common/nn/policy_net.h"

namespace {

std::atomic<luxrl::actor::Actor*> g_actor{nullptr};
// Set by a signal that came before there was anything to stop.
volatile std::sig_atomic_t g_stop_requested = 0;

void HandleSignal(int) {
  g_stop_requested = 1;
  if (luxrl::actor::Actor* p = g_actor.load()) p->Stop();
}

void Usage(std::FILE* out) {
  std::fputs(
      "Usage: actor [--config FILE.textproto] [--set FIELD=VALUE]...\n"
      "             [--actor_id N] [--max_steps N]\n"
      "  --config FILE   run config in protobuf text format (deploy/configs/)\n"
      "  --set F=V       override one config field, e.g. "
      "cluster.segment_endpoint=tcp://127.0.0.1:43117\n"
      "  --actor_id N    this actor's id in the run (seeds, segment ids); "
      "default 0\n"
      "  --max_steps N   stop after N env steps (0 = until a signal)\n",
      out);
}

}  // namespace

int main(int argc, char** argv) {
  luxrl::config::RunArgs args;
  luxrl::actor::ActorOptions options;
  int64_t max_steps = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    std::string error, value;
    if (luxrl::config::ConsumeRunArg(argc, argv, i, args, &error)) {
    } else if (luxrl::config::ConsumeFlag(argc, argv, i, "--actor_id", &value,
                                          &error)) {
      if (error.empty() && !absl::SimpleAtoi(value, &options.actor_id)) {
        error = "--actor_id needs a non-negative integer, got \"" + value + "\"";
      }
    } else if (luxrl::config::ConsumeFlag(argc, argv, i, "--max_steps", &value,
                                          &error)) {
      if (error.empty() && (!absl::SimpleAtoi(value, &max_steps) || max_steps < 0)) {
        error = "--max_steps needs a non-negative integer, got \"" + value + "\"";
      }
    } else if (arg == "-h" || arg == "--help") {
      Usage(stdout);
      return 0;
    } else {
      error = "unknown argument \"" + arg + "\"";
    }
    if (!error.empty()) {
      std::fprintf(stderr, "actor: %s\n", error.c_str());
      Usage(stderr);
      return 2;
    }
  }
  absl::StatusOr<luxrl::proto::RunConfig> config =
      luxrl::config::LoadRunConfig(args.config_path, args.overrides);
  if (!config.ok()) {
    std::fprintf(stderr, "actor: %s\n", config.status().ToString().c_str());
    return 2;
  }
  options.config = *config;
  options.console = &std::cout;
  luxrl::nn::RetainFreedCpuMemory();
  std::signal(SIGINT, HandleSignal);
  std::signal(SIGTERM, HandleSignal);
  absl::StatusOr<std::unique_ptr<luxrl::actor::Actor>> actor =
      luxrl::actor::Actor::Create(options);
  if (!actor.ok()) {
    std::fprintf(stderr, "actor: %s\n", actor.status().ToString().c_str());
    return absl::IsInvalidArgument(actor.status()) ? 2 : 1;
  }
  g_actor = actor->get();
  if (g_stop_requested) (*actor)->Stop();  // a signal during start-up
  const absl::Status status = (*actor)->Run(max_steps);
  g_actor = nullptr;
  if (!status.ok()) {
    std::fprintf(stderr, "actor: %s\n", status.ToString().c_str());
    return 1;
  }
  return 0;
}
