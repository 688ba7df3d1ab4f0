// lux_agent: one player of one Lux AI S2 game over the kits' stdin/stdout
// protocol (docs/kit-protocol-and-replays.md), as the official runner
// `luxai-s2` and Kaggle (through the packaged main.py) start agents.
//
//   lux_agent --agent NAME [--seed N]
//   lux_agent --model CHECKPOINT [--config run.textproto] [--deterministic]
//             [--seed N] [--safety_seconds S]
//
// NAME is a scripted agent (common/agents/scripted_agent.h); CHECKPOINT a
// checkpoint folder or its model.pt (the run config is found beside it, or
// given with --config), or ensemble:CKPT,CKPT,... to play the checkpoints'
// averaged logits (one model; the config is the first one's), as lux_match
// does. One JSON line in per engine step, one JSON line out,
// flushed; logs go to stderr only, in short lines (the runner's stderr
// reader dies on a line over 128 KiB). When the agent's recent turns would
// not fit into the time left (3 s + the overage pool - S), a turn is
// answered with {} (every queue goes on) instead of timing out.
// Exit codes: 0 at the end of input, 2 bad arguments or agent.
#include <cstdio>
#include <iostream>
#include <memory>
#include <string>

#include "absl/strings/str_cat.h"
#include "common/agents/kit_protocol.h"
#include "common/agents/policy_agent.h"
#include "common/agents/scripted_agent.h"
#include "common/config/run_args.h"
#include "torch/torch.h"

namespace luxrl::agents {
namespace {

struct Flags {
  std::string agent, model, config;
  uint64_t seed = 0;
  bool deterministic = false;
  double safety_seconds = 0.5;
  int torch_threads = 1;
};

bool Parse(int argc, char** argv, Flags& f, std::string* error) {
  for (int i = 1; i < argc; ++i) {
    const auto text = [&](const char* name, std::string* out) {
      return config::ConsumeFlag(argc, argv, i, name, out, error);
    };
    int64_t n = 0;
    if (std::string(argv[i]) == "--deterministic") {
      f.deterministic = true;
    } else if (text("--agent", &f.agent) || text("--model", &f.model) ||
               text("--config", &f.config) ||
               config::ConsumeDoubleFlag(argc, argv, i, "--safety_seconds", 0,
                                         60, &f.safety_seconds, error)) {
    } else if (config::ConsumeIntFlag(argc, argv, i, "--seed", 0,
                                      int64_t{1} << 62, &n, error)) {
      f.seed = static_cast<uint64_t>(n);
    } else if (config::ConsumeIntFlag(argc, argv, i, "--torch_threads", 1, 256,
                                      &n, error)) {
      f.torch_threads = static_cast<int>(n);
    } else {
      *error = std::string("unknown argument ") + argv[i];
    }
    if (!error->empty()) return false;
  }
  if (f.agent.empty() == f.model.empty()) {
    *error = "give one of --agent NAME and --model CHECKPOINT";
    return false;
  }
  return true;
}

absl::StatusOr<std::unique_ptr<Agent>> MakeAgent(const Flags& flags) {
  if (!flags.agent.empty()) return MakeScriptedAgent(flags.agent, flags.seed);
  PolicyAgentOptions o;
  absl::Status resolved = ResolvePolicySpec(flags.model, flags.config, &o);
  if (!resolved.ok()) return resolved;
  o.deterministic = flags.deterministic;
  o.seed = flags.seed;
  return MakePolicyAgent(o);
}

int Main(int argc, char** argv) {
  Flags flags;
  std::string error;
  if (!Parse(argc, argv, flags, &error)) {
    std::fprintf(stderr,
                 "lux_agent: %s\nusage: lux_agent --agent NAME [--seed N] | "
                 "--model CHECKPOINT [--config FILE] [--deterministic] "
                 "[--seed N] [--safety_seconds S] [--torch_threads T]\n",
                 error.c_str());
    return 2;
  }
  at::set_num_threads(flags.torch_threads);
  absl::StatusOr<std::unique_ptr<Agent>> agent = MakeAgent(flags);
  if (!agent.ok()) {
    std::fprintf(stderr, "lux_agent: %s\n", agent.status().ToString().c_str());
    return 2;
  }
  std::fprintf(stderr, "lux_agent: playing %s\n", (*agent)->name().c_str());
  KitSessionOptions options;
  options.safety_seconds = flags.safety_seconds;
  KitSession session(*std::move(agent), options);
  std::ios::sync_with_stdio(false);
  std::string line;
  int fallbacks = 0;
  while (std::getline(std::cin, line)) {
    absl::StatusOr<std::string> answer = session.Answer(line);
    if (!answer.ok()) {
      // Short: the message may quote the input.
      std::fprintf(stderr, "lux_agent: %.300s; answering {}\n",
                   answer.status().ToString().c_str());
    }
    std::cout << (answer.ok() ? *answer : std::string("{}")) << '\n'
              << std::flush;
    if (session.fallbacks() != fallbacks) {
      fallbacks = session.fallbacks();
      std::fprintf(stderr,
                   "lux_agent: turn over the time budget, answered {} "
                   "(%d so far)\n",
                   fallbacks);
    }
  }
  return 0;
}

}  // namespace
}  // namespace luxrl::agents

int main(int argc, char** argv) { return luxrl::agents::Main(argc, argv); }
