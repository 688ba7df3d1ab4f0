#include "common/rollout/policy.h"

#include <utility>

#include "common/rl/spec.h"
#include "common/util/check.h"

namespace luxrl::rollout {
namespace {

// Allowed-bit count of one robot component: [B, N] from bool [B, 22, N].
torch::Tensor ComponentCount(const torch::Tensor& allowed,
                             rl::RobotComponent component) {
  const int c = static_cast<int>(component);
  return allowed
      .slice(1, rl::kRobotComponentOffset[c],
             rl::kRobotComponentOffset[c] + rl::kRobotComponentSize[c])
      .sum(1);
}

}  // namespace

NetPolicy::NetPolicy(nn::PolicyNet net, bool sum_all_components,
                     ValueTransform value_transform, std::string name)
    : net_(std::move(net)),
      sum_all_components_(sum_all_components),
      value_transform_(std::move(value_transform)),
      name_(std::move(name)) {}

PolicyStep NetPolicy::Act(const PlayerBatch& batch, at::Generator& generator) {
  torch::NoGradGuard no_grad;
  net_->eval();
  const nn::PolicyOutput out = net_->forward(batch.obs);
  PolicyStep step;
  step.actions =
      nn::SampleActions(out.robot_logits, out.factory_logits, batch.robot_mask,
                        batch.factory_mask, /*deterministic=*/false, generator);
  step.log_prob = nn::EvaluateActions(out.robot_logits, out.factory_logits,
                                      batch.robot_mask, batch.factory_mask,
                                      step.actions, sum_all_components_)
                      .log_prob;
  step.value = value_transform_ ? value_transform_(out.value) : out.value;
  return step;
}

torch::Tensor NetPolicy::Value(const PlayerBatch& batch) {
  torch::NoGradGuard no_grad;
  net_->eval();
  const torch::Tensor value = net_->forward(batch.obs).value;
  return value_transform_ ? value_transform_(value) : value;
}

torch::Tensor UniformRobotLogits(const torch::Tensor& robot_mask,
                                 int64_t height, int64_t width) {
  LUXRL_CHECK(robot_mask.dim() == 2 && robot_mask.size(1) == height * width);
  const int64_t b = robot_mask.size(0);
  const torch::Tensor allowed =
      nn::ExpandMaskBits(robot_mask, rl::kRobotLogits).to(torch::kFloat);
  using rl::RobotComponent;
  // Joint actions per type: a move is one of the allowed directions, a
  // transfer one of the allowed (direction, amount, resource) triples.
  const torch::Tensor moves =
      ComponentCount(allowed, RobotComponent::kMoveDirection);
  const torch::Tensor transfers =
      ComponentCount(allowed, RobotComponent::kTransferDirection) *
      ComponentCount(allowed, RobotComponent::kAmount) *
      ComponentCount(allowed, RobotComponent::kResource);
  torch::Tensor counts =
      torch::ones({b, rl::kRobotActionTypes, height * width});
  counts.select(1, rl::kRobotMove).copy_(moves);
  counts.select(1, rl::kRobotTransfer).copy_(transfers);
  // A forbidden type is masked anyway; log(1) keeps its logit finite.
  torch::Tensor type_logits = counts.clamp_min(1).log();
  torch::Tensor logits = torch::zeros({b, rl::kRobotLogits, height * width});
  logits.slice(1, 0, rl::kRobotActionTypes).copy_(type_logits);
  return logits.view({b, rl::kRobotLogits, height, width});
}

PolicyStep UniformPolicy::Act(const PlayerBatch& batch,
                              at::Generator& generator) {
  torch::NoGradGuard no_grad;
  const int64_t b = batch.size();
  const int64_t h = batch.obs.size(2), w = batch.obs.size(3);
  const torch::Tensor robot_logits = UniformRobotLogits(batch.robot_mask, h, w);
  const torch::Tensor factory_logits =
      torch::zeros({b, rl::kFactoryLogits, h, w});
  PolicyStep step;
  step.actions =
      nn::SampleActions(robot_logits, factory_logits, batch.robot_mask,
                        batch.factory_mask, /*deterministic=*/false, generator);
  step.log_prob =
      nn::EvaluateActions(robot_logits, factory_logits, batch.robot_mask,
                          batch.factory_mask, step.actions, sum_all_components_)
          .log_prob;
  step.value = torch::zeros({b});
  return step;
}

torch::Tensor UniformPolicy::Value(const PlayerBatch& batch) {
  return torch::zeros({batch.size()});
}

}  // namespace luxrl::rollout
