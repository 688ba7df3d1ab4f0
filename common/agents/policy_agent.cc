#include "common/agents/policy_agent.h"

#include <ATen/CPUGeneratorImpl.h>

#include <filesystem>
#include <fstream>
#include <iterator>
#include <optional>
#include <utility>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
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
  PolicyAgent(std::string name, std::vector<nn::PolicyNet> nets, rl::Spec spec,
              rl::BatchedEnvConfig env, bool deterministic, uint64_t seed)
      : name_(std::move(name)),
        nets_(std::move(nets)),
        spec_(std::move(spec)),
        env_(std::move(env)),
        deterministic_(deterministic),
        generator_(at::make_generator<at::CPUGeneratorImpl>(seed)) {
    for (nn::PolicyNet& net : nets_) net->eval();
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
    nn::PolicyOutput out = nets_[0]->forward(obs);
    if (nets_.size() > 1) {
      // Averaged logits: per action component, the normalised product of
      // the members' distributions (the log-softmax constants cancel).
      for (size_t i = 1; i < nets_.size(); ++i) {
        const nn::PolicyOutput more = nets_[i]->forward(obs);
        out.robot_logits = out.robot_logits + more.robot_logits;
        out.factory_logits = out.factory_logits + more.factory_logits;
      }
      const double members = static_cast<double>(nets_.size());
      out.robot_logits = out.robot_logits / members;
      out.factory_logits = out.factory_logits / members;
    }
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
  std::vector<nn::PolicyNet> nets_;  // one, or an ensemble's members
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

absl::StatusOr<std::unique_ptr<Agent>> MakePolicyAgentOfNets(
    std::vector<nn::PolicyNet> nets, const PolicyAgentOptions& options) {
  if (nets.empty()) {
    return absl::InvalidArgumentError("a policy agent needs a network");
  }
  absl::StatusOr<rl::BatchedEnvConfig> env =
      config::BatchedEnvConfigOf(options.config);
  if (!env.ok()) return env.status();
  absl::StatusOr<rl::Spec> spec =
      rl::Spec::Create(env->env.map_size, env->features, env->actions);
  if (!spec.ok()) return spec.status();
  for (const nn::PolicyNet& net : nets) {
    if (net->shape().in_channels != spec->num_planes()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "the network reads ", net->shape().in_channels,
          " planes but the config's features are ", spec->num_planes()));
    }
  }
  return std::unique_ptr<Agent>(new PolicyAgent(
      options.name.empty() ? options.model_path : options.name, std::move(nets),
      *std::move(spec), *std::move(env), options.deterministic, options.seed));
}

absl::StatusOr<std::unique_ptr<Agent>> MakePolicyAgentOfNet(
    nn::PolicyNet net, const PolicyAgentOptions& options) {
  std::vector<nn::PolicyNet> nets;
  nets.push_back(std::move(net));
  return MakePolicyAgentOfNets(std::move(nets), options);
}

absl::StatusOr<std::unique_ptr<Agent>> MakePolicyAgent(
    const PolicyAgentOptions& options) {
  absl::StatusOr<nn::ModelShape> shape = config::ModelShapeOf(options.config);
  if (!shape.ok()) return shape.status();
  std::vector<std::string> paths = {options.model_path};
  paths.insert(paths.end(), options.more_model_paths.begin(),
               options.more_model_paths.end());
  std::vector<nn::PolicyNet> nets;
  for (const std::string& path : paths) {
    const std::string file = ModelFile(path);
    std::ifstream in(file, std::ios::binary);
    if (!in) {
      return absl::NotFoundError(absl::StrCat("cannot read model ", file));
    }
    const std::string bytes((std::istreambuf_iterator<char>(in)), {});
    nn::PolicyNet net(*shape);
    if (absl::Status s = nn::DeserializeWeights(net, bytes); !s.ok()) {
      return absl::DataLossError(absl::StrCat(file, ": ", s.message()));
    }
    nets.push_back(std::move(net));
  }
  return MakePolicyAgentOfNets(std::move(nets), options);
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

absl::Status ResolvePolicySpec(const std::string& spec,
                               const std::string& config_path,
                               PolicyAgentOptions* options) {
  std::vector<std::string> members = {spec};
  if (absl::StartsWith(spec, "ensemble:")) {
    members = absl::StrSplit(spec.substr(9), ',', absl::SkipEmpty());
    if (members.empty()) {
      return absl::InvalidArgumentError(
          "ensemble: needs checkpoints (ensemble:CKPT,CKPT,...)");
    }
  }
  std::string path = config_path;
  if (path.empty()) {
    absl::StatusOr<std::string> found = FindRunConfig(members[0]);
    if (!found.ok()) return found.status();
    path = *found;
  }
  absl::StatusOr<proto::RunConfig> config = config::LoadRunConfig(path, {});
  if (!config.ok()) return config.status();
  // Members of other models would average logits of unrelated features.
  const std::string fingerprint = config::ModelFingerprint(*config);
  for (size_t i = 1; i < members.size(); ++i) {
    absl::StatusOr<std::string> found = FindRunConfig(members[i]);
    if (!found.ok()) continue;  // its model is checked when it is loaded
    absl::StatusOr<proto::RunConfig> other = config::LoadRunConfig(*found, {});
    if (!other.ok()) return other.status();
    if (config::ModelFingerprint(*other) != fingerprint) {
      return absl::InvalidArgumentError(
          absl::StrCat("\"", spec, "\": ", members[i], " is another model (",
                       *found, ") than ", members[0]));
    }
  }
  options->config = *std::move(config);
  options->model_path = members[0];
  options->more_model_paths.assign(members.begin() + 1, members.end());
  return absl::OkStatus();
}

}  // namespace luxrl::agents
