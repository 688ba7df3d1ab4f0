// train_local: self-play PPO in one process (learner/trainer.h).
//
//   train_local [--config FILE.textproto] [--set FIELD=VALUE]... [--resume]
//               [--baseline uniform|untrained] [--bc] [--print_config]
//
// --set overrides one field of the run config (proto/config.proto), e.g.
// --set ppo.learning_rate=3e-4 --set model.stage_channels=32,64
// --set logging.run_dir=runs/try2 --set max_minutes=10. Ctrl-C stops after
// the update in progress and writes a checkpoint; --resume continues.
// --bc clones config.bc's scripted teacher into a fresh run (learner/bc.h)
// and writes the update-0 checkpoint that --resume then trains with PPO.
#include <csignal>
#include <cstdio>
#include <iostream>
#include <string>
#include <vector>

#include "common/config/run_args.h"
#include "common/config/run_config.h"
#include "common/config/text_config.h"
#include "common/nn/policy_net.h"
#include "learner/bc.h"
#include "learner/trainer.h"

namespace {

luxrl::learner::Trainer* g_trainer = nullptr;

void HandleSignal(int) {
  if (g_trainer != nullptr) g_trainer->Stop();
}

void Usage(std::FILE* out) {
  std::fputs(
      "Usage: train_local [--config FILE.textproto] [--set FIELD=VALUE]...\n"
      "                   [--resume] [--baseline NAME] [--print_config]\n"
      "  --config FILE     run config in protobuf text format "
      "(deploy/configs/)\n"
      "  --set F=V         override one config field, e.g. "
      "ppo.learning_rate=3e-4\n"
      "  --resume          continue the run in logging.run_dir from its "
      "newest checkpoint\n"
      "  --baseline NAME   play a baseline instead of learning (no updates):\n"
      "                    uniform   = uniform over each robot's allowed "
      "actions,\n"
      "                    untrained = the seed's freshly initialised "
      "network;\n"
      "                    both against themselves, metrics_NAME.csv\n"
      "  --random_policy   the same as --baseline uniform\n"
      "  --bc              behaviour cloning of the scripted bc.teacher into "
      "a\n"
      "                    new run (metrics_bc.csv, an update-0 checkpoint);\n"
      "                    then --resume continues it with PPO\n"
      "  --print_config    print the resolved config and exit\n",
      out);
}

}  // namespace

int main(int argc, char** argv) {
  luxrl::config::RunArgs args;
  luxrl::learner::TrainerOptions options;
  bool print_config = false;
  bool bc = false;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&](const char* name) -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "train_local: %s needs a value\n", name);
        Usage(stderr);
        std::exit(2);
      }
      return argv[++i];
    };
    std::string error;
    if (luxrl::config::ConsumeRunArg(argc, argv, i, args, &error)) {
      if (!error.empty()) {
        std::fprintf(stderr, "train_local: %s\n", error.c_str());
        Usage(stderr);
        std::exit(2);
      }
    } else if (arg == "--resume") {
      options.resume = true;
    } else if (arg == "--random_policy") {
      options.baseline = luxrl::learner::Baseline::kUniform;
    } else if (arg == "--baseline" || arg.rfind("--baseline=", 0) == 0) {
      const std::string name =
          arg == "--baseline" ? value("--baseline") : arg.substr(11);
      absl::StatusOr<luxrl::learner::Baseline> baseline =
          luxrl::learner::ParseBaseline(name);
      if (!baseline.ok()) {
        std::fprintf(stderr, "train_local: --baseline: %s\n",
                     std::string(baseline.status().message()).c_str());
        return 2;
      }
      options.baseline = *baseline;
    } else if (arg == "--bc") {
      bc = true;
    } else if (arg == "--print_config") {
      print_config = true;
    } else if (arg == "-h" || arg == "--help") {
      Usage(stdout);
      return 0;
    } else {
      std::fprintf(stderr, "train_local: unknown argument \"%s\"\n",
                   arg.c_str());
      Usage(stderr);
      return 2;
    }
  }
  if (bc &&
      (options.resume || options.baseline != luxrl::learner::Baseline::kNone)) {
    std::fprintf(stderr,
                 "train_local: --bc starts a new run; it takes neither "
                 "--resume nor --baseline\n");
    Usage(stderr);
    return 2;
  }
  absl::StatusOr<luxrl::proto::RunConfig> config =
      luxrl::config::LoadRunConfig(args.config_path, args.overrides);
  if (!config.ok()) {
    std::fprintf(stderr, "train_local: %s\n",
                 config.status().ToString().c_str());
    return 2;
  }
  if (print_config) {
    std::cout << luxrl::config::ToTextConfig(*config);
    return 0;
  }
  if (bc) {
    luxrl::nn::RetainFreedCpuMemory();
    const absl::Status cloned =
        luxrl::learner::RunBehaviourCloning(*config, &std::cout);
    if (!cloned.ok()) {
      std::fprintf(stderr, "train_local: --bc: %s\n",
                   cloned.ToString().c_str());
      return 1;
    }
    return 0;
  }
  options.config = *config;
  options.console = &std::cout;
  // Keeps freed tensor memory in the process: fresh large tensors otherwise
  // cost more in page faults than in arithmetic on this kind of VM.
  luxrl::nn::RetainFreedCpuMemory();
  absl::StatusOr<luxrl::nn::ModelShape> shape =
      luxrl::config::ModelShapeOf(*config);
  if (shape.ok()) {
    std::printf(
        "train_local: model %s, %lld parameters, %.3f GMAC/forward, "
        "receptive field %d cells\n",
        shape->ToString().c_str(),
        static_cast<long long>(luxrl::nn::ParameterCount(*shape)),
        luxrl::nn::MacsPerForward(*shape) / 1e9,
        luxrl::nn::ReceptiveField(*shape));
  }
  absl::StatusOr<std::unique_ptr<luxrl::learner::Trainer>> trainer =
      luxrl::learner::Trainer::Create(options);
  if (!trainer.ok()) {
    std::fprintf(stderr, "train_local: %s\n",
                 trainer.status().ToString().c_str());
    return 1;
  }
  std::printf(
      "train_local: run folder %s, %d games, %d steps per update%s\n",
      config->logging().run_dir().c_str(), config->env().num_envs(),
      config->ppo().num_steps(),
      options.baseline == luxrl::learner::Baseline::kNone
          ? ""
          : (std::string(" (baseline: ") +
             std::string(luxrl::learner::BaselineName(options.baseline)) +
             ", no learning)")
                .c_str());
  std::fflush(stdout);
  g_trainer = trainer->get();
  std::signal(SIGINT, HandleSignal);
  std::signal(SIGTERM, HandleSignal);
  const absl::Status status = (*trainer)->Run();
  g_trainer = nullptr;
  if (!status.ok()) {
    std::fprintf(stderr, "train_local: %s\n", status.ToString().c_str());
    return 1;
  }
  const luxrl::learner::TrainerState& state = (*trainer)->state();
  std::printf(
      "train_local: done: %lld updates, %lld env steps, %lld episodes\n",
      static_cast<long long>(state.update),
      static_cast<long long>(state.env_steps),
      static_cast<long long>(state.episodes));
  return 0;
}
