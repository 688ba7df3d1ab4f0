// bench_learner: the learner's update throughput with W data-parallel ranks
// (processes of one torch thread each, joined through c10d as learner ranks
// are; threads of one process would serialise on the BLAS library's lock),
// side by side for W = 1 and W = 2 in one run.
//
//   bench_learner [--config FILE] [--set F=V]... [--updates N] [--ranks 1,2]
//
// Each rank holds a ppo.num_steps x env.num_envs batch of the config's shape
// (random observations, actions sampled from the net under random masks, as
// replayed segments would fill it) and runs the learner's learning step
// (LearnFromStorage: GAE, value statistics, epochs x minibatches) N times.
// Prints samples/s over all ranks, seconds per update, and the time spent
// in the ranks' collectives per update; then the ratio of W = 2 to W = 1.
// Replay of segments (README "Performance": ~41 us/step) is not included.
#include <ATen/CPUGeneratorImpl.h>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <memory>
#include <string>
#include <optional>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_split.h"
#include "common/config/run_args.h"
#include "common/config/run_config.h"
#include "common/nn/distributions.h"
#include "common/nn/policy_net.h"
#include "common/util/clock.h"
#include "learner/collectives.h"
#include "learner/ppo.h"
#include "absl/strings/str_cat.h"

namespace luxrl::learner {
namespace {

// Times the collectives of the update it wraps.
class TimedParallel : public DataParallel {
 public:
  explicit TimedParallel(Collectives& c) : c_(c) {}
  int world_size() const override { return c_.world_size(); }
  absl::Status AverageTensors(std::vector<torch::Tensor>& t) override {
    const double t0 = util::MonotonicSeconds();
    absl::Status s = c_.AverageTensors(t);
    seconds += util::MonotonicSeconds() - t0;
    return s;
  }
  absl::StatusOr<int64_t> AgreeOnCount(int64_t count) override {
    const double t0 = util::MonotonicSeconds();
    absl::StatusOr<int64_t> s = c_.AgreeOnCount(count);
    seconds += util::MonotonicSeconds() - t0;
    return s;
  }
  double seconds = 0;

 private:
  Collectives& c_;
};

void Fill(RolloutStorage& storage, nn::PolicyNet& net) {
  torch::NoGradGuard no_grad;
  const int64_t n = storage.num_envs();
  const nn::ModelShape& shape = net->shape();
  const int64_t cells = int64_t{shape.height} * shape.width;
  for (int64_t t = 0; t < storage.num_steps(); ++t) {
    const torch::Tensor obs =
        torch::randn({n, shape.in_channels, shape.height, shape.width});
    const torch::Tensor robot_mask =
        (torch::rand({n, cells}) < 0.05).to(torch::kLong) *
        ((int64_t{1} << 22) - 1);
    const torch::Tensor factory_mask =
        (torch::rand({n, cells}) < 0.01).to(torch::kLong) * 15;
    const nn::PolicyOutput out = net->forward(obs);
    const nn::SampledActions actions = nn::SampleActions(
        out.robot_logits, out.factory_logits, robot_mask, factory_mask);
    const nn::ActionEvaluation eval = nn::EvaluateActions(
        out.robot_logits, out.factory_logits, robot_mask, factory_mask,
        actions);
    const torch::Tensor zeros = torch::zeros({n});
    storage.Insert(t, obs, robot_mask, factory_mask, actions, eval.log_prob,
                   out.value, torch::randn({n}), zeros, zeros, zeros);
  }
}

struct RankFigures {
  double seconds = 0, collective_seconds = 0;
};

// One rank (a child process): joins, fills its batch, runs the updates.
absl::StatusOr<RankFigures> RunRank(const proto::RunConfig& config,
                                    const nn::ModelShape& shape, int updates,
                                    const config::Rendezvous& rv) {
  absl::StatusOr<std::unique_ptr<Collectives>> c = Collectives::Connect(
      rv, 120000, [](int port) {
        std::printf("port %d\n", port);
        std::fflush(stdout);
      });
  if (!c.ok()) return c.status();
  const proto::PpoConfig& ppo = config.ppo();
  torch::manual_seed(1 + rv.rank);
  nn::PolicyNet net(shape);
  torch::optim::Adam optimizer(
      net->parameters(),
      torch::optim::AdamOptions(ppo.learning_rate()).eps(ppo.adam_eps()));
  ValueNormalizer norm(ppo.value_norm_beta());
  RolloutStorage storage(ppo.num_steps(), config.env().num_envs(),
                         shape.in_channels, shape.height, shape.width,
                         ppo.gamma(), ppo.gae_lambda());
  Fill(storage, net);
  TimedParallel parallel(**c);
  at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(3);
  const torch::Tensor next_value = torch::zeros({config.env().num_envs()});
  RankFigures f;
  for (int u = 0; u < updates; ++u) {
    const double t0 = util::MonotonicSeconds();
    absl::StatusOr<UpdateStats> s = LearnFromStorage(
        net, optimizer, storage, next_value, ppo, ppo.learning_rate(), gen,
        ppo.value_norm() ? &norm : nullptr,
        rv.world_size > 1 ? &parallel : nullptr);
    if (!s.ok()) return s.status();
    f.seconds += util::MonotonicSeconds() - t0;
  }
  f.collective_seconds = parallel.seconds;
  return f;
}

std::string Quote(const std::string& s) {
  std::string q = "'";
  for (char ch : s) q += ch == '\'' ? std::string("'\\''") : std::string(1, ch);
  return q + "'";
}

// Reads a child's stdout to its end: the "port N" line (rank 0) and the
// "figures SECONDS COLLECTIVE_SECONDS" line.
struct ChildOutput {
  int port = 0;
  std::optional<RankFigures> figures;
};
ChildOutput ReadChild(std::FILE* out, bool stop_at_port) {
  ChildOutput o;
  char line[512];
  while (std::fgets(line, sizeof(line), out) != nullptr) {
    RankFigures f;
    if (std::sscanf(line, "port %d", &o.port) == 1 && stop_at_port) return o;
    if (std::sscanf(line, "figures %lf %lf", &f.seconds,
                    &f.collective_seconds) == 2) {
      o.figures = f;
    }
  }
  return o;
}

int Main(int argc, char** argv) {
  config::RunArgs args;
  int updates = 3;
  std::vector<int> worlds = {1, 2};
  std::optional<int> rank, world_size, master_port;
  for (int i = 1; i < argc; ++i) {
    std::string error, value;
    auto number = [&](const char* name, std::optional<int>* out) {
      if (!config::ConsumeFlag(argc, argv, i, name, &value, &error)) {
        return false;
      }
      int n = 0;
      if (error.empty() && !absl::SimpleAtoi(value, &n)) {
        error = absl::StrCat(name, " needs a number");
      }
      *out = n;
      return true;
    };
    if (config::ConsumeRunArg(argc, argv, i, args, &error) ||
        number("--rank", &rank) || number("--world_size", &world_size) ||
        number("--master_port", &master_port)) {
    } else if (config::ConsumeFlag(argc, argv, i, "--updates", &value,
                                   &error)) {
      if (error.empty() && (!absl::SimpleAtoi(value, &updates) || updates < 1)) {
        error = "--updates needs a number >= 1";
      }
    } else if (config::ConsumeFlag(argc, argv, i, "--ranks", &value, &error)) {
      worlds.clear();
      for (absl::string_view w : absl::StrSplit(value, ',')) {
        int n = 0;
        if (!absl::SimpleAtoi(w, &n) || n < 1 || n > 16) {
          error = "--ranks needs numbers in 1..16, e.g. 1,2";
        }
        worlds.push_back(n);
      }
    } else {
      error = std::string("unknown argument ") + argv[i] +
              " (bench_learner [--config F] [--set F=V]... [--updates N] "
              "[--ranks 1,2])";
    }
    if (!error.empty()) {
      std::fprintf(stderr, "bench_learner: %s\n", error.c_str());
      return 2;
    }
  }
  absl::StatusOr<proto::RunConfig> config =
      config::LoadRunConfig(args.config_path, args.overrides);
  if (!config.ok()) {
    std::fprintf(stderr, "bench_learner: %s\n",
                 config.status().ToString().c_str());
    return 2;
  }
  absl::StatusOr<nn::ModelShape> shape = config::ModelShapeOf(*config);
  if (!shape.ok()) {
    std::fprintf(stderr, "bench_learner: %s\n",
                 shape.status().ToString().c_str());
    return 2;
  }
  // One torch thread per rank: ranks scale by processes (or GPUs).
  at::set_num_threads(1);
  if (rank.has_value()) {  // a child
    config::Rendezvous rv;
    rv.rank = *rank;
    rv.world_size = world_size.value_or(1);
    rv.master_port = master_port.value_or(0);
    absl::StatusOr<RankFigures> f = RunRank(*config, *shape, updates, rv);
    if (!f.ok()) {
      std::fprintf(stderr, "bench_learner rank %d: %s\n", *rank,
                   f.status().ToString().c_str());
      return 1;
    }
    std::printf("figures %.6f %.6f\n", f->seconds, f->collective_seconds);
    return 0;
  }
  const proto::PpoConfig& ppo = config->ppo();
  const int64_t batch = int64_t{ppo.num_steps()} * config->env().num_envs();
  std::printf(
      "bench_learner: batch %lld per rank (%d x %d), minibatch %d, %d epochs, "
      "%d updates, ranks are processes of 1 torch thread\n",
      static_cast<long long>(batch), ppo.num_steps(), config->env().num_envs(),
      ppo.minibatch_size(), ppo.update_epochs(), updates);
  std::string common = Quote("/proc/self/exe");
  {
    char self[4096];
    const ssize_t n = readlink("/proc/self/exe", self, sizeof(self) - 1);
    if (n > 0) common = Quote(std::string(self, static_cast<size_t>(n)));
  }
  if (!args.config_path.empty()) {
    absl::StrAppend(&common, " --config ", Quote(args.config_path));
  }
  for (const std::string& o : args.overrides) {
    absl::StrAppend(&common, " --set ", Quote(o));
  }
  absl::StrAppend(&common, " --updates ", updates);
  double base = 0;
  for (int world : worlds) {
    std::vector<std::FILE*> children;
    std::vector<ChildOutput> outputs(world);
    std::FILE* first = popen(
        absl::StrCat(common, " --rank 0 --world_size ", world).c_str(), "r");
    if (first == nullptr) {
      std::perror("bench_learner: popen");
      return 1;
    }
    children.push_back(first);
    if (world > 1) {
      outputs[0] = ReadChild(first, /*stop_at_port=*/true);
      if (outputs[0].port <= 0) {
        std::fprintf(stderr, "bench_learner: rank 0 reported no port\n");
        pclose(first);
        return 1;
      }
    }
    for (int r = 1; r < world; ++r) {
      std::FILE* child = popen(
          absl::StrCat(common, " --rank ", r, " --world_size ", world,
                       " --master_port ", outputs[0].port)
              .c_str(),
          "r");
      if (child == nullptr) {
        std::perror("bench_learner: popen");
        return 1;
      }
      children.push_back(child);
    }
    double slowest = 0, collectives = 0;
    bool failed = false;
    for (int r = 0; r < world; ++r) {
      const ChildOutput o = ReadChild(children[r], /*stop_at_port=*/false);
      if (o.figures.has_value()) outputs[r].figures = o.figures;
      if (pclose(children[r]) != 0 || !outputs[r].figures.has_value()) {
        failed = true;
        continue;
      }
      slowest = std::max(slowest, outputs[r].figures->seconds);
      collectives += outputs[r].figures->collective_seconds / world;
    }
    if (failed) {
      std::fprintf(stderr, "bench_learner: a rank of W=%d failed (above)\n",
                   world);
      return 1;
    }
    // Samples consumed per second (each is learned from update_epochs
    // times).
    const double samples_per_s =
        static_cast<double>(batch) * world * updates / slowest;
    if (world == worlds.front()) base = samples_per_s;
    std::printf(
        "W=%d: %8.1f samples/s | %6.2f s per update | collectives %7.1f ms "
        "per update | x%.2f of W=%d\n",
        world, samples_per_s, slowest / updates, 1000 * collectives / updates,
        samples_per_s / base, worlds.front());
    std::fflush(stdout);
  }
  return 0;
}

}  // namespace
}  // namespace luxrl::learner

int main(int argc, char** argv) { return luxrl::learner::Main(argc, argv); }
