#include "common/agents/policy_agent.h"

#include <ATen/CPUGeneratorImpl.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/config/run_config.h"
#include "common/nn/distributions.h"
#include "common/nn/policy_net.h"
#include "common/rl/actions.h"
#include "common/rl/batched_env.h"
#include "common/rl/features.h"
#include "common/rl/placement.h"
#include "common/rl/spec.h"
#include "torch/torch.h"

namespace luxrl::agents {
namespace {

namespace fs = std::filesystem;

class PolicyAgent final : public Agent {
 public:
  PolicyAgent(std::string name, nn::PolicyNet net, rl::Spec spec,
              rl::BatchedEnvConfig env, bool deterministic, uint64_t seed)
      : name_(std::move(name)),
        net_(std::move(net)),
        spec_(std::move(spec)),
        env_(std::move(env)),
        deterministic_(deterministic),
        generator_(at::make_generator<at::CPUGeneratorImpl>(seed)) {
    net_->eval();
  }

  const std::string& name() const override { return name_; }

  lux::PlayerAction Act(const lux::Game& game, int player) override {
    if (std::optional<lux::PlayerAction> a =
            BidOrPlacement(game, player, env_.placement)) {
      return *a;
    }
    torch::NoGradGuard no_grad;
    const int cells = spec_.num_cells();
    torch::Tensor obs =
        torch::empty({1, spec_.num_planes(), spec_.height(), spec_.width()});
    rl::WritePlanes(spec_, game, player, obs.data_ptr<float>());
    rl::ComputeMasks(spec_, game, player, masks_, env_.masks);
    torch::Tensor robot_mask = torch::empty({1, cells}, torch::kLong);
    torch::Tensor factory_mask = torch::empty({1, cells}, torch::kLong);
    for (int c = 0; c < cells; ++c) {
      robot_mask[0][c] = static_cast<int64_t>(masks_.robot[c]);
      factory_mask[0][c] = static_cast<int64_t>(masks_.factory[c]);
    }
    const nn::PolicyOutput out = net_->forward(obs);
    const nn::SampledActions a =
        nn::SampleActions(out.robot_logits, out.factory_logits, robot_mask,
                          factory_mask, deterministic_, generator_);
    const torch::Tensor robot = a.robot.to(torch::kLong).contiguous();
    const torch::Tensor factory = a.factory.to(torch::kLong).contiguous();
    const int64_t* r = robot.data_ptr<int64_t>();
    const int64_t* f = factory.data_ptr<int64_t>();
    robot_.assign(static_cast<size_t>(cells), rl::RobotChoice{});
    factory_.assign(static_cast<size_t>(cells), 0);
    for (int c = 0; c < cells; ++c) {
      rl::RobotChoice& choice = robot_[c];
      choice.type = static_cast<int8_t>(r[5 * c + 0]);
      choice.move_direction = static_cast<int8_t>(r[5 * c + 1]);
      choice.transfer_direction = static_cast<int8_t>(r[5 * c + 2]);
      choice.amount = static_cast<int8_t>(r[5 * c + 3]);
      choice.resource = static_cast<int8_t>(r[5 * c + 4]);
      factory_[c] = static_cast<int8_t>(f[c]);
    }
    return rl::DecodeActions(spec_, game, player, robot_.data(),
                             factory_.data(), env_.decode);
  }

 private:
  std::string name_;
  nn::PolicyNet net_;
  rl::Spec spec_;
  rl::BatchedEnvConfig env_;
  bool deterministic_;
  at::Generator generator_;
  rl::ActionMasks masks_;
  std::vector<rl::RobotChoice> robot_;
  std::vector<int8_t> factory_;
};

std::string ModelFile(const std::string& path) {
  std::error_code ignored;
  return fs::is_directory(path, ignored)
             ? (fs::path(path) / "model.pt").string()
             : path;
}

}  // namespace

absl::StatusOr<std::unique_ptr<Agent>> MakePolicyAgentOfNet(
    nn::PolicyNet net, const PolicyAgentOptions& options) {
  absl::StatusOr<rl::BatchedEnvConfig> env =
      config::BatchedEnvConfigOf(options.config);
  if (!env.ok()) return env.status();
  absl::StatusOr<rl::Spec> spec =
      rl::Spec::Create(env->env.map_size, env->features, env->actions);
  if (!spec.ok()) return spec.status();
  if (net->shape().in_channels != spec->num_planes()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "the network reads ", net->shape().in_channels,
        " planes but the config's features are ", spec->num_planes()));
  }
  return std::unique_ptr<Agent>(new PolicyAgent(
      options.name.empty() ? options.model_path : options.name, std::move(net),
      *std::move(spec), *std::move(env), options.deterministic, options.seed));
}

absl::StatusOr<std::unique_ptr<Agent>> MakePolicyAgent(
    const PolicyAgentOptions& options) {
  absl::StatusOr<nn::ModelShape> shape = config::ModelShapeOf(options.config);
  if (!shape.ok()) return shape.status();
  const std::string file = ModelFile(options.model_path);
  std::ifstream in(file, std::ios::binary);
  if (!in) {
    return absl::NotFoundError(absl::StrCat("cannot read model ", file));
  }
  const std::string bytes((std::istreambuf_iterator<char>(in)), {});
  nn::PolicyNet net(*shape);
  if (absl::Status s = nn::DeserializeWeights(net, bytes); !s.ok()) {
    return absl::DataLossError(absl::StrCat(file, ": ", s.message()));
  }
  return MakePolicyAgentOfNet(std::move(net), options);
}

absl::StatusOr<std::string> FindRunConfig(const std::string& model_path) {
  std::error_code ignored;
  fs::path p = fs::absolute(model_path, ignored);
  if (!fs::is_directory(p, ignored)) p = p.parent_path();  // model.pt
  // ckpt-N -> checkpoints -> run dir, or a BC epoch's
  // ckpt-N -> epoch-NN -> epochs -> run dir.
  for (int up = 0; up < 4 && !p.empty(); ++up) {
    const fs::path candidate = p / "config.textproto";
    if (fs::exists(candidate, ignored)) return candidate.string();
    p = p.parent_path();
  }
  return absl::NotFoundError(
      absl::StrCat("no config.textproto beside or above ", model_path,
                   " (pass the run's config with --config)"));
}

}  // namespace luxrl::agents
