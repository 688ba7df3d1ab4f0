// bench_actor: the actor's throughput on one core and where its time goes,
// without network or learner.
//
//   bench_actor [--config FILE.textproto] [--set FIELD=VALUE]... [--steps N]
//               [--warmup N] [--flush_every N]
//
// Builds what actor/actor.cc builds from the run config: the BatchedEnv
// (config::BatchedEnvConfigOf, the actor's game seeds for actor 0), the
// learner's NetPolicy over a fresh PolicyNet (the config's weight seed), a
// network opponent (a second fresh PolicyNet behind a FixedOpponent, as a
// league snapshot would be) and a rollout::SegmentSink whose emit serializes
// every segment (SerializeAsString) and counts its bytes. torch_threads and
// env.num_threads are forced to 1. After --warmup steps (default 10) it
// times --steps (default 200) RolloutWorker::Collect(1, ...) calls, each one
// BatchedEnv step of all num_envs games, and splits their wall time into:
//   learner inference    the learner's Policy::Act (timing decorator)
//   opponent inference   the opponent's Policy::Act (timing decorator)
//   env step             BatchedEnv::Step: engine, rewards, features, masks,
//                        decode, auto-reset (between the sink's BeforeStep
//                        and Record)
//   segment recording    the sink's BeforeStep + Record without serialization
//   serialization        SerializeAsString of the segments that ended
//   rest of Collect      views (GatherPlayers), WriteChoices, bookkeeping
// Bytes per learner step: all emitted bytes (warm-up and a final Flush
// included, so every recorded step is in exactly one segment) over all
// recorded learner steps. --flush_every N cuts every open segment each N
// steps (what a new policy version does in a real actor); 0 = never.
#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <cstdint>
#include <cstdio>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/strings/numbers.h"
#include "absl/strings/str_format.h"
#include "common/config/run_args.h"
#include "common/config/run_config.h"
#include "common/nn/policy_net.h"
#include "common/rl/batched_env.h"
#include "common/rollout/opponents.h"
#include "common/rollout/policy.h"
#include "common/rollout/rollout_worker.h"
#include "common/rollout/segment_sink.h"
#include "common/util/clock.h"
#include "common/util/seed.h"
#include "proto/trajectory.pb.h"
#include "torch/torch.h"

namespace {

namespace rollout = luxrl::rollout;
using luxrl::util::MonotonicSeconds;

// The seed purposes of actor/actor.cc (games, actions) and of the trainers'
// initial weights; the opponent's weights get one of their own.
enum SeedPurpose : uint64_t {
  kSeedGames = 20,
  kSeedActions = 21,
  kSeedWeights = 3,
  kSeedOpponentWeights = 90
};

// A policy whose Act time is measured.
class TimingPolicy final : public rollout::Policy {
 public:
  explicit TimingPolicy(rollout::Policy* inner) : inner_(inner) {}
  rollout::PolicyStep Act(const rollout::PlayerBatch& batch,
                          at::Generator& generator) override {
    const double t0 = MonotonicSeconds();
    rollout::PolicyStep step = inner_->Act(batch, generator);
    seconds_ += MonotonicSeconds() - t0;
    ++batches_;
    rows_ += batch.size();
    return step;
  }
  torch::Tensor Value(const rollout::PlayerBatch& batch) override {
    return inner_->Value(batch);
  }
  std::string Name() const override { return inner_->Name(); }
  void Reset() { seconds_ = 0, batches_ = 0, rows_ = 0; }
  double seconds() const { return seconds_; }
  int64_t batches() const { return batches_; }
  int64_t rows() const { return rows_; }

 private:
  rollout::Policy* inner_;
  double seconds_ = 0;
  int64_t batches_ = 0, rows_ = 0;
};

// What the emit callback did.
struct EmitCounters {
  double serialize_seconds = 0;
  int64_t segments = 0, bytes = 0;
};

// Forwards to the segment sink and measures it; the time between the end of
// BeforeStep and the start of Record is the env's Step.
class TimingSink final : public rollout::StepSink {
 public:
  explicit TimingSink(rollout::StepSink* inner) : inner_(inner) {}
  void BeforeStep(int64_t t, const rollout::PreStepRecord& pre) override {
    const double t0 = MonotonicSeconds();
    inner_->BeforeStep(t, pre);
    before_end_ = MonotonicSeconds();
    sink_seconds_ += before_end_ - t0;
  }
  void Record(int64_t t, const rollout::StepRecord& step) override {
    const double t0 = MonotonicSeconds();
    env_seconds_ += t0 - before_end_;
    inner_->Record(t, step);
    sink_seconds_ += MonotonicSeconds() - t0;
  }
  void Reset() { sink_seconds_ = 0, env_seconds_ = 0; }
  // BeforeStep + Record, serialization in the emit callback included.
  double sink_seconds() const { return sink_seconds_; }
  double env_seconds() const { return env_seconds_; }

 private:
  rollout::StepSink* inner_;
  double before_end_ = 0;
  double sink_seconds_ = 0, env_seconds_ = 0;
};

void Usage(std::FILE* out) {
  std::fputs(
      "Usage: bench_actor [--config FILE.textproto] [--set FIELD=VALUE]...\n"
      "                   [--steps N] [--warmup N] [--flush_every N]\n"
      "  --config FILE     run config in protobuf text format (deploy/configs/)\n"
      "  --set F=V         override one config field, e.g. env.num_envs=16\n"
      "  --steps N         timed BatchedEnv steps (default 200)\n"
      "  --warmup N        untimed steps first (default 10)\n"
      "  --flush_every N   cut the open segments every N steps, as a new policy\n"
      "                    version does (default 0 = never)\n"
      "torch_threads and env.num_threads are forced to 1 (one core).\n",
      out);
}

bool ParseCount(const std::string& flag, const std::string& value, int64_t min,
                int64_t* out, std::string* error) {
  if (!error->empty()) return false;
  if (!absl::SimpleAtoi(value, out) || *out < min) {
    *error = absl::StrFormat("%s needs an integer >= %d, got \"%s\"", flag, min,
                             value);
    return false;
  }
  return true;
}

struct Row {
  const char* name;
  double seconds;
};

}  // namespace

int main(int argc, char** argv) {
  namespace config = luxrl::config;
  config::RunArgs args;
  int64_t steps = 200, warmup = 10, flush_every = 0;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    std::string error, value;
    if (config::ConsumeRunArg(argc, argv, i, args, &error)) {
    } else if (config::ConsumeFlag(argc, argv, i, "--steps", &value, &error)) {
      ParseCount("--steps", value, 1, &steps, &error);
    } else if (config::ConsumeFlag(argc, argv, i, "--warmup", &value, &error)) {
      ParseCount("--warmup", value, 0, &warmup, &error);
    } else if (config::ConsumeFlag(argc, argv, i, "--flush_every", &value,
                                   &error)) {
      ParseCount("--flush_every", value, 0, &flush_every, &error);
    } else if (arg == "-h" || arg == "--help") {
      Usage(stdout);
      return 0;
    } else {
      error = "unknown argument \"" + arg + "\"";
    }
    if (!error.empty()) {
      std::fprintf(stderr, "bench_actor: %s\n", error.c_str());
      Usage(stderr);
      return 2;
    }
  }
  args.overrides.push_back("torch_threads=1");
  args.overrides.push_back("env.num_threads=1");
  absl::StatusOr<luxrl::proto::RunConfig> loaded =
      config::LoadRunConfig(args.config_path, args.overrides);
  if (!loaded.ok()) {
    std::fprintf(stderr, "bench_actor: %s\n", loaded.status().ToString().c_str());
    return 2;
  }
  const luxrl::proto::RunConfig& c = *loaded;
  auto fail = [](const absl::Status& status) {
    std::fprintf(stderr, "bench_actor: %s\n", status.ToString().c_str());
    return 1;
  };

  luxrl::nn::RetainFreedCpuMemory();
  at::set_num_threads(1);
  absl::StatusOr<luxrl::nn::ModelShape> shape = config::ModelShapeOf(c);
  if (!shape.ok()) return fail(shape.status());
  torch::manual_seed(luxrl::util::MixSeed(c.env().seed(), 0, kSeedWeights));
  luxrl::nn::PolicyNet net(*shape);
  torch::manual_seed(
      luxrl::util::MixSeed(c.env().seed(), 0, kSeedOpponentWeights));
  luxrl::nn::PolicyNet opponent_net(*shape);
  // The actor's value transform, with a fresh normaliser's moments.
  const double value_norm_mean = 0.0, value_norm_std = 1.0;
  rollout::NetPolicy::ValueTransform to_env_scale =
      [=](const torch::Tensor& v) {
        return v * value_norm_std + value_norm_mean;
      };
  rollout::NetPolicy learner_net(net, c.ppo().sum_all_components(),
                                 to_env_scale, "learner");
  rollout::NetPolicy opponent_policy(opponent_net, c.ppo().sum_all_components(),
                                     {}, "opponent");
  TimingPolicy learner(&learner_net);
  TimingPolicy opponent(&opponent_policy);
  rollout::FixedOpponent opponents(&opponent);

  absl::StatusOr<luxrl::rl::BatchedEnvConfig> env_config =
      config::BatchedEnvConfigOf(c);
  if (!env_config.ok()) return fail(env_config.status());
  env_config->seed = luxrl::util::MixSeed(c.env().seed(), 0, kSeedGames);
  absl::StatusOr<std::unique_ptr<luxrl::rl::BatchedEnv>> env =
      luxrl::rl::BatchedEnv::Create(*env_config);
  if (!env.ok()) return fail(env.status());
  const int num_envs = (*env)->num_envs();
  rollout::RolloutWorker worker(*std::move(env), &learner, &opponents);

  EmitCounters emitted;
  rollout::SegmentSink::Options sink_options;
  sink_options.segment_steps = c.actor().segment_steps();
  sink_options.run_id = 0x6265'6e63'685f'6163ULL;
  sink_options.actor_id = 0;
  sink_options.policy_version = 1;
  sink_options.model_fingerprint = config::ModelFingerprint(c);
  rollout::SegmentSink segments(
      worker.env().spec(), num_envs, sink_options,
      [&emitted](luxrl::proto::Segment&& segment) {
        const double t0 = MonotonicSeconds();
        const std::string bytes = segment.SerializeAsString();
        emitted.serialize_seconds += MonotonicSeconds() - t0;
        emitted.bytes += static_cast<int64_t>(bytes.size());
        ++emitted.segments;
      });
  TimingSink sink(&segments);

  const double reset0 = MonotonicSeconds();
  if (absl::Status s = worker.Reset(c.env().stagger_turns()); !s.ok()) {
    return fail(s);
  }
  const double reset_seconds = MonotonicSeconds() - reset0;
  at::Generator generator = at::make_generator<at::CPUGeneratorImpl>(
      luxrl::util::MixSeed(c.env().seed(), 0, kSeedActions));

  int64_t episodes = 0, done_steps = 0;
  auto play = [&](int64_t n, double* collect_seconds) -> absl::Status {
    for (int64_t k = 0; k < n; ++k) {
      const double t0 = MonotonicSeconds();
      absl::StatusOr<rollout::RolloutStats> stats =
          worker.Collect(1, generator, &sink);
      if (collect_seconds != nullptr) *collect_seconds += MonotonicSeconds() - t0;
      if (!stats.ok()) return stats.status();
      episodes += static_cast<int64_t>(stats->episodes.size());
      ++done_steps;
      if (flush_every > 0 && done_steps % flush_every == 0) {
        segments.Flush(worker.env());  // untimed: a version change's cost
      }
    }
    return absl::OkStatus();
  };
  if (absl::Status s = play(warmup, nullptr); !s.ok()) return fail(s);
  learner.Reset();
  opponent.Reset();
  sink.Reset();
  const EmitCounters before = emitted;
  const int64_t episodes_before = episodes;
  double collect = 0;
  const double start = MonotonicSeconds();
  if (absl::Status s = play(steps, &collect); !s.ok()) return fail(s);
  const double wall = MonotonicSeconds() - start;
  const double serialize = emitted.serialize_seconds - before.serialize_seconds;
  const int64_t timed_segments = emitted.segments - before.segments;
  segments.Flush(worker.env());

  const double learner_s = learner.seconds(), opponent_s = opponent.seconds();
  const double env_s = sink.env_seconds();
  const double record_s = sink.sink_seconds() - serialize;
  const double rest_s = collect - learner_s - opponent_s - env_s - record_s - serialize;
  const std::vector<Row> rows = {
      {"learner inference", learner_s},
      {"opponent inference", opponent_s},
      {"env step (engine, features, masks)", env_s},
      {"segment recording", record_s},
      {"segment serialization", serialize},
      {"rest of Collect (views, choices)", rest_s},
  };
  const int64_t learner_steps = (warmup + steps) * num_envs;
  std::printf(
      "bench_actor: %s, %d envs, model %s, segment_steps %d, 1 thread; "
      "%lld steps timed after %lld warm-up (reset %.2f s)\n",
      args.config_path.empty() ? "(defaults)" : args.config_path.c_str(),
      num_envs, c.model().preset().c_str(), sink_options.segment_steps,
      static_cast<long long>(steps), static_cast<long long>(warmup),
      reset_seconds);
  std::printf("  %-36s %9s %7s %10s\n", "part", "seconds", "share", "ms/step");
  for (const Row& r : rows) {
    std::printf("  %-36s %9.4f %6.1f%% %10.3f\n", r.name, r.seconds,
                100.0 * r.seconds / std::max(1e-9, collect),
                1e3 * r.seconds / static_cast<double>(steps));
  }
  std::printf("  %-36s %9.4f %6.1f%% %10.3f\n", "total (Collect)", collect,
              100.0, 1e3 * collect / static_cast<double>(steps));
  std::printf(
      "  inference per batch: learner %.2f ms (%lld rows/batch), opponent "
      "%.2f ms (%.1f rows/batch)\n",
      1e3 * learner_s / std::max<int64_t>(1, learner.batches()),
      static_cast<long long>(learner.rows() /
                             std::max<int64_t>(1, learner.batches())),
      1e3 * opponent_s / std::max<int64_t>(1, opponent.batches()),
      static_cast<double>(opponent.rows()) /
          std::max<int64_t>(1, opponent.batches()));
  std::printf(
      "  throughput (one core): %.1f batched steps/s = %.0f env-steps/s "
      "(game-steps, learner side); %lld games ended\n",
      steps / wall, steps * num_envs / wall,
      static_cast<long long>(episodes - episodes_before));
  std::printf(
      "  segments: %.1f bytes per learner step (%lld segments, %.1f KB mean, "
      "%lld ended in the timed steps)\n",
      static_cast<double>(emitted.bytes) / static_cast<double>(learner_steps),
      static_cast<long long>(emitted.segments),
      emitted.segments > 0 ? emitted.bytes / 1e3 / emitted.segments : 0.0,
      static_cast<long long>(timed_segments));
  return 0;
}
