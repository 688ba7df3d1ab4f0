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

}  // namespace

bool ModelShape::operator==(const ModelShape& other) const {
  return in_channels == other.in_channels && height == other.height &&
         width == other.width && stage_channels == other.stage_channels &&
         blocks_per_stage == other.blocks_per_stage &&
         se_reduction == other.se_reduction &&
         head_hidden == other.head_hidden &&
         critic_hidden == other.critic_hidden &&
         critic_scaled_pool == other.critic_scaled_pool;
}

std::string ModelShape::ToString() const {
  std::vector<std::string> stages;
  stages.reserve(stage_channels.size());
  for (int c : stage_channels) {
    stages.push_back(absl::StrCat(c, "x", blocks_per_stage));
  }
  return absl::StrCat("in=", in_channels, " ", height, "x", width, " stages=[",
                      absl::StrJoin(stages, ","), "] se=", se_reduction,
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
  } else {
    return absl::InvalidArgumentError(absl::StrCat(
        "unknown model preset \"", preset, "\" (known: small, paper)"));
  }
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
    const int64_t se_hidden = std::max(1, c / shape.se_reduction);
    total += Conv(prev, c, 3);
    const int64_t block =
        2 * Conv(c, c, 3) + Linear(c, se_hidden) + Linear(se_hidden, c);
    total += shape.blocks_per_stage * block;
    prev = c;
  }
  total += Conv(prev, shape.head_hidden, 1) +
           Conv(shape.head_hidden, rl::kRobotLogits, 1);
  total += Conv(prev, shape.head_hidden, 1) +
           Conv(shape.head_hidden, rl::kFactoryLogits, 1);
  total += Linear(prev, shape.critic_hidden) + Linear(shape.critic_hidden, 1);
  return total;
}

int64_t MacsPerForward(const ModelShape& shape) {
  const int64_t cells = static_cast<int64_t>(shape.height) * shape.width;
  int64_t conv_per_cell = 0;  // MACs of the convolutions at one cell
  int64_t dense = 0;          // MACs of the linear layers (once per sample)
  int64_t prev = shape.in_channels;
  for (int c : shape.stage_channels) {
    const int64_t se_hidden = std::max(1, c / shape.se_reduction);
    conv_per_cell += prev * c * 9;
    conv_per_cell += shape.blocks_per_stage * 2 * c * c * 9;
    dense += shape.blocks_per_stage * 2 * c * se_hidden;
    prev = c;
  }
  conv_per_cell += 2 * prev * shape.head_hidden +
                   shape.head_hidden * (rl::kRobotLogits + rl::kFactoryLogits);
  dense += prev * shape.critic_hidden + shape.critic_hidden;
  return conv_per_cell * cells + dense;
}

}  // namespace luxrl::nn
