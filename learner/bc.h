// Behaviour cloning from the scripted agents (issue 17's warm start): games
// of a scripted teacher recorded as the learner's per-cell choices
// (rl::EncodeActions), and cross-entropy steps of the policy on them under
// the invalid-action masks (nn::EvaluateActions: the same log-probability
// as PPO's).
//
// What the per-cell space cannot express is reported, not hidden: a robot
// whose choice does not reproduce the teacher's action this turn
// (rl::CheckEncoding) or whose choice the masks forbid is left out of the
// loss (its mask is cleared in the example) and counted in BcReport.
//
// Thread-safety: none; one thread per net.
#ifndef LUXRL_LEARNER_BC_H_
#define LUXRL_LEARNER_BC_H_

#include <array>
#include <cstdint>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/agents/scripted_agent.h"
#include "common/nn/policy_net.h"
#include "common/rl/actions.h"
#include "common/rl/batched_env.h"
#include "common/rl/features.h"
#include "common/rl/spec.h"
#include "proto/config.pb.h"
#include "torch/torch.h"

namespace luxrl::learner {

// One main-phase turn of the teacher's side.
struct BcExample {
  rl::EncodedPlanes planes;
  std::vector<uint32_t> robot_mask;  // 0 on cells left out
  std::vector<uint8_t> factory_mask;
  std::vector<rl::RobotChoice> robot;
  std::vector<int8_t> factory;
};

struct BcReport {
  int64_t games = 0;
  int64_t turns = 0;
  int64_t robot_cells = 0;    // robot-turns in the loss
  int64_t factory_cells = 0;  // factory-turns in the loss
  // Robot-turns left out, by rl::EncodingLoss (index 0 unused).
  std::array<int64_t, rl::kNumEncodingLosses> lost = {};
  int64_t masked = 0;  // robot and factory turns whose choice is masked
  // Power pickups of less than a full battery kept in the loss as the
  // pickup choice (which fills it; BcRecordOptions.approximate_pickups).
  int64_t approximate_pickups = 0;
  int64_t teacher_wins = 0;
  // Games in which the recorded side still had a factory at the end.
  int64_t survived = 0;
};

struct BcRecordOptions {
  std::string teacher = "ice_miner";
  std::string opponent = "ice_miner";
  int64_t first_seed = 0;  // map seeds first_seed, first_seed + 1, ...
  int games = 1;           // the teacher plays player g % 2 in game g
  int max_turns = 0;       // main-phase turns recorded per game; 0 = all
  // A power pickup of another amount than a full battery is learnt as the
  // pickup choice (the nearest the space has) instead of left out: the
  // scripted agents pick up power on most trips, and without it the cloned
  // policy would never learn to.
  bool approximate_pickups = true;
  // DAgger: when set, `driver` plays the teacher's side and the teacher only
  // labels the turns it reaches (the states the student visits, where its
  // mistakes lead). Not owned; null: the teacher plays.
  agents::Agent* driver = nullptr;
  // The share of main-phase turns kept as examples (each turn drawn with
  // this probability, seeded by the game's seed): consecutive turns are
  // near copies, and many maps at a fraction of their turns generalise
  // better than a few maps whole at the same training cost.
  double turn_fraction = 1.0;
};

// Plays and records the games. InvalidArgument for unknown agent names or
// bad options.
absl::StatusOr<std::vector<BcExample>> RecordScriptedGames(
    const rl::BatchedEnvConfig& env, const BcRecordOptions& options,
    BcReport* report);

// DAgger round `round`'s student: a policy agent of a copy of `net`'s
// weights (later steps on `net` do not change it) that samples with seed
// env.seed + round, or plays its argmax with bc.dagger_deterministic.
absl::StatusOr<std::unique_ptr<agents::Agent>> MakeDaggerStudent(
    const proto::RunConfig& config, nn::PolicyNet net, int round);

// What a policy scored in deterministic games against a scripted agent.
struct BcValidation {
  int games = 0;
  int wins = 0;
  int draws = 0;
  int survived = 0;        // games in which the policy still had a factory
  int64_t turns = 0;       // main-phase turns, summed over the games
  double WinRate() const;  // (wins + draws / 2) / games
};

// bc.validation_games games of a copy of `net`'s weights playing its argmax
// (config's features and masks) against bc.opponent: game g on the map of
// bc.validation_first_seed + g / 2, the policy as player g % 2. The order
// of candidates BetterValidation ranks: win rate, then survival.
absl::StatusOr<BcValidation> ValidatePolicy(const proto::RunConfig& config,
                                            nn::PolicyNet net);
bool BetterValidation(const BcValidation& a, const BcValidation& b);

struct BcStats {
  double loss = 0;  // -log-probability per cell in the loss
  double type_accuracy =
      0;  // robot cells whose most likely type is the teacher's
  int64_t cells = 0;
};

// One step on examples[indices] (all on the net's device): the mean
// negative log-probability per cell; with `optimizer` also its gradient
// step (null: evaluation only, no gradient).
absl::StatusOr<BcStats> BcStep(nn::PolicyNet& net,
                               torch::optim::Optimizer* optimizer,
                               const rl::Spec& spec,
                               const std::vector<BcExample>& examples,
                               const std::vector<int64_t>& indices);

// `train_local --bc`: records config.bc()'s games (training and held-out;
// bc.turn_fraction of their turns), runs bc.epochs epochs of BcStep in
// shuffled minibatches (seeded by env.seed), then bc.dagger_rounds DAgger
// rounds: bc.dagger_games games in which the current policy (sampling)
// drives the teacher's side and the teacher labels the turns, added to the
// training set, then bc.dagger_epochs more epochs. One row per epoch goes to
// run_dir/metrics_bc.csv (and tb_bc/ with logging.tensorboard): losses,
// held-out type accuracy, seconds, training turns, and after a round its
// student's turns and survival, and with bc.validation_games the iterate's
// (and with bc.ema_decay its average's) ValidatePolicy win rate and
// survival. Every epoch's iterate is also a checkpoint of its own, in
// EpochCheckpointDir (run_dir/config.textproto is written first, so that
// lux_match finds its config). At the end it writes the update-0
// checkpoint of the best validated candidate (without validation: the
// average with bc.ema_decay, the mean of the last bc.average_last_epochs
// iterates with that, else the last iterate), which PPO continues
// with --resume (train_local or the learner)
// and registers the policy in run_dir/league as the learner's update-0
// snapshot, which the resumed run adopts. Only the policy heads learn; the
// critic stays as initialised. FailedPrecondition when run_dir already holds
// a checkpoint. Progress lines go to `console` (may be null).
absl::Status RunBehaviourCloning(const proto::RunConfig& config,
                                 std::ostream* console);

// The mean of `members`' weights (every parameter and floating-point
// buffer) in a net of its own; other buffers are the first member's. A run's
// late iterates lie close together, so their mean tends to play like their
// ensemble (agents' `ensemble:`) at one forward pass per turn, and it is one
// checkpoint that a league can hold. InvalidArgument for no members or for
// members of different shapes (parameter names or sizes).
absl::StatusOr<nn::PolicyNet> AverageNets(
    const std::vector<nn::PolicyNet>& members);

// `average_weights`: the mean of the checkpoints `members` (folders or their
// model.pt, of one model: agents::ResolvePolicySpec, config from
// `config_path` or the first member's run) as a run of its own in
// `run_dir`: run_dir/config.textproto (the members' config with
// logging.run_dir = run_dir), the update-0 checkpoint run_dir/checkpoints
// (fresh optimizer state, as a BC run's, so --resume continues it with PPO)
// and its entry in run_dir/league. FailedPrecondition when run_dir already
// holds a checkpoint; the members' errors name the member. Progress lines go
// to `console` (may be null).
absl::Status WriteAveragedRun(const std::vector<std::string>& members,
                              const std::string& config_path,
                              const std::string& run_dir,
                              std::ostream* console);

// The checkpoints folder of epoch `epoch`'s iterate: run_dir/epochs/epoch-NN
// (its checkpoint is .../ckpt-00000000, which lux_match and
// deploy/evaluate.sh play and bc.init_from continues).
std::string EpochCheckpointDir(const std::string& run_dir, int epoch);

}  // namespace luxrl::learner

#endif  // LUXRL_LEARNER_BC_H_
