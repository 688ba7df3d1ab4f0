// Acting policies: what picks one player's per-cell actions for a batch of
// games during a rollout. A policy network (NetPolicy) or the uniformly random
// baseline (UniformPolicy); opponents and the learner side use the same
// interface, so the rollout worker does not care which is which.
//
// Thread-safety: a policy is used by one thread at a time (the rollout's).
#ifndef LUXRL_COMMON_ROLLOUT_POLICY_H_
#define LUXRL_COMMON_ROLLOUT_POLICY_H_

#include <functional>
#include <string>

#include "common/nn/distributions.h"
#include "common/nn/policy_net.h"
#include "torch/torch.h"

namespace luxrl::rollout {

// One player's view of B games (CPU tensors): obs float [B, C, H, W], masks
// int64 bits [B, H*W] (common/nn/distributions.h).
struct PlayerBatch {
  torch::Tensor obs, robot_mask, factory_mask;
  int64_t size() const { return obs.size(0); }
};

// What a policy did: the sampled actions, their behaviour log-probabilities
// [B] (nn::EvaluateActions) and the state values [B] in the reward's scale
// (zeros for a policy without a critic).
struct PolicyStep {
  nn::SampledActions actions;
  torch::Tensor log_prob;
  torch::Tensor value;
};

class Policy {
 public:
  virtual ~Policy() = default;
  // Samples actions for every row of `batch` with `generator` (CPU).
  virtual PolicyStep Act(const PlayerBatch& batch,
                         at::Generator& generator) = 0;
  // V(s) [B] for bootstrapping a rollout's last step.
  virtual torch::Tensor Value(const PlayerBatch& batch) = 0;
  virtual std::string Name() const = 0;
};

// A policy network, run without gradient in eval mode. The net is shared
// (PolicyNet is a handle): a learner updating it changes what acts.
// `value_transform` maps the critic's raw output to the reward's scale (value
// normalisation); empty = identity. `sum_all_components` as in
// nn::EvaluateActions.
class NetPolicy final : public Policy {
 public:
  using ValueTransform = std::function<torch::Tensor(const torch::Tensor&)>;
  NetPolicy(nn::PolicyNet net, bool sum_all_components,
            ValueTransform value_transform = {}, std::string name = "net");

  PolicyStep Act(const PlayerBatch& batch, at::Generator& generator) override;
  torch::Tensor Value(const PlayerBatch& batch) override;
  std::string Name() const override { return name_; }

 private:
  nn::PolicyNet net_;
  bool sum_all_components_;
  ValueTransform value_transform_;
  std::string name_;
};

// The uniformly random baseline: every robot draws uniformly among all of
// its allowed actions (each allowed move direction, each allowed transfer
// (direction, amount, resource) combination, pickup, dig, self-destruct and
// NOOP count as one action each), every factory uniformly among its allowed
// actions. Value 0. Log-probabilities are exact for that distribution
// (with sum_all_components they also count the unused components, as for a
// network).
class UniformPolicy final : public Policy {
 public:
  explicit UniformPolicy(bool sum_all_components = false)
      : sum_all_components_(sum_all_components) {}
  PolicyStep Act(const PlayerBatch& batch, at::Generator& generator) override;
  torch::Tensor Value(const PlayerBatch& batch) override;
  std::string Name() const override { return "uniform"; }

 private:
  bool sum_all_components_;
};

// Robot logits [B, 22, H, W] under which the masked per-component sampling of
// nn::SampleActions is uniform over each cell's allowed joint actions: the
// type logit is log(number of allowed actions of that type), every other
// logit 0. `robot_mask` int64 bits [B, H*W].
torch::Tensor UniformRobotLogits(const torch::Tensor& robot_mask,
                                 int64_t height, int64_t width);

}  // namespace luxrl::rollout

#endif  // LUXRL_COMMON_ROLLOUT_POLICY_H_
