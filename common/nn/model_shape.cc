#include "common/nn/model_shape.h"

#include <algorithm>
#include <cstdint>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/rl/spec.h"

namespace luxrl::nn {
namespace {

constexpr int kMaxChannels = 4096;
constexpr int kMaxStages = 16;
constexpr int kMaxBlocks = 64;
constexpr int kMaxHidden = 4096;
constexpr int kMaxMap = 128;

ModelShape SmallPreset() {
  ModelShape shape;
  shape.stage_channels = {32};
  shape.blocks_per_stage = 4;
  shape.se_reduction = 16;
  shape.head_hidden = 32;
  shape.critic_hidden = 64;
  return shape;
}

ModelShape PaperPreset() {
  ModelShape shape;
  shape.stage_channels = {32, 64, 128, 256};
  shape.blocks_per_stage = 2;
  shape.se_reduction = 16;
  shape.head_hidden = 64;
  shape.critic_hidden = 128;
  return shape;
}

ModelShape UNetPreset() {
  ModelShape shape;
  shape.encoder = EncoderKind::kUNet;
  shape.stage_channels = {32, 48, 64, 96};
  shape.blocks_per_stage = 1;
  shape.up_blocks = 1;
  shape.se_reduction = 16;
  shape.head_hidden = 32;
  shape.critic_hidden = 64;
  return shape;
}

absl::Status CheckRange(const char* name, int value, int lo, int hi) {
  if (value < lo || value > hi) {
    return absl::InvalidArgumentError(absl::StrCat(
        "model ", name, " = ", value, " is out of range [", lo, ", ", hi, "]"));
  }
  return absl::OkStatus();
}

absl::Status Validate(const ModelShape& shape) {
  if (absl::Status s =
          CheckRange("in_channels", shape.in_channels, 1, kMaxChannels);
      !s.ok()) {
    return s;
  }
  if (absl::Status s = CheckRange("height", shape.height, 1, kMaxMap);
      !s.ok()) {
    return s;
  }
  if (absl::Status s = CheckRange("width", shape.width, 1, kMaxMap); !s.ok()) {
    return s;
  }
  if (shape.stage_channels.empty() ||
      static_cast<int>(shape.stage_channels.size()) > kMaxStages) {
    return absl::InvalidArgumentError(
        absl::StrCat("model stage_channels must have 1..", kMaxStages,
                     " entries, got ", shape.stage_channels.size()));
  }
  for (int c : shape.stage_channels) {
    if (absl::Status s = CheckRange("stage_channels entry", c, 1, kMaxChannels);
        !s.ok()) {
      return s;
    }
  }
  if (absl::Status s =
          CheckRange("blocks_per_stage", shape.blocks_per_stage, 0, kMaxBlocks);
      !s.ok()) {
    return s;
  }
  if (absl::Status s = CheckRange("up_blocks", shape.up_blocks, 0, kMaxBlocks);
      !s.ok()) {
    return s;
  }
  if (absl::Status s =
          CheckRange("se_reduction", shape.se_reduction, 1, kMaxChannels);
      !s.ok()) {
    return s;
  }
  if (absl::Status s =
          CheckRange("head_hidden", shape.head_hidden, 1, kMaxHidden);
      !s.ok()) {
    return s;
  }
  return CheckRange("critic_hidden", shape.critic_hidden, 1, kMaxHidden);
}

int64_t Conv(int64_t in, int64_t out, int64_t k) {  // weights + bias
  return in * out * k * k + out;
}
int64_t Linear(int64_t in, int64_t out) { return in * out + out; }

int64_t SeBlockParameters(int64_t c, int se_reduction) {
  const int64_t se_hidden = SeHidden(c, se_reduction);
  return 2 * Conv(c, c, 3) + Linear(c, se_hidden) + Linear(se_hidden, c);
}

// MACs of one SE block on `cells` cells (two 3x3 convs and the SE linears).
int64_t SeBlockMacs(int64_t c, int se_reduction, int64_t cells) {
  const int64_t se_hidden = SeHidden(c, se_reduction);
  return 2 * c * c * 9 * cells + 2 * c * se_hidden;
}

// Stride-2 3x3 convs with padding 1 give ceil(size / 2).
int Halved(int size) { return (size + 1) / 2; }

}  // namespace

bool ModelShape::operator==(const ModelShape& other) const {
  return in_channels == other.in_channels && height == other.height &&
         width == other.width && stage_channels == other.stage_channels &&
         blocks_per_stage == other.blocks_per_stage &&
         se_reduction == other.se_reduction &&
         head_hidden == other.head_hidden &&
         critic_hidden == other.critic_hidden &&
         critic_scaled_pool == other.critic_scaled_pool &&
         encoder == other.encoder &&
         (encoder != EncoderKind::kUNet || up_blocks == other.up_blocks);
}

std::string ModelShape::ToString() const {
  std::vector<std::string> stages;
  stages.reserve(stage_channels.size());
  for (int c : stage_channels) {
    stages.push_back(absl::StrCat(c, "x", blocks_per_stage));
  }
  const bool unet = encoder == EncoderKind::kUNet;
  return absl::StrCat(
      "in=", in_channels, " ", height, "x", width, unet ? " unet" : "",
      " stages=[", absl::StrJoin(stages, ","), "]",
      unet ? absl::StrCat(" up=", up_blocks) : "", " se=", se_reduction,
      " head=", head_hidden, " critic=", critic_hidden,
      critic_scaled_pool ? " pool=scaled_mean" : "");
}

absl::StatusOr<ModelShape> ResolveModelShape(const proto::ModelConfig& config,
                                             int in_channels, int height,
                                             int width) {
  ModelShape shape;
  const std::string& preset = config.preset();
  if (preset == "small") {
    shape = SmallPreset();
  } else if (preset == "paper") {
    shape = PaperPreset();
  } else if (preset == "unet") {
    shape = UNetPreset();
  } else {
    return absl::InvalidArgumentError(absl::StrCat(
        "unknown model preset \"", preset, "\" (known: small, paper, unet)"));
  }
  if (config.has_encoder()) {
    if (config.encoder() == "resnet") {
      shape.encoder = EncoderKind::kResNet;
    } else if (config.encoder() == "unet") {
      shape.encoder = EncoderKind::kUNet;
    } else {
      return absl::InvalidArgumentError(
          absl::StrCat("model.encoder: unknown encoder \"", config.encoder(),
                       "\" (known: resnet, unet)"));
    }
  }
  if (config.has_up_blocks()) shape.up_blocks = config.up_blocks();
  shape.in_channels = in_channels;
  shape.height = height;
  shape.width = width;
  if (config.stage_channels_size() > 0) {
    shape.stage_channels.assign(config.stage_channels().begin(),
                                config.stage_channels().end());
  }
  if (config.has_blocks_per_stage()) {
    shape.blocks_per_stage = config.blocks_per_stage();
  }
  if (config.has_head_hidden()) shape.head_hidden = config.head_hidden();
  if (config.has_critic_hidden()) shape.critic_hidden = config.critic_hidden();
  if (config.has_se_reduction()) shape.se_reduction = config.se_reduction();
  // Unset means the config's default (scaled_mean), not the preset's.
  if (config.critic_pool() == "scaled_mean") {
    shape.critic_scaled_pool = true;
  } else if (config.critic_pool() == "mean") {
    shape.critic_scaled_pool = false;
  } else {
    return absl::InvalidArgumentError(
        absl::StrCat("model.critic_pool: unknown pooling \"",
                     config.critic_pool(), "\" (known: mean, scaled_mean)"));
  }
  if (absl::Status s = Validate(shape); !s.ok()) return s;
  return shape;
}

int64_t ParameterCount(const ModelShape& shape) {
  int64_t total = 0;
  int64_t prev = shape.in_channels;
  for (int c : shape.stage_channels) {
    total += Conv(prev, c, 3) +
             shape.blocks_per_stage * SeBlockParameters(c, shape.se_reduction);
    prev = c;
  }
  if (shape.encoder == EncoderKind::kUNet) {
    for (size_t s = shape.stage_channels.size() - 1; s-- > 0;) {
      const int64_t c = shape.stage_channels[s];
      total += Conv(shape.stage_channels[s + 1], c, 1) +
               shape.up_blocks * SeBlockParameters(c, shape.se_reduction);
    }
  }
  const int64_t out = shape.output_channels();
  total += Conv(out, shape.head_hidden, 1) +
           Conv(shape.head_hidden, rl::kRobotLogits, 1);
  total += Conv(out, shape.head_hidden, 1) +
           Conv(shape.head_hidden, rl::kFactoryLogits, 1);
  total += Linear(out, shape.critic_hidden) + Linear(shape.critic_hidden, 1);
  return total;
}

int64_t MacsPerForward(const ModelShape& shape) {
  const bool unet = shape.encoder == EncoderKind::kUNet;
  std::vector<int64_t> cells;  // per stage
  int h = shape.height;
  int w = shape.width;
  int64_t total = 0;
  int64_t prev = shape.in_channels;
  for (size_t s = 0; s < shape.stage_channels.size(); ++s) {
    if (unet && s > 0) {
      h = Halved(h);
      w = Halved(w);
    }
    cells.push_back(static_cast<int64_t>(h) * w);
    const int64_t c = shape.stage_channels[s];
    total += prev * c * 9 * cells.back() +
             shape.blocks_per_stage *
                 SeBlockMacs(c, shape.se_reduction, cells.back());
    prev = c;
  }
  if (unet) {
    for (size_t s = shape.stage_channels.size() - 1; s-- > 0;) {
      const int64_t c = shape.stage_channels[s];
      total += shape.stage_channels[s + 1] * c * cells[s] +
               shape.up_blocks * SeBlockMacs(c, shape.se_reduction, cells[s]);
    }
  }
  const int64_t out = shape.output_channels();
  total += (2 * out * shape.head_hidden +
            shape.head_hidden * (rl::kRobotLogits + rl::kFactoryLogits)) *
           cells.front();
  total += out * shape.critic_hidden + shape.critic_hidden;
  return total;
}

int ReceptiveField(const ModelShape& shape) {
  const bool unet = shape.encoder == EncoderKind::kUNet;
  int field = 1;
  int step = 1;  // input cells between neighbouring cells of the level
  for (size_t s = 0; s < shape.stage_channels.size(); ++s) {
    field += 2 * step;  // the stage's 3x3 conv (stride 2 into a deeper level)
    if (unet && s > 0) step *= 2;
    field += 2 * step * 2 * shape.blocks_per_stage;
  }
  if (unet) {
    for (size_t s = shape.stage_channels.size() - 1; s-- > 0;) {
      step /= 2;
      field += 2 * step * 2 * shape.up_blocks;
    }
  }
  return field;
}

int64_t SeHidden(int64_t channels, int se_reduction) {
  return std::max<int64_t>(1, channels / std::max(1, se_reduction));
}

}  // namespace luxrl::nn
