#include "common/nn/policy_net.h"

#include <algorithm>
#include <climits>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <sstream>
#include <string>
#include <unordered_map>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "caffe2/serialize/inline_container.h"
#include "common/rl/spec.h"
#include "common/util/check.h"
#include "common/util/crc32.h"
#include "torch/csrc/jit/serialization/pickle.h"
#include "torch/csrc/jit/serialization/pickler.h"

#if defined(__GLIBC__)
#include <malloc.h>
#endif

namespace luxrl::nn {
namespace {

const double kHiddenGain = std::sqrt(2.0);
constexpr double kPolicyGain = 0.01;
constexpr double kValueGain = 1.0;

torch::nn::Conv2d MakeConv(int64_t in, int64_t out, int64_t kernel, double gain,
                           int64_t stride = 1) {
  torch::nn::Conv2d conv(torch::nn::Conv2dOptions(in, out, kernel)
                             .stride(stride)
                             .padding(kernel / 2)
                             .bias(true));
  torch::NoGradGuard no_grad;
  torch::nn::init::orthogonal_(conv->weight, gain);
  torch::nn::init::zeros_(conv->bias);
  return conv;
}

torch::nn::Linear MakeLinear(int64_t in, int64_t out, double gain) {
  torch::nn::Linear linear(torch::nn::LinearOptions(in, out).bias(true));
  torch::NoGradGuard no_grad;
  torch::nn::init::orthogonal_(linear->weight, gain);
  torch::nn::init::zeros_(linear->bias);
  return linear;
}

// x + SE(conv3x3(ReLU(conv3x3(ReLU(x))))), SE = channel scale by
// sigmoid(Linear(ReLU(Linear(avgpool(y))))).
class SeBlockImpl : public torch::nn::Module {
 public:
  SeBlockImpl(int64_t channels, int64_t se_hidden)
      : conv1_(register_module("conv1",
                               MakeConv(channels, channels, 3, kHiddenGain))),
        conv2_(register_module("conv2",
                               MakeConv(channels, channels, 3, kHiddenGain))),
        se_fc1_(register_module("se_fc1",
                                MakeLinear(channels, se_hidden, kHiddenGain))),
        se_fc2_(
            register_module("se_fc2", MakeLinear(se_hidden, channels, 1.0))) {}

  torch::Tensor forward(const torch::Tensor& x) {
    torch::Tensor y = conv1_->forward(torch::relu(x));
    y = conv2_->forward(y.relu_());
    torch::Tensor scale = se_fc1_->forward(y.mean({2, 3})).relu_();
    scale = torch::sigmoid(se_fc2_->forward(scale));
    return x + y * scale.unsqueeze(-1).unsqueeze(-1);
  }

 private:
  torch::nn::Conv2d conv1_;
  torch::nn::Conv2d conv2_;
  torch::nn::Linear se_fc1_;
  torch::nn::Linear se_fc2_;
};
TORCH_MODULE(SeBlock);

// `count` SE blocks of `channels`, registered as "blocks" in `owner`.
std::vector<SeBlock> RegisterBlocks(torch::nn::Module& owner, int64_t channels,
                                    int count, int se_reduction) {
  const int64_t se_hidden = SeHidden(channels, se_reduction);
  torch::nn::ModuleList list =
      owner.register_module("blocks", torch::nn::ModuleList());
  std::vector<SeBlock> blocks;
  for (int i = 0; i < count; ++i) {
    SeBlock block(channels, se_hidden);
    list->push_back(block);
    blocks.push_back(block);
  }
  return blocks;
}

// 3x3 conv (in -> out channels, stride 1 or 2), then `blocks` SE residual
// blocks.
class StageImpl : public torch::nn::Module {
 public:
  StageImpl(int64_t in, int64_t out, int blocks, int se_reduction,
            int64_t stride = 1)
      : conv_(
            register_module("conv", MakeConv(in, out, 3, kHiddenGain, stride))),
        blocks_(RegisterBlocks(*this, out, blocks, se_reduction)) {}

  torch::Tensor forward(const torch::Tensor& x) {
    torch::Tensor y = conv_->forward(x);
    for (SeBlock& block : blocks_) y = block->forward(y);
    return y;
  }

 private:
  torch::nn::Conv2d conv_;
  std::vector<SeBlock> blocks_;  // the registered modules, typed
};
TORCH_MODULE(Stage);

// A U-Net's up level: the deeper level upsampled (nearest) to the skip's
// size, a 1x1 conv to the skip's channels, plus the skip, then `blocks` SE
// blocks.
class UpStageImpl : public torch::nn::Module {
 public:
  UpStageImpl(int64_t deeper, int64_t out, int blocks, int se_reduction)
      : merge_(register_module("merge", MakeConv(deeper, out, 1, kHiddenGain))),
        blocks_(RegisterBlocks(*this, out, blocks, se_reduction)) {}

  torch::Tensor forward(const torch::Tensor& deeper,
                        const torch::Tensor& skip) {
    namespace F = torch::nn::functional;
    torch::Tensor y = F::interpolate(
        deeper, F::InterpolateFuncOptions()
                    .size(std::vector<int64_t>{skip.size(2), skip.size(3)})
                    .mode(torch::kNearest));
    y = merge_->forward(y) + skip;
    for (SeBlock& block : blocks_) y = block->forward(y);
    return y;
  }

 private:
  torch::nn::Conv2d merge_;
  std::vector<SeBlock> blocks_;
};
TORCH_MODULE(UpStage);

bool ShapeIsValid(const ModelShape& s) {
  if (s.in_channels < 1 || s.height < 1 || s.width < 1) return false;
  if (s.stage_channels.empty() || s.blocks_per_stage < 0 || s.up_blocks < 0) {
    return false;
  }
  for (int c : s.stage_channels) {
    if (c < 1) return false;
  }
  return s.se_reduction >= 1 && s.head_hidden >= 1 && s.critic_hidden >= 1;
}

// The archive's extra record: the CRC-32 (decimal) of data.pkl, then the
// tensor records data/0, data/1, ... in order. libtorch's zip reader does not
// check the zip's own CRCs, so without it a flipped bit in a tensor would load
// silently. torch.load ignores the record; archives without it (saved from
// Python) load unchecked.
constexpr char kChecksumRecord[] = "luxrl_crc32";

// The weights as name -> cpu contiguous tensor, parameters then buffers.
c10::Dict<std::string, at::Tensor> StateDict(PolicyNet& net) {
  c10::Dict<std::string, at::Tensor> dict;
  for (const auto& item : net->named_parameters(/*recurse=*/true)) {
    dict.insert(item.key(), item.value().detach().to(torch::kCPU).contiguous());
  }
  for (const auto& item : net->named_buffers(/*recurse=*/true)) {
    dict.insert(item.key(), item.value().detach().to(torch::kCPU).contiguous());
  }
  return dict;
}

// torch::pickle_save without the TorchScript type tag on the dict
// (torch.jit._pickle.restore_type_tag), which Python's torch.load with
// weights_only=True (its default since 2.6) refuses; the zip container layout
// is that of torch.save / torch::pickle_save.
std::string PickleSave(const c10::Dict<std::string, at::Tensor>& dict) {
  std::vector<char> pickle_data;
  torch::jit::Pickler pickler(
      [&](const char* buf, size_t size) {
        pickle_data.insert(pickle_data.end(), buf, buf + size);
      },
      /*tensor_table=*/nullptr, /*type_renamer=*/nullptr,
      /*memoized_class_types=*/nullptr, /*get_tensor_id=*/nullptr,
      /*tag_aggregates=*/false);
  pickler.protocol();
  pickler.pushIValue(c10::IValue(dict));
  pickler.stop();

  std::string out;
  out.reserve(pickle_data.size() + 1024);
  {
    caffe2::serialize::PyTorchStreamWriter writer(
        [&](const void* bytes, size_t len) -> size_t {
          out.append(static_cast<const char*>(bytes), len);
          return len;
        });
    uint32_t crc = util::Crc32Extend(0, pickle_data.data(), pickle_data.size());
    size_t i = 0;
    for (const at::Tensor& tensor : pickler.tensorData()) {
      torch::jit::WriteableTensorData data =
          torch::jit::getWriteableTensorData(tensor);
      writer.writeRecord(absl::StrCat("data/", i++), data.data(),
                         data.sizeInBytes());
      crc = util::Crc32Extend(crc, data.data(), data.sizeInBytes());
    }
    writer.writeRecord("data.pkl", pickle_data.data(), pickle_data.size());
    const std::string crc_text = absl::StrCat(crc);
    writer.writeRecord(kChecksumRecord, crc_text.data(), crc_text.size());
    writer.writeEndOfFile();
  }
  return out;
}

absl::StatusOr<std::vector<std::pair<std::string, at::Tensor>>> PickleLoad(
    const std::string& bytes) {
  c10::IValue value;
  try {
    {
      std::istringstream stream(bytes);
      caffe2::serialize::PyTorchStreamReader reader(&stream);
      if (reader.hasRecord(kChecksumRecord)) {
        auto [want_data, want_size] = reader.getRecord(kChecksumRecord);
        const std::string want(static_cast<const char*>(want_data.get()),
                               want_size);
        auto [pkl, pkl_size] = reader.getRecord("data.pkl");
        uint32_t crc = util::Crc32Extend(0, pkl.get(), pkl_size);
        for (int i = 0;; ++i) {
          const std::string name = absl::StrCat("data/", i);
          if (!reader.hasRecord(name)) break;
          auto [data, size] = reader.getRecord(name);
          crc = util::Crc32Extend(crc, data.get(), size);
        }
        if (absl::StrCat(crc) != want) {
          return absl::DataLossError(
              absl::StrCat("weights archive checksum mismatch: CRC-32 ", crc,
                           ", recorded ", want));
        }
      }
    }
    value = torch::pickle_load(std::vector<char>(bytes.begin(), bytes.end()));
  } catch (const c10::Error& e) {
    return absl::DataLossError(
        absl::StrCat("cannot read weights: ", e.what_without_backtrace()));
  } catch (const std::exception& e) {
    return absl::DataLossError(absl::StrCat("cannot read weights: ", e.what()));
  }
  if (!value.isGenericDict()) {
    return absl::DataLossError(absl::StrCat(
        "weights file holds a ", value.tagKind(), ", not a dict of tensors"));
  }
  std::vector<std::pair<std::string, at::Tensor>> entries;
  for (const auto& item : value.toGenericDict()) {
    if (!item.key().isString() || !item.value().isTensor()) {
      return absl::DataLossError(
          "weights file holds a dict that is not {name: tensor}");
    }
    entries.emplace_back(item.key().toStringRef(), item.value().toTensor());
  }
  return entries;
}

std::string ShapeString(at::IntArrayRef sizes) {
  return absl::StrCat("[", absl::StrJoin(sizes, ", "), "]");
}

}  // namespace

PolicyNetImpl::PolicyNetImpl(const ModelShape& shape) : shape_(shape) {
  LUXRL_CHECK(ShapeIsValid(shape));
  const bool unet = shape.encoder == EncoderKind::kUNet;
  torch::nn::ModuleList down =
      register_module(unet ? "down" : "encoder", torch::nn::ModuleList());
  int64_t prev = shape.in_channels;
  for (size_t s = 0; s < shape.stage_channels.size(); ++s) {
    const int c = shape.stage_channels[s];
    Stage stage(prev, c, shape.blocks_per_stage, shape.se_reduction,
                unet && s > 0 ? 2 : 1);
    down->push_back(stage);
    down_.push_back(stage.ptr());
    prev = c;
  }
  if (unet) {
    torch::nn::ModuleList up = register_module("up", torch::nn::ModuleList());
    // up.{k} merges into stage (levels - 2 - k): the deepest first.
    for (size_t s = shape.stage_channels.size() - 1; s-- > 0;) {
      UpStage stage(shape.stage_channels[s + 1], shape.stage_channels[s],
                    shape.up_blocks, shape.se_reduction);
      up->push_back(stage);
      up_.push_back(stage.ptr());
    }
  }
  prev = shape.output_channels();
  robot_head_ = register_module(
      "robot_head",
      torch::nn::Sequential(
          MakeConv(prev, shape.head_hidden, 1, kHiddenGain), torch::nn::ReLU(),
          MakeConv(shape.head_hidden, rl::kRobotLogits, 1, kPolicyGain)));
  factory_head_ = register_module(
      "factory_head",
      torch::nn::Sequential(
          MakeConv(prev, shape.head_hidden, 1, kHiddenGain), torch::nn::ReLU(),
          MakeConv(shape.head_hidden, rl::kFactoryLogits, 1, kPolicyGain)));
  critic_hidden_ = register_module(
      "critic_hidden", MakeLinear(prev, shape.critic_hidden, kHiddenGain));
  critic_out_ = register_module("critic_out",
                                MakeLinear(shape.critic_hidden, 1, kValueGain));
}

PolicyOutput PolicyNetImpl::forward(const torch::Tensor& obs) {
  LUXRL_CHECK(obs.dim() == 4 && obs.size(1) == shape_.in_channels);
  torch::Tensor x = obs;
  std::vector<torch::Tensor> skips;
  for (const auto& stage : down_) {
    x = std::static_pointer_cast<StageImpl>(stage)->forward(x);
    if (!up_.empty()) skips.push_back(x);
  }
  for (size_t k = 0; k < up_.size(); ++k) {
    x = std::static_pointer_cast<UpStageImpl>(up_[k])->forward(
        x, skips[skips.size() - 2 - k]);
  }
  PolicyOutput out;
  out.robot_logits = robot_head_->forward(x);
  out.factory_logits = factory_head_->forward(x);
  torch::Tensor pooled = x.mean({2, 3});
  if (shape_.critic_scaled_pool) {
    pooled =
        pooled * std::sqrt(static_cast<double>(shape_.height) * shape_.width);
  }
  out.value = critic_out_->forward(torch::relu(critic_hidden_->forward(pooled)))
                  .squeeze(-1);
  return out;
}

void PolicyNetImpl::RescaleValueOutput(double scale, double shift) {
  torch::NoGradGuard no_grad;
  critic_out_->weight.mul_(scale);
  critic_out_->bias.mul_(scale).add_(shift);
}

int64_t PolicyNetImpl::NumParameters() const {
  int64_t n = 0;
  for (const torch::Tensor& p : parameters(/*recurse=*/true)) n += p.numel();
  return n;
}

std::string SerializeWeights(PolicyNet& net) {
  return PickleSave(StateDict(net));
}

absl::Status DeserializeWeights(PolicyNet& net, const std::string& bytes) {
  absl::StatusOr<std::vector<std::pair<std::string, at::Tensor>>> loaded =
      PickleLoad(bytes);
  if (!loaded.ok()) return loaded.status();

  // Module tensors by name (parameters, then buffers).
  std::vector<std::pair<std::string, torch::Tensor>> targets;
  for (const auto& item : net->named_parameters(/*recurse=*/true)) {
    targets.emplace_back(item.key(), item.value());
  }
  for (const auto& item : net->named_buffers(/*recurse=*/true)) {
    targets.emplace_back(item.key(), item.value());
  }
  std::unordered_map<std::string, const at::Tensor*> by_name;
  for (const auto& [name, tensor] : *loaded) {
    if (!by_name.emplace(name, &tensor).second) {
      return absl::DataLossError(
          absl::StrCat("weights hold \"", name, "\" twice"));
    }
  }
  // Check everything before changing anything.
  std::vector<std::pair<torch::Tensor, const at::Tensor*>> copies;
  for (const auto& [name, target] : targets) {
    auto it = by_name.find(name);
    if (it == by_name.end()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "weights lack \"", name, "\" ", ShapeString(target.sizes()),
          " of model ", net->shape().ToString()));
    }
    const at::Tensor& source = *it->second;
    if (source.sizes() != target.sizes()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "weights \"", name, "\" has shape ", ShapeString(source.sizes()),
          ", model ", net->shape().ToString(), " wants ",
          ShapeString(target.sizes())));
    }
    if (source.scalar_type() != target.scalar_type()) {
      return absl::InvalidArgumentError(
          absl::StrCat("weights \"", name, "\" has dtype ",
                       c10::toString(source.scalar_type()), ", model wants ",
                       c10::toString(target.scalar_type())));
    }
    copies.emplace_back(target, &source);
    by_name.erase(it);
  }
  if (!by_name.empty()) {
    std::vector<std::string> extra;
    for (const auto& [name, tensor] : *loaded) {
      if (by_name.count(name) > 0) extra.push_back(name);
    }
    return absl::InvalidArgumentError(
        absl::StrCat("weights hold \"", extra.front(), "\" (", extra.size(),
                     " extra tensors), which model ", net->shape().ToString(),
                     " does not have"));
  }
  torch::NoGradGuard no_grad;
  for (auto& [target, source] : copies) target.copy_(*source);
  return absl::OkStatus();
}

absl::Status SaveWeights(PolicyNet& net, const std::string& path) {
  const std::string bytes = SerializeWeights(net);
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) {
      return absl::UnavailableError(
          absl::StrCat("cannot open \"", tmp, "\" for writing"));
    }
    out.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    out.flush();
    if (!out) {
      std::remove(tmp.c_str());
      return absl::UnavailableError(absl::StrCat("cannot write \"", tmp, "\""));
    }
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    std::remove(tmp.c_str());
    return absl::UnavailableError(
        absl::StrCat("cannot rename \"", tmp, "\" to \"", path, "\""));
  }
  return absl::OkStatus();
}

absl::Status LoadWeights(PolicyNet& net, const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    return absl::NotFoundError(absl::StrCat("cannot open \"", path, "\""));
  }
  std::string bytes((std::istreambuf_iterator<char>(in)),
                    std::istreambuf_iterator<char>());
  if (in.bad()) {
    return absl::DataLossError(absl::StrCat("cannot read \"", path, "\""));
  }
  absl::Status status = DeserializeWeights(net, bytes);
  if (!status.ok()) {
    return absl::Status(status.code(),
                        absl::StrCat(path, ": ", status.message()));
  }
  return status;
}

bool RetainFreedCpuMemory() {
#if defined(__GLIBC__)
  const bool no_mmap = mallopt(M_MMAP_MAX, 0) == 1;
  const bool no_trim = mallopt(M_TRIM_THRESHOLD, INT_MAX) == 1;
  return no_mmap && no_trim;
#else
  return false;
#endif
}

}  // namespace luxrl::nn
