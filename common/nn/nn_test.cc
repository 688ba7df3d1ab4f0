#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <string>
#include <vector>

#include "ATen/CPUGeneratorImpl.h"
#include "absl/status/status.h"
#include "common/nn/distributions.h"
#include "common/nn/model_shape.h"
#include "common/nn/policy_net.h"
#include "common/rl/spec.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "proto/config.pb.h"
#include "torch/torch.h"

namespace luxrl::nn {
namespace {

using rl::kFactoryLogits;
using rl::kNumRobotComponents;
using rl::kRobotComponentOffset;
using rl::kRobotComponentSize;
using rl::kRobotLogits;
using ::testing::HasSubstr;

ModelShape SmallShape(int in_channels, int size) {
  proto::ModelConfig config;
  config.set_preset("small");
  absl::StatusOr<ModelShape> shape =
      ResolveModelShape(config, in_channels, size, size);
  EXPECT_TRUE(shape.ok()) << shape.status();
  return *shape;
}

// A smaller shape than the preset for the tests that do not care.
ModelShape TinyShape(int in_channels, int size) {
  ModelShape shape;
  shape.in_channels = in_channels;
  shape.height = size;
  shape.width = size;
  shape.stage_channels = {8};
  shape.blocks_per_stage = 1;
  shape.se_reduction = 4;
  shape.head_hidden = 8;
  shape.critic_hidden = 8;
  return shape;
}

std::string TempPath(const std::string& name) {
  return (std::filesystem::path(::testing::TempDir()) / name).string();
}

// ---------------------------------------------------------------- shapes

TEST(NnShapeTest, PresetsAndOverrides) {
  proto::ModelConfig config;  // preset defaults to "small"
  ASSERT_OK_AND_ASSIGN(ModelShape small, ResolveModelShape(config, 17));
  EXPECT_EQ(small.in_channels, 17);
  EXPECT_EQ(small.height, 48);
  EXPECT_EQ(small.width, 48);
  EXPECT_EQ(small.stage_channels, std::vector<int>({32}));
  EXPECT_EQ(small.blocks_per_stage, 4);
  EXPECT_EQ(small.head_hidden, 32);
  EXPECT_EQ(small.critic_hidden, 64);
  EXPECT_EQ(small.se_reduction, 16);
  EXPECT_TRUE(small.critic_scaled_pool);  // the config's default
  EXPECT_EQ(small.ToString(),
            "in=17 48x48 stages=[32x4] se=16 head=32 critic=64 "
            "pool=scaled_mean");

  config.set_preset("paper");
  ASSERT_OK_AND_ASSIGN(ModelShape paper, ResolveModelShape(config, 22, 32, 40));
  EXPECT_EQ(paper.stage_channels, std::vector<int>({32, 64, 128, 256}));
  EXPECT_EQ(paper.blocks_per_stage, 2);
  EXPECT_EQ(paper.head_hidden, 64);
  EXPECT_EQ(paper.critic_hidden, 128);
  EXPECT_EQ(paper.ToString(),
            "in=22 32x40 stages=[32x2,64x2,128x2,256x2] se=16 head=64 "
            "critic=128 pool=scaled_mean");
  EXPECT_NE(paper, small);

  config.add_stage_channels(48);
  config.add_stage_channels(96);
  config.set_blocks_per_stage(0);
  config.set_head_hidden(7);
  config.set_critic_hidden(9);
  config.set_se_reduction(3);
  ASSERT_OK_AND_ASSIGN(ModelShape custom, ResolveModelShape(config, 5, 8, 8));
  EXPECT_EQ(custom.stage_channels, std::vector<int>({48, 96}));
  EXPECT_EQ(custom.blocks_per_stage, 0);
  EXPECT_EQ(custom.head_hidden, 7);
  EXPECT_EQ(custom.critic_hidden, 9);
  EXPECT_EQ(custom.se_reduction, 3);
  ModelShape copy = custom;
  EXPECT_EQ(copy, custom);
}

TEST(NnShapeTest, CriticPoolScalesTheMeanBySqrtOfTheCells) {
  proto::ModelConfig config;
  config.set_critic_pool("scaled_mean");
  ASSERT_OK_AND_ASSIGN(ModelShape scaled, ResolveModelShape(config, 3, 4, 4));
  EXPECT_TRUE(scaled.critic_scaled_pool);
  EXPECT_THAT(scaled.ToString(), HasSubstr("pool=scaled_mean"));
  ModelShape mean_shape = scaled;
  mean_shape.critic_scaled_pool = false;
  EXPECT_NE(mean_shape, scaled);
  EXPECT_EQ(ParameterCount(mean_shape), ParameterCount(scaled));
  config.set_critic_pool("max");
  EXPECT_THAT(ResolveModelShape(config, 3, 4, 4),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("mean, scaled_mean")));
  // Same weights: the critic's hidden layer sees the pooled features 4x
  // (sqrt(16)) larger, the policy heads are unchanged.
  torch::manual_seed(9);
  PolicyNet a(mean_shape);
  PolicyNet b(scaled);
  ASSERT_OK(DeserializeWeights(b, SerializeWeights(a)));
  const torch::Tensor obs = torch::randn({2, 3, 4, 4});
  const PolicyOutput oa = a->forward(obs);
  const PolicyOutput ob = b->forward(obs);
  EXPECT_TRUE(torch::equal(oa.robot_logits, ob.robot_logits));
  EXPECT_FALSE(torch::allclose(oa.value, ob.value));
}

TEST(NnShapeTest, RejectsBadConfigs) {
  proto::ModelConfig config;
  config.set_preset("huge");
  EXPECT_THAT(
      ResolveModelShape(config, 17),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("small, paper")));
  auto bad = [](auto edit, int in = 17, int h = 48, int w = 48) {
    proto::ModelConfig c;
    edit(c);
    return ResolveModelShape(c, in, h, w).status();
  };
  const auto invalid = absl::StatusCode::kInvalidArgument;
  EXPECT_THAT(bad([](auto& c) { c.add_stage_channels(0); }),
              StatusIs(invalid, HasSubstr("stage_channels")));
  EXPECT_THAT(bad([](auto& c) { c.add_stage_channels(4097); }),
              StatusIs(invalid));
  EXPECT_THAT(bad([](auto& c) { c.set_blocks_per_stage(-1); }),
              StatusIs(invalid, HasSubstr("blocks_per_stage")));
  EXPECT_THAT(bad([](auto& c) { c.set_blocks_per_stage(65); }),
              StatusIs(invalid));
  EXPECT_THAT(bad([](auto& c) { c.set_se_reduction(0); }),
              StatusIs(invalid, HasSubstr("se_reduction")));
  EXPECT_THAT(bad([](auto& c) { c.set_head_hidden(0); }),
              StatusIs(invalid, HasSubstr("head_hidden")));
  EXPECT_THAT(bad([](auto& c) { c.set_critic_hidden(5000); }),
              StatusIs(invalid, HasSubstr("critic_hidden")));
  EXPECT_THAT(bad([](auto& c) { c.set_encoder("densenet"); }),
              StatusIs(invalid, HasSubstr("known: resnet, unet")));
  EXPECT_THAT(bad([](auto& c) { c.set_up_blocks(65); }),
              StatusIs(invalid, HasSubstr("up_blocks")));
  EXPECT_THAT(bad([](auto&) {}, 0),
              StatusIs(invalid, HasSubstr("in_channels")));
  EXPECT_THAT(bad([](auto&) {}, 17, 0), StatusIs(invalid, HasSubstr("height")));
  EXPECT_THAT(bad([](auto&) {}, 17, 48, 129),
              StatusIs(invalid, HasSubstr("width")));
}

TEST(NnShapeTest, PaperPresetCounts) {
  proto::ModelConfig config;
  config.set_preset("paper");
  ASSERT_OK_AND_ASSIGN(ModelShape paper, ResolveModelShape(config, 17));
  // Hand count: encoder 3,550,588 + robot head 17,878 + factory head 16,708
  // + critic 33,025.
  EXPECT_EQ(ParameterCount(paper), 3618199);
  // Convolutions: 3,559,840 MACs per cell x 2304 cells, + SE and critic
  // linears (21,760 + 32,896).
  EXPECT_EQ(MacsPerForward(paper), int64_t{3559840} * 2304 + 21760 + 32896);
  EXPECT_NEAR(static_cast<double>(MacsPerForward(paper)), 8.2e9, 0.05e9);

  PolicyNet net(paper);
  EXPECT_EQ(net->NumParameters(), ParameterCount(paper));
}

TEST(NnShapeTest, UNetPresetReachesTheWholeMapAtTheSmallCost) {
  proto::ModelConfig config;
  config.set_preset("unet");
  ASSERT_OK_AND_ASSIGN(ModelShape unet, ResolveModelShape(config, 17));
  EXPECT_EQ(unet.encoder, EncoderKind::kUNet);
  EXPECT_EQ(unet.stage_channels, std::vector<int>({32, 48, 64, 96}));
  EXPECT_EQ(unet.output_channels(), 32);
  EXPECT_EQ(unet.ToString(),
            "in=17 48x48 unet stages=[32x1,48x1,64x1,96x1] up=1 se=16 head=32 "
            "critic=64 pool=scaled_mean");
  // Hand count at 48/24/12/6 cells: down convs and blocks, up merges and
  // blocks, heads at 2304 cells, SE and critic linears.
  const int64_t cells[] = {2304, 576, 144, 36};
  const int64_t c[] = {32, 48, 64, 96};
  int64_t macs = 0;
  int64_t prev = 17;
  for (int s = 0; s < 4; ++s) {
    macs += (prev * c[s] * 9 + 2 * c[s] * c[s] * 9) * cells[s] +
            2 * c[s] * std::max<int64_t>(1, c[s] / 16);
    prev = c[s];
  }
  for (int s = 2; s >= 0; --s) {
    macs += (c[s + 1] * c[s] + 2 * c[s] * c[s] * 9) * cells[s] +
            2 * c[s] * std::max<int64_t>(1, c[s] / 16);
  }
  macs += (2 * 32 * 32 + 32 * 26) * 2304 + 32 * 64 + 64;
  EXPECT_EQ(MacsPerForward(unet), macs);
  const ModelShape small = SmallShape(17, 48);
  EXPECT_LT(MacsPerForward(unet), MacsPerForward(small) * 11 / 10);
  // Receptive fields: the small preset's 9 3x3 convs give 19 cells; the
  // U-Net's deepest level (cells 8 apart) alone spans more than the map.
  EXPECT_EQ(ReceptiveField(small), 19);
  EXPECT_EQ(ReceptiveField(unet), 105);
  // The encoder field switches a preset's layout; up_blocks applies to it.
  config.set_preset("small");
  config.set_encoder("unet");
  config.set_up_blocks(2);
  ASSERT_OK_AND_ASSIGN(ModelShape small_unet, ResolveModelShape(config, 17));
  EXPECT_EQ(small_unet.encoder, EncoderKind::kUNet);
  EXPECT_EQ(small_unet.up_blocks, 2);
  EXPECT_NE(small_unet, small);
  // A one-level U-Net is the ResNet's stage 0 (no down or up steps).
  ModelShape one_level = small;
  one_level.encoder = EncoderKind::kUNet;
  EXPECT_EQ(MacsPerForward(one_level), MacsPerForward(small));
  EXPECT_EQ(ReceptiveField(one_level), ReceptiveField(small));
}

// ------------------------------------------------------------ policy net

TEST(NnPolicyNetTest, OutputShapes) {
  torch::manual_seed(1);
  PolicyNet net(SmallShape(17, 8));
  const torch::Tensor obs = torch::randn({3, 17, 8, 8});
  PolicyOutput out = net->forward(obs);
  EXPECT_EQ(out.robot_logits.sizes(), at::IntArrayRef({3, kRobotLogits, 8, 8}));
  EXPECT_EQ(out.factory_logits.sizes(),
            at::IntArrayRef({3, kFactoryLogits, 8, 8}));
  EXPECT_EQ(out.value.sizes(), at::IntArrayRef({3}));
  EXPECT_TRUE(torch::isfinite(out.robot_logits).all().item<bool>());
  EXPECT_TRUE(torch::isfinite(out.value).all().item<bool>());

  // Non-square maps work too (no downsampling).
  ModelShape rect = TinyShape(4, 1);
  rect.height = 3;
  rect.width = 5;
  PolicyNet rect_net(rect);
  out = rect_net->forward(torch::randn({2, 4, 3, 5}));
  EXPECT_EQ(out.robot_logits.sizes(), at::IntArrayRef({2, kRobotLogits, 3, 5}));
}

TEST(NnPolicyNetTest, UNetOutputShapesNamesAndCounts) {
  torch::manual_seed(5);
  ModelShape shape = TinyShape(4, 1);
  shape.encoder = EncoderKind::kUNet;
  shape.stage_channels = {6, 8, 10};
  shape.up_blocks = 2;
  // Odd sizes: 5x7 -> 3x4 -> 2x2 on the way down, upsampled back to them.
  shape.height = 5;
  shape.width = 7;
  PolicyNet net(shape);
  EXPECT_EQ(net->NumParameters(), ParameterCount(shape));
  std::set<std::string> names;
  for (const auto& item : net->named_parameters()) names.insert(item.key());
  for (const char* name : {"down.0.conv.weight", "down.2.conv.bias",
                           "down.1.blocks.0.conv1.weight", "up.0.merge.weight",
                           "up.1.merge.bias", "up.1.blocks.1.se_fc2.weight",
                           "robot_head.0.weight", "critic_hidden.weight"}) {
    EXPECT_EQ(names.count(name), 1u) << name;
  }
  EXPECT_EQ(names.count("encoder.0.conv.weight"), 0u);
  const auto params = net->named_parameters();
  EXPECT_EQ(params["down.1.conv.weight"].sizes(),
            at::IntArrayRef({8, 6, 3, 3}));
  EXPECT_EQ(params["up.0.merge.weight"].sizes(),  // level 2 -> level 1
            at::IntArrayRef({8, 10, 1, 1}));
  EXPECT_EQ(params["robot_head.0.weight"].size(1), 6);

  const torch::Tensor obs = torch::randn({2, 4, 5, 7});
  PolicyOutput out = net->forward(obs);
  EXPECT_EQ(out.robot_logits.sizes(), at::IntArrayRef({2, kRobotLogits, 5, 7}));
  EXPECT_EQ(out.factory_logits.sizes(),
            at::IntArrayRef({2, kFactoryLogits, 5, 7}));
  EXPECT_EQ(out.value.sizes(), at::IntArrayRef({2}));
  EXPECT_TRUE(torch::isfinite(out.robot_logits).all().item<bool>());
  // Every parameter gets a gradient (the deepest level and the up path are
  // in the output's graph).
  (out.robot_logits.sum() + out.factory_logits.sum() + out.value.sum())
      .backward();
  for (const auto& item : net->named_parameters()) {
    ASSERT_TRUE(item.value().grad().defined()) << item.key();
  }
  EXPECT_GT(params["down.2.conv.weight"].grad().abs().sum().item<float>(), 0);

  // The weights round-trip, and a ResNet refuses them by name.
  PolicyNet copy(shape);
  ASSERT_OK(DeserializeWeights(copy, SerializeWeights(net)));
  torch::NoGradGuard no_grad;
  EXPECT_TRUE(torch::equal(copy->forward(obs).robot_logits,
                           net->forward(obs).robot_logits));
  ModelShape resnet = shape;
  resnet.encoder = EncoderKind::kResNet;
  PolicyNet other(resnet);
  EXPECT_THAT(DeserializeWeights(other, SerializeWeights(net)),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("lack \"encoder.0.conv.weight\"")));
}

TEST(NnPolicyNetTest, ParameterCountMatchesModule) {
  std::vector<ModelShape> shapes = {SmallShape(17, 8), TinyShape(3, 4)};
  ModelShape multi = TinyShape(22, 6);
  multi.stage_channels = {5, 12, 7};
  multi.blocks_per_stage = 2;
  multi.se_reduction = 16;  // SE hidden clamps to 1
  shapes.push_back(multi);
  ModelShape no_blocks = TinyShape(2, 4);
  no_blocks.blocks_per_stage = 0;
  shapes.push_back(no_blocks);
  ModelShape unet = multi;
  unet.encoder = EncoderKind::kUNet;
  unet.up_blocks = 0;
  shapes.push_back(unet);
  for (const ModelShape& shape : shapes) {
    PolicyNet net(shape);
    EXPECT_EQ(net->NumParameters(), ParameterCount(shape)) << shape.ToString();
    int64_t total = 0;
    for (const auto& p : net->parameters()) total += p.numel();
    EXPECT_EQ(total, ParameterCount(shape)) << shape.ToString();
    EXPECT_GT(MacsPerForward(shape), 0);
  }
  // Small preset at 48x48: 17->32 conv + 8 convs 32->32 + heads per cell.
  ModelShape small48 = SmallShape(17, 48);
  EXPECT_EQ(
      MacsPerForward(small48),
      int64_t{(9 * 17 * 32 + 8 * 9 * 32 * 32 + 2 * 32 * 32 + 32 * 26)} * 2304 +
          4 * 2 * 32 * 2 + 32 * 64 + 64);
}

TEST(NnPolicyNetTest, StableNamesAndInit) {
  torch::manual_seed(2);
  ModelShape shape = TinyShape(3, 4);
  shape.stage_channels = {8, 16};
  shape.blocks_per_stage = 2;
  PolicyNet net(shape);
  std::set<std::string> names;
  for (const auto& item : net->named_parameters()) names.insert(item.key());
  for (const char* name :
       {"encoder.0.conv.weight", "encoder.0.conv.bias",
        "encoder.0.blocks.0.conv1.weight", "encoder.0.blocks.1.conv2.bias",
        "encoder.1.blocks.1.se_fc1.weight", "encoder.1.blocks.1.se_fc2.bias",
        "robot_head.0.weight", "robot_head.2.weight", "factory_head.2.bias",
        "critic_hidden.weight", "critic_out.bias"}) {
    EXPECT_EQ(names.count(name), 1u) << name;
  }
  EXPECT_EQ(names.size(), net->named_parameters().size());

  torch::NoGradGuard no_grad;
  for (const auto& item : net->named_parameters()) {
    if (item.key().find("bias") != std::string::npos) {
      EXPECT_EQ(item.value().abs().max().item<float>(), 0.0f) << item.key();
    }
  }
  // Orthogonal rows with gain 0.01 on the policy outputs (22 x 8: columns
  // orthonormal, so W^T W = gain^2 I), gain 1 on the value.
  auto gram = [](const torch::Tensor& w) {
    torch::Tensor m = w.reshape({w.size(0), -1});
    return m.size(0) <= m.size(1) ? m.matmul(m.t()) : m.t().matmul(m);
  };
  const auto params = net->named_parameters();
  torch::Tensor g = gram(params["robot_head.2.weight"]);
  EXPECT_TRUE(torch::allclose(g, 1e-4 * torch::eye(g.size(0)), 1e-3, 1e-7));
  g = gram(params["critic_out.weight"]);
  EXPECT_NEAR(g.item<float>(), 1.0f, 1e-5);
  g = gram(params["encoder.1.blocks.0.conv1.weight"]);
  EXPECT_TRUE(torch::allclose(g, 2.0 * torch::eye(g.size(0)), 1e-3, 1e-4));
}

// --------------------------------------------------------------- weights

TEST(NnWeightsTest, RoundTripIsBitIdentical) {
  torch::manual_seed(3);
  const ModelShape shape = SmallShape(5, 6);
  PolicyNet a(shape);
  torch::manual_seed(4);
  PolicyNet b(shape);
  PolicyNet c(shape);
  const torch::Tensor obs = torch::randn({2, 5, 6, 6});
  torch::NoGradGuard no_grad;
  const PolicyOutput want = a->forward(obs);
  ASSERT_FALSE(torch::equal(b->forward(obs).robot_logits, want.robot_logits));

  const std::string path = TempPath("nn_weights_roundtrip.pt");
  ASSERT_OK(SaveWeights(a, path));
  ASSERT_OK(LoadWeights(b, path));
  PolicyOutput got = b->forward(obs);
  EXPECT_TRUE(torch::equal(got.robot_logits, want.robot_logits));
  EXPECT_TRUE(torch::equal(got.factory_logits, want.factory_logits));
  EXPECT_TRUE(torch::equal(got.value, want.value));

  const std::string bytes = SerializeWeights(a);
  ASSERT_OK(DeserializeWeights(c, bytes));
  got = c->forward(obs);
  EXPECT_TRUE(torch::equal(got.robot_logits, want.robot_logits));
  EXPECT_TRUE(torch::equal(got.value, want.value));
  // Same weights, same bytes.
  EXPECT_EQ(SerializeWeights(c), bytes);
  std::filesystem::remove(path);
}

TEST(NnWeightsTest, PythonReadableLayout) {
  torch::manual_seed(5);
  PolicyNet net(TinyShape(3, 4));
  const std::string bytes = SerializeWeights(net);
  // A zip (torch.save's container) with data.pkl and one record per tensor,
  // and no TorchScript type tag (which torch.load(weights_only=True) would
  // refuse).
  EXPECT_EQ(bytes.substr(0, 2), "PK");
  EXPECT_NE(bytes.find("data.pkl"), std::string::npos);
  EXPECT_NE(bytes.find("encoder.0.conv.weight"), std::string::npos);
  EXPECT_NE(bytes.find("_rebuild_tensor_v2"), std::string::npos);
  EXPECT_EQ(bytes.find("restore_type_tag"), std::string::npos);
  // torch::pickle_load reads it back as a plain dict of tensors.
  const c10::IValue value =
      torch::pickle_load(std::vector<char>(bytes.begin(), bytes.end()));
  ASSERT_TRUE(value.isGenericDict());
  EXPECT_EQ(value.toGenericDict().size(), net->named_parameters().size());
}

TEST(NnWeightsTest, ShapeMismatchIsInvalidArgument) {
  torch::manual_seed(6);
  const ModelShape shape = TinyShape(3, 4);
  PolicyNet net(shape);
  const std::string bytes = SerializeWeights(net);

  ModelShape wider = shape;
  wider.head_hidden = 9;
  PolicyNet other(wider);
  const torch::Tensor before =
      other->named_parameters()["robot_head.0.weight"].clone();
  EXPECT_THAT(DeserializeWeights(other, bytes),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("robot_head.0.weight")));
  // Nothing was changed by the failed load.
  EXPECT_TRUE(
      torch::equal(other->named_parameters()["robot_head.0.weight"], before));

  ModelShape deeper = shape;
  deeper.blocks_per_stage = 2;
  PolicyNet more(deeper);
  EXPECT_THAT(DeserializeWeights(more, bytes),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("lack \"encoder.0.blocks.1.")));

  ModelShape shallower = shape;
  shallower.blocks_per_stage = 0;
  PolicyNet fewer(shallower);
  EXPECT_THAT(DeserializeWeights(fewer, bytes),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("encoder.0.blocks.0.")));

  ModelShape input = shape;
  input.in_channels = 4;
  PolicyNet planes(input);
  const std::string path = TempPath("nn_weights_mismatch.pt");
  ASSERT_OK(SaveWeights(net, path));
  EXPECT_THAT(LoadWeights(planes, path),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("encoder.0.conv.weight")));
  std::filesystem::remove(path);
}

TEST(NnWeightsTest, CorruptDataIsDataLoss) {
  torch::manual_seed(7);
  PolicyNet net(TinyShape(3, 4));
  const std::string bytes = SerializeWeights(net);
  const auto data_loss = absl::StatusCode::kDataLoss;
  EXPECT_THAT(DeserializeWeights(net, ""), StatusIs(data_loss));
  EXPECT_THAT(DeserializeWeights(net, "not a weights file at all"),
              StatusIs(data_loss));
  EXPECT_THAT(DeserializeWeights(net, bytes.substr(0, bytes.size() / 2)),
              StatusIs(data_loss));
  EXPECT_THAT(DeserializeWeights(net, bytes.substr(0, bytes.size() - 100)),
              StatusIs(data_loss));
  // One flipped byte inside a tensor record: the zip's CRC-32 catches it.
  std::string flipped = bytes;
  flipped[bytes.size() / 3] ^= 0x01;
  EXPECT_THAT(DeserializeWeights(net, flipped), StatusIs(data_loss));
  std::string scrambled = bytes;
  for (size_t i = 0; i < scrambled.size(); i += 7) scrambled[i] ^= 0x5a;
  EXPECT_THAT(DeserializeWeights(net, scrambled), StatusIs(data_loss));

  // A valid archive of something else than a dict of tensors.
  const std::vector<char> list = torch::pickle_save(c10::IValue(int64_t{3}));
  EXPECT_THAT(DeserializeWeights(net, std::string(list.begin(), list.end())),
              StatusIs(data_loss, HasSubstr("not a dict")));

  EXPECT_THAT(LoadWeights(net, TempPath("nn_weights_missing.pt")),
              StatusIs(absl::StatusCode::kNotFound));
  const std::string path = TempPath("nn_weights_corrupt.pt");
  {
    std::ofstream out(path, std::ios::binary);
    out << "PK\x03\x04garbage";
  }
  EXPECT_THAT(LoadWeights(net, path), StatusIs(data_loss, HasSubstr(path)));
  std::filesystem::remove(path);
  // Still usable after the failed loads.
  EXPECT_OK(DeserializeWeights(net, bytes));
}

// --------------------------------------------------------- distributions

TEST(NnDistributionsTest, ExpandMaskBits) {
  const torch::Tensor bits =
      torch::tensor({int64_t{0b101}, int64_t{0}, int64_t{0b1000}}).view({1, 3});
  const torch::Tensor mask = ExpandMaskBits(bits, 4);
  EXPECT_EQ(mask.sizes(), at::IntArrayRef({1, 4, 3}));
  EXPECT_EQ(mask.scalar_type(), torch::kBool);
  const std::vector<std::vector<bool>> want = {{true, false, false},
                                               {false, false, false},
                                               {true, false, false},
                                               {false, false, true}};
  for (int k = 0; k < 4; ++k) {
    for (int n = 0; n < 3; ++n) {
      EXPECT_EQ(mask[0][k][n].item<bool>(), want[k][n]) << k << " " << n;
    }
  }
  // All 22 robot bits.
  const torch::Tensor full =
      ExpandMaskBits(torch::full({2, 5}, (int64_t{1} << 22) - 1), kRobotLogits);
  EXPECT_TRUE(full.all().item<bool>());
}

// A hand-built case: B = 2 samples on a 1x3 map. Sample 0: cell 0 a moving
// robot, cell 1 a transferring robot, cell 2 empty; factory at cell 1.
// Sample 1: cell 0 a digging robot, cell 2 a factory.
struct HandCase {
  torch::Tensor robot_logits;    // [2, 22, 1, 3]
  torch::Tensor factory_logits;  // [2, 4, 1, 3]
  torch::Tensor robot_mask;      // [2, 3]
  torch::Tensor factory_mask;    // [2, 3]
  SampledActions actions;
};

int64_t Bits(std::initializer_list<int> on) {
  int64_t bits = 0;
  for (int b : on) bits |= int64_t{1} << b;
  return bits;
}

HandCase MakeHandCase() {
  torch::manual_seed(11);
  HandCase h;
  h.robot_logits = torch::randn({2, kRobotLogits, 1, 3}, torch::kFloat32) * 2;
  h.factory_logits = torch::randn({2, kFactoryLogits, 1, 3}) * 2;
  const int move = kRobotComponentOffset[1];
  const int tdir = kRobotComponentOffset[2];
  const int amount = kRobotComponentOffset[3];
  const int res = kRobotComponentOffset[4];
  // Cell masks (type bits 0..5, move 6..9, transfer dir 10..14, amount
  // 15..18, resource 19..21).
  const int64_t moving =
      Bits({0, 1, 2, 4, move + 1, move + 3, tdir + 0, amount + 0, amount + 1,
            amount + 2, amount + 3, res + 2});
  const int64_t transferring =
      Bits({0, 1, 2, move + 0, tdir + 0, tdir + 4, amount + 0, amount + 1,
            amount + 2, amount + 3, res + 0, res + 2});
  const int64_t digging = Bits({0, 4, 5});  // no move / transfer bits at all
  h.robot_mask = torch::tensor({moving, transferring, int64_t{0}, digging,
                                int64_t{0}, int64_t{0}})
                     .view({2, 3});
  h.factory_mask = torch::tensor({int64_t{0}, Bits({0, 1, 3}), int64_t{0},
                                  int64_t{0}, int64_t{0}, Bits({0, 2})})
                       .view({2, 3});
  // type, move dir, transfer dir, amount, resource
  h.actions.robot = torch::tensor(std::vector<int64_t>{1, 3, 0, 2, 2,  //
                                                       2, 0, 4, 1, 0,  //
                                                       0, 0, 0, 0, 0,  //
                                                       4, 1, 2, 3, 1,  //
                                                       0, 0, 0, 0, 0,  //
                                                       0, 0, 0, 0, 0})
                        .view({2, 3, 5});
  h.actions.factory =
      torch::tensor(std::vector<int64_t>{0, 3, 0, 0, 0, 2}).view({2, 3});
  return h;
}

// log p(choice) and entropy of one component of one cell, in double.
struct Component {
  double log_prob;
  double entropy;
};
Component HandComponent(const torch::Tensor& logits /*[K]*/, int64_t bits,
                        int offset, int size, int choice) {
  std::vector<double> x;
  std::vector<bool> allowed;
  bool any = false;
  for (int k = 0; k < size; ++k) {
    x.push_back(logits[k].item<double>());
    allowed.push_back(((bits >> (offset + k)) & 1) != 0);
    any = any || allowed.back();
  }
  if (!any) return {-std::log(size), std::log(size)};  // uniform
  double max = -1e300;
  for (int k = 0; k < size; ++k) {
    if (allowed[k]) max = std::max(max, x[k]);
  }
  double z = 0;
  for (int k = 0; k < size; ++k) {
    if (allowed[k]) z += std::exp(x[k] - max);
  }
  const double lse = max + std::log(z);
  double entropy = 0;
  for (int k = 0; k < size; ++k) {
    if (allowed[k]) entropy -= std::exp(x[k] - lse) * (x[k] - lse);
  }
  return {allowed[choice] ? x[choice] - lse : -1e8, entropy};
}

void HandEvaluate(const HandCase& h, bool all_components,
                  std::vector<double>& log_prob, std::vector<double>& entropy) {
  log_prob.assign(2, 0.0);
  entropy.assign(2, 0.0);
  for (int b = 0; b < 2; ++b) {
    for (int n = 0; n < 3; ++n) {
      const int64_t rbits = h.robot_mask[b][n].item<int64_t>();
      if (rbits != 0) {
        const int64_t type = h.actions.robot[b][n][0].item<int64_t>();
        for (int c = 0; c < kNumRobotComponents; ++c) {
          const bool used = all_components || c == 0 ||
                            (c == 1 && type == rl::kRobotMove) ||
                            (c >= 2 && type == rl::kRobotTransfer);
          if (!used) continue;
          const torch::Tensor cell =
              h.robot_logits[b].select(1, 0).select(1, n).narrow(
                  0, kRobotComponentOffset[c], kRobotComponentSize[c]);
          const Component comp = HandComponent(
              cell, rbits, kRobotComponentOffset[c], kRobotComponentSize[c],
              static_cast<int>(h.actions.robot[b][n][c].item<int64_t>()));
          log_prob[b] += comp.log_prob;
          entropy[b] += comp.entropy;
        }
      }
      const int64_t fbits = h.factory_mask[b][n].item<int64_t>();
      if (fbits != 0) {
        const Component comp = HandComponent(
            h.factory_logits[b].select(1, 0).select(1, n), fbits, 0,
            kFactoryLogits,
            static_cast<int>(h.actions.factory[b][n].item<int64_t>()));
        log_prob[b] += comp.log_prob;
        entropy[b] += comp.entropy;
      }
    }
  }
}

TEST(NnDistributionsTest, LogProbAndEntropyMatchHandComputation) {
  const HandCase h = MakeHandCase();
  for (bool all : {false, true}) {
    SCOPED_TRACE(all ? "sum_all_components" : "used components");
    const ActionEvaluation eval =
        EvaluateActions(h.robot_logits, h.factory_logits, h.robot_mask,
                        h.factory_mask, h.actions, all);
    ASSERT_EQ(eval.log_prob.sizes(), at::IntArrayRef({2}));
    ASSERT_EQ(eval.entropy.sizes(), at::IntArrayRef({2}));
    std::vector<double> log_prob, entropy;
    HandEvaluate(h, all, log_prob, entropy);
    for (int b = 0; b < 2; ++b) {
      EXPECT_NEAR(eval.log_prob[b].item<double>(), log_prob[b], 1e-4) << b;
      EXPECT_NEAR(eval.entropy[b].item<double>(), entropy[b], 1e-4) << b;
    }
  }
  // The two modes differ: the move robot's transfer components and the
  // transfer robot's move component (and the dig robot's uniform components,
  // log 4 + log 5 + log 4 + log 3 of entropy) only count with
  // sum_all_components.
  const ActionEvaluation used =
      EvaluateActions(h.robot_logits, h.factory_logits, h.robot_mask,
                      h.factory_mask, h.actions, false);
  const ActionEvaluation all =
      EvaluateActions(h.robot_logits, h.factory_logits, h.robot_mask,
                      h.factory_mask, h.actions, true);
  EXPECT_NEAR(all.entropy[1].item<double>() - used.entropy[1].item<double>(),
              std::log(4.0 * 5 * 4 * 3), 1e-4);
  EXPECT_GT(std::abs(all.log_prob[0].item<double>() -
                     used.log_prob[0].item<double>()),
            1e-3);
}

TEST(NnDistributionsTest, MaskedEntriesGetZeroProbabilityAndGradient) {
  HandCase h = MakeHandCase();
  for (bool all : {false, true}) {
    torch::Tensor robot = h.robot_logits.clone().requires_grad_(true);
    torch::Tensor factory = h.factory_logits.clone().requires_grad_(true);
    const ActionEvaluation eval = EvaluateActions(
        robot, factory, h.robot_mask, h.factory_mask, h.actions, all);
    ASSERT_TRUE(torch::isfinite(eval.log_prob).all().item<bool>());
    ASSERT_TRUE(torch::isfinite(eval.entropy).all().item<bool>());
    (eval.log_prob.sum() + eval.entropy.sum()).backward();
    const torch::Tensor robot_allowed =
        ExpandMaskBits(h.robot_mask, kRobotLogits)
            .view({2, kRobotLogits, 1, 3});
    const torch::Tensor factory_allowed =
        ExpandMaskBits(h.factory_mask, kFactoryLogits)
            .view({2, kFactoryLogits, 1, 3});
    const torch::Tensor robot_grad = robot.grad();
    const torch::Tensor factory_grad = factory.grad();
    EXPECT_TRUE(torch::isfinite(robot_grad).all().item<bool>());
    EXPECT_EQ(robot_grad.masked_select(robot_allowed.logical_not())
                  .abs()
                  .max()
                  .item<float>(),
              0.0f);
    EXPECT_EQ(factory_grad.masked_select(factory_allowed.logical_not())
                  .abs()
                  .max()
                  .item<float>(),
              0.0f);
    // Allowed entries of used components do get gradient.
    EXPECT_GT(robot_grad.abs().sum().item<float>(), 0.0f);
    EXPECT_GT(factory_grad.abs().sum().item<float>(), 0.0f);
  }
  // A masked choice has probability exactly 0.
  h.actions.robot[0][0][1] = 0;  // move up: bit move+0 is masked at cell 0
  const ActionEvaluation eval =
      EvaluateActions(h.robot_logits, h.factory_logits, h.robot_mask,
                      h.factory_mask, h.actions);
  EXPECT_LT(eval.log_prob[0].item<float>(), -1e7f);
  EXPECT_EQ(eval.log_prob.exp()[0].item<float>(), 0.0f);
  EXPECT_GT(eval.log_prob.exp()[1].item<float>(), 0.0f);
}

TEST(NnDistributionsTest, UnusedCellsContributeNothing) {
  HandCase h = MakeHandCase();
  const ActionEvaluation base =
      EvaluateActions(h.robot_logits, h.factory_logits, h.robot_mask,
                      h.factory_mask, h.actions);
  // Change logits and actions at cells with mask 0 (robots: (0,2), (1,1),
  // (1,2); factories: (0,0), (0,2), (1,0), (1,1)) and at components the
  // chosen types do not use.
  HandCase g = h;
  g.robot_logits = h.robot_logits.clone();
  g.factory_logits = h.factory_logits.clone();
  g.actions.robot = h.actions.robot.clone();
  g.actions.factory = h.actions.factory.clone();
  g.robot_logits.select(3, 2).fill_(7.0f);
  g.robot_logits[1].select(2, 1).fill_(-3.0f);
  g.factory_logits.select(3, 0).fill_(5.0f);
  g.factory_logits[1].select(2, 1).fill_(5.0f);
  g.actions.robot[0][2] = torch::tensor(std::vector<int64_t>{2, 1, 1, 1, 1});
  g.actions.robot[1][1] = torch::tensor(std::vector<int64_t>{5, 2, 2, 2, 2});
  g.actions.factory[0][0] = 2;
  g.actions.factory[1][1] = 1;
  g.actions.robot[0][0][2] = 3;  // transfer dir of a move
  g.actions.robot[0][1][1] = 2;  // move dir of a transfer
  g.robot_logits[1].narrow(0, kRobotComponentOffset[1], 16).fill_(4.0f);
  const ActionEvaluation changed =
      EvaluateActions(g.robot_logits, g.factory_logits, g.robot_mask,
                      g.factory_mask, g.actions);
  EXPECT_TRUE(torch::equal(changed.log_prob, base.log_prob));
  EXPECT_TRUE(torch::equal(changed.entropy, base.entropy));

  // And they get no gradient.
  torch::Tensor robot = h.robot_logits.clone().requires_grad_(true);
  const ActionEvaluation eval = EvaluateActions(
      robot, h.factory_logits, h.robot_mask, h.factory_mask, h.actions);
  (eval.log_prob.sum() + eval.entropy.sum()).backward();
  EXPECT_EQ(robot.grad().select(3, 2).abs().max().item<float>(), 0.0f);
  EXPECT_EQ(robot.grad()[1].select(2, 1).abs().max().item<float>(), 0.0f);

  // Everything unused: zero.
  const ActionEvaluation empty = EvaluateActions(
      h.robot_logits, h.factory_logits, torch::zeros_like(h.robot_mask),
      torch::zeros_like(h.factory_mask), h.actions, true);
  EXPECT_EQ(empty.log_prob.abs().max().item<float>(), 0.0f);
  EXPECT_EQ(empty.entropy.abs().max().item<float>(), 0.0f);
}

// Random masks where every robot cell allows NOOP and random other bits.
void RandomMasks(int64_t batch, int64_t cells, torch::Tensor& robot,
                 torch::Tensor& factory) {
  robot = torch::randint(0, int64_t{1} << kRobotLogits, {batch, cells},
                         torch::kLong)
              .bitwise_or(1);
  factory = torch::randint(0, 16, {batch, cells}, torch::kLong).bitwise_or(1);
  // A quarter of the cells unused.
  const torch::Tensor unused = torch::rand({batch, cells}) < 0.25;
  robot.masked_fill_(unused, 0);
  factory.masked_fill_(torch::rand({batch, cells}) < 0.5, 0);
}

TEST(NnDistributionsTest, SamplingNeverPicksMaskedActions) {
  torch::manual_seed(21);
  const int64_t batch = 16, size = 8, cells = size * size;
  for (int round = 0; round < 4; ++round) {
    torch::Tensor robot_mask, factory_mask;
    RandomMasks(batch, cells, robot_mask, factory_mask);
    // Large logits so that a leak would show.
    const torch::Tensor robot_logits =
        torch::randn({batch, kRobotLogits, size, size}) * 20;
    const torch::Tensor factory_logits =
        torch::randn({batch, kFactoryLogits, size, size}) * 20;
    const torch::Tensor robot_allowed =
        ExpandMaskBits(robot_mask, kRobotLogits);  // [B, 22, N]
    const torch::Tensor factory_allowed =
        ExpandMaskBits(factory_mask, kFactoryLogits);
    for (bool deterministic : {false, true}) {
      for (int draw = 0; draw < (deterministic ? 1 : 25); ++draw) {
        const SampledActions a =
            SampleActions(robot_logits, factory_logits, robot_mask,
                          factory_mask, deterministic);
        ASSERT_EQ(a.robot.sizes(), at::IntArrayRef({batch, cells, 5}));
        ASSERT_EQ(a.factory.sizes(), at::IntArrayRef({batch, cells}));
        ASSERT_EQ(a.robot.scalar_type(), torch::kLong);
        for (int c = 0; c < kNumRobotComponents; ++c) {
          const torch::Tensor comp = robot_allowed.narrow(
              1, kRobotComponentOffset[c], kRobotComponentSize[c]);
          const torch::Tensor choice = a.robot.select(2, c);  // [B, N]
          ASSERT_TRUE((choice >= 0).all().item<bool>());
          ASSERT_TRUE((choice < kRobotComponentSize[c]).all().item<bool>());
          const torch::Tensor picked =
              comp.gather(1, choice.unsqueeze(1)).squeeze(1);
          // Wherever the component allows something, the pick is allowed.
          const torch::Tensor any = comp.any(1);
          ASSERT_TRUE(picked.logical_or(any.logical_not()).all().item<bool>())
              << "component " << c;
        }
        // Unused cells get all-zero actions.
        ASSERT_EQ(a.robot.masked_select(robot_mask.eq(0).unsqueeze(-1))
                      .abs()
                      .sum()
                      .item<int64_t>(),
                  0);
        ASSERT_EQ(a.factory.masked_select(factory_mask.eq(0))
                      .abs()
                      .sum()
                      .item<int64_t>(),
                  0);
        const torch::Tensor picked =
            factory_allowed.gather(1, a.factory.unsqueeze(1)).squeeze(1);
        ASSERT_TRUE(picked.logical_or(factory_allowed.any(1).logical_not())
                        .all()
                        .item<bool>());
      }
    }
  }
}

TEST(NnDistributionsTest, AcceptsOtherMaskDtypesAndNoUsedCells) {
  const HandCase h = MakeHandCase();
  const ActionEvaluation want =
      EvaluateActions(h.robot_logits, h.factory_logits, h.robot_mask,
                      h.factory_mask, h.actions);
  // uint32 robot bits fit int32; factory bits are bytes in rl::ActionMasks.
  const ActionEvaluation got = EvaluateActions(
      h.robot_logits, h.factory_logits, h.robot_mask.to(torch::kInt),
      h.factory_mask.to(torch::kByte), h.actions);
  EXPECT_TRUE(torch::equal(got.log_prob, want.log_prob));
  EXPECT_TRUE(torch::equal(got.entropy, want.entropy));
  const SampledActions greedy = SampleActions(
      h.robot_logits, h.factory_logits, h.robot_mask.to(torch::kInt),
      h.factory_mask.to(torch::kByte), true);
  EXPECT_EQ(greedy.robot[0][0][0].item<int64_t>(),
            SampleActions(h.robot_logits, h.factory_logits, h.robot_mask,
                          h.factory_mask, true)
                .robot[0][0][0]
                .item<int64_t>());

  // No used cell at all: zero actions, zero log-prob and entropy.
  const torch::Tensor none = torch::zeros({2, 3}, torch::kLong);
  const SampledActions a =
      SampleActions(h.robot_logits, h.factory_logits, none, none);
  EXPECT_EQ(a.robot.abs().sum().item<int64_t>(), 0);
  EXPECT_EQ(a.factory.abs().sum().item<int64_t>(), 0);
  torch::Tensor robot = h.robot_logits.clone().requires_grad_(true);
  const ActionEvaluation e =
      EvaluateActions(robot, h.factory_logits, none, none, a);
  EXPECT_EQ(e.log_prob.abs().sum().item<float>(), 0.0f);
  (e.log_prob.sum() + e.entropy.sum()).backward();
  EXPECT_EQ(robot.grad().abs().sum().item<float>(), 0.0f);
}

TEST(NnDistributionsTest, SamplingIsDeterministicPerGeneratorSeed) {
  torch::manual_seed(22);
  const int64_t batch = 4, size = 6, cells = size * size;
  torch::Tensor robot_mask, factory_mask;
  RandomMasks(batch, cells, robot_mask, factory_mask);
  const torch::Tensor robot_logits =
      torch::randn({batch, kRobotLogits, size, size});
  const torch::Tensor factory_logits =
      torch::randn({batch, kFactoryLogits, size, size});
  auto draw = [&](uint64_t seed) {
    at::Generator gen = at::detail::createCPUGenerator(seed);
    return SampleActions(robot_logits, factory_logits, robot_mask, factory_mask,
                         false, gen);
  };
  const SampledActions a = draw(123);
  const SampledActions b = draw(123);
  const SampledActions c = draw(124);
  EXPECT_TRUE(torch::equal(a.robot, b.robot));
  EXPECT_TRUE(torch::equal(a.factory, b.factory));
  EXPECT_FALSE(torch::equal(a.robot, c.robot));
  // One generator advances between draws.
  at::Generator gen = at::detail::createCPUGenerator(123);
  const SampledActions first = SampleActions(
      robot_logits, factory_logits, robot_mask, factory_mask, false, gen);
  const SampledActions second = SampleActions(
      robot_logits, factory_logits, robot_mask, factory_mask, false, gen);
  EXPECT_TRUE(torch::equal(first.robot, a.robot));
  EXPECT_FALSE(torch::equal(second.robot, a.robot));

  // Deterministic mode is the per-component argmax of the masked logits.
  const SampledActions greedy = SampleActions(robot_logits, factory_logits,
                                              robot_mask, factory_mask, true);
  const torch::Tensor masked =
      robot_logits.view({batch, kRobotLogits, cells})
          .masked_fill(ExpandMaskBits(robot_mask, kRobotLogits).logical_not(),
                       kMaskedLogit);
  for (int c = 0; c < kNumRobotComponents; ++c) {
    EXPECT_TRUE(torch::equal(
        greedy.robot.select(2, c),
        masked.narrow(1, kRobotComponentOffset[c], kRobotComponentSize[c])
            .argmax(1)));
  }
}

TEST(NnDistributionsTest, SamplingFollowsTheSoftmax) {
  // 1 x 100 x 100 cells with the same logits: 10,000 draws per component.
  const int64_t size = 100, cells = size * size;
  const std::vector<float> type_logits = {0.5f, 1.5f, -1.0f, 0.0f, 2.0f, 1.0f};
  torch::Tensor robot_logits = torch::zeros({1, kRobotLogits, size, size});
  for (int k = 0; k < 6; ++k) robot_logits[0][k].fill_(type_logits[k]);
  const torch::Tensor factory_logits =
      torch::zeros({1, kFactoryLogits, size, size});
  // Type 4 (the largest logit) masked.
  const int64_t bits = ((int64_t{1} << kRobotLogits) - 1) & ~(int64_t{1} << 4);
  const torch::Tensor robot_mask = torch::full({1, cells}, bits);
  const torch::Tensor factory_mask = torch::full({1, cells}, int64_t{0b1011});
  at::Generator gen = at::detail::createCPUGenerator(7);
  const SampledActions a = SampleActions(robot_logits, factory_logits,
                                         robot_mask, factory_mask, false, gen);
  double z = 0;
  for (int k = 0; k < 6; ++k) {
    if (k != 4) z += std::exp(type_logits[k]);
  }
  const torch::Tensor types = a.robot.select(2, 0);
  for (int k = 0; k < 6; ++k) {
    const double freq = types.eq(k).to(torch::kDouble).mean().item<double>();
    const double want = k == 4 ? 0.0 : std::exp(type_logits[k]) / z;
    EXPECT_NEAR(freq, want, 0.015) << "type " << k;
  }
  for (int k = 0; k < 4; ++k) {
    const double freq =
        a.factory.eq(k).to(torch::kDouble).mean().item<double>();
    EXPECT_NEAR(freq, k == 2 ? 0.0 : 1.0 / 3, 0.015) << "factory " << k;
  }
}

// ---------------------------------------------------------------- learning

// A synthetic per-cell problem through the real net, heads and masks: on 4x4
// maps of 3 random planes, the right action type at a cell is NOOP / move /
// dig for plane 0 = -1 / 0 / +1, and a move goes right for plane 1 = +1, left
// for -1 (plane 2 is noise). Random extra mask bits; a quarter of the cells
// unused. Maximise the log-probability of the right actions.
TEST(NnLearningTest, LearnsCellwiseActionsWithMasks) {
  torch::manual_seed(31);
  ModelShape shape = TinyShape(3, 4);
  shape.stage_channels = {16};
  shape.head_hidden = 16;
  PolicyNet net(shape);
  torch::optim::Adam optimizer(net->parameters(),
                               torch::optim::AdamOptions(3e-3).eps(1e-5));
  const int64_t cells = 16;
  auto make_batch = [&](int64_t batch, torch::Tensor& obs,
                        torch::Tensor& robot_mask, torch::Tensor& factory_mask,
                        SampledActions& target) {
    const torch::Tensor p0 =
        torch::randint(-1, 2, {batch, 4, 4}).to(torch::kFloat32);
    const torch::Tensor p1 =
        torch::randint(0, 2, {batch, 4, 4}).to(torch::kFloat32) * 2 - 1;
    obs = torch::stack({p0, p1, torch::randn({batch, 4, 4})}, 1);
    const torch::Tensor type =
        torch::where(p0.eq(-1), torch::full_like(p0, int64_t{rl::kRobotNoop}),
                     torch::where(p0.eq(0),
                                  torch::full_like(p0, int64_t{rl::kRobotMove}),
                                  torch::full_like(p0, int64_t{rl::kRobotDig})))
            .to(torch::kLong)
            .view({batch, cells});
    const torch::Tensor dir =
        torch::where(p1.gt(0), torch::ones_like(p1), torch::full_like(p1, 3))
            .to(torch::kLong)
            .view({batch, cells});
    RandomMasks(batch, cells, robot_mask, factory_mask);
    const torch::Tensor needed =
        torch::bitwise_left_shift(torch::ones_like(type), type)
            .bitwise_or(torch::bitwise_left_shift(
                torch::ones_like(dir), dir + kRobotComponentOffset[1]))
            .bitwise_or(1);
    robot_mask = torch::where(robot_mask.ne(0), robot_mask.bitwise_or(needed),
                              robot_mask);
    target.robot =
        torch::stack({type, dir, torch::zeros_like(type),
                      torch::zeros_like(type), torch::zeros_like(type)},
                     2);
    target.factory = torch::zeros_like(type);
    factory_mask.zero_();
  };

  auto accuracy = [&]() {
    torch::NoGradGuard no_grad;
    torch::Tensor obs, robot_mask, factory_mask;
    SampledActions target;
    make_batch(256, obs, robot_mask, factory_mask, target);
    const PolicyOutput out = net->forward(obs);
    const SampledActions got =
        SampleActions(out.robot_logits, out.factory_logits, robot_mask,
                      factory_mask, /*deterministic=*/true);
    const torch::Tensor used = robot_mask.ne(0);
    const torch::Tensor type_ok =
        got.robot.select(2, 0).eq(target.robot.select(2, 0));
    const torch::Tensor is_move =
        target.robot.select(2, 0).eq(int64_t{rl::kRobotMove});
    const torch::Tensor dir_ok = got.robot.select(2, 1)
                                     .eq(target.robot.select(2, 1))
                                     .logical_or(is_move.logical_not());
    return type_ok.logical_and(dir_ok)
        .masked_select(used)
        .to(torch::kDouble)
        .mean()
        .item<double>();
  };

  const double before = accuracy();
  const auto start = std::chrono::steady_clock::now();
  double loss_value = 0;
  for (int step = 0; step < 300; ++step) {
    torch::Tensor obs, robot_mask, factory_mask;
    SampledActions target;
    make_batch(32, obs, robot_mask, factory_mask, target);
    const PolicyOutput out = net->forward(obs);
    const ActionEvaluation eval = EvaluateActions(
        out.robot_logits, out.factory_logits, robot_mask, factory_mask, target);
    const torch::Tensor loss = -eval.log_prob.mean() / cells;
    optimizer.zero_grad();
    loss.backward();
    optimizer.step();
    loss_value = loss.item<double>();
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  const double after = accuracy();
  std::printf("learning: accuracy %.3f -> %.3f, final loss %.4f, %.2f s\n",
              before, after, loss_value, seconds);
  EXPECT_LT(before, 0.6);
  EXPECT_GT(after, 0.95);
}

}  // namespace
}  // namespace luxrl::nn
