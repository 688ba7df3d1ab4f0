#include "learner/trainer.h"

#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <limits>
#include <optional>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/config/run_config.h"
#include "common/config/text_config.h"
#include "common/util/clock.h"
#include "common/util/file_system.h"
#include "common/util/seed.h"
#include "common/util/status_macros.h"

namespace luxrl::learner {
namespace {

// Seeds for (env.seed, update, purpose), so that a resumed run draws what a
// fresh one would at that update.
enum SeedPurpose : uint64_t {
  kSeedGames = 0,
  kSeedActions = 1,
  kSeedOpponents = 2,
  kSeedWeights = 3,
};
uint64_t SeedFor(const proto::RunConfig& c, int64_t update,
                 SeedPurpose purpose) {
  return util::MixSeed(c.env().seed(), static_cast<uint64_t>(update), purpose);
}

// The learner side's steps into PPO storage.
class StorageSink final : public rollout::StepSink {
 public:
  explicit StorageSink(RolloutStorage& storage) : storage_(storage) {}
  void Record(int64_t t, const rollout::StepRecord& step) override {
    const torch::Tensor zeros = torch::zeros({step.reward.size(0)});
    storage_.Insert(t, step.learner->obs, step.learner->robot_mask,
                    step.learner->factory_mask, step.act->actions,
                    step.act->log_prob, step.act->value, step.reward, step.done,
                    zeros, zeros);
    storage_.gammas[t] = step.phase.gamma;
    storage_.lambdas[t] = step.phase.lambda;
  }

 private:
  RolloutStorage& storage_;
};

// One metrics.csv row: (column, value) in column order, so that names and
// values cannot drift apart.
std::vector<std::pair<std::string, double>> Metrics(const UpdateLog& log) {
  return {{"update", static_cast<double>(log.update)},
          {"env_steps", static_cast<double>(log.env_steps)},
          {"sps", log.sps},
          {"episodes", static_cast<double>(log.episodes)},
          {"episode_return", log.episode_return},
          {"episode_length", log.episode_length},
          {"win_rate", log.win_rate},
          {"ice_dug", log.ice_dug},
          {"water_made", log.water_made},
          {"learning_rate", log.learning_rate},
          {"policy_loss", log.ppo.policy_loss},
          {"value_loss", log.ppo.value_loss},
          {"entropy", log.ppo.entropy},
          {"approx_kl", log.ppo.approx_kl},
          {"clip_fraction", log.ppo.clip_fraction},
          {"grad_norm", log.ppo.grad_norm},
          {"explained_variance", log.ppo.explained_variance},
          {"value_norm_mean", log.value_norm_mean},
          {"value_norm_std", log.value_norm_std},
          {"sparse", log.sparse ? 1.0 : 0.0},
          {"pool_size", static_cast<double>(log.pool_size)},
          {"league_top_expose", log.league_top_expose},
          {"league_learner_expose", log.league_learner_expose},
          {"rollout_seconds", log.rollout_seconds},
          {"update_seconds", log.update_seconds}};
}

void FillLeagueRatings(const league::League& league, UpdateLog* log) {
  const league::TrueSkillEnv& env = league.config().trueskill;
  int64_t newest_rated = -1;
  for (const league::Entry& e : league.Leaderboard()) {  // by expose
    if (e.anchor) continue;
    const double expose = league::Expose(env, e.rating);
    if (std::isnan(log->league_top_expose)) log->league_top_expose = expose;
    // A snapshot just registered has played nothing (expose 0 by
    // construction): the newest one with games says how the learner rates.
    if (e.player_id == kLearnerPlayerId && e.games > 0 && e.id > newest_rated) {
      newest_rated = e.id;
      log->league_learner_expose = expose;
    }
  }
}

std::vector<std::string> MetricsColumns() {
  std::vector<std::string> columns;
  for (auto& [name, value] : Metrics(UpdateLog{})) columns.push_back(name);
  return columns;
}

std::vector<double> MetricsValues(const UpdateLog& log) {
  std::vector<double> values;
  for (auto& [name, value] : Metrics(log)) values.push_back(value);
  return values;
}

}  // namespace

absl::StatusOr<Baseline> ParseBaseline(std::string_view name) {
  if (name == "uniform") return Baseline::kUniform;
  if (name == "untrained") return Baseline::kUntrained;
  return absl::InvalidArgumentError(
      absl::StrCat("unknown baseline \"", std::string(name),
                   "\"; known: uniform, untrained"));
}

std::string_view BaselineName(Baseline baseline) {
  switch (baseline) {
    case Baseline::kUniform:
      return "uniform";
    case Baseline::kUntrained:
      return "untrained";
    case Baseline::kNone:
      break;
  }
  return "none";
}

Trainer::Trainer(const TrainerOptions& options) : options_(options) {}
Trainer::~Trainer() = default;

absl::StatusOr<std::unique_ptr<Trainer>> Trainer::Create(
    const TrainerOptions& options) {
  RETURN_IF_ERROR(config::ValidateRunConfig(options.config));
  std::unique_ptr<Trainer> trainer(new Trainer(options));
  RETURN_IF_ERROR(trainer->Init());
  return trainer;
}

util::FileSystem* Trainer::files() const {
  return options_.file_system != nullptr ? options_.file_system
                                         : util::PosixFileSystem();
}

absl::StatusOr<std::unique_ptr<league::League>> OpenRunLeague(
    const proto::RunConfig& config, util::FileSystem* fs) {
  ASSIGN_OR_RETURN(league::LeagueConfig league_config,
                   config::LeagueConfigOf(config));
  league::OpenOptions open;
  open.config = league_config;
  open.fs = fs;
  return league::League::Open(config.logging().run_dir() + "/league", open);
}

absl::StatusOr<int64_t> RegisterLearnerSnapshot(league::League& league,
                                                const TrainerState& state,
                                                nn::PolicyNet& net) {
  league::CheckpointInfo info;
  info.player_id = std::string(kLearnerPlayerId);
  info.policy_version = state.update;
  info.env_steps = state.env_steps;
  info.config_hash = state.config_hash;
  return league.Register(info, nn::SerializeWeights(net));
}

bool Trainer::SnapshotUpdate(int64_t update) const {
  return update % options_.config.self_play().snapshot_every_updates() == 0;
}

absl::Status Trainer::Init() {
  const proto::RunConfig& c = options_.config;
  if (c.torch_threads() > 0) at::set_num_threads(c.torch_threads());
  const std::string run_dir = c.logging().run_dir();
  const std::string checkpoint_dir = run_dir + "/checkpoints";
  if (absl::Status made = files()->CreateDir(checkpoint_dir); !made.ok()) {
    return absl::PermissionDeniedError(absl::StrCat(
        "cannot create run folder ", checkpoint_dir, ": ", made.message()));
  }
  const bool has_checkpoint = HasCheckpoint(checkpoint_dir, files());
  const bool has_league =
      files()->FileSize(run_dir + "/league/index.json").ok();
  if (learning() && !options_.resume && (has_checkpoint || has_league)) {
    return absl::FailedPreconditionError(
        has_checkpoint
            ? absl::StrCat("run folder ", run_dir,
                           " already holds a run; pass --resume to continue "
                           "it or choose another logging.run_dir")
            : absl::StrCat(
                  "run folder ", run_dir,
                  " holds a league but no checkpoint (the run stopped before "
                  "its first checkpoint); pass --resume to start it again "
                  "from update 0 on that league, or delete ",
                  run_dir, " or choose another logging.run_dir"));
  }
  if (learning()) {
    // Found now rather than after the first update's work.
    const std::string probe = checkpoint_dir + "/.write_probe";
    if (absl::Status written = files()->WriteFileAtomic(probe, "probe\n");
        !written.ok()) {
      return absl::PermissionDeniedError(
          absl::StrCat("checkpoint folder ", checkpoint_dir,
                       " is not writable: ", written.message()));
    }
    files()->Delete(probe).IgnoreError();
  }

  ASSIGN_OR_RETURN(nn::ModelShape shape, config::ModelShapeOf(c));
  // LibTorch seeds its default generator nondeterministically; the initial
  // weights must come from the config's seed for runs to be repeatable.
  torch::manual_seed(SeedFor(c, 0, kSeedWeights));
  net_ = nn::PolicyNet(shape);
  optimizer_ = std::make_unique<torch::optim::Adam>(
      net_->parameters(), torch::optim::AdamOptions(c.ppo().learning_rate())
                              .eps(c.ppo().adam_eps()));
  state_.model_fingerprint = config::ModelFingerprint(c);
  state_.config_hash = config::ConfigHash(c);
  if (c.ppo().value_norm()) {
    value_norm_ = std::make_unique<ValueNormalizer>(c.ppo().value_norm_beta());
  }

  if (options_.resume && has_checkpoint) {
    ASSIGN_OR_RETURN(LoadedCheckpoint loaded,
                     ReadLatestCheckpoint(checkpoint_dir, net_, *optimizer_,
                                          state_.model_fingerprint, files()));
    if (!loaded.skipped.empty() && options_.console != nullptr) {
      *options_.console << "train_local: resuming from " << loaded.path
                        << ", the newest intact checkpoint; skipped:\n";
      for (const std::string& why : loaded.skipped) {
        *options_.console << "  " << why << "\n";
      }
    }
    state_ = std::move(loaded.state);
    if (value_norm_ != nullptr) value_norm_->set_moments(state_.value_norm);
    // Snapshots from now on carry this run's config (--set may differ).
    state_.config_hash = config::ConfigHash(c);
    last_checkpoint_update_ = state_.update;
  } else if (options_.resume && !(learning() && has_league)) {
    return absl::NotFoundError(
        absl::StrCat("nothing to resume in ", run_dir, ": no checkpoint (no ",
                     checkpoint_dir, "/LATEST) and no league"));
  } else if (options_.resume && options_.console != nullptr) {
    *options_.console << "train_local: " << run_dir
                      << " has no checkpoint yet; starting from update 0 on "
                         "its league\n";
  }

  const bool sum_all = c.ppo().sum_all_components();
  switch (options_.baseline) {
    case Baseline::kUniform:
      learner_policy_ = std::make_unique<rollout::UniformPolicy>(sum_all);
      break;
    case Baseline::kUntrained:
      learner_policy_ = std::make_unique<rollout::NetPolicy>(
          net_, sum_all, rollout::NetPolicy::ValueTransform{}, "untrained");
      break;
    case Baseline::kNone: {
      rollout::NetPolicy::ValueTransform to_env_scale;
      if (value_norm_ != nullptr) {
        ValueNormalizer* norm = value_norm_.get();
        to_env_scale = [norm](const torch::Tensor& v) {
          return norm->Denormalize(v);
        };
      }
      learner_policy_ = std::make_unique<rollout::NetPolicy>(
          net_, sum_all, std::move(to_env_scale), "learner");
      break;
    }
  }

  if (learning()) {
    ASSIGN_OR_RETURN(league_, OpenRunLeague(c, options_.file_system));
    ASSIGN_OR_RETURN(league::SamplerConfig sampler, config::SamplerConfigOf(c));
    auto pool = std::make_unique<PoolOpponentSource>(
        league_.get(), std::move(sampler), shape, sum_all);
    pool_opponents_ = pool.get();
    opponents_ = std::move(pool);
    RETURN_IF_ERROR(files()->WriteFileAtomic(run_dir + "/config.textproto",
                                             config::ToTextConfig(c)));
    RETURN_IF_ERROR(ReconcileLeague());
    pool_opponents_->set_learner_entry(state_.latest_snapshot_id);
    pool_opponents_->Seed(SeedFor(c, state_.update, kSeedOpponents));
  } else {
    opponents_ =
        std::make_unique<rollout::FixedOpponent>(learner_policy_.get());
  }

  ASSIGN_OR_RETURN(rl::BatchedEnvConfig env_config,
                   config::BatchedEnvConfigOf(c));
  env_config.seed = SeedFor(c, state_.update, kSeedGames);
  ASSIGN_OR_RETURN(std::unique_ptr<rl::BatchedEnv> env,
                   rl::BatchedEnv::Create(env_config));
  // The curriculum switches at a count of env steps of the whole run.
  env->set_env_steps(state_.env_steps);
  const rl::Spec& spec = env->spec();
  storage_ = std::make_unique<RolloutStorage>(
      c.ppo().num_steps(), env->num_envs(), spec.num_planes(), spec.height(),
      spec.width(), c.ppo().gamma(), c.ppo().gae_lambda());
  worker_ = std::make_unique<rollout::RolloutWorker>(
      std::move(env), learner_policy_.get(), opponents_.get());

  const std::string suffix =
      learning()
          ? std::string()
          : absl::StrCat("_", std::string(BaselineName(options_.baseline)));
  metrics::MetricsLogOptions log_options;
  log_options.csv_path = absl::StrCat(run_dir, "/metrics", suffix, ".csv");
  log_options.columns = MetricsColumns();
  log_options.append = options_.resume;
  if (c.logging().tensorboard()) {
    log_options.tensorboard_dir = absl::StrCat(run_dir, "/tb", suffix);
  }
  log_options.files = files();
  std::string note;
  ASSIGN_OR_RETURN(metrics_log_, metrics::MetricsLog::Open(log_options, &note));
  if (!note.empty() && options_.console != nullptr) {
    *options_.console << "train_local: " << note << "\n";
  }
  return worker_->Reset(c.env().stagger_turns());
}

// The league may hold snapshots this checkpoint does not know: the one of
// the checkpoint's own update (Update writes the checkpoint, then registers)
// and, from builds that registered first, snapshots of later updates, which
// the resumed run will play again.
absl::Status Trainer::ReconcileLeague() {
  std::optional<int64_t> own;
  for (const league::Entry& e : league_->List()) {
    if (e.anchor || e.player_id != kLearnerPlayerId) continue;
    if (e.policy_version > state_.update) {
      RETURN_IF_ERROR(league_->Remove(e.id));
      if (options_.console != nullptr) {
        *options_.console << "train_local: removed league entry " << e.id
                          << " (snapshot of update " << e.policy_version
                          << "): it is newer than the checkpoint of update "
                          << state_.update << " this run resumes from\n";
      }
    } else if (e.policy_version == state_.update) {
      own = e.id;
    }
  }
  if (!SnapshotUpdate(state_.update)) return absl::OkStatus();
  if (!own.has_value()) return RegisterSnapshot();
  if (*own != state_.latest_snapshot_id) {
    // Registered after the checkpoint was written: what the run did next.
    state_.latest_snapshot_id = *own;
    ++state_.snapshots;
  }
  return absl::OkStatus();
}

absl::Status Trainer::RegisterSnapshot() {
  ASSIGN_OR_RETURN(int64_t id, RegisterLearnerSnapshot(*league_, state_, net_));
  state_.latest_snapshot_id = id;
  ++state_.snapshots;
  if (pool_opponents_ != nullptr) {
    pool_opponents_->set_learner_entry(id);
    pool_opponents_->Retain(worker_ != nullptr ? worker_->OpponentsInUse()
                                               : std::vector<int64_t>{});
  }
  return absl::OkStatus();
}

absl::Status Trainer::Update() {
  const proto::RunConfig& c = options_.config;
  const double start = util::MonotonicSeconds();
  at::Generator generator = at::make_generator<at::CPUGeneratorImpl>(
      SeedFor(c, state_.update, kSeedActions));

  StorageSink sink(*storage_);
  ASSIGN_OR_RETURN(rollout::RolloutStats rollout,
                   worker_->Collect(c.ppo().num_steps(), generator, &sink));
  state_.env_steps += rollout.steps;
  state_.episodes += static_cast<int64_t>(rollout.episodes.size());
  const double rollout_end = util::MonotonicSeconds();

  UpdateLog log;
  log.rollout_seconds = rollout_end - start;
  log.learning_rate = AnnealedLearningRate(c.ppo(), state_.env_steps);
  log.sparse = worker_->last_step().phase.sparse;
  if (learning()) {
    const torch::Tensor next_value =
        learner_policy_->Value(worker_->LearnerView());
    ASSIGN_OR_RETURN(
        log.ppo,
        LearnFromStorage(net_, *optimizer_, *storage_, next_value, c.ppo(),
                         log.learning_rate, generator, value_norm_.get()));
    if (value_norm_ != nullptr) state_.value_norm = value_norm_->moments();
  } else {
    // No critic is trained: say so rather than log a perfect-looking 0.
    log.ppo.explained_variance = std::numeric_limits<double>::quiet_NaN();
  }
  log.update_seconds = util::MonotonicSeconds() - rollout_end;
  ++state_.update;
  // Checkpoint before snapshot: a crash in between leaves a checkpoint whose
  // resume registers (or adopts) the same snapshot; the other order leaves
  // a snapshot that the resumed run, playing the update anew, contradicts.
  const bool snapshot = learning() && SnapshotUpdate(state_.update);
  if (snapshot) {
    RETURN_IF_ERROR(SaveCheckpoint());
    RETURN_IF_ERROR(RegisterSnapshot());
  }

  log.update = state_.update;
  log.env_steps = state_.env_steps;
  log.sps = static_cast<double>(rollout.steps) /
            std::max(1e-9, util::MonotonicSeconds() - start);
  log.episodes = static_cast<int64_t>(rollout.episodes.size());
  log.episode_return = rollout.MeanReturn();
  log.episode_length = rollout.MeanLength();
  log.win_rate = rollout.WinRate();
  log.ice_dug = rollout.MeanIceDug();
  log.water_made = rollout.MeanWaterMade();
  if (value_norm_ != nullptr) {
    log.value_norm_mean = value_norm_->mean();
    log.value_norm_std = value_norm_->std();
  }
  if (league_ != nullptr) {
    log.pool_size = static_cast<int64_t>(league_->size());
    FillLeagueRatings(*league_, &log);
  }
  logs_.push_back(log);
  WriteLog(log);
  if (learning() && !snapshot &&
      state_.update % c.logging().checkpoint_every_updates() == 0) {
    RETURN_IF_ERROR(SaveCheckpoint());
  }
  std::string warning;
  RETURN_IF_ERROR(metrics_log_->Append(MetricsValues(log), &warning));
  if (!warning.empty() && options_.console != nullptr) {
    *options_.console << "train_local: " << warning << "\n";
  }
  return absl::OkStatus();
}

void Trainer::WriteLog(const UpdateLog& log) {
  if (options_.console == nullptr ||
      log.update % options_.config.logging().log_every_updates() != 0) {
    return;
  }
  *options_.console << absl::StrFormat(
      "update %4d | steps %9d | %6.0f sps | episodes %3d ret %7.2f len %5.1f "
      "win %.2f ice %6.0f water %5.0f | pi %+.4f v %.4f ent %6.2f kl %.4f "
      "clip %.3f ev %+.2f | lr %.2e | pool %d%s | %.1fs+%.1fs\n",
      log.update, log.env_steps, log.sps, log.episodes, log.episode_return,
      log.episode_length, log.win_rate, log.ice_dug, log.water_made,
      log.ppo.policy_loss, log.ppo.value_loss, log.ppo.entropy,
      log.ppo.approx_kl, log.ppo.clip_fraction, log.ppo.explained_variance,
      log.learning_rate, log.pool_size, log.sparse ? " | sparse" : "",
      log.rollout_seconds, log.update_seconds);
  options_.console->flush();
}

absl::Status Trainer::SaveCheckpoint() {
  RETURN_IF_ERROR(
      WriteCheckpoint(options_.config.logging().run_dir() + "/checkpoints",
                      net_, *optimizer_, state_, /*keep=*/3, files()));
  last_checkpoint_update_ = state_.update;
  return absl::OkStatus();
}

absl::Status Trainer::RunUpdates(int n) {
  for (int i = 0; i < n; ++i) RETURN_IF_ERROR(Update());
  return absl::OkStatus();
}

absl::Status Trainer::Run() {
  const proto::RunConfig& c = options_.config;
  const double start = util::MonotonicSeconds();
  while (!stop_.load()) {
    if (c.max_updates() > 0 && state_.update >= c.max_updates()) break;
    if (c.total_env_steps() > 0 && state_.env_steps >= c.total_env_steps()) {
      break;
    }
    if (c.max_minutes() > 0 &&
        util::MonotonicSeconds() - start >= 60 * c.max_minutes()) {
      break;
    }
    RETURN_IF_ERROR(Update());
  }
  // The update may have been checkpointed already (rewriting the folder
  // LATEST names would open a window without a complete checkpoint).
  if (!learning() || last_checkpoint_update_ == state_.update) {
    return absl::OkStatus();
  }
  return SaveCheckpoint();
}

}  // namespace luxrl::learner
