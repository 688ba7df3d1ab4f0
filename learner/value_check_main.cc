// value_check: how much of the return a critic explains, next to how much any
// critic could explain under the same policy.
//
//   value_check [--config FILE] [--set F=V]... [--run_dir DIR | --untrained]
//               [--maps 8] [--branches 16] [--turns 10,40,70,100,130]
//
// For each map and branch turn t, K = --branches copies of one game play the
// same actions up to turn t (both sides drawn from the policy once, copied to
// every copy), then continue independently until the game ends. Each copy's
// discounted return G from t (per player, the run's dense reward and gamma) is
// a Monte Carlo sample of the return from one state. Per turn, and pooled:
//   bound EV  = 1 - E[within-state variance of G] / Var(G): the explained
//               variance of the exact expected return E[G | s], the ceiling
//               for any critic on these states under this policy;
//   critic EV = 1 - Var(G - V(s)) / Var(G) for the network's critic.
// The per-turn rows are what one synchronised batch sees (every game near the
// same turn); the pooled row mixes turns as a staggered batch would.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_split.h"
#include "common/config/run_config.h"
#include "common/nn/policy_net.h"
#include "common/rl/batched_env.h"
#include "common/rollout/policy.h"
#include "common/rollout/rollout_worker.h"
#include "common/util/seed.h"
#include "common/util/status_macros.h"
#include "learner/checkpoint.h"
#include "learner/ppo.h"

namespace luxrl::learner {
namespace {

struct Options {
  std::string config_path;
  std::vector<std::string> overrides;
  std::string run_dir;  // empty: the untrained network
  int maps = 8;
  int branches = 16;
  bool verbose = false;  // one line per branch state
  std::vector<int> turns = {10, 40, 70, 100, 130};
};

// One branch point: the critic's value and the K sampled returns, per player.
struct BranchSample {
  int64_t map_seed = 0;
  int player = 0;
  int turn = 0;
  double value = 0;
  std::vector<double> returns;
};

struct Summary {
  int states = 0;
  int64_t samples = 0;
  double mean = 0, sd = 0, bound_ev = 0, critic_ev = 0;
};

double Variance(const std::vector<double>& x) {
  if (x.size() < 2) return NAN;
  double mean = 0;
  for (double v : x) mean += v;
  mean /= static_cast<double>(x.size());
  double ss = 0;
  for (double v : x) ss += (v - mean) * (v - mean);
  return ss / static_cast<double>(x.size() - 1);
}

Summary Summarise(const std::vector<const BranchSample*>& states) {
  Summary s;
  s.states = static_cast<int>(states.size());
  std::vector<double> all, residual;
  double within = 0;
  for (const BranchSample* b : states) {
    within += Variance(b->returns);
    for (double g : b->returns) {
      all.push_back(g);
      residual.push_back(g - b->value);
    }
  }
  s.samples = static_cast<int64_t>(all.size());
  if (all.size() < 2 || states.empty()) {
    s.mean = s.sd = s.bound_ev = s.critic_ev = NAN;
    return s;
  }
  for (double g : all) s.mean += g;
  s.mean /= static_cast<double>(all.size());
  const double total = Variance(all);
  s.sd = std::sqrt(total);
  s.bound_ev = 1.0 - (within / static_cast<double>(states.size())) / total;
  s.critic_ev = 1.0 - Variance(residual) / total;
  return s;
}

// Plays one map: for each branch turn a fresh set of K identical games.
absl::Status PlayMap(const proto::RunConfig& config, int64_t map_seed,
                     const Options& options, rollout::Policy& policy,
                     at::Generator& generator,
                     std::vector<BranchSample>& out) {
  ASSIGN_OR_RETURN(rl::BatchedEnvConfig env_config,
                   config::BatchedEnvConfigOf(config));
  env_config.num_envs = options.branches;
  ASSIGN_OR_RETURN(std::unique_ptr<rl::BatchedEnv> env,
                   rl::BatchedEnv::Create(env_config));
  const rl::Spec& spec = env->spec();
  const int k_envs = options.branches;
  const size_t choices = static_cast<size_t>(k_envs) * 2 * spec.num_cells();
  std::vector<rl::RobotChoice> robot(choices);
  std::vector<int8_t> factory(choices);
  std::vector<int64_t> all_envs, first_env = {0, 0};
  std::vector<int> all_players, both_players = {0, 1};
  for (int e = 0; e < k_envs; ++e) {
    for (int p = 0; p < 2; ++p) {
      all_envs.push_back(e);
      all_players.push_back(p);
    }
  }
  rl::BatchedStep step;
  for (int turn : options.turns) {
    RETURN_IF_ERROR(
        env->Reset(std::vector<int64_t>(k_envs, map_seed), step));
    bool ended_early = false;
    for (int t = 0; t < turn && !ended_early; ++t) {
      const rollout::PolicyStep act = policy.Act(
          rollout::GatherPlayers(step, spec, first_env, both_players),
          generator);
      for (int e = 0; e < k_envs; ++e) {
        rollout::WriteChoices(act.actions, spec, {e, e}, both_players, robot,
                              factory);
      }
      RETURN_IF_ERROR(env->Step(robot, factory, step));
      ended_early = step.dones[0] != 0;
    }
    if (ended_early) continue;  // the game ended before this turn
    // The copies must be one state: same seed, same actions, a deterministic
    // engine.
    const size_t row = step.obs.size() / (static_cast<size_t>(k_envs) * 2);
    for (int e = 1; e < k_envs; ++e) {
      if (!std::equal(step.obs.begin(), step.obs.begin() + 2 * row,
                      step.obs.begin() + 2 * row * e)) {
        return absl::InternalError(absl::StrCat(
            "copy ", e, " of map ", map_seed, " differs at turn ", turn));
      }
    }
    const torch::Tensor values =
        policy.Value(rollout::GatherPlayers(step, spec, first_env, both_players));
    std::vector<std::vector<double>> returns(2,
                                             std::vector<double>(k_envs, 0.0));
    std::vector<double> discount(k_envs, 1.0);
    std::vector<bool> running(k_envs, true);
    int live = k_envs;
    for (int t = 0; live > 0 && t < 2000; ++t) {
      const rollout::PolicyStep act = policy.Act(
          rollout::GatherPlayers(step, spec, all_envs, all_players), generator);
      rollout::WriteChoices(act.actions, spec, all_envs, all_players, robot,
                            factory);
      RETURN_IF_ERROR(env->Step(robot, factory, step));
      for (int e = 0; e < k_envs; ++e) {
        if (!running[e]) continue;
        for (int p = 0; p < 2; ++p) {
          returns[p][e] += discount[e] * step.rewards[e * 2 + p];
        }
        discount[e] *= step.phase.gamma;
        if (step.dones[e] != 0) {
          running[e] = false;
          --live;
        }
      }
    }
    if (live > 0) {
      return absl::InternalError("a game did not end within 2000 turns");
    }
    for (int p = 0; p < 2; ++p) {
      BranchSample sample;
      sample.map_seed = map_seed;
      sample.player = p;
      sample.turn = turn;
      sample.value = values[p].item<double>();
      sample.returns = returns[p];
      out.push_back(std::move(sample));
    }
  }
  return absl::OkStatus();
}

absl::Status Run(const Options& options) {
  ASSIGN_OR_RETURN(proto::RunConfig config,
                   config::LoadRunConfig(options.config_path,
                                         options.overrides));
  ASSIGN_OR_RETURN(nn::ModelShape shape, config::ModelShapeOf(config));
  if (config.torch_threads() > 0) torch::set_num_threads(config.torch_threads());
  torch::manual_seed(util::MixSeed(config.env().seed(), 0, 3));
  nn::PolicyNet net(shape);
  rollout::NetPolicy::ValueTransform to_env_scale;
  ValueNormalizer norm(config.ppo().value_norm_beta());
  std::string what = "untrained network (weights from env.seed)";
  if (!options.run_dir.empty()) {
    torch::optim::Adam optimizer(net->parameters());
    ASSIGN_OR_RETURN(
        LoadedCheckpoint loaded,
        ReadLatestCheckpoint(options.run_dir + "/checkpoints", net, optimizer,
                             config::ModelFingerprint(config)));
    for (const std::string& why : loaded.skipped) {
      std::fprintf(stderr, "value_check: skipped %s\n", why.c_str());
    }
    const TrainerState& state = loaded.state;
    if (config.ppo().value_norm()) {
      norm.set_moments(state.value_norm);
      to_env_scale = [&norm](const torch::Tensor& v) {
        return norm.Denormalize(v);
      };
    }
    what = absl::StrFormat("%s, update %d (%d learner steps)", options.run_dir,
                           state.update, state.env_steps);
  }
  rollout::NetPolicy policy(net, config.ppo().sum_all_components(),
                            std::move(to_env_scale));
  at::Generator generator = at::detail::createCPUGenerator(
      util::MixSeed(config.env().seed(), 1, 11));

  std::vector<BranchSample> samples;
  for (int m = 0; m < options.maps; ++m) {
    const int64_t map_seed = static_cast<int64_t>(
        util::MixSeed(config.env().seed(), static_cast<uint64_t>(m), 7) &
        0xffffffffULL);
    RETURN_IF_ERROR(PlayMap(config, map_seed, options, policy, generator,
                            samples));
    std::fprintf(stderr, "value_check: map %d/%d done\n", m + 1, options.maps);
  }

  std::cout << "policy and critic: " << what << "\n"
            << absl::StrFormat(
                   "%d maps x %d branches, dense reward, gamma %.5f\n",
                   options.maps, options.branches, config.ppo().gamma())
            << absl::StrFormat("%-8s %7s %8s %9s %8s %9s %10s\n", "turn",
                               "states", "samples", "mean G", "sd G",
                               "bound EV", "critic EV");
  auto print = [](const std::string& label, const Summary& s) {
    std::cout << absl::StrFormat("%-8s %7d %8d %9.3f %8.3f %9.3f %10.3f\n",
                                 label, s.states, s.samples, s.mean, s.sd,
                                 s.bound_ev, s.critic_ev);
  };
  if (options.verbose) {
    for (const BranchSample& b : samples) {
      double mean = 0;
      for (double g : b.returns) mean += g;
      mean /= static_cast<double>(b.returns.size());
      std::cout << absl::StrFormat(
          "  map %d player %d turn %d: V %.3f, mean G %.3f, sd G %.3f\n",
          b.map_seed, b.player, b.turn, b.value, mean,
          std::sqrt(Variance(b.returns)));
    }
  }
  std::vector<const BranchSample*> pooled;
  for (int turn : options.turns) {
    std::vector<const BranchSample*> at_turn;
    for (const BranchSample& b : samples) {
      if (b.turn == turn) at_turn.push_back(&b);
    }
    pooled.insert(pooled.end(), at_turn.begin(), at_turn.end());
    print(absl::StrCat(turn), Summarise(at_turn));
  }
  print("pooled", Summarise(pooled));
  return absl::OkStatus();
}

void Usage(std::FILE* out) {
  std::fputs(
      "Usage: value_check [--config FILE] [--set FIELD=VALUE]...\n"
      "                   [--run_dir DIR] [--maps N] [--branches K]\n"
      "                   [--turns T1,T2,...]\n"
      "  --run_dir DIR  a train_local run folder: its newest checkpoint is\n"
      "                 the policy and critic (default: the untrained net)\n"
      "  --maps N       maps to branch on (default 8)\n"
      "  --branches K   continuations per branch point (default 16, >= 2)\n"
      "  --turns LIST   branch turns (default 10,40,70,100,130)\n"
      "  --verbose      print every branch state (V, mean and sd of G)\n",
      out);
}

}  // namespace
}  // namespace luxrl::learner

int main(int argc, char** argv) {
  luxrl::learner::Options options;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) {
        std::fprintf(stderr, "value_check: %s needs a value\n", arg.c_str());
        std::exit(2);
      }
      return argv[++i];
    };
    auto positive = [&](const std::string& text, int minimum) {
      int n = 0;
      if (!absl::SimpleAtoi(text, &n) || n < minimum) {
        std::fprintf(stderr, "value_check: %s needs an integer >= %d, got %s\n",
                     arg.c_str(), minimum, text.c_str());
        std::exit(2);
      }
      return n;
    };
    if (arg == "--config") {
      options.config_path = value();
    } else if (arg == "--set") {
      options.overrides.push_back(value());
    } else if (arg == "--run_dir") {
      options.run_dir = value();
    } else if (arg == "--maps") {
      options.maps = positive(value(), 1);
    } else if (arg == "--verbose") {
      options.verbose = true;
    } else if (arg == "--branches") {
      options.branches = positive(value(), 2);
    } else if (arg == "--turns") {
      options.turns.clear();
      for (absl::string_view t : absl::StrSplit(value(), ',')) {
        options.turns.push_back(positive(std::string(t), 0));
      }
    } else if (arg == "-h" || arg == "--help") {
      luxrl::learner::Usage(stdout);
      return 0;
    } else {
      std::fprintf(stderr, "value_check: unknown argument \"%s\"\n",
                   arg.c_str());
      luxrl::learner::Usage(stderr);
      return 2;
    }
  }
  luxrl::nn::RetainFreedCpuMemory();
  const absl::Status status = luxrl::learner::Run(options);
  if (!status.ok()) {
    std::fprintf(stderr, "value_check: %s\n", status.ToString().c_str());
    return 1;
  }
  return 0;
}
