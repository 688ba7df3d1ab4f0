// The shape of the policy network (paper-design section 5), without torch:
// resolved from the run config's model section (a named preset, then explicit
// fields on top), validated, with its parameter count and multiply-
// accumulates per forward computed arithmetically (so configs can be checked
// and logged without building a network).
#ifndef LUXRL_COMMON_NN_MODEL_SHAPE_H_
#define LUXRL_COMMON_NN_MODEL_SHAPE_H_

#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "proto/config.pb.h"

namespace luxrl::nn {

struct ModelShape {
  int in_channels = 17;  // observation planes
  int height = 48;
  int width = 48;
  // Encoder: stage s = 3x3 conv (previous channels -> stage_channels[s]),
  // then blocks_per_stage SE residual blocks; no downsampling.
  std::vector<int> stage_channels = {32};
  int blocks_per_stage = 4;
  int se_reduction = 16;   // SE hidden = max(1, channels / se_reduction)
  int head_hidden = 32;    // robot and factory heads: 1x1 C->hidden->out
  int critic_hidden = 64;  // critic: pool -> Linear C->hidden -> 1
  // Critic pooling: mean over cells, times sqrt(height * width) when set.
  bool critic_scaled_pool = false;

  bool operator==(const ModelShape& other) const;
  bool operator!=(const ModelShape& other) const { return !(*this == other); }
  // "in=17 48x48 stages=[32x4] se=16 head=32 critic=64".
  std::string ToString() const;
};

// Presets: "small" (CPU: one stage of 32 channels, 4 blocks, head 32, critic
// 64) and "paper" (32/64/128/256, 2 blocks each, head 64, critic 128, the
// best published run: about 3.6M parameters). The critic pool comes from
// config.critic_pool (default scaled_mean), not from the preset.
// InvalidArgument for an unknown preset (listing the known ones) or a shape
// field out of range (1..16 stages of channels 1..4096, blocks 0..64,
// reduction 1..4096, hidden 1..4096, in_channels 1..4096, map 1..128).
absl::StatusOr<ModelShape> ResolveModelShape(const proto::ModelConfig& config,
                                             int in_channels, int height = 48,
                                             int width = 48);

// Trainable parameters of PolicyNet with this shape.
int64_t ParameterCount(const ModelShape& shape);
// Multiply-accumulates of one forward pass for one sample (convolutions and
// linear layers; activations and pooling not counted).
int64_t MacsPerForward(const ModelShape& shape);

}  // namespace luxrl::nn

#endif  // LUXRL_COMMON_NN_MODEL_SHAPE_H_
