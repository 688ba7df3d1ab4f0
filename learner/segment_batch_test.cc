#include "learner/segment_batch.h"

#include <ATen/CPUGeneratorImpl.h>

#include <map>
#include <memory>
#include <utility>
#include <vector>

#include "common/config/run_config.h"
#include "common/rollout/policy.h"
#include "common/rollout/rollout_worker.h"
#include "common/rollout/segment_sink.h"
#include "common/trajectory/segment.h"
#include "common/util/status_matchers.h"
#include "gtest/gtest.h"
#include "learner/ppo.h"

namespace luxrl::learner {
namespace {

// Feeds segments and the train_local storage from one rollout into the
// same update.
class SegmentBatchTest : public ::testing::Test {
 protected:
  static constexpr int kEnvs = 4;
  static constexpr int kSteps = 8;

  void SetUp() override {
    torch::manual_seed(7);
    absl::StatusOr<proto::RunConfig> c = config::LoadRunConfig(
        "", {"env.num_envs=4", "ppo.num_steps=8", "ppo.minibatch_size=8",
             "ppo.update_epochs=2", "model.stage_channels=4",
             "model.blocks_per_stage=1", "model.head_hidden=8",
             "model.critic_hidden=8", "torch_threads=1"});
    ASSERT_OK(c.status());
    config_ = *c;
    ASSERT_OK_AND_ASSIGN(shape_, config::ModelShapeOf(config_));
    ASSERT_OK_AND_ASSIGN(env_config_, config::BatchedEnvConfigOf(config_));
    // Games of 5 turns: the rollout holds game ends and new games.
    env_config_.env.max_episode_length = 5;
    env_config_.seed = 11;
    net_ = nn::PolicyNet(shape_);
  }

  nn::PolicyNet Copy(nn::PolicyNet& net) {
    nn::PolicyNet copy(shape_);
    EXPECT_OK(nn::DeserializeWeights(copy, nn::SerializeWeights(net)));
    return copy;
  }

  proto::RunConfig config_;
  nn::ModelShape shape_;
  rl::BatchedEnvConfig env_config_;
  nn::PolicyNet net_{nullptr};
};

// Records into train_local's storage and, through the actor's sink, into
// segments (which the test orders by game, as the batcher expects).
class TeeSink final : public rollout::StepSink {
 public:
  TeeSink(RolloutStorage& storage, rollout::SegmentSink& segments)
      : storage_(storage), segments_(segments) {}
  void BeforeStep(int64_t t, const rollout::PreStepRecord& pre) override {
    segments_.BeforeStep(t, pre);
  }
  void Record(int64_t t, const rollout::StepRecord& step) override {
    const torch::Tensor zeros = torch::zeros({step.reward.size(0)});
    storage_.Insert(t, step.learner->obs, step.learner->robot_mask,
                    step.learner->factory_mask, step.act->actions,
                    step.act->log_prob, step.act->value, step.reward,
                    step.done, zeros, zeros);
    storage_.gammas[t] = step.phase.gamma;
    storage_.lambdas[t] = step.phase.lambda;
    segments_.Record(t, step);
  }

 private:
  RolloutStorage& storage_;
  rollout::SegmentSink& segments_;
};

std::vector<torch::Tensor> Params(nn::PolicyNet& net) {
  std::vector<torch::Tensor> out;
  for (const torch::Tensor& p : net->parameters()) {
    out.push_back(p.detach().clone());
  }
  return out;
}

TEST_F(SegmentBatchTest, SegmentsOfARolloutGiveTrainLocalsUpdate) {
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<rl::BatchedEnv> env,
                       rl::BatchedEnv::Create(env_config_));
  const rl::Spec spec = env->spec();
  rollout::NetPolicy learner(net_, /*sum_all_components=*/false);
  rollout::UniformPolicy uniform;
  rollout::FixedOpponent opponents(&uniform);
  rollout::RolloutWorker worker(std::move(env), &learner, &opponents);
  ASSERT_OK(worker.Reset());

  // The sink numbers games 0..E-1 for envs 0..E-1, then one id per new game
  // in the order games end; the test follows that to put segments in game
  // order.
  std::map<uint64_t, int> env_of_game;
  for (int e = 0; e < kEnvs; ++e) env_of_game[e] = e;
  uint64_t next_game = kEnvs;
  std::vector<std::vector<proto::Segment>> by_env(kEnvs);
  rollout::SegmentSink::Options sink_options;
  sink_options.segment_steps = 64;
  sink_options.run_id = 5;
  sink_options.model_fingerprint = config::ModelFingerprint(config_);
  rollout::SegmentSink segments(
      spec, kEnvs, sink_options, [&](proto::Segment&& s) {
        const int e = env_of_game.at(s.game_id());
        if (s.has_end()) env_of_game[next_game++] = e;
        by_env[e].push_back(std::move(s));
      });
  RolloutStorage local(kSteps, kEnvs, spec.num_planes(), spec.height(),
                       spec.width(), config_.ppo().gamma(),
                       config_.ppo().gae_lambda());
  TeeSink tee(local, segments);
  at::Generator act_gen = at::make_generator<at::CPUGeneratorImpl>(3);
  ASSERT_OK_AND_ASSIGN(rollout::RolloutStats stats,
                       worker.Collect(kSteps, act_gen, &tee));
  ASSERT_GT(stats.episodes.size(), 0u);  // the test covers game ends
  segments.Flush(worker.env());
  const torch::Tensor next_value = learner.Value(worker.LearnerView());

  SegmentBatcher::Options options;
  options.dense_gamma = config_.ppo().gamma();
  options.dense_lambda = config_.ppo().gae_lambda();
  options.recompute_values = false;
  const auto value_of = [&](const torch::Tensor& obs) {
    rollout::PlayerBatch b;
    b.obs = obs;
    return learner.Value(b);
  };
  const rl::GameStepOptions step_options{env_config_.decode, env_config_.masks,
                                         env_config_.curriculum};
  trajectory::ReplayExpectations expect;
  expect.run_id = 5;
  expect.model_fingerprint = sink_options.model_fingerprint;

  // Each finished game's end carries the learner side's whole return, the
  // sum of what its segments replay to.
  int games_checked = 0;
  for (const auto& list : by_env) {
    std::map<uint64_t, double> sums;
    for (const proto::Segment& s : list) {
      ASSERT_OK_AND_ASSIGN(
          trajectory::ReplayedSegment r,
          trajectory::ReplaySegment(s, spec, step_options, env_config_.env,
                                    expect));
      for (const trajectory::ReplayedStep& step : r.steps) {
        sums[s.game_id()] += step.reward;
      }
      if (s.has_end()) {
        ASSERT_TRUE(s.end().has_learner_return());
        EXPECT_NEAR(s.end().learner_return(), sums[s.game_id()], 1e-9);
        ++games_checked;
      }
    }
  }
  EXPECT_GT(games_checked, 0);

  auto batch_from_segments = [&](RolloutStorage& storage) {
    SegmentBatcher batcher(spec, options);
    for (const auto& list : by_env) {
      for (const proto::Segment& s : list) {
        absl::StatusOr<trajectory::ReplayedSegment> replayed =
            trajectory::ReplaySegment(s, spec, step_options, env_config_.env,
                                      expect);
        EXPECT_OK(replayed.status());
        if (replayed.ok()) batcher.Add(*std::move(replayed));
      }
    }
    EXPECT_EQ(batcher.pending_steps(), kSteps * kEnvs);
    absl::StatusOr<torch::Tensor> zeros = batcher.Fill(storage, value_of);
    EXPECT_OK(zeros.status());
    EXPECT_EQ(batcher.pending_steps(), 0);
    return zeros.value_or(torch::Tensor());
  };
  RolloutStorage remote(kSteps, kEnvs, spec.num_planes(), spec.height(),
                        spec.width());
  const torch::Tensor remote_next = batch_from_segments(remote);

  // The replay rebuilt what the actor saw.
  EXPECT_TRUE(torch::equal(remote.obs, local.obs));
  EXPECT_TRUE(torch::equal(remote.robot_mask, local.robot_mask));
  EXPECT_TRUE(torch::equal(remote.factory_mask, local.factory_mask));
  EXPECT_TRUE(torch::equal(remote.rewards, local.rewards));
  EXPECT_TRUE(torch::equal(remote.dones, local.dones));
  EXPECT_TRUE(torch::equal(remote.log_probs, local.log_probs));
  EXPECT_TRUE(torch::equal(remote.values, local.values));

  // The same update from both.
  nn::PolicyNet a = Copy(net_), b = Copy(net_), c = Copy(net_);
  auto update = [&](nn::PolicyNet& net, const RolloutStorage& storage,
                    const torch::Tensor& next) {
    torch::optim::Adam adam(net->parameters(),
                            torch::optim::AdamOptions(1e-3).eps(1e-5));
    at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(9);
    absl::StatusOr<UpdateStats> s = LearnFromStorage(
        net, adam, storage, next, config_.ppo(), 1e-3, gen, nullptr);
    EXPECT_OK(s.status());
    return s.value_or(UpdateStats{});
  };
  const UpdateStats sa = update(a, local, next_value);
  const UpdateStats sb = update(b, remote, remote_next);
  EXPECT_EQ(sa.policy_loss, sb.policy_loss);
  EXPECT_EQ(sa.value_loss, sb.value_loss);
  EXPECT_EQ(sa.explained_variance, sb.explained_variance);
  const std::vector<torch::Tensor> pa = Params(a), pb = Params(b);
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t i = 0; i < pa.size(); ++i) EXPECT_TRUE(torch::equal(pa[i], pb[i]));

  // Deterministic: the segments again give the same update.
  RolloutStorage again(kSteps, kEnvs, spec.num_planes(), spec.height(),
                       spec.width());
  const UpdateStats sc = update(c, again, batch_from_segments(again));
  EXPECT_EQ(sb.total_loss, sc.total_loss);
  const std::vector<torch::Tensor> pc = Params(c);
  for (size_t i = 0; i < pb.size(); ++i) EXPECT_TRUE(torch::equal(pb[i], pc[i]));
}

// Hand-made runs: planes all equal to a step's number, V = the planes' mean.
trajectory::ReplayedSegment MakeRun(const rl::Spec& spec, int first, int steps,
                                bool ends) {
  trajectory::ReplayedSegment s;
  s.num_steps = steps;
  s.sides = 1;
  for (int t = 0; t < steps; ++t) {
    trajectory::ReplayedStep step;
    step.obs.assign(spec.obs_floats(), static_cast<float>(first + t));
    step.robot_mask.assign(spec.num_cells(), 0);
    step.factory_mask.assign(spec.num_cells(), 0);
    step.robot.assign(spec.num_cells(), rl::RobotChoice{});
    step.factory.assign(spec.num_cells(), 0);
    step.reward = 1;
    step.value = -1;  // the actor's, replaced by recomputation
    step.done = ends && t == steps - 1;
    s.steps.push_back(std::move(step));
  }
  if (!ends) {
    s.end_obs.emplace_back(spec.obs_floats(),
                           static_cast<float>(first + steps));
  }
  return s;
}

TEST(SegmentBatcherTest, RunsFillColumnsAndCarryTheRest) {
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<rl::BatchedEnv> env,
                       rl::BatchedEnv::Create(rl::BatchedEnvConfig{}));
  const rl::Spec& spec = env->spec();
  SegmentBatcher batcher(spec, SegmentBatcher::Options{});
  batcher.Add(MakeRun(spec, 0, 3, /*ends=*/true));     // steps 0..2, game over
  batcher.Add(MakeRun(spec, 100, 3, /*ends=*/false));  // 100..102, cut
  batcher.Add(MakeRun(spec, 200, 5, /*ends=*/false));  // 200..204, cut
  EXPECT_EQ(batcher.pending_steps(), 11);
  RolloutStorage storage(4, 2, spec.num_planes(), spec.height(), spec.width());
  const auto mean = [](const torch::Tensor& obs) {
    return obs.reshape({obs.size(0), -1}).mean(1);
  };
  ASSERT_OK_AND_ASSIGN(torch::Tensor next, batcher.Fill(storage, mean));
  EXPECT_EQ(batcher.pending_steps(), 3);  // 202..204 wait for the next batch
  EXPECT_TRUE(torch::equal(next, torch::zeros({2})));
  // Column 0: 0, 1, 2 (done), 100; column 1: 101, 102 (cut), 200, 201.
  const auto at = [&](const torch::Tensor& x, int t, int n) {
    return x[t][n].item<float>();
  };
  EXPECT_EQ(at(storage.values, 0, 0), 0);
  EXPECT_EQ(at(storage.values, 3, 0), 100);  // recomputed
  EXPECT_EQ(at(storage.values, 0, 1), 101);
  EXPECT_EQ(at(storage.dones, 2, 0), 1);
  EXPECT_EQ(at(storage.truncated, 2, 0), 0);
  // 100 continues in the next column: bootstrapped with V(101).
  EXPECT_EQ(at(storage.truncated, 3, 0), 1);
  EXPECT_EQ(at(storage.truncation_values, 3, 0), 101);
  // 102 was cut: V of the state after it (103).
  EXPECT_EQ(at(storage.truncated, 1, 1), 1);
  EXPECT_EQ(at(storage.truncation_values, 1, 1), 103);
  // 201 continues in the next batch: V(202).
  EXPECT_EQ(at(storage.truncated, 3, 1), 1);
  EXPECT_EQ(at(storage.truncation_values, 3, 1), 202);
  EXPECT_EQ(at(storage.truncated, 2, 1), 0);

  // The carried steps lead the next batch.
  batcher.Add(MakeRun(spec, 300, 5, /*ends=*/true));
  ASSERT_OK_AND_ASSIGN(next, batcher.Fill(storage, mean));
  EXPECT_EQ(at(storage.values, 0, 0), 202);
  EXPECT_EQ(at(storage.values, 2, 0), 204);
  EXPECT_EQ(at(storage.truncation_values, 2, 0), 205);
  EXPECT_EQ(at(storage.values, 3, 0), 300);
  EXPECT_EQ(batcher.pending_steps(), 0);
  EXPECT_EQ(at(storage.dones, 3, 1), 1);
  EXPECT_FALSE(batcher.Fill(storage, mean).ok());  // nothing left
}

}  // namespace
}  // namespace luxrl::learner
