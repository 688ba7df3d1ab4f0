// Masked per-cell categorical distributions over the Gridnet action space
// (paper-design section 3). Masks come from rl::ComputeMasks as bits: bit i of
// a robot cell's uint32 allows robot logit i (component offsets in
// common/rl/spec.h), bit i of a factory cell's byte allows factory action i.
// A masked logit is replaced by kMaskedLogit (not -inf), so it gets
// probability 0 (exp underflows) and zero gradient, and a component with no
// allowed bit stays finite (uniform) instead of NaN.
//
// Used cells: a robot cell is used when its mask is non-zero (an own robot;
// NOOP is always allowed there), likewise a factory cell. The log-probability
// of a turn is the sum over used cells of the log-probabilities of the
// components the chosen action uses: the action type; + move direction for a
// move; + transfer direction, amount and resource for a transfer; the
// factory action. Entropy is summed the same way (the type's entropy plus
// the entropies of the components the chosen type uses). With
// sum_all_components every robot component counts (the published scripts).
//
// Shapes: B samples, N = H * W cells. Masks are integer tensors (any integer
// dtype; int64 is usual) of the bits [B, N] (robot) and [B, N] (factory);
// actions int64 [B, N, 5] (robot choice: type, move direction, transfer
// direction, amount, resource) and [B, N] (factory). Masks and actions may
// live on another device than the logits (they are moved); results are on
// the logits' device. Logits of any floating dtype are computed in float32
// (double stays double).
//
// Cost: only used cells are gathered and computed ([M, 22] for M robots), so
// both functions scale with the number of units, not with B * H * W; the
// gradient of EvaluateActions is scattered back into a [B, 22, H, W] tensor
// that is zero at unused cells. (Large fresh tensors are slow to fault in on
// small VMs; see RetainFreedCpuMemory in policy_net.h.)
#ifndef LUXRL_COMMON_NN_DISTRIBUTIONS_H_
#define LUXRL_COMMON_NN_DISTRIBUTIONS_H_

#include "torch/torch.h"

namespace luxrl::nn {

inline constexpr float kMaskedLogit = -1e8f;

// Expands bit masks [B, N] into bool [B, K, N] for K logits.
torch::Tensor ExpandMaskBits(const torch::Tensor& bits, int64_t num_logits);

struct SampledActions {
  torch::Tensor robot;    // int64 [B, N, 5]
  torch::Tensor factory;  // int64 [B, N]
};

// Draws one action per used cell from the masked logits ([B, 22, H, W] and
// [B, 4, H, W]); unused cells (mask 0) get all-zero actions. Each component
// is drawn independently (also those the chosen type does not use) by
// inverse CDF from one uniform per used cell and component, so a masked
// entry is never drawn while its component allows anything. With
// `deterministic` the argmax of each component. `generator` may be undefined
// (torch's default generator of the logits' device); a given one is used on
// its own device, and the draws are a function of its seed and the inputs.
// No gradient.
SampledActions SampleActions(const torch::Tensor& robot_logits,
                             const torch::Tensor& factory_logits,
                             const torch::Tensor& robot_mask,
                             const torch::Tensor& factory_mask,
                             bool deterministic = false,
                             c10::optional<at::Generator> generator = {});

struct ActionEvaluation {
  torch::Tensor log_prob;  // [B], summed as described above
  torch::Tensor entropy;   // [B]
};

ActionEvaluation EvaluateActions(const torch::Tensor& robot_logits,
                                 const torch::Tensor& factory_logits,
                                 const torch::Tensor& robot_mask,
                                 const torch::Tensor& factory_mask,
                                 const SampledActions& actions,
                                 bool sum_all_components = false);

}  // namespace luxrl::nn

#endif  // LUXRL_COMMON_NN_DISTRIBUTIONS_H_
