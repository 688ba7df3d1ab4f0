#include "common/config/run_config.h"

#include <algorithm>
#include <cinttypes>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/agents/scripted_agent.h"
#include "common/config/text_config.h"
#include "common/rl/spec.h"
#include "common/util/fnv.h"
#include "common/util/status_macros.h"
#include "league/run_settings.h"

namespace luxrl::config {
namespace {

// The maps of a run: the engine's default size.
int MapSize() { return lux::EnvConfig().map_size; }

// Collects "field: problem" messages.
class Errors {
 public:
  void Add(std::string message) { errors_.push_back(std::move(message)); }

  // `field` must be in [lo, hi].
  void IntRange(const char* field, int64_t value, int64_t lo, int64_t hi) {
    if (value < lo || value > hi) {
      Add(absl::StrCat(field, " must be in ", lo, "..", hi, ", got ", value));
    }
  }
  void IntAtLeast(const char* field, int64_t value, int64_t lo) {
    if (value < lo) {
      Add(absl::StrCat(field, " must be >= ", lo, ", got ", value));
    }
  }
  void Finite(const char* field, double value) {
    if (!std::isfinite(value)) {
      Add(absl::StrCat(field, " must be finite, got ", value));
    }
  }
  void UnitInterval(const char* field, double value) {
    if (!(value >= 0.0 && value <= 1.0)) {
      Add(absl::StrCat(field, " must be in [0, 1], got ", value));
    }
  }
  void NonNegative(const char* field, double value) {
    if (!(std::isfinite(value) && value >= 0.0)) {
      Add(absl::StrCat(field, " must be finite and >= 0, got ", value));
    }
  }
  void Positive(const char* field, double value) {
    if (!(std::isfinite(value) && value > 0.0)) {
      Add(absl::StrCat(field, " must be finite and > 0, got ", value));
    }
  }

  absl::Status ToStatus() const {
    if (errors_.empty()) return absl::OkStatus();
    return absl::InvalidArgumentError(absl::StrJoin(errors_, "; "));
  }

 private:
  std::vector<std::string> errors_;
};

absl::StatusOr<rl::PlacementPolicy> ParsePlacement(const std::string& name) {
  if (name == "published") return rl::PlacementPolicy::kPublished;
  if (name == "improved") return rl::PlacementPolicy::kImproved;
  return absl::InvalidArgumentError(
      absl::StrCat("env.placement: unknown placement policy '", name,
                   "'; known: published, improved"));
}

void CheckEnv(const proto::GamesConfig& env, Errors& errors) {
  errors.IntRange("env.num_envs", env.num_envs(), 1, 4096);
  errors.IntRange("env.num_threads", env.num_threads(), 1, 256);
  // Factories start with 150 water and burn one a turn: idling longer would
  // start games nearly starved.
  errors.IntRange("env.stagger_turns", env.stagger_turns(), 0, 100);
  absl::StatusOr<rl::PlacementPolicy> placement =
      ParsePlacement(env.placement());
  if (!placement.ok()) errors.Add(std::string(placement.status().message()));
}

void CheckFeatures(const proto::RunConfig& config, Errors& errors) {
  absl::StatusOr<rl::Spec> spec =
      rl::Spec::Create(MapSize(), FeatureNames(config));
  if (!spec.ok()) {
    errors.Add(absl::StrCat("features.planes: ", spec.status().message()));
  }
}

void CheckModel(const proto::RunConfig& config, Errors& errors) {
  absl::StatusOr<nn::ModelShape> shape = nn::ResolveModelShape(
      config.model(), static_cast<int>(FeatureNames(config).size()), MapSize(),
      MapSize());
  if (!shape.ok()) {
    errors.Add(absl::StrCat("model: ", shape.status().message()));
  }
}

void CheckReward(const proto::RewardConfig& r, Errors& errors) {
  errors.IntAtLeast("reward.dense_until_env_steps", r.dense_until_env_steps(),
                    0);
  errors.Finite("reward.lichen_scale", r.lichen_scale());
  errors.Finite("reward.ice_dug", r.ice_dug());
  errors.Finite("reward.water_produced", r.water_produced());
  errors.Finite("reward.ore_dug", r.ore_dug());
  errors.Finite("reward.metal_produced", r.metal_produced());
  errors.Finite("reward.lights_built", r.lights_built());
  errors.Finite("reward.heavies_built", r.heavies_built());
  errors.Finite("reward.lights_lost", r.lights_lost());
  errors.Finite("reward.heavies_lost", r.heavies_lost());
  errors.Finite("reward.lichen", r.lichen());
  errors.Finite("reward.factories_lost", r.factories_lost());
}

// The parts of ppo that the env's curriculum reads.
void CheckDiscount(const proto::PpoConfig& p, Errors& errors) {
  errors.UnitInterval("ppo.gamma", p.gamma());
  errors.UnitInterval("ppo.gae_lambda", p.gae_lambda());
}

void CheckPpo(const proto::PpoConfig& p, Errors& errors) {
  errors.NonNegative("ppo.learning_rate", p.learning_rate());
  errors.IntAtLeast("ppo.anneal_env_steps", p.anneal_env_steps(), 0);
  CheckDiscount(p, errors);
  errors.Positive("ppo.clip_coef", p.clip_coef());
  errors.IntAtLeast("ppo.update_epochs", p.update_epochs(), 1);
  errors.IntAtLeast("ppo.minibatch_size", p.minibatch_size(), 1);
  errors.IntAtLeast("ppo.num_steps", p.num_steps(), 1);
  errors.Finite("ppo.ent_coef", p.ent_coef());
  errors.Finite("ppo.vf_coef", p.vf_coef());
  errors.Positive("ppo.max_grad_norm", p.max_grad_norm());
  errors.Positive("ppo.adam_eps", p.adam_eps());
  if (!(p.value_norm_beta() >= 0.0 && p.value_norm_beta() < 1.0)) {
    errors.Add(absl::StrCat("ppo.value_norm_beta must be in [0, 1), got ",
                            p.value_norm_beta()));
  }
}

void CheckLeague(const proto::SelfPlayConfig& s, Errors& errors) {
  errors.IntAtLeast("self_play.pool_size", s.pool_size(), 1);
  absl::StatusOr<league::Eviction> eviction =
      league::ParseEviction(s.eviction());
  if (!eviction.ok()) {
    errors.Add(
        absl::StrCat("self_play.eviction: ", eviction.status().message()));
  }
}

void CheckSelfPlay(const proto::SelfPlayConfig& s, Errors& errors) {
  absl::StatusOr<league::SamplerConfig> sampler = league::DefaultSamplerOf(s);
  if (!sampler.ok()) errors.Add(std::string(sampler.status().message()));
  errors.IntAtLeast("self_play.snapshot_every_updates",
                    s.snapshot_every_updates(), 1);
  CheckLeague(s, errors);
}

void CheckLogging(const proto::LoggingConfig& l, Errors& errors) {
  if (l.run_dir().empty()) errors.Add("logging.run_dir must not be empty");
  errors.IntAtLeast("logging.checkpoint_every_updates",
                    l.checkpoint_every_updates(), 1);
  errors.IntAtLeast("logging.log_every_updates", l.log_every_updates(), 1);
}

void CheckActor(const proto::ActorConfig& a, Errors& errors) {
  errors.IntAtLeast("actor.segment_steps", a.segment_steps(), 1);
  errors.IntAtLeast("actor.send_high_water_mark", a.send_high_water_mark(), 1);
  errors.Positive("actor.status_every_seconds", a.status_every_seconds());
  errors.Positive("actor.heartbeat_seconds", a.heartbeat_seconds());
  errors.Positive("actor.learner_silence_seconds", a.learner_silence_seconds());
  errors.IntAtLeast("actor.report_batch", a.report_batch(), 1);
  errors.Positive("actor.report_every_seconds", a.report_every_seconds());
  errors.IntAtLeast("actor.retry_initial_ms", a.retry_initial_ms(), 1);
  errors.IntAtLeast("actor.torch_threads", a.torch_threads(), 0);
  if (a.report_batch() > 65536) {  // the league's limit per request
    errors.Add(absl::StrCat("actor.report_batch must be at most 65536, got ",
                            a.report_batch()));
  }
  errors.IntAtLeast("actor.retry_max_ms", a.retry_max_ms(),
                    std::max(1, a.retry_initial_ms()));
}

void CheckBehaviourCloning(const proto::BehaviourCloningConfig& b,
                           Errors& errors) {
  const std::vector<std::string>& known = agents::ScriptedAgentNames();
  for (const auto& [field, name] :
       {std::pair<const char*, std::string>{"bc.teacher", b.teacher()},
        {"bc.opponent", b.opponent()}}) {
    if (std::find(known.begin(), known.end(), name) == known.end()) {
      errors.Add(absl::StrCat(field, ": \"", name, "\" is no scripted agent (",
                              absl::StrJoin(known, ", "), ")"));
    }
  }
  errors.IntRange("bc.games", b.games(), 1, 100000);
  errors.IntRange("bc.held_out_games", b.held_out_games(), 0, 100000);
  errors.IntRange("bc.first_seed", b.first_seed(), 0, int64_t{1} << 40);
  errors.IntAtLeast("bc.max_turns", b.max_turns(), 0);
  errors.IntRange("bc.epochs", b.epochs(), 0, 100000);
  errors.IntRange("bc.minibatch_size", b.minibatch_size(), 1, 100000);
  errors.Positive("bc.learning_rate", b.learning_rate());
  errors.IntRange("bc.dagger_rounds", b.dagger_rounds(), 0, 100000);
  errors.IntRange("bc.dagger_games", b.dagger_games(), 1, 100000);
  errors.IntRange("bc.dagger_epochs", b.dagger_epochs(), 0, 100000);
  const auto share = [&errors](const char* field, double value) {
    if (!(value > 0 && value <= 1)) {
      errors.Add(absl::StrCat(field, " must be in (0, 1], got ", value));
    }
  };
  share("bc.turn_fraction", b.turn_fraction());
  if (b.has_dagger_turn_fraction()) {
    share("bc.dagger_turn_fraction", b.dagger_turn_fraction());
  }
  errors.IntRange("bc.validation_games", b.validation_games(), 0, 100000);
  errors.IntRange("bc.validation_first_seed", b.validation_first_seed(), 0,
                  int64_t{1} << 40);
  if (b.has_last_learning_rate()) {
    errors.Positive("bc.last_learning_rate", b.last_learning_rate());
  }
  if (!(b.ema_decay() >= 0 && b.ema_decay() < 1)) {
    errors.Add(
        absl::StrCat("bc.ema_decay must be in [0, 1), got ", b.ema_decay()));
  }
  const int64_t epochs =
      int64_t{b.epochs()} + int64_t{b.dagger_rounds()} * b.dagger_epochs();
  errors.IntRange("bc.average_last_epochs", b.average_last_epochs(), 0,
                  std::max<int64_t>(1, epochs));
  if (b.average_last_epochs() > 1 &&
      (b.validation_games() > 0 || b.ema_decay() > 0)) {
    errors.Add(
        "bc.average_last_epochs cannot be combined with bc.validation_games "
        "or bc.ema_decay (each chooses the checkpoint's weights)");
  }
}

void CheckEvaluation(const proto::EvaluationConfig& e, Errors& errors) {
  errors.IntAtLeast("evaluation.every_updates", e.every_updates(), 0);
  errors.IntAtLeast("evaluation.games_per_actor", e.games_per_actor(), 1);
  if (e.games_per_actor() > 1000) {
    errors.Add(
        absl::StrCat("evaluation.games_per_actor must be at most 1000, "
                     "got ",
                     e.games_per_actor()));
  }
  const std::vector<std::string>& known = agents::ScriptedAgentNames();
  std::vector<std::string> anchors = absl::StrSplit(e.anchors(), ',');
  std::set<std::string> seen;
  for (const std::string& name : anchors) {
    if (std::find(known.begin(), known.end(), name) == known.end()) {
      errors.Add(absl::StrCat("evaluation.anchors: \"", name,
                              "\" is no scripted agent (",
                              absl::StrJoin(known, ", "), ")"));
    } else if (!seen.insert(name).second) {
      errors.Add(absl::StrCat("evaluation.anchors names \"", name, "\" twice"));
    }
  }
}

void CheckLearner(const proto::LearnerConfig& l, Errors& errors) {
  errors.IntAtLeast("learner.max_policy_lag", l.max_policy_lag(), 0);
  errors.IntAtLeast("learner.queue_segments", l.queue_segments(), 1);
  errors.IntAtLeast("learner.max_segment_bytes", l.max_segment_bytes(), 1024);
  errors.IntAtLeast("learner.parameter_chunk_bytes", l.parameter_chunk_bytes(),
                    1024);
  errors.IntAtLeast("learner.weight_check_every_updates",
                    l.weight_check_every_updates(), 0);
  errors.Positive("learner.peer_timeout_seconds", l.peer_timeout_seconds());
  errors.Positive("learner.actor_live_seconds", l.actor_live_seconds());
  errors.Positive("learner.collective_timeout_seconds",
                  l.collective_timeout_seconds());
  // At most a day: they become milliseconds in 64 bits (and a longer wait
  // is a hang by another name).
  for (const auto& [field, value] :
       {std::pair<const char*, double>{"learner.peer_timeout_seconds",
                                       l.peer_timeout_seconds()},
        {"learner.collective_timeout_seconds",
         l.collective_timeout_seconds()}}) {
    if (value > 86400) {
      errors.Add(
          absl::StrCat(field, " must be at most 86400 (a day), got ", value));
    }
  }
}

void CheckCluster(const proto::ClusterConfig& c, Errors& errors) {
  for (const auto& [name, value] :
       {std::pair<std::string_view, const std::string*>{
            "cluster.segment_endpoint", &c.segment_endpoint()},
        {"cluster.parameter_endpoint", &c.parameter_endpoint()},
        {"cluster.parameter_request_endpoint",
         &c.parameter_request_endpoint()}}) {
    if (value->empty())
      errors.Add(absl::StrCat(std::string(name), " must not be empty"));
  }
}

void CheckLimits(const proto::RunConfig& c, Errors& errors) {
  errors.IntAtLeast("total_env_steps", c.total_env_steps(), 0);
  errors.IntAtLeast("max_updates", c.max_updates(), 0);
  errors.NonNegative("max_minutes", c.max_minutes());
  errors.IntAtLeast("torch_threads", c.torch_threads(), 0);
  if (c.device() != "cpu" && c.device() != "cuda") {
    errors.Add(absl::StrCat("device must be \"cpu\" or \"cuda\", got \"",
                            c.device(), "\""));
  }
}

}  // namespace

absl::StatusOr<proto::RunConfig> LoadRunConfig(
    const std::string& path, const std::vector<std::string>& overrides) {
  proto::RunConfig config;
  if (!path.empty()) {
    absl::Status read = config::ReadTextConfig(path, config);
    if (!read.ok()) return read;
  }
  absl::Status applied = config::ApplyOverrides(overrides, config);
  if (!applied.ok()) return applied;
  absl::Status valid = ValidateRunConfig(config);
  if (!valid.ok()) {
    return absl::InvalidArgumentError(absl::StrCat(
        "run config ", path.empty() ? "(defaults)" : path,
        overrides.empty() ? "" : " with overrides", ": ", valid.message()));
  }
  return config;
}

absl::Status ValidateRunConfig(const proto::RunConfig& config) {
  Errors errors;
  CheckEnv(config.env(), errors);
  CheckFeatures(config, errors);
  CheckModel(config, errors);
  CheckReward(config.reward(), errors);
  CheckPpo(config.ppo(), errors);
  CheckSelfPlay(config.self_play(), errors);
  // The league section (TrueSkill, decay, endpoint); self_play's fields are
  // reported above already.
  if (config.self_play().pool_size() >= 1) {
    absl::StatusOr<league::LeagueRunSettings> league =
        league::LeagueSettingsOf(config);
    if (!league.ok() &&
        !absl::StrContains(league.status().message(), "self_play.")) {
      errors.Add(std::string(league.status().message()));
    }
  }
  CheckLogging(config.logging(), errors);
  CheckActor(config.actor(), errors);
  CheckEvaluation(config.evaluation(), errors);
  CheckBehaviourCloning(config.bc(), errors);
  CheckLearner(config.learner(), errors);
  CheckCluster(config.cluster(), errors);
  CheckLimits(config, errors);
  return errors.ToStatus();
}

std::vector<std::string> EvaluationAnchors(const proto::RunConfig& config) {
  if (config.evaluation().every_updates() <= 0) return {};
  return absl::StrSplit(config.evaluation().anchors(), ',');
}

std::vector<std::string> FeatureNames(const proto::RunConfig& config) {
  if (config.features().planes().empty()) {
    return rl::PaperPlusGlobalFeatureNames();
  }
  return {config.features().planes().begin(), config.features().planes().end()};
}

absl::StatusOr<nn::ModelShape> ModelShapeOf(const proto::RunConfig& config) {
  Errors errors;
  CheckFeatures(config, errors);
  if (absl::Status s = errors.ToStatus(); !s.ok()) return s;
  absl::StatusOr<nn::ModelShape> shape = nn::ResolveModelShape(
      config.model(), static_cast<int>(FeatureNames(config).size()), MapSize(),
      MapSize());
  if (!shape.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("model: ", shape.status().message()));
  }
  return shape;
}

absl::StatusOr<rl::BatchedEnvConfig> BatchedEnvConfigOf(
    const proto::RunConfig& config) {
  Errors errors;
  CheckEnv(config.env(), errors);
  CheckFeatures(config, errors);
  CheckReward(config.reward(), errors);
  CheckDiscount(config.ppo(), errors);
  if (absl::Status s = errors.ToStatus(); !s.ok()) return s;

  const proto::GamesConfig& env = config.env();
  const proto::RewardConfig& reward = config.reward();
  rl::BatchedEnvConfig out;
  out.num_envs = env.num_envs();
  out.num_threads = env.num_threads();
  out.env.map_size = MapSize();
  out.features = FeatureNames(config);
  out.placement.policy = *ParsePlacement(env.placement());
  out.decode.skip_unchanged_queue = env.skip_unchanged_queue();
  out.masks.forbid_pointless = env.mask_pointless_actions();
  out.actions.whole_cargo_transfers = env.whole_cargo_transfers();
  out.seed = env.seed();

  rl::CurriculumConfig& curriculum = out.curriculum;
  curriculum.dense_until_env_steps = reward.dense_until_env_steps();
  curriculum.dense_gamma = config.ppo().gamma();
  curriculum.dense_lambda = config.ppo().gae_lambda();
  curriculum.lichen_scale = reward.lichen_scale();
  rl::DenseRewardCoefficients& dense = curriculum.dense;
  dense.ice_dug = reward.ice_dug();
  dense.water_produced = reward.water_produced();
  dense.ore_dug = reward.ore_dug();
  dense.metal_produced = reward.metal_produced();
  dense.lights_built = reward.lights_built();
  dense.heavies_built = reward.heavies_built();
  dense.lights_lost = reward.lights_lost();
  dense.heavies_lost = reward.heavies_lost();
  dense.lichen = reward.lichen();
  dense.factories_lost = reward.factories_lost();
  return out;
}

absl::StatusOr<league::LeagueConfig> LeagueConfigOf(
    const proto::RunConfig& config) {
  ASSIGN_OR_RETURN(league::LeagueRunSettings settings,
                   league::LeagueSettingsOf(config));
  return settings.league;
}

absl::StatusOr<league::SamplerConfig> SamplerConfigOf(
    const proto::RunConfig& config) {
  return league::DefaultSamplerOf(config.self_play());
}

std::string ModelFingerprint(const proto::RunConfig& config) {
  absl::StatusOr<nn::ModelShape> shape = ModelShapeOf(config);
  const std::string shape_text =
      shape.ok() ? shape->ToString()
                 : absl::StrCat("invalid(", shape.status().message(), ")");
  // A value-normalised critic outputs standardised values: its weights mean
  // something else (the statistics live in the trainer state).
  return absl::StrCat("shape:", shape_text,
                      ";features:", absl::StrJoin(FeatureNames(config), ","),
                      config.ppo().value_norm() ? ";value_norm" : "");
}

std::string Fnv1a64Hex(std::string_view bytes) {
  const uint64_t hash = util::Fnv1a64(bytes);
  char hex[17];
  std::snprintf(hex, sizeof(hex), "%016" PRIx64, hash);
  return std::string(hex, 16);
}

std::string ConfigHash(const proto::RunConfig& config) {
  proto::RunConfig effective = config;
  // Where the processes meet and log, the run's limits and the machine
  // settings are not what was trained: a resumed run (new ports, a longer
  // limit) keeps its hash, so it can adopt its own league snapshots. The
  // cleared fields hash as their defaults.
  effective.clear_cluster();
  effective.clear_logging();
  effective.mutable_league()->clear_endpoint();
  effective.clear_total_env_steps();
  effective.clear_max_updates();
  effective.clear_max_minutes();
  effective.clear_torch_threads();
  effective.clear_device();
  effective.clear_bc();  // how the warm start was made, not how the run plays
  config::MaterializeDefaults(effective);
  return Fnv1a64Hex(config::ToTextConfig(effective));
}

}  // namespace luxrl::config
