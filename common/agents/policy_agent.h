// An Agent that plays a trained policy network (a checkpoint's model.pt with
// its run config): observation planes and masks of common/rl, one forward
// pass per turn, the per-cell choices decoded to engine actions; bid and
// placement as in training (bid 0, the config's placement heuristic).
// Sampling (seeded) by default, or the most likely action per cell. Several
// networks of one shape make an ensemble: their logits are averaged before
// the masks (a product of the members' per-component distributions), which
// evens out the argmax flips of single iterates.
//
// Links torch (agents_policy); the scripted agents stay torch-free.
// Thread-safety: one agent per thread.
#ifndef LUXRL_COMMON_AGENTS_POLICY_AGENT_H_
#define LUXRL_COMMON_AGENTS_POLICY_AGENT_H_

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/agents/scripted_agent.h"
#include "common/nn/policy_net.h"
#include "proto/config.pb.h"

namespace luxrl::agents {

struct PolicyAgentOptions {
  std::string model_path;     // model.pt (or a checkpoint folder holding it)
  // More members of an ensemble with model_path's net (same shape and
  // config); empty: the one net.
  std::vector<std::string> more_model_paths;
  proto::RunConfig config;    // the run's config (shape, features, masks)
  bool deterministic = false;  // argmax instead of sampling
  uint64_t seed = 0;
  std::string name;  // empty: the model path
};

// InvalidArgument for a config whose shape or features do not resolve,
// NotFound / DataLoss for a missing or unreadable model (naming the path),
// also of an ensemble's members.
absl::StatusOr<std::unique_ptr<Agent>> MakePolicyAgent(
    const PolicyAgentOptions& options);

// The same for a network in memory (e.g. an actor's copy of the learner's
// weights), which the agent then owns (model_path unused; name defaults to
// it). Callers hand over a copy they no longer change: a PolicyNet is a
// handle. InvalidArgument when the net's input planes do not match the
// config's features.
absl::StatusOr<std::unique_ptr<Agent>> MakePolicyAgentOfNet(
    nn::PolicyNet net, const PolicyAgentOptions& options);

// An ensemble of networks in memory (at least one, all of one shape).
absl::StatusOr<std::unique_ptr<Agent>> MakePolicyAgentOfNets(
    std::vector<nn::PolicyNet> nets, const PolicyAgentOptions& options);

// The run config that belongs to a checkpoint: <run_dir>/config.textproto
// for <run_dir>/checkpoints/ckpt-N[/model.pt] (the learner and train_local
// write it there) and for a BC epoch's <run_dir>/epochs/epoch-NN/ckpt-N; the
// nearest one up to three folders above the checkpoint folder. NotFound when
// there is none.
absl::StatusOr<std::string> FindRunConfig(const std::string& model_path);

// A checkpoint or an ensemble ("ensemble:CKPT,CKPT,...") as options'
// model_path, more_model_paths and config: the config read from config_path,
// or when that is empty the first member's run config (FindRunConfig).
// Members whose run config is found must have the config's model
// (config::ModelFingerprint); the others are checked when they are loaded.
// InvalidArgument for an ensemble without members or a member of another
// model, NotFound when no config is given or found, and the config reader's
// errors. Reads only configs, not the models.
absl::Status ResolvePolicySpec(const std::string& spec,
                               const std::string& config_path,
                               PolicyAgentOptions* options);

}  // namespace luxrl::agents

#endif  // LUXRL_COMMON_AGENTS_POLICY_AGENT_H_
