// train_local's engine, a composition of the system's parts in one process:
// a rollout worker (common/rollout) plays E games, the learner's network on
// one side (player e % 2 in game e) and an opponent on the other, drawn per
// game from an in-process league pool (<run_dir>/league: snapshots of the
// learner every N updates, pool limit with eviction, sampling by the
// configured mixture; the paper's mode by default); PPO (learner/ppo.h)
// learns from the learner side's steps.
//
// Outputs under run_dir: metrics.csv (one row per update) and, with
// logging.tensorboard, the same rows as TensorBoard scalars in tb/ (baselines:
// tb_<name>/), config.textproto (the resolved config), checkpoints/
// (learner/checkpoint.h), league/.
// Resume: the newest checkpoint restores weights, optimizer, value
// normalisation and counters (the curriculum follows the restored env-step
// count). Crash safety: an update that registers a snapshot writes its
// checkpoint first, so the league never holds a snapshot of an update past
// the newest checkpoint but the checkpoint's own; on resume that one is
// adopted (or registered, when the crash came first), and entries of later
// updates (left by older builds) are removed with a message. A run that died
// before its first checkpoint resumes from update 0 on its league. Games in
// progress are not saved, so a resumed run starts new games, seeded from
// (env.seed, update), and matches an uninterrupted run at that update boundary
// in counters, curriculum phase and learning rate, not in the games after it.
//
// Baselines (no learning, no league, no checkpoints; metrics_<name>.csv):
// kUniform plays UniformPolicy (uniform over each robot's allowed actions)
// against itself, kUntrained the freshly initialised network (the seed's
// initial weights) against itself.
//
// Determinism: with torch_threads = 1 a run is a function of the config
// (seeds for maps and sampling derive from env.seed and the update number).
//
// Thread-safety: Run on one thread; Stop() from any thread or a signal
// handler.
#ifndef LUXRL_LEARNER_TRAINER_H_
#define LUXRL_LEARNER_TRAINER_H_

#include <atomic>
#include <cstdint>
#include <limits>
#include <memory>
#include <ostream>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/metrics/metrics_log.h"
#include "common/nn/policy_net.h"
#include "common/rollout/opponents.h"
#include "common/rollout/rollout_worker.h"
#include "common/util/file_system.h"
#include "league/league.h"
#include "learner/checkpoint.h"
#include "learner/pool_opponents.h"
#include "learner/ppo.h"
#include "proto/config.pb.h"

namespace luxrl::learner {

// The league player id of the learner's snapshots.
inline constexpr std::string_view kLearnerPlayerId = "main";

// The run's in-process league, <run_dir>/league, with the config's league
// settings (created when absent).
absl::StatusOr<std::unique_ptr<league::League>> OpenRunLeague(
    const proto::RunConfig& config, util::FileSystem* fs);

// Registers `net` as the learner's snapshot of `state`'s update (player
// kLearnerPlayerId, its env steps and config hash); returns the entry's id.
absl::StatusOr<int64_t> RegisterLearnerSnapshot(league::League& league,
                                                const TrainerState& state,
                                                nn::PolicyNet& net);

enum class Baseline { kNone, kUniform, kUntrained };
// "uniform" / "untrained" (InvalidArgument listing them otherwise).
absl::StatusOr<Baseline> ParseBaseline(std::string_view name);
std::string_view BaselineName(Baseline baseline);  // "none", ...

struct TrainerOptions {
  proto::RunConfig config;
  // Continue from the newest checkpoint in run_dir (error if none).
  bool resume = false;
  // Play a baseline instead of learning (see above).
  Baseline baseline = Baseline::kNone;
  // Progress lines (nullptr = none).
  std::ostream* console = nullptr;
  // Does the IO of checkpoints, the league and config.textproto (not
  // owned; nullptr: util::PosixFileSystem()). Tests inject faults here.
  util::FileSystem* file_system = nullptr;
};

// One update's figures (also a metrics.csv row).
struct UpdateLog {
  int64_t update = 0;
  int64_t env_steps = 0;
  double sps = 0;        // learner game-steps per second, this update
  int64_t episodes = 0;  // finished this update
  double episode_return = 0, episode_length = 0;  // means (NaN if none)
  double win_rate = 0;                 // vs the pool, draws 0.5 (NaN if none)
  double ice_dug = 0, water_made = 0;  // per finished episode, learner side
  double learning_rate = 0;
  double rollout_seconds = 0, update_seconds = 0;  // wall time of the parts
  UpdateStats ppo;
  double value_norm_mean = 0, value_norm_std = 1;  // with ppo.value_norm
  bool sparse = false;  // the curriculum phase of the update's last step
  int64_t pool_size = 0;
  // Expose (mu - 3 sigma) of the best non-anchor entry and of the learner's
  // newest snapshot that has played games (NaN without a league or games).
  double league_top_expose = std::numeric_limits<double>::quiet_NaN();
  double league_learner_expose = std::numeric_limits<double>::quiet_NaN();
};

class Trainer {
 public:
  // Validates the config, creates run_dir, the env, the model, the league
  // pool; with resume loads the checkpoint (FailedPrecondition when its model
  // does not match the config).
  static absl::StatusOr<std::unique_ptr<Trainer>> Create(
      const TrainerOptions& options);
  ~Trainer();

  // Runs updates until a limit of the config (total_env_steps, max_updates,
  // max_minutes) or Stop(); writes a checkpoint every
  // checkpoint_every_updates and at the end.
  absl::Status Run();
  // Exactly n more updates (no limits, no final checkpoint).
  absl::Status RunUpdates(int n);
  void Stop() { stop_.store(true); }

  absl::Status SaveCheckpoint();

  const TrainerState& state() const { return state_; }
  const std::vector<UpdateLog>& logs() const { return logs_; }
  nn::PolicyNet& net() { return net_; }
  league::League& league() { return *league_; }
  rollout::RolloutWorker& worker() { return *worker_; }
  const RolloutStorage& storage() const { return *storage_; }

 private:
  explicit Trainer(const TrainerOptions& options);
  absl::Status Init();
  absl::Status Update();
  absl::Status RegisterSnapshot();
  absl::Status ReconcileLeague();
  bool SnapshotUpdate(int64_t update) const;
  util::FileSystem* files() const;
  void WriteLog(const UpdateLog& log);
  bool learning() const { return options_.baseline == Baseline::kNone; }

  TrainerOptions options_;
  TrainerState state_;
  std::atomic<bool> stop_{false};

  nn::PolicyNet net_{nullptr};
  std::unique_ptr<torch::optim::Adam> optimizer_;
  std::unique_ptr<ValueNormalizer> value_norm_;  // with ppo.value_norm
  std::unique_ptr<league::League> league_;
  std::unique_ptr<rollout::Policy> learner_policy_;
  std::unique_ptr<rollout::OpponentSource> opponents_;
  PoolOpponentSource* pool_opponents_ = nullptr;  // opponents_ when learning
  std::unique_ptr<rollout::RolloutWorker> worker_;
  std::unique_ptr<RolloutStorage> storage_;
  std::unique_ptr<metrics::MetricsLog> metrics_log_;
  std::vector<UpdateLog> logs_;
  int64_t last_checkpoint_update_ = -1;
};

}  // namespace luxrl::learner

#endif  // LUXRL_LEARNER_TRAINER_H_
