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

enum class EncoderKind {
  // Stage s = 3x3 conv (previous channels -> stage_channels[s]), then
  // blocks_per_stage SE residual blocks; every stage at full resolution.
  kResNet,
  // Down path: stage 0 as above at full resolution; stage s > 0 at
  // ceil(size / 2^s), entered by a stride-2 3x3 conv. Up path, for s from the
  // second deepest to 0: nearest-upsample the deeper level to stage s's size,
  // 1x1 conv to stage_channels[s], add stage s's output, then up_blocks SE
  // blocks. The heads and critic read level 0 (stage_channels[0] channels).
  kUNet,
};

struct ModelShape {
  int in_channels = 17;  // observation planes
  int height = 48;
  int width = 48;
  EncoderKind encoder = EncoderKind::kResNet;
  std::vector<int> stage_channels = {32};
  int blocks_per_stage = 4;
  int up_blocks = 1;       // kUNet only
  int se_reduction = 16;   // SE hidden = max(1, channels / se_reduction)
  int head_hidden = 32;    // robot and factory heads: 1x1 C->hidden->out
  int critic_hidden = 64;  // critic: pool -> Linear C->hidden -> 1
  // Critic pooling: mean over cells, times sqrt(height * width) when set.
  bool critic_scaled_pool = false;

  bool operator==(const ModelShape& other) const;
  bool operator!=(const ModelShape& other) const { return !(*this == other); }
  // "in=17 48x48 stages=[32x4] se=16 head=32 critic=64"; a U-Net's has
  // "unet stages=[32x1,48x1] up=1".
  std::string ToString() const;
  // The channels the heads and the critic read.
  int output_channels() const {
    return encoder == EncoderKind::kUNet ? stage_channels.front()
                                         : stage_channels.back();
  }
};

// Presets: "small" (CPU: one stage of 32 channels, 4 blocks, head 32, critic
// 64), "paper" (32/64/128/256, 2 blocks each, head 64, critic 128, the
// best published run: about 3.6M parameters) and "unet" (a U-Net of
// 32/48/64/96 channels at 48/24/12/6 cells, 1 block per level down and up,
// head 32, critic 64: about the small preset's multiply-accumulates, with
// a receptive field beyond the whole map instead of 19x19). The critic pool
// comes from config.critic_pool (default scaled_mean), not from the preset.
// InvalidArgument for an unknown preset (listing the known ones) or a shape
// field out of range (1..16 stages of channels 1..4096, blocks 0..64,
// reduction 1..4096, hidden 1..4096, in_channels 1..4096, map 1..128), an
// unknown encoder (known: resnet, unet) or up_blocks out of 0..64.
absl::StatusOr<ModelShape> ResolveModelShape(const proto::ModelConfig& config,
                                             int in_channels, int height = 48,
                                             int width = 48);

// Trainable parameters of PolicyNet with this shape.
int64_t ParameterCount(const ModelShape& shape);
// Multiply-accumulates of one forward pass for one sample (convolutions and
// linear layers; activations and pooling not counted).
int64_t MacsPerForward(const ModelShape& shape);
// The side, in cells, of the square of inputs whose positions can reach one
// output cell (the longest path's 3x3 convs; upsampling and 1x1 convs add
// none; the SE blocks' global pooling, which rescales channels from the
// whole map but carries no position, aside). The small preset: 19; the unet
// preset: 105, more than the 48-cell map.
int ReceptiveField(const ModelShape& shape);
// The hidden width of an SE block of `channels`: max(1, channels /
// se_reduction) (a reduction below 1 counts as 1).
int64_t SeHidden(int64_t channels, int se_reduction);

}  // namespace luxrl::nn

#endif  // LUXRL_COMMON_NN_MODEL_SHAPE_H_
