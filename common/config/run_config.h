// The run configuration (proto/config.proto) checked and turned into the
// settings of the modules that use it. Torch-free.
#ifndef LUXRL_COMMON_CONFIG_RUN_CONFIG_H_
#define LUXRL_COMMON_CONFIG_RUN_CONFIG_H_

#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/nn/model_shape.h"
#include "common/rl/batched_env.h"
#include "league/league_config.h"
#include "league/sampling.h"
#include "proto/config.pb.h"

namespace luxrl::config {

// Reads a text-format RunConfig from `path` (empty path = all defaults) and
// applies the "path=value" overrides in order, then validates.
absl::StatusOr<proto::RunConfig> LoadRunConfig(
    const std::string& path, const std::vector<std::string>& overrides);

// InvalidArgument naming the field for anything out of range: num_envs
// 1..4096, num_threads 1..256, unknown placement/feature plane (or one listed
// twice)/preset/eviction, a model shape field out of range, a bad mixture,
// learning rate < 0 or not finite, gamma/lambda outside [0, 1], clip <= 0,
// epochs/minibatch/num_steps < 1, coefficients (reward, ent, vf) not finite,
// max_grad_norm <= 0, adam_eps <= 0, pool_size < 1, snapshot/checkpoint/log
// intervals < 1, empty run_dir, negative limits/anneal/switch steps/
// torch_threads. Every problem is reported, joined by "; ", each as
// "<field path> ...", e.g. "ppo.gamma must be in [0, 1], got 1.5".
absl::Status ValidateRunConfig(const proto::RunConfig& config);

// The scripted anchors evaluated during training (evaluation.anchors), or
// none when evaluation is off. Valid for a validated config.
std::vector<std::string> EvaluationAnchors(const proto::RunConfig& config);

// The feature plane names (the paper's 17 when the list is empty).
std::vector<std::string> FeatureNames(const proto::RunConfig& config);

// The model shape for this config's feature set (48x48 maps). Checks the
// feature list and the model section only.
absl::StatusOr<nn::ModelShape> ModelShapeOf(const proto::RunConfig& config);

// BatchedEnv settings: envs, threads, seed, features, placement, decode
// options and the curriculum (dense coefficients, switch step, gamma/lambda
// of the dense phase from ppo). Checks only the fields it reads.
absl::StatusOr<rl::BatchedEnvConfig> BatchedEnvConfigOf(
    const proto::RunConfig& config);

// The league config of the in-process opponent pool (league/run_settings.h:
// pool_size, eviction, the league section's TrueSkill and decay) and the
// sampler config (mixture, validated; exclude_requester stays at its
// default). Each checks only its fields.
absl::StatusOr<league::LeagueConfig> LeagueConfigOf(
    const proto::RunConfig& config);
absl::StatusOr<league::SamplerConfig> SamplerConfigOf(
    const proto::RunConfig& config);

// A stable fingerprint of what fixes the network's inputs, shape and the
// meaning of its value output (the resolved ModelShape, the feature names,
// ";value_norm" with ppo.value_norm), e.g. "shape:<...>;features:<...>";
// checkpoints store it and refuse to load into another. A config
// whose shape does not resolve gets "shape:invalid(<why>)" (validate first).
std::string ModelFingerprint(const proto::RunConfig& config);
// A short hex hash (FNV-1a 64, 16 lower-case hex digits) of the training
// config's text form with every default spelled out
// (config::MaterializeDefaults), so a field set to its default hashes like
// an unset one; stored as the league entries' config_hash. Left out: where
// the processes meet and log (cluster, league.endpoint, logging), the run's
// limits (total_env_steps, max_updates, max_minutes), torch_threads and
// device; a resumed run on new ports hashes like its first start.
std::string ConfigHash(const proto::RunConfig& config);
// FNV-1a 64 of `bytes` as 16 lower-case hex digits.
std::string Fnv1a64Hex(std::string_view bytes);

}  // namespace luxrl::config

#endif  // LUXRL_COMMON_CONFIG_RUN_CONFIG_H_
