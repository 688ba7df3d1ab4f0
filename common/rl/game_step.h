// One RL step of one game, the per-game half of BatchedEnv: both players'
// per-cell choices decoded, the engine stepped, each player's reward, and a
// player's view (planes and masks) of the state. BatchedEnv steps its games
// with it, and a process that replays a recorded segment (lockstep replay:
// a game snapshot plus both sides' choices) gets bit for bit what the actor's
// BatchedEnv produced.
//
// Thread-safety: functions of their arguments; a GameStepper is one game,
// one thread.
#ifndef LUXRL_COMMON_RL_GAME_STEP_H_
#define LUXRL_COMMON_RL_GAME_STEP_H_

#include <array>
#include <cstdint>
#include <utility>

#include "common/lux/game.h"
#include "common/rl/actions.h"
#include "common/rl/reward.h"
#include "common/rl/spec.h"

namespace luxrl::rl {

// What decides an RL step besides the choices (BatchedEnvConfig's parts).
struct GameStepOptions {
  DecodeOptions decode;
  MaskOptions masks;
  CurriculumConfig curriculum;
};

struct GameStepOutcome {
  std::array<float, 2> rewards = {};  // in the step's curriculum phase
  lux::StepResult result;             // the engine's (done, final rewards)
};

// A game with the statistics its next dense reward is measured from.
class GameStepper {
 public:
  GameStepper(const Spec& spec, const GameStepOptions& options,
              lux::Game game);

  // robot[p] and factory[p]: player p's per-cell choices (spec.num_cells()
  // each, components in range). Rewards: dense = the change of each player's
  // statistics since the last step (or the start), sparse = the outcome when
  // the game ends, 0 before.
  GameStepOutcome Step(const std::array<const RobotChoice*, 2>& robot,
                       const std::array<const int8_t*, 2>& factory,
                       const CurriculumPhase& phase);

  // Steps with neither player acting (nothing queued; BatchedEnv::IdleTurns)
  // and makes the new statistics the next dense reward's baseline. Returns
  // whether the game ended.
  bool Idle();

  // Player p's planes (spec.obs_floats()) and masks (spec.num_cells() each)
  // of the current state. `scratch` is reused between calls.
  void WriteView(int player, float* obs, uint32_t* robot_mask,
                 uint8_t* factory_mask, ActionMasks& scratch) const;

  const lux::Game& game() const { return game_; }
  // Moves the game out (of a finished game, before the stepper is replaced);
  // the stepper must not be used afterwards.
  lux::Game TakeGame() { return std::move(game_); }

 private:
  const Spec* spec_;
  GameStepOptions options_;
  lux::Game game_;
  std::array<lux::Stats, 2> prev_stats_;
};

}  // namespace luxrl::rl

#endif  // LUXRL_COMMON_RL_GAME_STEP_H_
