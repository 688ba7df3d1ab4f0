// E games stepped together for RL: reset from seeds (maps from the seed-exact
// generator) or from a recorded board, bid + placement played by the heuristic,
// both players' per-cell choices decoded and stepped, finished games reset
// automatically, and per game and player the observation planes, masks, rewards
// and done flags written into flat buffers. Optional worker threads; results do
// not depend on the thread count. Not thread-safe itself (one caller).
#ifndef LUXRL_COMMON_RL_BATCHED_ENV_H_
#define LUXRL_COMMON_RL_BATCHED_ENV_H_

#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <vector>

#include "absl/status/statusor.h"
#include "common/lux/config.h"
#include "common/lux/game.h"
#include "common/rl/actions.h"
#include "common/rl/placement.h"
#include "common/rl/reward.h"
#include "common/rl/spec.h"

namespace luxrl::rl {

struct BatchedEnvConfig {
  int num_envs = 8;
  // Worker threads for stepping and featurising (1 = the caller's thread).
  int num_threads = 1;
  lux::EnvConfig env;
  std::vector<std::string> features = DefaultFeatureNames();
  PlacementConfig placement;
  CurriculumConfig curriculum;
  DecodeOptions decode;
  MaskOptions masks;
  ActionSpaceOptions actions;
  // Env k's i-th game (i counts every game it started: Reset and auto-resets)
  // gets a map seed derived from (seed, k, i) when no seed is given.
  uint64_t seed = 0;
};

// The outcome of a game that ended in the last step (before it was reset).
struct FinishedGame {
  int env = 0;
  int64_t map_seed = 0;
  // Engine rewards (lichen or -1000).
  std::array<int64_t, 2> final_rewards = {};
  int winner = -1;  // 0, 1, or -1 for a draw
  int length = 0;   // main-phase turns played
  // Each player's statistics at the end (ice dug, water made, ...).
  std::array<lux::Stats, 2> stats = {};
  // The game's last state (a segment's end for lockstep replay).
  std::optional<lux::Game> last_state;
};

// Per-step outputs, for envs e and players p, flattened as [e][p][...].
struct BatchedStep {
  std::vector<float> obs;             // [E][2][C*H*W]
  std::vector<uint32_t> robot_mask;   // [E][2][H*W]
  std::vector<uint8_t> factory_mask;  // [E][2][H*W]
  std::vector<float> rewards;  // [E][2] (dense or sparse per the curriculum)
  std::vector<uint8_t> dones;  // [E]
  std::vector<FinishedGame> finished;
  CurriculumPhase phase;
};

class BatchedEnv {
 public:
  static absl::StatusOr<std::unique_ptr<BatchedEnv>> Create(
      const BatchedEnvConfig& config);
  ~BatchedEnv();

  const Spec& spec() const;
  int num_envs() const;
  const lux::Game& game(int env) const;
  // The map seed of game `env`'s current game (-1 for a recorded board).
  int64_t map_seed(int env) const;

  // Resets every game: from the seeds (one per env; map seeds in [0, 2^32 - 1])
  // or, when `seeds` is empty, from seeds derived from the config's seed. Fills
  // `out`. A seed whose map cannot be made (board seed 0) is replaced by the
  // next seed; FinishedGame.map_seed is the seed actually played. Games that
  // finish later get derived seeds.
  absl::Status Reset(const std::vector<int64_t>& seeds, BatchedStep& out);
  // Resets every game on one recorded board (e.g. from a trace's step-0
  // observation); games that finish restart on the same board
  // (FinishedGame.map_seed = -1).
  absl::Status ResetFromBoard(const lux::Board& board, BatchedStep& out);

  // Steps every game with per-cell choices for both players: robot[e][p][cell]
  // and factory[e][p][cell] (sizes E*2*H*W). Finished games are reset (their
  // outcome is in out.finished and their dones flag is set; obs/masks then
  // describe the new game).
  absl::Status Step(const std::vector<RobotChoice>& robot,
                    const std::vector<int8_t>& factory, BatchedStep& out);

  // Advances game e by idle[e] main-phase turns in which neither player acts
  // (no rewards, env_steps unchanged), to desynchronise the games of a batch
  // (games reset together would otherwise start, starve and end in
  // lockstep). A game that ends meanwhile restarts. Fills `out` with the
  // current games (rewards and dones 0, nothing finished). InvalidArgument
  // for a wrong size or a negative count; FailedPrecondition before Reset.
  absl::Status IdleTurns(const std::vector<int>& idle, BatchedStep& out);

  // Game-steps taken so far (E per Step), which place the curriculum's
  // switch; a resumed run sets the count it had reached.
  int64_t env_steps() const;
  void set_env_steps(int64_t env_steps);
  // The curriculum phase the next Step is played in.
  CurriculumPhase NextPhase() const;

 private:
  struct Impl;
  explicit BatchedEnv(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace luxrl::rl

#endif  // LUXRL_COMMON_RL_BATCHED_ENV_H_
