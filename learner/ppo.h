// PPO for the Gridnet policy (paper-design section 6), independent of where
// the data came from: rollout storage filled step by step, GAE with episode
// ends and truncations, the clipped surrogate / clipped value / entropy
// losses, and an update (epochs x shuffled minibatches, advantage
// normalisation per minibatch, gradient-norm clipping, Adam) that takes a
// batch and a model. The distributed learner will run the same update.
//
// Thread-safety: none; one thread owns a storage, a model and its optimizer.
#ifndef LUXRL_LEARNER_PPO_H_
#define LUXRL_LEARNER_PPO_H_

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/nn/distributions.h"
#include "common/nn/policy_net.h"
#include "proto/config.pb.h"
#include "torch/torch.h"

namespace luxrl::learner {

// GAE(gamma, lambda) over T steps of N parallel episodes, all [T, N] float:
//   rewards[t]     reward after the action at t
//   values[t]      V(s_t) at collection
//   dones[t]       1 when the episode ended by the rules after step t (no
//                  bootstrap: the future is worth 0)
//   truncated[t]   1 when the episode was cut after step t without ending
//                  (bootstrap with truncation_values[t] = V(s_{t+1}) of the
//                  cut episode's last observation); may be undefined = none
//   next_value     [N] V(s_T) for the step after the rollout (bootstrap of
//                  the unfinished episodes)
// Advantages never flow across an episode boundary. Returns = advantages +
// values. Computed on the CPU in double, returned as float.
struct GaeResult {
  torch::Tensor advantages;  // [T, N]
  torch::Tensor returns;     // [T, N]
};
GaeResult ComputeGae(const torch::Tensor& rewards, const torch::Tensor& values,
                     const torch::Tensor& dones, const torch::Tensor& truncated,
                     const torch::Tensor& truncation_values,
                     const torch::Tensor& next_value, double gamma,
                     double lambda);
// The same with gamma and lambda per step ([T] each, CPU), for a rollout
// that straddles a curriculum switch: step t uses gammas[t] to discount
// V(s_{t+1}) and gammas[t] * lambdas[t] to carry the advantage of t + 1.
// With T * N entries each, they are per step and game (index t * N + n: the
// distributed learner's columns hold steps of different games and times).
GaeResult ComputeGae(const torch::Tensor& rewards, const torch::Tensor& values,
                     const torch::Tensor& dones, const torch::Tensor& truncated,
                     const torch::Tensor& truncation_values,
                     const torch::Tensor& next_value,
                     const std::vector<double>& gammas,
                     const std::vector<double>& lambdas);

// Running statistics of the value targets for value normalisation
// (PpoConfig.value_norm): a debiased exponential moving average, over
// updates, of the mean and the mean square of the batch's returns. Before
// the first Update it is the identity (mean 0, std 1). std is floored at
// kMinStd so that constant returns do not blow up the standardised scale.
struct ValueNormMoments {
  double mean = 0, mean_sq = 0, debias = 0;
};

class ValueNormalizer {
 public:
  static constexpr double kMinStd = 1e-2;
  using Moments = ValueNormMoments;
  explicit ValueNormalizer(double beta = 0.99);

  // Folds in one batch of returns (any shape). InvalidArgument, with the
  // statistics unchanged, for an empty batch or non-finite returns (a
  // diverged critic).
  absl::Status Update(const torch::Tensor& returns);
  // The same from a batch's mean and mean square (data-parallel ranks fold
  // in the means over all ranks' batches); InvalidArgument when not finite.
  absl::Status UpdateFromBatchMoments(double batch_mean, double batch_mean_sq);
  // InvalidArgument unless the moments are finite, debias in [0, 1] and
  // mean_sq >= 0 (e.g. from a damaged checkpoint).
  static absl::Status ValidateMoments(const Moments& m);
  double mean() const;
  double std() const;
  torch::Tensor Normalize(const torch::Tensor& x) const;
  torch::Tensor Denormalize(const torch::Tensor& x) const;

  // The raw accumulators, for checkpoints.
  const Moments& moments() const { return moments_; }
  void set_moments(const Moments& m) { moments_ = m; }

 private:
  double beta_;
  Moments moments_;
};

// One rollout: T steps x N learner-controlled games, preallocated on the CPU.
// Planes are float [T, N, C, H, W]. Masks [T, N, H*W] and actions
// [T, N, H*W, 5] / [T, N, H*W] are stored in narrow integer types to save
// memory (11 instead of 64 bytes a cell; the 17 float planes take 68): robot
// mask bits int32 (22 bits), factory mask bits uint8 (4 bits), action indices
// int8 (all < 6). Insert takes any integer dtype (int64 as
// nn::SampleActions gives) and any device; the per-step float inputs may be
// float or bool. log_probs ... truncation_values are float [T, N].
inline constexpr torch::ScalarType kRobotMaskDtype = torch::kInt32;
inline constexpr torch::ScalarType kFactoryMaskDtype = torch::kUInt8;
inline constexpr torch::ScalarType kActionDtype = torch::kInt8;
class RolloutStorage {
 public:
  RolloutStorage(int64_t num_steps, int64_t num_envs, int64_t channels,
                 int64_t height, int64_t width, double gamma = 0.99,
                 double lambda = 0.95);

  // Writes step t (0 <= t < num_steps) for all N games. obs [N, C, H, W],
  // masks [N, H*W], actions [N, H*W, 5] / [N, H*W], log_prob/value/reward/
  // done/truncated/truncation_value [N].
  void Insert(int64_t t, const torch::Tensor& obs,
              const torch::Tensor& robot_mask,
              const torch::Tensor& factory_mask,
              const nn::SampledActions& actions, const torch::Tensor& log_prob,
              const torch::Tensor& value, const torch::Tensor& reward,
              const torch::Tensor& done, const torch::Tensor& truncated,
              const torch::Tensor& truncation_value);

  int64_t num_steps() const { return num_steps_; }
  int64_t num_envs() const { return num_envs_; }

  torch::Tensor obs, robot_mask, factory_mask, robot_actions, factory_actions,
      log_probs, values, rewards, dones, truncated, truncation_values;
  // Discount and GAE lambda of each step's reward (the curriculum's phase
  // when it was collected), [T] or [T * N] (see ComputeGae); the configured
  // ones, [T], until set.
  std::vector<double> gammas, lambdas;

 private:
  int64_t num_steps_;
  int64_t num_envs_;
};

// A flat batch of B samples for the update (after GAE). Masks and actions
// keep the storage's narrow integer dtypes (see RolloutStorage); PpoUpdate
// converts each minibatch to int64 (and moves it to the model's device), so
// call .to(torch::kLong) before handing them to nn:: functions yourself.
struct PpoBatch {
  torch::Tensor obs;            // [B, C, H, W] float
  torch::Tensor robot_mask;     // [B, N] integer bits
  torch::Tensor factory_mask;   // [B, N] integer bits
  nn::SampledActions actions;   // [B, N, 5], [B, N] integer
  torch::Tensor old_log_probs;  // [B]
  torch::Tensor old_values;     // [B]
  torch::Tensor advantages;     // [B]
  torch::Tensor returns;        // [B]
};
// Flattens [T, N] into B = T * N samples: step t of game n is row t * N + n.
// The tensors are views of the storage (no copy), so refilling the storage
// changes the batch.
PpoBatch MakeBatch(const RolloutStorage& storage, const GaeResult& gae);

// The loss of one minibatch and its parts (scalars). With norm_adv the
// advantages are normalised over the minibatch: (A - mean) / (std + 1e-8),
// std unbiased as torch's (a one-sample minibatch is left unnormalised).
// Gradients flow through new_log_probs, entropy and new_values only.
//   ratio = exp(new_log_prob - old_log_prob)
//   policy_loss = mean(max(-A ratio, -A clamp(ratio, 1 - c, 1 + c)))
//   value_loss = 0.5 mean(max((V - R)^2, (old_V + clamp(V - old_V, -c, c)
//                 - R)^2)) with clip_value_loss, else 0.5 mean((V - R)^2)
//   total = policy_loss - ent_coef mean(entropy) + vf_coef value_loss
//   approx_kl = mean((ratio - 1) - log ratio); clip_fraction = mean(|ratio -
//   1| > c)
struct PpoLoss {
  torch::Tensor total, policy_loss, value_loss, entropy, approx_kl,
      clip_fraction;
};
PpoLoss ComputePpoLoss(
    const torch::Tensor& new_log_probs, const torch::Tensor& entropy,
    const torch::Tensor& new_values, const torch::Tensor& old_log_probs,
    const torch::Tensor& old_values, const torch::Tensor& advantages,
    const torch::Tensor& returns, const proto::PpoConfig& config);

// Averages over the minibatches of an update.
struct UpdateStats {
  double policy_loss = 0, value_loss = 0, entropy = 0, approx_kl = 0,
         clip_fraction = 0, total_loss = 0, grad_norm = 0;
  // 1 - Var[returns - old_values] / Var[returns] over the whole batch (the
  // collection-time values, as CleanRL); NaN when Var[returns] == 0.
  double explained_variance = 0;
  // grad_norm is the mean of the total gradient norms before clipping.
  int64_t minibatches = 0;
};

// Data-parallel training (learner ranks, learner/collectives.h): every rank
// runs the same update on its own batch; the hooks make the ranks' results
// identical. nullptr everywhere = one process.
class DataParallel {
 public:
  virtual ~DataParallel() = default;
  virtual int world_size() const = 0;
  // In place: each tensor becomes its mean over the ranks, bit-identical on
  // every rank. All tensors of one call have one dtype.
  virtual absl::Status AverageTensors(std::vector<torch::Tensor>& tensors) = 0;
  // The count every rank uses: the smallest of the ranks' `count`s.
  virtual absl::StatusOr<int64_t> AgreeOnCount(int64_t count) = 0;
};

// The learning rate after `env_steps` with the linear anneal:
// learning_rate * max(0, 1 - env_steps / anneal_env_steps), the constant
// learning_rate when anneal_env_steps <= 0 (negative env_steps count as 0).
double AnnealedLearningRate(const proto::PpoConfig& config, int64_t env_steps);

// update_epochs passes over the batch in shuffled minibatches of
// minibatch_size (the last partial one included), each: forward, loss,
// backward, clip grad norm to max_grad_norm, optimizer step. The caller sets
// the optimizer's learning rate (AnnealedLearningRate). `generator` (a CPU
// generator) shuffles: torch::randperm per epoch. The batch may live on any
// device; minibatches are gathered there and moved to the device of the
// net's parameters. Puts the net in train mode.
//
// With a `value_norm`, the batch's returns and old values are in the
// environment's scale (de-normalised) and the net's value output is read as
// standardised: the value loss (and its clip) compares it with
// value_norm->Normalize(returns / old values). The caller updates the
// statistics (and rescales the value output) before calling.
//
// With `parallel`, the ranks agree on the number of minibatches (the
// smallest), average the gradients of each minibatch before clipping and the
// optimizer step (so replicas stay identical), and average the returned
// statistics (explained_variance stays this rank's). Errors only come from
// `parallel` (a lost peer); the net may then be part-way through the update.
absl::StatusOr<UpdateStats> PpoUpdate(nn::PolicyNet& net,
                                      torch::optim::Adam& optimizer,
                                      const PpoBatch& batch,
                                      const proto::PpoConfig& config,
                                      at::Generator& generator,
                                      const ValueNormalizer* value_norm = nullptr,
                                      DataParallel* parallel = nullptr);

// The learning step of both trainers (train_local and the distributed
// learner), on a filled storage whose values are in the reward's scale:
// GAE with the storage's per-step discounts, bootstrapped with next_value
// [num_envs]; with a value_norm, its statistics move to the batch's returns
// and the critic's output is rescaled so that its de-normalised predictions
// stay what they were (PopArt); the optimizer's learning rate is set to
// learning_rate; then PpoUpdate. InvalidArgument (nothing changed) for
// non-finite returns. With `parallel` the value statistics move to the
// returns of all ranks' batches (equal batch sizes: the mean of the ranks'
// means) and PpoUpdate runs data-parallel.
absl::StatusOr<UpdateStats> LearnFromStorage(
    nn::PolicyNet& net, torch::optim::Adam& optimizer,
    const RolloutStorage& storage, const torch::Tensor& next_value,
    const proto::PpoConfig& config, double learning_rate,
    at::Generator& generator, ValueNormalizer* value_norm,
    DataParallel* parallel = nullptr);

}  // namespace luxrl::learner

#endif  // LUXRL_LEARNER_PPO_H_
