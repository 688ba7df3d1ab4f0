#include "common/nn/distributions.h"

#include <cstdint>
#include <tuple>
#include <vector>

#include "common/rl/spec.h"
#include "common/util/check.h"

namespace luxrl::nn {
namespace {

using rl::kNumRobotComponents;
using rl::kRobotComponentOffset;
using rl::kRobotComponentSize;
using torch::indexing::Slice;

// Bits [M] -> bool [M, K] (bit k allows logit k).
torch::Tensor ExpandBits(const torch::Tensor& bits, int64_t num_logits) {
  LUXRL_CHECK(num_logits >= 1 && num_logits <= 63);
  // int32 arithmetic when the bits fit (half the memory of int64).
  const torch::ScalarType type = num_logits <= 31 ? torch::kInt : torch::kLong;
  const auto options = torch::TensorOptions().dtype(type).device(bits.device());
  const torch::Tensor powers = torch::bitwise_left_shift(
      torch::ones({num_logits}, options), torch::arange(num_logits, options));
  return bits.to(type).unsqueeze(-1).bitwise_and(powers).ne(0);
}

// The used cells of one head (mask != 0), gathered: only they are computed,
// so the cost follows the number of robots / factories, not B * H * W.
struct UsedCells {
  torch::Tensor sample;  // int64 [M]: b of each used cell
  torch::Tensor cell;    // int64 [M]: n of each used cell
  torch::Tensor logits;  // [M, K] masked (kMaskedLogit), float32 or double
};

UsedCells GatherUsed(const torch::Tensor& logits, const torch::Tensor& bits,
                     int64_t num_logits) {
  LUXRL_CHECK(logits.dim() == 4 && logits.size(1) == num_logits);
  const int64_t batch = logits.size(0);
  const int64_t cells = logits.size(2) * logits.size(3);
  LUXRL_CHECK(bits.dim() == 2 && bits.size(0) == batch &&
              bits.size(1) == cells);
  LUXRL_CHECK(!bits.is_floating_point());
  const torch::Tensor mask_bits = bits.to(logits.device());
  const torch::Tensor used = torch::nonzero(mask_bits.ne(0));  // [M, 2]
  UsedCells out;
  out.sample = used.select(1, 0);
  out.cell = used.select(1, 1);
  // kMaskedLogit needs float32's range (it would be -inf in half precision).
  const torch::Tensor wide = logits.scalar_type() == torch::kDouble
                                 ? logits
                                 : logits.to(torch::kFloat32);
  const torch::Tensor gathered =
      wide.reshape({batch, num_logits, cells})
          .index({out.sample, Slice(), out.cell});  // [M, K]
  const torch::Tensor allowed =
      ExpandBits(mask_bits.index({out.sample, out.cell}), num_logits);
  out.logits = gathered.masked_fill(allowed.logical_not(), kMaskedLogit);
  return out;
}

// One categorical draw per row of masked logits x [M, K] by inverse CDF: the
// first index whose cumulative probability exceeds u * total, u [M, 1]
// uniform in [0, 1). A masked entry has probability exactly 0 (exp
// underflows), so its cumulative sum equals its predecessor's and it is never
// the first to exceed the threshold; the threshold stays below the total, so
// some index always does. One uniform per component, not per logit.
torch::Tensor InverseCdfDraw(const torch::Tensor& x, const torch::Tensor& u) {
  const int64_t k = x.size(1);
  const torch::Tensor cdf = torch::softmax(x, /*dim=*/1).cumsum(1);
  const torch::Tensor total = cdf.narrow(1, k - 1, 1);
  const torch::Tensor threshold = torch::minimum(
      u * total, torch::nextafter(total, torch::zeros_like(total)));
  return cdf.le(threshold).sum(1);  // int64 [M]
}

// Per-row argmax of [M, K] (max(dim) is much faster than argmax on CPU).
torch::Tensor ArgMax(const torch::Tensor& x) {
  return std::get<1>(x.max(/*dim=*/1));
}

// Uniforms [rows, cols] in [0, 1) from `generator` (on its device) or the
// default generator, on `device`.
torch::Tensor Uniform(int64_t rows, int64_t cols, torch::ScalarType type,
                      const torch::Device& device,
                      const c10::optional<at::Generator>& generator) {
  const torch::Device on = generator.has_value() ? generator->device() : device;
  return torch::rand({rows, cols}, generator,
                     torch::TensorOptions().dtype(type).device(on))
      .to(device);
}

// Sum of per-cell values [M] into their samples: [batch].
torch::Tensor SumPerSample(const torch::Tensor& values,
                           const torch::Tensor& sample, int64_t batch) {
  return torch::zeros({batch}, values.options()).index_add(0, sample, values);
}

}  // namespace

torch::Tensor ExpandMaskBits(const torch::Tensor& bits, int64_t num_logits) {
  LUXRL_CHECK(bits.dim() == 2);
  return ExpandBits(bits, num_logits).permute({0, 2, 1});
}

SampledActions SampleActions(const torch::Tensor& robot_logits,
                             const torch::Tensor& factory_logits,
                             const torch::Tensor& robot_mask,
                             const torch::Tensor& factory_mask,
                             bool deterministic,
                             c10::optional<at::Generator> generator) {
  torch::NoGradGuard no_grad;
  const UsedCells robots =
      GatherUsed(robot_logits.detach(), robot_mask, rl::kRobotLogits);
  const UsedCells factories =
      GatherUsed(factory_logits.detach(), factory_mask, rl::kFactoryLogits);
  const torch::Device device = robots.logits.device();
  const int64_t batch = robot_logits.size(0);
  const int64_t cells = robot_logits.size(2) * robot_logits.size(3);
  const auto long_options =
      torch::TensorOptions().dtype(torch::kLong).device(device);

  // Robots: one uniform per used cell and component.
  torch::Tensor uniform;
  if (!deterministic) {
    uniform = Uniform(robots.logits.size(0), kNumRobotComponents,
                      robots.logits.scalar_type(), device, generator);
  }
  std::vector<torch::Tensor> parts;
  parts.reserve(kNumRobotComponents);
  for (int c = 0; c < kNumRobotComponents; ++c) {
    const torch::Tensor x = robots.logits.narrow(1, kRobotComponentOffset[c],
                                                 kRobotComponentSize[c]);
    parts.push_back(deterministic ? ArgMax(x)
                                  : InverseCdfDraw(x, uniform.narrow(1, c, 1)));
  }
  SampledActions out;
  out.robot = torch::zeros({batch, cells, kNumRobotComponents}, long_options);
  out.robot.index_put_({robots.sample, robots.cell}, torch::stack(parts, 1));

  // Factories: one uniform per used cell, drawn after the robots'.
  torch::Tensor factory_choice;
  if (deterministic) {
    factory_choice = ArgMax(factories.logits);
  } else {
    factory_choice =
        InverseCdfDraw(factories.logits, Uniform(factories.logits.size(0), 1,
                                                 factories.logits.scalar_type(),
                                                 device, generator));
  }
  out.factory = torch::zeros({batch, cells}, long_options);
  out.factory.index_put_({factories.sample, factories.cell}, factory_choice);
  return out;
}

ActionEvaluation EvaluateActions(const torch::Tensor& robot_logits,
                                 const torch::Tensor& factory_logits,
                                 const torch::Tensor& robot_mask,
                                 const torch::Tensor& factory_mask,
                                 const SampledActions& actions,
                                 bool sum_all_components) {
  const int64_t batch = robot_logits.size(0);
  const int64_t cells = robot_logits.size(2) * robot_logits.size(3);
  LUXRL_CHECK(actions.robot.dim() == 3 && actions.robot.size(0) == batch &&
              actions.robot.size(1) == cells &&
              actions.robot.size(2) == kNumRobotComponents);
  LUXRL_CHECK(actions.factory.dim() == 2 && actions.factory.size(0) == batch &&
              actions.factory.size(1) == cells);
  const UsedCells robots =
      GatherUsed(robot_logits, robot_mask, rl::kRobotLogits);
  const UsedCells factories =
      GatherUsed(factory_logits, factory_mask, rl::kFactoryLogits);
  const torch::Device device = robots.logits.device();

  // log p(chosen) and entropy of one component, [M] each. p * log p is
  // exactly 0 at masked entries (p underflows to 0, log p stays finite), so
  // they add nothing and get no gradient (masked_fill blocks it anyway).
  auto component = [](const torch::Tensor& x, const torch::Tensor& chosen) {
    const torch::Tensor log_p = torch::log_softmax(x, /*dim=*/1);
    return std::make_pair(log_p.gather(1, chosen.unsqueeze(1)).squeeze(1),
                          -(log_p.exp() * log_p).sum(1));
  };

  // Robots: [M, 5] log-probs, entropies and weights.
  const torch::Tensor chosen =
      actions.robot.to(device, torch::kLong)
          .index({robots.sample, robots.cell});  // [M, 5]
  std::vector<torch::Tensor> log_probs, entropies;
  for (int c = 0; c < kNumRobotComponents; ++c) {
    auto [log_prob, entropy] =
        component(robots.logits.narrow(1, kRobotComponentOffset[c],
                                       kRobotComponentSize[c]),
                  chosen.select(1, c));
    log_probs.push_back(log_prob);
    entropies.push_back(entropy);
  }
  torch::Tensor robot_log_prob = torch::stack(log_probs, 1);
  torch::Tensor robot_entropy = torch::stack(entropies, 1);
  if (!sum_all_components) {
    const torch::Tensor type = chosen.select(1, 0);
    const torch::Tensor move = type.eq(int64_t{rl::kRobotMove});
    const torch::Tensor transfer = type.eq(int64_t{rl::kRobotTransfer});
    const torch::Tensor weights =
        torch::stack(
            {torch::ones_like(move), move, transfer, transfer, transfer}, 1)
            .to(robot_log_prob.scalar_type());
    robot_log_prob = robot_log_prob * weights;
    robot_entropy = robot_entropy * weights;
  }

  // Factories: [M'].
  auto [factory_log_prob, factory_entropy] = component(
      factories.logits, actions.factory.to(device, torch::kLong)
                            .index({factories.sample, factories.cell}));

  ActionEvaluation out;
  out.log_prob = SumPerSample(robot_log_prob.sum(1), robots.sample, batch) +
                 SumPerSample(factory_log_prob, factories.sample, batch);
  out.entropy = SumPerSample(robot_entropy.sum(1), robots.sample, batch) +
                SumPerSample(factory_entropy, factories.sample, batch);
  return out;
}

}  // namespace luxrl::nn
