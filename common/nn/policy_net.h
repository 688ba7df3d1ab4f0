// The pixel-to-pixel actor-critic of paper-design section 5, in LibTorch:
// encoder stages (3x3 conv + N squeeze-excitation residual blocks, no
// downsampling, no normalisation), a robot head (per-cell 22 logits), a
// factory head (per-cell 4 logits) and a critic (global average pool + MLP).
// All convolutions and linears use orthogonal init (gain sqrt(2); 0.01 for
// the two policy outputs, 1 for the value and the SE expansion), biases 0.
// Forward, with mean_hw the global average pool:
//   stage(x)  = blocks(conv(x))                    (no activation between)
//   block(x)  = x + y * sigmoid(se_fc2(relu(se_fc1(mean_hw(y))))),
//               y = conv2(relu(conv1(relu(x))))   (SE hidden max(1, C / r))
//   robot     = robot_head(trunk)  = conv1x1(relu(conv1x1(trunk)))
//   factory   = factory_head(trunk)
//   value     = critic_out(relu(critic_hidden(mean_hw(trunk))))
//
// Weights are saved as a zip archive in torch.save's format holding a plain
// {name: tensor} dict (cpu, contiguous; parameters, then buffers), written
// without TorchScript type tags, so Python's torch.load reads it as is (also
// with weights_only=True, the default since torch 2.6):
// `sd = torch.load("model.pt")` gives the state dict. Names, as in
// named_parameters():
//   encoder.{s}.conv.{weight,bias}                    stage s 3x3 conv
//   encoder.{s}.blocks.{b}.conv{1,2}.{weight,bias}     block b 3x3 convs
//   encoder.{s}.blocks.{b}.se_fc{1,2}.{weight,bias}    block b SE linears
//   robot_head.{0,2}.{weight,bias}, factory_head.{0,2}.{weight,bias}
//   critic_hidden.{weight,bias}, critic_out.{weight,bias}
// A U-Net (ModelShape::encoder kUNet) has down.{s}.* in place of
// encoder.{s}.* (stage s > 0's conv has stride 2) and
//   up.{k}.merge.{weight,bias}                         1x1 conv, deeper -> s
//   up.{k}.blocks.{b}.*                                 as in a stage
// where up.{k} feeds stage levels - 2 - k; forward: x_s = down.s(x_{s-1}),
// then from y = x_last: y = up.k.blocks(up.k.merge(upsample(y)) + x_s), with
// nearest upsampling to x_s's size.
// A Python module with the same attribute names (encoder = nn.Sequential of
// stages with .conv and .blocks = nn.ModuleList of blocks with .conv1, .conv2,
// .se_fc1, .se_fc2; robot_head = nn.Sequential(Conv2d(C, hidden, 1), ReLU(),
// Conv2d(hidden, 22, 1)); factory_head likewise with 4; critic_hidden and
// critic_out nn.Linear) takes it with `model.load_state_dict(sd)`. The
// archive also holds a record "luxrl_crc32" (a CRC-32 over data.pkl and the
// tensor records; libtorch's reader checks no CRC) that torch.load ignores.
// A dict saved in Python with `torch.save(dict(model.state_dict()), path)`
// (a plain dict, not the OrderedDict) should load here with LoadWeights
// (unchecked: no checksum record); not covered by the tests, which run
// without Python torch.
//
// Thread-safety: a module is not safe for concurrent forward + update; one
// thread per module (or torch::NoGradGuard forwards only, serialised).
#ifndef LUXRL_COMMON_NN_POLICY_NET_H_
#define LUXRL_COMMON_NN_POLICY_NET_H_

#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/nn/model_shape.h"
#include "torch/torch.h"

namespace luxrl::nn {

struct PolicyOutput {
  torch::Tensor robot_logits;    // [B, 22, H, W]
  torch::Tensor factory_logits;  // [B, 4, H, W]
  torch::Tensor value;           // [B]
};

class PolicyNetImpl : public torch::nn::Module {
 public:
  // CHECK-fails on a shape that ResolveModelShape would refuse.
  explicit PolicyNetImpl(const ModelShape& shape);

  // obs: float [B, in_channels, H, W] on the module's device.
  PolicyOutput forward(const torch::Tensor& obs);

  const ModelShape& shape() const { return shape_; }
  int64_t NumParameters() const;  // == ParameterCount(shape())

  // value <- value * scale + shift for every input, by rescaling the critic's
  // output layer (PopArt's "preserve outputs" step when the value
  // normalisation statistics change). No gradient.
  void RescaleValueOutput(double scale, double shift);

 private:
  ModelShape shape_;
  // The encoder's stages, typed in policy_net.cc: the down path (stage s),
  // and for a U-Net the up path (up_[k] merges into stage levels - 2 - k).
  std::vector<std::shared_ptr<torch::nn::Module>> down_;
  std::vector<std::shared_ptr<torch::nn::Module>> up_;
  torch::nn::Sequential robot_head_{nullptr};
  torch::nn::Sequential factory_head_{nullptr};
  torch::nn::Linear critic_hidden_{nullptr};
  torch::nn::Linear critic_out_{nullptr};
};
TORCH_MODULE(PolicyNet);

// Weights as a Python-readable file (see the top). Save writes `path` via a
// temp file + rename (Unavailable when it cannot). Load checks names, shapes
// and dtypes against the module before changing anything (a failed load
// leaves the module as it was): InvalidArgument naming the first
// missing/mismatched tensor or an extra one; NotFound for a missing file;
// DataLoss for unreadable or corrupt data (bad zip or pickle, checksum
// mismatch, not a {name: tensor} dict).
absl::Status SaveWeights(PolicyNet& net, const std::string& path);
absl::Status LoadWeights(PolicyNet& net, const std::string& path);
// The same to/from bytes (league blobs).
std::string SerializeWeights(PolicyNet& net);
absl::Status DeserializeWeights(PolicyNet& net, const std::string& bytes);

// Process-wide CPU memory tuning for torch-heavy binaries (call once, early in
// main, before threads start): makes glibc malloc keep freed memory for reuse
// (no mmap for large blocks, no trimming of the heap top) instead of handing
// it back to the kernel and faulting it in again on the next allocation. On
// the 2-core CI VMs a fresh 50 MB tensor cost ~150 ms of page faults, more
// than the arithmetic on it; with this, ~1 ms. The cost: the resident size
// stays at its peak. Returns false where it does nothing (not glibc).
bool RetainFreedCpuMemory();

}  // namespace luxrl::nn

#endif  // LUXRL_COMMON_NN_POLICY_NET_H_
