// train_local's engine: one process plays E games in a BatchedEnv, the
// learner on one side (player e % 2 in game e) and an opponent checkpoint on
// the other, drawn per game from an in-process league pool
// (<run_dir>/league, the league library: snapshots of the learner every N
// updates, pool limit with eviction, sampling by the configured mixture; the
// paper's mode by default), and runs PPO updates (learner/ppo.h) on the
// learner's rollouts. Learner inference is batched over all games; opponent
// inference is batched per opponent.
//
// Outputs under run_dir: metrics.csv (one row per update), config.textproto
// (the resolved config), checkpoints/ (learner/checkpoint.h), league/.
// Resume: the newest checkpoint restores weights, optimizer, counters and
// the pool; games in progress are not saved, so a resumed run starts new
// games, seeded from (env.seed, update), as an uninterrupted run would at that
// update boundary only in its counters and weights.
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
#include <map>
#include <memory>
#include <ostream>
#include <random>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/nn/policy_net.h"
#include "common/rl/batched_env.h"
#include "league/pool.h"
#include "learner/checkpoint.h"
#include "learner/ppo.h"
#include "proto/config.pb.h"

namespace luxrl::learner {

struct TrainerOptions {
  proto::RunConfig config;
  // Continue from the newest checkpoint in run_dir (error if none).
  bool resume = false;
  // Baseline: the learner side plays uniformly random masked actions and
  // never updates (same logging), for comparison with a trained policy.
  bool random_policy = false;
  // Progress lines (nullptr = none).
  std::ostream* console = nullptr;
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
  int64_t pool_size = 0;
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

 private:
  explicit Trainer(const TrainerOptions& options);
  absl::Status Init();
  absl::Status Update();
  absl::Status ResetGames();
  absl::Status RegisterSnapshot();
  absl::StatusOr<int64_t> SampleOpponent();
  absl::StatusOr<nn::PolicyNet*> OpponentNet(int64_t id);
  void WriteLog(const UpdateLog& log);

  TrainerOptions options_;
  TrainerState state_;
  std::atomic<bool> stop_{false};

  std::unique_ptr<rl::BatchedEnv> env_;
  rl::BatchedStep step_;
  int64_t channels_ = 0, height_ = 0, width_ = 0;
  nn::PolicyNet net_{nullptr};
  std::unique_ptr<torch::optim::Adam> optimizer_;
  std::unique_ptr<league::League> league_;
  league::SamplerConfig sampler_;
  std::mt19937_64 sample_rng_;
  std::map<int64_t, nn::PolicyNet> opponents_;  // loaded opponent nets
  std::vector<int64_t> opponent_of_env_;        // league id per game
  std::vector<int> learner_side_;               // 0 or 1 per game
  std::vector<double> episode_return_;          // running, per game
  std::unique_ptr<RolloutStorage> storage_;
  std::vector<UpdateLog> logs_;
  std::string csv_path_;
  double start_seconds_ = 0;
};

}  // namespace luxrl::learner

#endif  // LUXRL_LEARNER_TRAINER_H_
