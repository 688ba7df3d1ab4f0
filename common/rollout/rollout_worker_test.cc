#include "common/rollout/rollout_worker.h"

#include <ATen/CPUGeneratorImpl.h>

#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <set>
#include <vector>

#include "common/rl/actions.h"
#include "common/rl/features.h"
#include "common/rl/spec.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::rollout {
namespace {

using ::testing::ElementsAre;

std::unique_ptr<rl::BatchedEnv> MakeEnv(int num_envs, uint64_t seed) {
  rl::BatchedEnvConfig config;
  config.num_envs = num_envs;
  config.seed = seed;
  absl::StatusOr<std::unique_ptr<rl::BatchedEnv>> env =
      rl::BatchedEnv::Create(config);
  EXPECT_OK(env.status());
  return std::move(env).value();
}

at::Generator Generator(uint64_t seed) {
  return at::make_generator<at::CPUGeneratorImpl>(seed);
}

// Wraps a policy and checks, on every call, that the batch is exactly the
// view of the (env, player) pairs it should act for: planes and masks
// recomputed from the games.
class CheckingPolicy final : public Policy {
 public:
  // `rows` gives the expected (env, player) pairs at the time of a call.
  using RowsFn = std::function<std::vector<std::pair<int, int>>()>;
  CheckingPolicy(Policy* inner, const rl::BatchedEnv* const* env, RowsFn rows)
      : inner_(inner), env_(env), rows_(std::move(rows)) {}

  PolicyStep Act(const PlayerBatch& batch, at::Generator& generator) override {
    const rl::BatchedEnv& env = **env_;
    const rl::Spec& spec = env.spec();
    const std::vector<std::pair<int, int>> rows = rows_();
    EXPECT_EQ(batch.size(), static_cast<int64_t>(rows.size()));
    std::vector<float> planes(spec.obs_floats());
    rl::ActionMasks masks;
    for (size_t k = 0; k < rows.size() && k < size_t(batch.size()); ++k) {
      const auto [e, player] = rows[k];
      rl::WritePlanes(spec, env.game(e), player, planes.data());
      const torch::Tensor expected =
          torch::from_blob(planes.data(), {spec.obs_floats()});
      EXPECT_TRUE(torch::equal(batch.obs[k].reshape({-1}), expected))
          << "obs of env " << e << " player " << player;
      rl::ComputeMasks(spec, env.game(e), player, masks);
      const torch::Tensor robot = torch::from_blob(
          masks.robot.data(), {spec.num_cells()}, torch::kInt32);
      const torch::Tensor factory = torch::from_blob(
          masks.factory.data(), {spec.num_cells()}, torch::kUInt8);
      EXPECT_TRUE(torch::equal(batch.robot_mask[k], robot.to(torch::kLong)))
          << "robot mask of env " << e << " player " << player;
      EXPECT_TRUE(torch::equal(batch.factory_mask[k], factory.to(torch::kLong)))
          << "factory mask of env " << e << " player " << player;
    }
    ++calls_;
    return inner_->Act(batch, generator);
  }
  torch::Tensor Value(const PlayerBatch& batch) override {
    return inner_->Value(batch);
  }
  std::string Name() const override { return "checking"; }
  int calls() const { return calls_; }

 private:
  Policy* inner_;
  const rl::BatchedEnv* const* env_;
  RowsFn rows_;
  int calls_ = 0;
};

// Robots do nothing, factories never build or water.
class IdlePolicy final : public Policy {
 public:
  PolicyStep Act(const PlayerBatch& batch, at::Generator&) override {
    const int64_t b = batch.size(), n = batch.robot_mask.size(1);
    PolicyStep step;
    step.actions.robot = torch::zeros({b, n, 5}, torch::kLong);
    step.actions.factory = torch::zeros({b, n}, torch::kLong);
    step.log_prob = torch::zeros({b});
    step.value = torch::zeros({b});
    return step;
  }
  torch::Tensor Value(const PlayerBatch& batch) override {
    return torch::zeros({batch.size()});
  }
  std::string Name() const override { return "idle"; }
};

// Two opponents, ids 10 and 11, drawn alternately; reports are kept.
class TwoOpponents final : public OpponentSource {
 public:
  TwoOpponents(Policy* a, Policy* b) : policies_{{10, a}, {11, b}} {}
  absl::StatusOr<int64_t> Sample() override { return 10 + (draws_++ % 2); }
  absl::StatusOr<Policy*> PolicyOf(int64_t id) override {
    auto it = policies_.find(id);
    if (it == policies_.end()) return absl::NotFoundError("no such opponent");
    return it->second;
  }
  absl::Status Report(const std::vector<GameResult>& results) override {
    reports.insert(reports.end(), results.begin(), results.end());
    return absl::OkStatus();
  }
  std::vector<GameResult> reports;

 private:
  std::map<int64_t, Policy*> policies_;
  int draws_ = 0;
};

// Keeps every step's learner-side reward and done flag.
class RecordingSink final : public StepSink {
 public:
  explicit RecordingSink(const RolloutWorker* worker) : worker_(worker) {}
  void Record(int64_t t, const StepRecord& step) override {
    EXPECT_EQ(t, static_cast<int64_t>(rewards.size()) - offset);
    const rl::BatchedStep& last = worker_->last_step();
    const int64_t num_envs = step.reward.size(0);
    std::vector<float> r(num_envs), d(num_envs);
    for (int64_t e = 0; e < num_envs; ++e) {
      r[e] = step.reward[e].item<float>();
      d[e] = step.done[e].item<float>();
      // The learner of game e plays side e % 2.
      EXPECT_EQ(r[e], last.rewards[e * 2 + e % 2]) << "env " << e;
      EXPECT_EQ(d[e], last.dones[e] ? 1.0f : 0.0f);
    }
    EXPECT_EQ(step.learner->size(), num_envs);
    EXPECT_EQ(step.act->log_prob.size(0), num_envs);
    rewards.push_back(r);
    dones.push_back(d);
  }
  std::vector<std::vector<float>> rewards, dones;
  int64_t offset = 0;  // steps recorded by earlier Collect calls

 private:
  const RolloutWorker* worker_;
};

TEST(RolloutWorkerTest, EveryPolicySeesItsOwnSideOfItsOwnGames) {
  UniformPolicy uniform;
  const rl::BatchedEnv* env_ptr = nullptr;
  RolloutWorker* worker_ptr = nullptr;
  auto rows_for = [&](int64_t id) {
    return [&, id] {
      std::vector<std::pair<int, int>> rows;
      const std::vector<int64_t> opponents = worker_ptr->OpponentsInUse();
      for (size_t e = 0; e < opponents.size(); ++e) {
        const int side = worker_ptr->learner_sides()[e];
        if (id < 0) {
          rows.push_back({static_cast<int>(e), side});
        } else if (opponents[e] == id) {
          rows.push_back({static_cast<int>(e), 1 - side});
        }
      }
      return rows;
    };
  };
  CheckingPolicy learner(&uniform, &env_ptr, rows_for(-1));
  CheckingPolicy first(&uniform, &env_ptr, rows_for(10));
  CheckingPolicy second(&uniform, &env_ptr, rows_for(11));
  TwoOpponents opponents(&first, &second);
  RolloutWorker worker(MakeEnv(4, 7), &learner, &opponents);
  worker_ptr = &worker;
  env_ptr = &worker.env();
  ASSERT_OK(worker.Reset());
  EXPECT_THAT(worker.learner_sides(), ElementsAre(0, 1, 0, 1));
  EXPECT_THAT(worker.OpponentsInUse(), ElementsAre(10, 11, 10, 11));
  at::Generator generator = Generator(1);
  RecordingSink sink(&worker);
  ASSERT_OK_AND_ASSIGN(RolloutStats stats, worker.Collect(6, generator, &sink));
  EXPECT_EQ(stats.steps, 6 * 4);
  EXPECT_EQ(learner.calls(), 6);
  EXPECT_EQ(first.calls(), 6);
  EXPECT_EQ(second.calls(), 6);
  EXPECT_EQ(sink.rewards.size(), 6u);
}

TEST(RolloutWorkerTest, OpponentActionsComeFromTheOpponent) {
  // The opponent never builds, so its side never has a robot; the learner
  // (uniform over allowed actions) builds some. Sides alternate by game.
  UniformPolicy uniform;
  IdlePolicy idle;
  FixedOpponent opponents(&idle);
  RolloutWorker worker(MakeEnv(4, 3), &uniform, &opponents);
  ASSERT_OK(worker.Reset());
  at::Generator generator = Generator(2);
  ASSERT_OK(worker.Collect(20, generator, nullptr).status());
  int learner_robots = 0;
  for (int e = 0; e < 4; ++e) {
    const lux::State& s = worker.env().game(e).state();
    const int side = e % 2;
    EXPECT_TRUE(s.units[1 - side].empty()) << "env " << e;
    learner_robots += static_cast<int>(s.units[side].size());
  }
  EXPECT_GT(learner_robots, 0);
}

TEST(RolloutWorkerTest, EpisodeStatsAreRightAcrossAutoResets) {
  UniformPolicy uniform;
  UniformPolicy other;
  TwoOpponents opponents(&other, &other);
  RolloutWorker worker(MakeEnv(2, 11), &uniform, &opponents);
  ASSERT_OK(worker.Reset());
  at::Generator generator = Generator(3);
  RecordingSink sink(&worker);
  std::vector<EpisodeSummary> episodes;
  // Several calls: running returns carry over between them.
  for (int call = 0; call < 4; ++call) {
    sink.offset = static_cast<int64_t>(sink.rewards.size());
    ASSERT_OK_AND_ASSIGN(RolloutStats stats,
                         worker.Collect(100, generator, &sink));
    episodes.insert(episodes.end(), stats.episodes.begin(),
                    stats.episodes.end());
  }
  // Rebuild every finished game from the recorded steps.
  std::vector<double> running(2, 0.0);
  std::vector<int> length(2, 0);
  std::vector<std::vector<std::pair<double, int>>> expected(2);
  for (size_t t = 0; t < sink.rewards.size(); ++t) {
    for (int e = 0; e < 2; ++e) {
      running[e] += sink.rewards[t][e];
      ++length[e];
      if (sink.dones[t][e] != 0.0f) {
        expected[e].push_back({running[e], length[e]});
        running[e] = 0;
        length[e] = 0;
      }
    }
  }
  ASSERT_GE(episodes.size(), 2u) << "games should end within 400 turns";
  std::vector<size_t> seen(2, 0);
  for (const EpisodeSummary& ep : episodes) {
    SCOPED_TRACE(ep.env);
    ASSERT_LT(seen[ep.env], expected[ep.env].size());
    const auto [ret, len] = expected[ep.env][seen[ep.env]++];
    EXPECT_NEAR(ep.learner_return, ret, 1e-4 * (1 + std::fabs(ret)));
    EXPECT_EQ(ep.length, len);
    EXPECT_EQ(ep.learner_side, ep.env % 2);
    EXPECT_TRUE(ep.opponent == 10 || ep.opponent == 11);
  }
  EXPECT_EQ(seen[0], expected[0].size());
  EXPECT_EQ(seen[1], expected[1].size());
  // Every finished game was reported once, against the opponent it played.
  ASSERT_EQ(opponents.reports.size(), episodes.size());
  for (size_t i = 0; i < episodes.size(); ++i) {
    EXPECT_EQ(opponents.reports[i].opponent, episodes[i].opponent);
    EXPECT_EQ(opponents.reports[i].outcome, episodes[i].outcome);
  }
}

TEST(RolloutWorkerTest, CollectNeedsReset) {
  UniformPolicy uniform;
  FixedOpponent opponents(&uniform);
  RolloutWorker worker(MakeEnv(1, 1), &uniform, &opponents);
  at::Generator generator = Generator(1);
  EXPECT_THAT(worker.Collect(1, generator, nullptr),
              StatusIs(absl::StatusCode::kFailedPrecondition));
}

// One robot cell: move up/down allowed, transfer right with all amounts and
// resources ice + power, dig allowed: 1 + 2 + 1*4*2 + 1 = 12 joint actions.
TEST(UniformPolicyTest, IsUniformOverTheAllowedJointActions) {
  using rl::RobotComponent;
  auto bit = [](RobotComponent c, int i) {
    return int64_t{1} << (rl::kRobotComponentOffset[static_cast<int>(c)] + i);
  };
  int64_t mask = bit(RobotComponent::kType, rl::kRobotNoop) |
                 bit(RobotComponent::kType, rl::kRobotMove) |
                 bit(RobotComponent::kType, rl::kRobotTransfer) |
                 bit(RobotComponent::kType, rl::kRobotDig) |
                 bit(RobotComponent::kMoveDirection, 0) |
                 bit(RobotComponent::kMoveDirection, 2) |
                 bit(RobotComponent::kTransferDirection, 2) |
                 bit(RobotComponent::kResource, 0) |
                 bit(RobotComponent::kResource, 2);
  for (int k = 0; k < rl::kTransferAmounts; ++k) {
    mask |= bit(RobotComponent::kAmount, k);
  }
  constexpr int kDraws = 12000;
  PlayerBatch batch;
  batch.obs = torch::zeros({kDraws, 1, 2, 2});
  batch.robot_mask = torch::zeros({kDraws, 4}, torch::kLong);
  batch.robot_mask.select(1, 1).fill_(mask);
  batch.factory_mask = torch::zeros({kDraws, 4}, torch::kLong);
  UniformPolicy uniform;
  at::Generator generator = Generator(5);
  const PolicyStep step = uniform.Act(batch, generator);
  // Every draw has probability exactly 1/12.
  EXPECT_TRUE(
      torch::allclose(step.log_prob, torch::full({kDraws}, -std::log(12.0f))));
  std::map<std::vector<int64_t>, int> counts;
  const torch::Tensor a = step.actions.robot.select(1, 1);
  for (int i = 0; i < kDraws; ++i) {
    const int64_t type = a[i][0].item<int64_t>();
    std::vector<int64_t> key = {type};
    if (type == rl::kRobotMove) key.push_back(a[i][1].item<int64_t>());
    if (type == rl::kRobotTransfer) {
      for (int c = 2; c < 5; ++c) key.push_back(a[i][c].item<int64_t>());
    }
    ++counts[key];
  }
  EXPECT_EQ(counts.size(), 12u);
  for (const auto& [key, n] : counts) {
    // 1000 expected; 5 standard deviations is ~150.
    EXPECT_NEAR(n, kDraws / 12, 150) << "type " << key[0];
  }
}

}  // namespace
}  // namespace luxrl::rollout
