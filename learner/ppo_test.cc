#include "learner/ppo.h"

#include <ATen/CPUGeneratorImpl.h>

#include <cmath>
#include <cstdint>
#include <future>
#include <vector>

#include "common/nn/distributions.h"
#include "common/nn/model_shape.h"
#include "common/nn/policy_net.h"
#include "learner/collectives.h"
#include "learner/testing/on_ranks.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/config.pb.h"
#include "torch/torch.h"

namespace luxrl::learner {
namespace {

constexpr double kTol = 1e-6;

torch::Tensor F(const std::vector<float>& v, int64_t rows, int64_t cols) {
  return torch::tensor(v, torch::kFloat).reshape({rows, cols}).clone();
}
torch::Tensor F1(const std::vector<float>& v) {
  return torch::tensor(v, torch::kFloat).clone();
}

// ---------------------------------------------------------------- GAE ----

// T = 4, N = 2, gamma 0.9, lambda 0.8 (gamma * lambda = 0.72).
// Game 0: an episode ends by the rules after step 1; the next one runs into
// the rollout end (bootstrap next_value 3).
// Game 1: the episode is cut after step 2 (bootstrap truncation value 5); the
// next one runs into the rollout end (bootstrap next_value -1).
struct GaeExample {
  torch::Tensor rewards = F({1, 0,   //
                             2, 1,   //
                             3, -1,  //
                             4, 2},
                            4, 2);
  torch::Tensor values = F({0.5, 1.0,  //
                            1.0, 0.0,  //
                            1.5, 2.0,  //
                            2.0, 1.0},
                           4, 2);
  torch::Tensor dones = F({0, 0,  //
                           1, 0,  //
                           0, 0,  //
                           0, 0},
                          4, 2);
  torch::Tensor truncated = F({0, 0,  //
                               0, 0,  //
                               0, 1,  //
                               0, 0},
                              4, 2);
  // Only [2][1] is read; the rest is junk that must be ignored.
  torch::Tensor truncation_values = F({99, 99,  //
                                       99, 99,  //
                                       99, 5,   //
                                       99, 99},
                                      4, 2);
  torch::Tensor next_value = F1({3.0, -1.0});
};

TEST(PpoGae, HandComputedExample) {
  GaeExample ex;
  const GaeResult gae =
      ComputeGae(ex.rewards, ex.values, ex.dones, ex.truncated,
                 ex.truncation_values, ex.next_value, 0.9, 0.8);
  // Game 0, backwards:
  //   t=3: delta = 4 + 0.9 * 3.0 - 2.0 = 4.7;  A = 4.7 (rollout-end bootstrap)
  //   t=2: delta = 3 + 0.9 * 2.0 - 1.5 = 3.3;  A = 3.3 + 0.72 * 4.7 = 6.684
  //   t=1: done: delta = 2 + 0 - 1.0 = 1.0;   A = 1.0 (nothing flows in)
  //   t=0: delta = 1 + 0.9 * 1.0 - 0.5 = 1.4;  A = 1.4 + 0.72 * 1.0 = 2.12
  // Game 1, backwards:
  //   t=3: delta = 2 + 0.9 * -1.0 - 1.0 = 0.1; A = 0.1
  //   t=2: cut: delta = -1 + 0.9 * 5.0 - 2.0 = 1.5; A = 1.5 (nothing flows in)
  //   t=1: delta = 1 + 0.9 * 2.0 - 0.0 = 2.8;  A = 2.8 + 0.72 * 1.5 = 3.88
  //   t=0: delta = 0 + 0.9 * 0.0 - 1.0 = -1.0; A = -1.0 + 0.72 * 3.88 = 1.7936
  const double expected_adv[4][2] = {
      {2.12, 1.7936}, {1.0, 3.88}, {6.684, 1.5}, {4.7, 0.1}};
  const double value[4][2] = {{0.5, 1.0}, {1.0, 0.0}, {1.5, 2.0}, {2.0, 1.0}};
  ASSERT_EQ(gae.advantages.sizes(), torch::IntArrayRef({4, 2}));
  ASSERT_EQ(gae.returns.sizes(), torch::IntArrayRef({4, 2}));
  EXPECT_EQ(gae.advantages.scalar_type(), torch::kFloat);
  auto adv = gae.advantages.accessor<float, 2>();
  auto ret = gae.returns.accessor<float, 2>();
  for (int t = 0; t < 4; ++t) {
    for (int n = 0; n < 2; ++n) {
      EXPECT_NEAR(adv[t][n], expected_adv[t][n], kTol) << t << "," << n;
      EXPECT_NEAR(ret[t][n], expected_adv[t][n] + value[t][n], kTol)
          << t << "," << n;
    }
  }
}

TEST(PpoGae, FiveStepsDoneAtLastStepAndDoneWinsOverTruncation) {
  // T = 5, N = 1, gamma 0.5, lambda 0.5 (0.25). Done after step 4 (the last):
  // next_value must be ignored. Step 1 is both done and truncated: done wins
  // (no bootstrap, the truncation value is ignored).
  const torch::Tensor rewards = F({1, 1, 1, 1, 1}, 5, 1);
  const torch::Tensor values = F({0, 0, 0, 0, 0}, 5, 1);
  const torch::Tensor dones = F({0, 1, 0, 0, 1}, 5, 1);
  const torch::Tensor truncated = F({0, 1, 0, 0, 0}, 5, 1);
  const torch::Tensor trunc_values = F({7, 7, 7, 7, 7}, 5, 1);
  const GaeResult gae = ComputeGae(rewards, values, dones, truncated,
                                   trunc_values, F1({100}), 0.5, 0.5);
  //   t=4: done: delta = 1; A = 1
  //   t=3: delta = 1 + 0.5 * 0 - 0 = 1; A = 1 + 0.25 * 1 = 1.25
  //   t=2: delta = 1; A = 1 + 0.25 * 1.25 = 1.3125
  //   t=1: done: delta = 1; A = 1
  //   t=0: delta = 1; A = 1 + 0.25 * 1 = 1.25
  const double expected[5] = {1.25, 1.0, 1.3125, 1.25, 1.0};
  for (int t = 0; t < 5; ++t) {
    EXPECT_NEAR(gae.advantages[t][0].item<float>(), expected[t], kTol) << t;
  }
}

TEST(PpoGae, UndefinedTruncationMeansNone) {
  GaeExample ex;
  const torch::Tensor none = torch::zeros({4, 2});
  const GaeResult a = ComputeGae(ex.rewards, ex.values, ex.dones, none,
                                 ex.truncation_values, ex.next_value, 0.9, 0.8);
  const GaeResult b =
      ComputeGae(ex.rewards, ex.values, ex.dones, torch::Tensor(),
                 torch::Tensor(), ex.next_value, 0.9, 0.8);
  EXPECT_TRUE(torch::equal(a.advantages, b.advantages));
  EXPECT_TRUE(torch::equal(a.returns, b.returns));
}

TEST(PpoGae, GammaLambdaOneIsRewardToGoMinusValue) {
  // gamma = lambda = 1: A_t = sum_{k >= t in the episode} r_k (+ bootstrap
  // at a cut or at the rollout end) - V(s_t).
  torch::manual_seed(3);
  const int64_t t_len = 5, n = 2;
  const torch::Tensor rewards = torch::randn({t_len, n});
  const torch::Tensor values = torch::randn({t_len, n});
  torch::Tensor dones = torch::zeros({t_len, n});
  dones[1][1] = 1;  // game 1: episode end after step 1
  torch::Tensor truncated = torch::zeros({t_len, n});
  truncated[2][0] = 1;  // game 0: cut after step 2, bootstrap 0.75
  torch::Tensor trunc_values = torch::zeros({t_len, n});
  trunc_values[2][0] = 0.75;
  const torch::Tensor next_value = F1({0.25, -0.5});
  const GaeResult gae = ComputeGae(rewards, values, dones, truncated,
                                   trunc_values, next_value, 1.0, 1.0);
  auto r = rewards.accessor<float, 2>();
  auto v = values.accessor<float, 2>();
  // Reward-to-go, written out per game.
  std::vector<std::vector<double>> to_go(t_len, std::vector<double>(n));
  // Game 0: steps 0..2 end in a cut (0.75); steps 3..4 run to the end (0.25).
  to_go[4][0] = r[4][0] + 0.25;
  to_go[3][0] = r[3][0] + to_go[4][0];
  to_go[2][0] = r[2][0] + 0.75;
  to_go[1][0] = r[1][0] + to_go[2][0];
  to_go[0][0] = r[0][0] + to_go[1][0];
  // Game 1: steps 0..1 end by the rules; steps 2..4 run to the end (-0.5).
  to_go[4][1] = r[4][1] - 0.5;
  to_go[3][1] = r[3][1] + to_go[4][1];
  to_go[2][1] = r[2][1] + to_go[3][1];
  to_go[1][1] = r[1][1];
  to_go[0][1] = r[0][1] + to_go[1][1];
  for (int t = 0; t < t_len; ++t) {
    for (int i = 0; i < n; ++i) {
      EXPECT_NEAR(gae.advantages[t][i].item<float>(), to_go[t][i] - v[t][i],
                  kTol);
      EXPECT_NEAR(gae.returns[t][i].item<float>(), to_go[t][i], kTol);
    }
  }
}

// ---------------------------------------------------------- PPO loss ----

proto::PpoConfig LossConfig(bool norm_adv, bool clip_value_loss) {
  proto::PpoConfig config;
  config.set_clip_coef(0.2);
  config.set_norm_adv(norm_adv);
  config.set_clip_value_loss(clip_value_loss);
  config.set_ent_coef(0.01);
  config.set_vf_coef(0.5);
  return config;
}

// Four samples, clip 0.2. Ratios 1.5, 0.5, 1.5, 0.9 with advantages 1, -2,
// -1, 0.5: sample 0 is clipped above (A > 0), sample 1 clipped below (A < 0),
// sample 2 is outside the range but the unclipped term is the pessimistic
// one (A < 0), sample 3 is inside.
struct LossExample {
  torch::Tensor new_log_probs =
      F1({std::log(1.5f), std::log(0.5f), std::log(1.5f), std::log(0.9f)})
          .set_requires_grad(true);
  torch::Tensor entropy = F1({1.0, 2.0, 0.5, 0.5});
  torch::Tensor new_values = F1({1.5, 0.1, 1.0, -1.0});
  torch::Tensor old_log_probs = F1({0, 0, 0, 0});
  torch::Tensor old_values = F1({1.0, 0.0, 2.0, -1.0});
  torch::Tensor advantages = F1({1.0, -2.0, -1.0, 0.5});
  torch::Tensor returns = F1({2.0, 1.0, 1.0, 0.0});

  PpoLoss Compute(const proto::PpoConfig& config) const {
    return ComputePpoLoss(new_log_probs, entropy, new_values, old_log_probs,
                          old_values, advantages, returns, config);
  }
};

// approx_kl = mean((r - 1) - log r).
double ExpectedApproxKl() {
  return ((0.5 - std::log(1.5)) + (-0.5 - std::log(0.5)) +
          (0.5 - std::log(1.5)) + (-0.1 - std::log(0.9))) /
         4.0;
}

TEST(PpoGae, PerStepDiscountsMatchTheScalarOnesAndACurriculumSwitch) {
  torch::manual_seed(3);
  const torch::Tensor rewards = torch::randn({5, 2});
  const torch::Tensor values = torch::randn({5, 2});
  const torch::Tensor dones = torch::zeros({5, 2});
  const torch::Tensor next_value = torch::randn({2});
  const double g = 0.9, l = 0.8;
  const GaeResult scalar =
      ComputeGae(rewards, values, dones, {}, {}, next_value, g, l);
  const GaeResult per_step =
      ComputeGae(rewards, values, dones, {}, {}, next_value,
                 std::vector<double>(5, g), std::vector<double>(5, l));
  EXPECT_TRUE(torch::equal(scalar.advantages, per_step.advantages));
  // Dense (g, l) for steps 0-1, sparse (1, 1) from step 2 on: each step
  // discounts with its own phase.
  const GaeResult sw = ComputeGae(rewards, values, dones, {}, {}, next_value,
                                  {g, g, 1.0, 1.0, 1.0}, {l, l, 1.0, 1.0, 1.0});
  for (int n = 0; n < 2; ++n) {
    auto r = [&](int t) { return rewards[t][n].item<double>(); };
    auto v = [&](int t) { return values[t][n].item<double>(); };
    const double a4 = r(4) + next_value[n].item<double>() - v(4);
    const double a3 = r(3) + v(4) - v(3) + a4;
    const double a2 = r(2) + v(3) - v(2) + a3;
    const double a1 = r(1) + g * v(2) - v(1) + g * l * a2;
    const double a0 = r(0) + g * v(1) - v(0) + g * l * a1;
    const std::vector<double> expected = {a0, a1, a2, a3, a4};
    for (int t = 0; t < 5; ++t) {
      EXPECT_NEAR(sw.advantages[t][n].item<double>(), expected[t], 1e-5)
          << "t " << t << " n " << n;
    }
  }
}

TEST(ValueNormalizerTest, DebiasedMovingMoments) {
  ValueNormalizer norm(0.5);
  EXPECT_EQ(norm.mean(), 0.0);  // identity before the first batch
  EXPECT_EQ(norm.std(), 1.0);
  ASSERT_TRUE(norm.Update(torch::tensor({1.0, 3.0})).ok());
  // The first batch exactly: mean 2, population std 1.
  EXPECT_DOUBLE_EQ(norm.mean(), 2.0);
  EXPECT_DOUBLE_EQ(norm.std(), 1.0);
  ASSERT_TRUE(norm.Update(torch::tensor({5.0, 5.0})).ok());
  // mean = (0.25 * 2 + 0.5 * 5) / 0.75 = 4; E[x^2] = (0.25 * 5 + 0.5 * 25) /
  // 0.75 = 18.333..., var = 2.333...
  EXPECT_NEAR(norm.mean(), 4.0, 1e-12);
  EXPECT_NEAR(norm.std(), std::sqrt(18.0 + 1.0 / 3.0 - 16.0), 1e-12);
  const torch::Tensor x = torch::tensor({-1.0f, 0.5f, 7.0f});
  EXPECT_TRUE(torch::allclose(norm.Denormalize(norm.Normalize(x)), x));
  // Constant returns: std floored, not zero.
  ValueNormalizer flat(0.9);
  ASSERT_TRUE(flat.Update(torch::full({4}, 3.0)).ok());
  EXPECT_EQ(flat.std(), ValueNormalizer::kMinStd);
  // A diverged batch is refused and changes nothing.
  const ValueNormalizer::Moments before = norm.moments();
  EXPECT_FALSE(norm.Update(torch::tensor({1.0, std::nan("")})).ok());
  EXPECT_FALSE(norm.Update(torch::zeros({0})).ok());
  EXPECT_EQ(norm.moments().mean, before.mean);
  EXPECT_TRUE(ValueNormalizer::ValidateMoments(before).ok());
  EXPECT_FALSE(ValueNormalizer::ValidateMoments({0, -1, 0.5}).ok());
  EXPECT_FALSE(ValueNormalizer::ValidateMoments({0, 1, 2}).ok());
}

TEST(PpoLoss, HandComputedWithoutAdvantageNormalisation) {
  LossExample ex;
  const PpoLoss loss = ex.Compute(LossConfig(false, true));
  // Policy terms max(-A r, -A clip(r)):
  //   s0: max(-1.5, -1.2) = -1.2;  s1: max(1.0, 1.6) = 1.6
  //   s2: max(1.5, 1.2) = 1.5;     s3: max(-0.45, -0.45) = -0.45
  const double policy = (-1.2 + 1.6 + 1.5 - 0.45) / 4.0;  // 0.3625
  // Value terms max((V - R)^2, (oldV + clip(V - oldV) - R)^2):
  //   s0: max(0.25, (1.2 - 2)^2 = 0.64) = 0.64
  //   s1: max(0.81, (0.1 - 1)^2 = 0.81) = 0.81
  //   s2: max(0, (1.8 - 1)^2 = 0.64) = 0.64
  //   s3: max(1, 1) = 1
  const double value = 0.5 * (0.64 + 0.81 + 0.64 + 1.0) / 4.0;  // 0.38625
  const double entropy = (1.0 + 2.0 + 0.5 + 0.5) / 4.0;
  EXPECT_NEAR(loss.policy_loss.item<double>(), policy, kTol);
  EXPECT_NEAR(loss.value_loss.item<double>(), value, kTol);
  EXPECT_NEAR(loss.entropy.item<double>(), entropy, kTol);
  EXPECT_NEAR(loss.approx_kl.item<double>(), ExpectedApproxKl(), kTol);
  EXPECT_NEAR(loss.clip_fraction.item<double>(), 0.75, kTol);
  EXPECT_NEAR(loss.total.item<double>(), policy - 0.01 * entropy + 0.5 * value,
              kTol);  // 0.545625

  // The clipped samples get no policy gradient; the others -A r / 4.
  loss.policy_loss.backward();
  const torch::Tensor grad = ex.new_log_probs.grad();
  EXPECT_NEAR(grad[0].item<double>(), 0.0, kTol);
  EXPECT_NEAR(grad[1].item<double>(), 0.0, kTol);
  EXPECT_NEAR(grad[2].item<double>(), 1.0 * 1.5 / 4.0, kTol);
  EXPECT_NEAR(grad[3].item<double>(), -0.5 * 0.9 / 4.0, kTol);
}

TEST(PpoLoss, HandComputedWithAdvantageNormalisation) {
  LossExample ex;
  const PpoLoss loss = ex.Compute(LossConfig(true, true));
  // mean(A) = (1 - 2 - 1 + 0.5) / 4 = -0.375; deviations 1.375, -1.625,
  // -0.625, 0.875; squares sum 5.6875; unbiased std sqrt(5.6875 / 3).
  const double sd = std::sqrt(5.6875 / 3.0) + 1e-8;
  const double a0 = 1.375 / sd, a1 = -1.625 / sd, a2 = -0.625 / sd,
               a3 = 0.875 / sd;
  // The signs are unchanged, so the same terms win as without normalisation.
  const double policy = (-a0 * 1.2 + -a1 * 0.8 + -a2 * 1.5 + -a3 * 0.9) / 4.0;
  const double value = 0.5 * (0.64 + 0.81 + 0.64 + 1.0) / 4.0;
  EXPECT_NEAR(loss.policy_loss.item<double>(), policy, kTol);
  EXPECT_NEAR(loss.value_loss.item<double>(), value, kTol);
  EXPECT_NEAR(loss.entropy.item<double>(), 1.0, kTol);
  EXPECT_NEAR(loss.approx_kl.item<double>(), ExpectedApproxKl(), kTol);
  EXPECT_NEAR(loss.clip_fraction.item<double>(), 0.75, kTol);
  EXPECT_NEAR(loss.total.item<double>(), policy - 0.01 * 1.0 + 0.5 * value,
              kTol);
}

TEST(PpoLoss, UnclippedValueLoss) {
  LossExample ex;
  const PpoLoss loss = ex.Compute(LossConfig(false, false));
  // 0.5 mean((V - R)^2) = 0.5 (0.25 + 0.81 + 0 + 1) / 4 = 0.2575.
  const double value = 0.5 * (0.25 + 0.81 + 0.0 + 1.0) / 4.0;
  EXPECT_NEAR(loss.value_loss.item<double>(), value, kTol);
  EXPECT_NEAR(loss.total.item<double>(), 0.3625 - 0.01 * 1.0 + 0.5 * value,
              kTol);
}

TEST(PpoLoss, OneSampleMinibatchStaysFinite) {
  const proto::PpoConfig config = LossConfig(true, true);
  const PpoLoss loss = ComputePpoLoss(F1({0.1f}), F1({1.0}), F1({0.5}), F1({0}),
                                      F1({0.4}), F1({2.0}), F1({1.0}), config);
  EXPECT_TRUE(std::isfinite(loss.total.item<double>()));
}

// ------------------------------------------------------ learning rate ----

TEST(PpoLearningRate, LinearAnneal) {
  proto::PpoConfig config;
  config.set_learning_rate(1e-3);
  config.set_anneal_env_steps(1000);
  EXPECT_DOUBLE_EQ(AnnealedLearningRate(config, 0), 1e-3);
  EXPECT_DOUBLE_EQ(AnnealedLearningRate(config, 250), 7.5e-4);
  EXPECT_DOUBLE_EQ(AnnealedLearningRate(config, 500), 5e-4);
  EXPECT_DOUBLE_EQ(AnnealedLearningRate(config, 1000), 0.0);
  EXPECT_DOUBLE_EQ(AnnealedLearningRate(config, 5000), 0.0);
}

TEST(PpoLearningRate, ZeroAnnealIsConstant) {
  proto::PpoConfig config;
  config.set_learning_rate(2.5e-4);
  config.set_anneal_env_steps(0);
  EXPECT_DOUBLE_EQ(AnnealedLearningRate(config, 0), 2.5e-4);
  EXPECT_DOUBLE_EQ(AnnealedLearningRate(config, 123456789), 2.5e-4);
}

// ---------------------------------------------------- rollout storage ----

TEST(PpoRolloutStorage, InsertMakeBatchRoundTrip) {
  const int64_t t_len = 3, n = 2, c = 2, h = 2, w = 3, cells = h * w;
  RolloutStorage storage(t_len, n, c, h, w);
  EXPECT_EQ(storage.num_steps(), t_len);
  EXPECT_EQ(storage.num_envs(), n);
  for (int64_t t = 0; t < t_len; ++t) {
    // Everything for (t, n) encodes k = t * N + n.
    const torch::Tensor k =
        torch::arange(n, torch::kLong) + t * n;  // [N] = t*N + n
    const torch::Tensor obs =
        (k.to(torch::kFloat) * 100).view({n, 1, 1, 1}) +
        torch::arange(c * h * w, torch::kFloat).view({1, c, h, w});
    const torch::Tensor robot_mask = (k.view({n, 1}) | (int64_t{1} << 21)) +
                                     torch::zeros({n, cells}, torch::kLong);
    const torch::Tensor factory_mask =
        (k.view({n, 1}) % 16) + torch::zeros({n, cells}, torch::kLong);
    nn::SampledActions actions;
    actions.robot = (k.view({n, 1, 1}) + torch::arange(5, torch::kLong)) % 6 +
                    torch::zeros({n, cells, 5}, torch::kLong);
    actions.factory =
        (k.view({n, 1}) % 4) + torch::zeros({n, cells}, torch::kLong);
    const torch::Tensor kf = k.to(torch::kFloat);
    storage.Insert(t, obs, robot_mask, factory_mask, actions, kf + 0.5,
                   kf + 0.25, kf + 0.125, (k % 2 == 0), (k % 3 == 0), kf - 0.5);
  }
  EXPECT_EQ(storage.robot_mask.scalar_type(), kRobotMaskDtype);
  EXPECT_EQ(storage.factory_mask.scalar_type(), kFactoryMaskDtype);
  EXPECT_EQ(storage.robot_actions.scalar_type(), kActionDtype);

  GaeResult gae;
  gae.advantages = torch::arange(t_len * n, torch::kFloat).view({t_len, n}) * 2;
  gae.returns = torch::arange(t_len * n, torch::kFloat).view({t_len, n}) * 3;
  const PpoBatch batch = MakeBatch(storage, gae);
  const int64_t b = t_len * n;
  ASSERT_EQ(batch.obs.sizes(), torch::IntArrayRef({b, c, h, w}));
  ASSERT_EQ(batch.robot_mask.sizes(), torch::IntArrayRef({b, cells}));
  ASSERT_EQ(batch.factory_mask.sizes(), torch::IntArrayRef({b, cells}));
  ASSERT_EQ(batch.actions.robot.sizes(), torch::IntArrayRef({b, cells, 5}));
  ASSERT_EQ(batch.actions.factory.sizes(), torch::IntArrayRef({b, cells}));
  ASSERT_EQ(batch.old_log_probs.sizes(), torch::IntArrayRef({b}));
  for (int64_t t = 0; t < t_len; ++t) {
    for (int64_t i = 0; i < n; ++i) {
      const int64_t k = t * n + i;  // the row of (t, i)
      EXPECT_TRUE(torch::equal(
          batch.obs[k],
          torch::arange(c * h * w, torch::kFloat).view({c, h, w}) + 100 * k));
      EXPECT_TRUE(torch::equal(
          batch.robot_mask[k].to(torch::kLong),
          torch::full({cells}, k | (int64_t{1} << 21), torch::kLong)));
      EXPECT_TRUE(torch::equal(batch.factory_mask[k].to(torch::kLong),
                               torch::full({cells}, k % 16, torch::kLong)));
      EXPECT_TRUE(torch::equal(
          batch.actions.robot[k].to(torch::kLong),
          ((torch::arange(5, torch::kLong) + k) % 6).expand({cells, 5})));
      EXPECT_TRUE(torch::equal(batch.actions.factory[k].to(torch::kLong),
                               torch::full({cells}, k % 4, torch::kLong)));
      EXPECT_FLOAT_EQ(batch.old_log_probs[k].item<float>(), k + 0.5f);
      EXPECT_FLOAT_EQ(batch.old_values[k].item<float>(), k + 0.25f);
      EXPECT_FLOAT_EQ(batch.advantages[k].item<float>(), 2.0f * k);
      EXPECT_FLOAT_EQ(batch.returns[k].item<float>(), 3.0f * k);
      // Per-step scalars that stay in the storage.
      EXPECT_FLOAT_EQ(storage.rewards[t][i].item<float>(), k + 0.125f);
      EXPECT_FLOAT_EQ(storage.dones[t][i].item<float>(), k % 2 == 0 ? 1 : 0);
      EXPECT_FLOAT_EQ(storage.truncated[t][i].item<float>(),
                      k % 3 == 0 ? 1 : 0);
      EXPECT_FLOAT_EQ(storage.truncation_values[t][i].item<float>(), k - 0.5f);
    }
  }
}

// -------------------------------------------------------------- update ----

nn::ModelShape TinyShape() {
  nn::ModelShape shape;
  shape.in_channels = 3;
  shape.height = 4;
  shape.width = 4;
  shape.stage_channels = {8};
  shape.blocks_per_stage = 1;
  shape.se_reduction = 4;
  shape.head_hidden = 8;
  shape.critic_hidden = 8;
  return shape;
}

// A batch of T x N = 4 x 4 samples collected with `net` (so old log-probs
// and values are the net's own: ratio 1 at the start), random advantages
// and returns; built through RolloutStorage + MakeBatch.
PpoBatch CollectBatch(nn::PolicyNet& net, int64_t t_len = 4, int64_t n = 4) {
  const nn::ModelShape& shape = net->shape();
  const int64_t cells = shape.height * shape.width;
  RolloutStorage storage(t_len, n, shape.in_channels, shape.height,
                         shape.width);
  torch::NoGradGuard no_grad;
  for (int64_t t = 0; t < t_len; ++t) {
    const torch::Tensor obs =
        torch::randn({n, shape.in_channels, shape.height, shape.width});
    // About half the cells hold an own robot (all 22 bits allowed), a
    // quarter an own factory (all 4 actions allowed).
    const torch::Tensor robot_mask =
        (torch::rand({n, cells}) < 0.5).to(torch::kLong) *
        ((int64_t{1} << 22) - 1);
    const torch::Tensor factory_mask =
        (torch::rand({n, cells}) < 0.25).to(torch::kLong) * 15;
    const nn::PolicyOutput out = net->forward(obs);
    const nn::SampledActions actions = nn::SampleActions(
        out.robot_logits, out.factory_logits, robot_mask, factory_mask);
    const nn::ActionEvaluation eval =
        nn::EvaluateActions(out.robot_logits, out.factory_logits, robot_mask,
                            factory_mask, actions);
    const torch::Tensor zeros = torch::zeros({n});
    storage.Insert(t, obs, robot_mask, factory_mask, actions, eval.log_prob,
                   out.value, torch::randn({n}), zeros, zeros, zeros);
  }
  GaeResult gae;
  gae.advantages = torch::randn({t_len, n});
  gae.returns = storage.values + torch::randn({t_len, n});
  return MakeBatch(storage, gae);
}

// The loss of the whole batch under the net's current weights.
double BatchLoss(nn::PolicyNet& net, const PpoBatch& batch,
                 const proto::PpoConfig& config) {
  torch::NoGradGuard no_grad;
  const nn::PolicyOutput out = net->forward(batch.obs);
  nn::SampledActions actions{batch.actions.robot.to(torch::kLong),
                             batch.actions.factory.to(torch::kLong)};
  const nn::ActionEvaluation eval = nn::EvaluateActions(
      out.robot_logits, out.factory_logits, batch.robot_mask.to(torch::kLong),
      batch.factory_mask.to(torch::kLong), actions,
      config.sum_all_components());
  return ComputePpoLoss(eval.log_prob, eval.entropy, out.value,
                        batch.old_log_probs, batch.old_values, batch.advantages,
                        batch.returns, config)
      .total.item<double>();
}

proto::PpoConfig UpdateConfig(int64_t batch_size) {
  proto::PpoConfig config;
  config.set_clip_coef(0.2);
  config.set_update_epochs(1);
  config.set_minibatch_size(static_cast<int32_t>(batch_size));
  config.set_ent_coef(0.01);
  config.set_vf_coef(0.5);
  config.set_max_grad_norm(100.0);
  config.set_norm_adv(true);
  config.set_clip_value_loss(true);
  return config;
}

std::vector<torch::Tensor> CloneParams(nn::PolicyNet& net) {
  std::vector<torch::Tensor> out;
  for (const torch::Tensor& p : net->parameters()) {
    out.push_back(p.detach().clone());
  }
  return out;
}

double MaxAbsChange(nn::PolicyNet& net,
                    const std::vector<torch::Tensor>& before) {
  const std::vector<torch::Tensor> params = net->parameters();
  double change = 0;
  for (size_t i = 0; i < params.size(); ++i) {
    change = std::max(
        change, (params[i].detach() - before[i]).abs().max().item<double>());
  }
  return change;
}

double GradNorm(nn::PolicyNet& net) {
  double sq = 0;
  for (const torch::Tensor& p : net->parameters()) {
    if (p.grad().defined()) sq += p.grad().pow(2).sum().item<double>();
  }
  return std::sqrt(sq);
}

TEST(PopArtTest, RescalingPreservesTheDenormalisedValues) {
  torch::manual_seed(4);
  nn::PolicyNet net(TinyShape());
  const torch::Tensor obs = torch::randn({6, 3, 4, 4});
  ValueNormalizer norm(0.9);
  ASSERT_TRUE(norm.Update(torch::randn({32}) * 3 + 1).ok());
  const torch::Tensor before =
      norm.Denormalize(net->forward(obs).value).detach();
  const double old_mean = norm.mean(), old_std = norm.std();
  ASSERT_TRUE(norm.Update(torch::randn({32}) * 10 - 4).ok());
  ASSERT_NE(norm.std(), old_std);
  net->RescaleValueOutput(old_std / norm.std(),
                          (old_mean - norm.mean()) / norm.std());
  const torch::Tensor after =
      norm.Denormalize(net->forward(obs).value).detach();
  EXPECT_TRUE(torch::allclose(after, before, 1e-4, 1e-4)) << before << after;
}

TEST(PpoUpdate, OneUpdateLowersTheLossOnAFixedBatch) {
  torch::manual_seed(0);
  nn::PolicyNet net(TinyShape());
  const PpoBatch batch = CollectBatch(net);
  const int64_t b = batch.obs.size(0);
  // One epoch, one minibatch = the whole batch: the update's loss is the
  // batch loss whatever the shuffle (advantages normalised over it all).
  const proto::PpoConfig config = UpdateConfig(b);
  torch::optim::Adam optimizer(net->parameters(),
                               torch::optim::AdamOptions(1e-3).eps(1e-5));
  at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(7);

  const double before = BatchLoss(net, batch, config);
  const std::vector<torch::Tensor> weights = CloneParams(net);
  const UpdateStats stats = PpoUpdate(net, optimizer, batch, config, gen).value();
  const double after = BatchLoss(net, batch, config);

  EXPECT_EQ(stats.minibatches, 1);
  EXPECT_NEAR(stats.total_loss, before, 1e-5);
  EXPECT_NEAR(stats.approx_kl, 0.0, 1e-6);  // ratio 1 at the start
  EXPECT_NEAR(stats.clip_fraction, 0.0, 1e-9);
  EXPECT_GT(stats.grad_norm, 0.0);
  EXPECT_GT(stats.entropy, 0.0);
  EXPECT_LT(after, before);
  EXPECT_GT(MaxAbsChange(net, weights), 1e-4);
}

PpoBatch Concat(const PpoBatch& a, const PpoBatch& b) {
  PpoBatch c;
  c.obs = torch::cat({a.obs, b.obs});
  c.robot_mask = torch::cat({a.robot_mask, b.robot_mask});
  c.factory_mask = torch::cat({a.factory_mask, b.factory_mask});
  c.actions.robot = torch::cat({a.actions.robot, b.actions.robot});
  c.actions.factory = torch::cat({a.actions.factory, b.actions.factory});
  c.old_log_probs = torch::cat({a.old_log_probs, b.old_log_probs});
  c.old_values = torch::cat({a.old_values, b.old_values});
  c.advantages = torch::cat({a.advantages, b.advantages});
  c.returns = torch::cat({a.returns, b.returns});
  return c;
}

// Two data-parallel ranks, each with half the data, take the step one
// process takes on all of it (the mean loss of two equal halves is the mean
// over the whole; advantages unnormalised, which is per minibatch), and end
// bit-identical to each other.
TEST(PpoUpdate, TwoRanksStepAsOneProcessOnTheWholeBatch) {
  std::vector<nn::PolicyNet> nets;
  for (int i = 0; i < 3; ++i) {
    torch::manual_seed(5);
    nets.emplace_back(TinyShape());
  }
  const PpoBatch halves[2] = {CollectBatch(nets[0]), CollectBatch(nets[0])};
  proto::PpoConfig config = UpdateConfig(halves[0].obs.size(0));
  config.set_norm_adv(false);
  config.set_update_epochs(2);

  std::vector<absl::StatusOr<UpdateStats>> stats =
      testing::OnRanks<UpdateStats>(
          2, [&](int r, Collectives& c) -> absl::StatusOr<UpdateStats> {
            torch::optim::Adam optimizer(
                nets[r]->parameters(),
                torch::optim::AdamOptions(1e-3).eps(1e-5));
            at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(7 + r);
            return PpoUpdate(nets[r], optimizer, halves[r], config, gen,
                             nullptr, &c);
          });
  const absl::StatusOr<UpdateStats>&s0 = stats[0], &s1 = stats[1];
  ASSERT_TRUE(s0.ok()) << s0.status();
  ASSERT_TRUE(s1.ok()) << s1.status();

  const std::vector<torch::Tensor> start = CloneParams(nets[2]);
  proto::PpoConfig whole = config;
  whole.set_minibatch_size(2 * config.minibatch_size());
  torch::optim::Adam optimizer(nets[2]->parameters(),
                               torch::optim::AdamOptions(1e-3).eps(1e-5));
  at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(7);
  const UpdateStats one =
      PpoUpdate(nets[2], optimizer, Concat(halves[0], halves[1]), whole, gen)
          .value();

  EXPECT_EQ(s0->minibatches, 2);
  EXPECT_EQ(s0->total_loss, s1->total_loss);
  EXPECT_NEAR(s0->total_loss, one.total_loss, 1e-5);
  const auto p0 = nets[0]->parameters(), p1 = nets[1]->parameters(),
             p2 = nets[2]->parameters();
  double gap = 0;
  for (size_t i = 0; i < p0.size(); ++i) {
    EXPECT_TRUE(torch::equal(p0[i], p1[i])) << "parameter " << i;
    gap = std::max(gap, (p0[i] - p2[i]).abs().max().item<double>());
  }
  EXPECT_LT(gap, 1e-5);
  EXPECT_GT(MaxAbsChange(nets[2], start), 1e-4);  // a real step
}

TEST(PpoUpdate, GradNormIsClipped) {
  torch::manual_seed(1);
  nn::PolicyNet net(TinyShape());
  const PpoBatch batch = CollectBatch(net);
  const int64_t b = batch.obs.size(0);
  nn::PolicyNet twin(TinyShape());
  {
    torch::NoGradGuard no_grad;
    const auto src = net->parameters();
    auto dst = twin->parameters();
    for (size_t i = 0; i < src.size(); ++i) dst[i].copy_(src[i]);
  }
  const std::vector<torch::Tensor> weights = CloneParams(net);
  const double lr = 1e-3;

  proto::PpoConfig loose = UpdateConfig(b);
  loose.set_max_grad_norm(1e6);
  torch::optim::Adam opt_loose(net->parameters(),
                               torch::optim::AdamOptions(lr).eps(1e-5));
  at::Generator gen1 = at::make_generator<at::CPUGeneratorImpl>(7);
  const UpdateStats s_loose = PpoUpdate(net, opt_loose, batch, loose, gen1).value();
  const double change_loose = MaxAbsChange(net, weights);

  proto::PpoConfig tight = loose;
  tight.set_max_grad_norm(1e-9);
  torch::optim::Adam opt_tight(twin->parameters(),
                               torch::optim::AdamOptions(lr).eps(1e-5));
  at::Generator gen2 = at::make_generator<at::CPUGeneratorImpl>(7);
  const UpdateStats s_tight = PpoUpdate(twin, opt_tight, batch, tight, gen2).value();
  const double change_tight = MaxAbsChange(twin, weights);

  // The reported norm is the one before clipping: the same for both.
  EXPECT_GT(s_tight.grad_norm, 1e-6);
  EXPECT_NEAR(s_tight.grad_norm, s_loose.grad_norm, 1e-4 * s_loose.grad_norm);
  // The gradients left in the tight net were scaled down to the limit.
  EXPECT_LE(GradNorm(twin), 1e-9 * 1.01);
  EXPECT_NEAR(GradNorm(net), s_loose.grad_norm, 1e-4 * s_loose.grad_norm);
  // Adam's first step is about lr per weight for gradients >> eps, and
  // lr * |g| / eps for a clipped gradient far below eps.
  EXPECT_GT(change_loose, 0.5 * lr);
  EXPECT_LT(change_tight, 1e-2 * lr);
}

TEST(PpoUpdate, CountsMinibatchesIncludingThePartialLast) {
  torch::manual_seed(2);
  nn::PolicyNet net(TinyShape());
  const PpoBatch batch = CollectBatch(net);   // 16 samples
  proto::PpoConfig config = UpdateConfig(5);  // 5 + 5 + 5 + 1
  config.set_update_epochs(2);
  torch::optim::Adam optimizer(net->parameters(),
                               torch::optim::AdamOptions(1e-3).eps(1e-5));
  at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(11);
  const UpdateStats stats = PpoUpdate(net, optimizer, batch, config, gen).value();
  EXPECT_EQ(stats.minibatches, 8);
  EXPECT_TRUE(std::isfinite(stats.total_loss));
  EXPECT_TRUE(std::isfinite(stats.grad_norm));
  EXPECT_GE(stats.clip_fraction, 0.0);
  EXPECT_LE(stats.clip_fraction, 1.0);
}

TEST(PpoUpdate, ExplainedVarianceOverTheBatch) {
  torch::manual_seed(4);
  nn::PolicyNet net(TinyShape());
  PpoBatch batch = CollectBatch(net, 2, 2);
  batch.returns = F1({1, 2, 3, 4});
  batch.old_values = F1({1, 2, 3, 5});
  proto::PpoConfig config = UpdateConfig(4);
  config.set_update_epochs(0);  // statistics only
  torch::optim::Adam optimizer(net->parameters(),
                               torch::optim::AdamOptions(1e-3));
  at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(1);
  const UpdateStats stats = PpoUpdate(net, optimizer, batch, config, gen).value();
  // Var[R] = 1.25; R - V = (0, 0, 0, -1): Var = 0.1875; 1 - 0.15 = 0.85.
  EXPECT_EQ(stats.minibatches, 0);
  EXPECT_NEAR(stats.explained_variance, 0.85, 1e-9);
}

}  // namespace
}  // namespace luxrl::learner
