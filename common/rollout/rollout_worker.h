// The rollout worker: E games in a BatchedEnv, the learner's policy on one
// side of each game (player e % 2 in game e) and an opponent from an
// OpponentSource on the other, drawn anew for every game. Learner inference is
// one batch over all games; opponents run one batch per opponent id. Per step
// the learner side's view, actions, log-probs, values, rewards and dones go to
// a StepSink (PPO storage in train_local, a trajectory encoder in an actor);
// finished games are summarised and reported to the source.
//
// Ownership: the worker owns the env; the policy, the source and the sink
// must outlive the calls that use them. Thread-safety: one thread.
#ifndef LUXRL_COMMON_ROLLOUT_ROLLOUT_WORKER_H_
#define LUXRL_COMMON_ROLLOUT_ROLLOUT_WORKER_H_

#include <cstdint>
#include <memory>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/rl/batched_env.h"
#include "common/rollout/opponents.h"
#include "common/rollout/policy.h"
#include "torch/torch.h"

namespace luxrl::rollout {

// One step of all E games, seen from the learner side.
struct StepRecord {
  const PlayerBatch* learner = nullptr;  // the view the learner acted on
  const PolicyStep* act = nullptr;       // what it did
  torch::Tensor reward;                  // float [E], after the step
  torch::Tensor done;                    // float [E], 1 = game ended
  rl::CurriculumPhase phase;             // the phase `reward` was made in
  const rl::BatchedStep* step = nullptr;  // the env's outputs (finished games)
};

// The moment before a step: the games as they are and both players' choices
// for them (what a trajectory recorder needs for lockstep replay).
struct PreStepRecord {
  const rl::BatchedEnv* env = nullptr;
  const std::vector<rl::RobotChoice>* robot = nullptr;  // [E][2][H*W]
  const std::vector<int8_t>* factory = nullptr;         // [E][2][H*W]
  const PolicyStep* act = nullptr;                      // the learner's
  const std::vector<int>* learner_sides = nullptr;      // per game
  const std::vector<int64_t>* opponents = nullptr;      // per game
  rl::CurriculumPhase phase;  // the phase the step is played in
};

class StepSink {
 public:
  virtual ~StepSink() = default;
  // Step t (0-based within the Collect call), before the env steps.
  virtual void BeforeStep(int64_t t, const PreStepRecord& pre) {
    (void)t;
    (void)pre;
  }
  // Step t, after the env stepped.
  virtual void Record(int64_t t, const StepRecord& step) = 0;
};

// A game that ended, from the learner side.
struct EpisodeSummary {
  int env = 0;
  int learner_side = 0;
  int64_t opponent = -1;
  GameOutcome outcome = GameOutcome::kDraw;
  double learner_return = 0;  // sum of the learner's rewards in that game
  int length = 0;  // main-phase turns (idle turns of a staggered start too)
  int64_t ice_dug = 0, water_made = 0;  // learner side's totals
};

struct RolloutStats {
  int64_t steps = 0;  // learner game-steps (num_steps * E)
  std::vector<EpisodeSummary> episodes;
  double seconds = 0;  // wall time of Collect
  // Means over `episodes` (NaN when none); wins count 1, draws 0.5.
  double MeanReturn() const;
  double MeanLength() const;
  double WinRate() const;
  double MeanIceDug() const;
  double MeanWaterMade() const;
};

// RolloutStats as (column, value) pairs for a metrics log (util::CsvLog):
// episodes, episode_return, episode_length, win_rate, ice_dug, water_made,
// rollout_seconds.
std::vector<std::pair<std::string, double>> RolloutMetrics(
    const RolloutStats& stats);

// Rows (envs[k], players[k]) of a step's buffers as a PlayerBatch (copied:
// the step's buffers change with the next step). `spec` is the env's.
PlayerBatch GatherPlayers(const rl::BatchedStep& step, const rl::Spec& spec,
                          const std::vector<int64_t>& envs,
                          const std::vector<int>& players);

// Writes row k of `actions` as the choices of player players[k] in game
// envs[k]: robot and factory are [E][2][H*W] (BatchedEnv::Step's inputs).
void WriteChoices(const nn::SampledActions& actions, const rl::Spec& spec,
                  const std::vector<int64_t>& envs,
                  const std::vector<int>& players,
                  std::vector<rl::RobotChoice>& robot,
                  std::vector<int8_t>& factory);

class RolloutWorker {
 public:
  RolloutWorker(std::unique_ptr<rl::BatchedEnv> env, Policy* learner,
                OpponentSource* opponents);

  // Starts every game anew (env Reset from its seeds) and draws opponents.
  // With stagger_turns > 0, game e then idles floor(e * stagger_turns / E)
  // turns (BatchedEnv::IdleTurns) so that the games of the batch are at
  // different phases (their first episodes are that much shorter).
  absl::Status Reset(int stagger_turns = 0);
  // Plays num_steps steps of every game. Needs a successful Reset.
  absl::StatusOr<RolloutStats> Collect(int64_t num_steps,
                                       at::Generator& generator,
                                       StepSink* sink);

  // The learner side's current view (for bootstrapping).
  PlayerBatch LearnerView() const;
  std::vector<int64_t> OpponentsInUse() const { return opponent_of_env_; }
  const std::vector<int>& learner_sides() const { return learner_side_; }
  const rl::BatchedStep& last_step() const { return step_; }
  rl::BatchedEnv& env() { return *env_; }
  void set_learner(Policy* learner) { learner_ = learner; }

 private:

  std::unique_ptr<rl::BatchedEnv> env_;
  Policy* learner_;
  OpponentSource* opponents_;
  rl::BatchedStep step_;
  std::vector<int> learner_side_;
  std::vector<int64_t> opponent_of_env_;
  std::vector<double> episode_return_;
  std::vector<rl::RobotChoice> robot_;
  std::vector<int8_t> factory_;
  bool ready_ = false;
};

}  // namespace luxrl::rollout

#endif  // LUXRL_COMMON_ROLLOUT_ROLLOUT_WORKER_H_
