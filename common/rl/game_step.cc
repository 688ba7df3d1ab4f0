#include "common/rl/game_step.h"

#include <algorithm>
#include <utility>

#include "common/rl/features.h"
#include "common/util/check.h"

namespace luxrl::rl {

GameStepper::GameStepper(const Spec& spec, const GameStepOptions& options,
                         lux::Game game)
    : spec_(&spec),
      options_(options),
      game_(std::move(game)),
      prev_stats_(game_.state().stats) {}

GameStepOutcome GameStepper::Step(
    const std::array<const RobotChoice*, 2>& robot,
    const std::array<const int8_t*, 2>& factory,
    const CurriculumPhase& phase) {
  lux::JointAction actions;
  for (int p = 0; p < 2; ++p) {
    actions[p] = DecodeActions(*spec_, game_, p, robot[p], factory[p],
                               options_.decode);
  }
  GameStepOutcome outcome;
  outcome.result = game_.Step(actions);
  for (int p = 0; p < 2; ++p) {
    const lux::Stats& stats = game_.state().stats[p];
    double r = 0;
    if (!phase.sparse) {
      r = DenseReward(prev_stats_[p], stats, options_.curriculum.dense);
    } else if (outcome.result.done) {
      r = SparseReward(outcome.result.rewards, p,
                       options_.curriculum.lichen_scale);
    }
    prev_stats_[p] = stats;
    outcome.rewards[p] = static_cast<float>(r);
  }
  return outcome;
}

bool GameStepper::Idle() {
  const bool done = game_.Step(lux::JointAction{}).done;
  prev_stats_ = game_.state().stats;
  return done;
}

void GameStepper::WriteView(int player, float* obs, uint32_t* robot_mask,
                            uint8_t* factory_mask,
                            ActionMasks& scratch) const {
  WritePlanes(*spec_, game_, player, obs);
  ComputeMasks(*spec_, game_, player, scratch, options_.masks);
  const size_t cells = static_cast<size_t>(spec_->num_cells());
  LUXRL_CHECK(scratch.robot.size() == cells && scratch.factory.size() == cells);
  std::copy(scratch.robot.begin(), scratch.robot.end(), robot_mask);
  std::copy(scratch.factory.begin(), scratch.factory.end(), factory_mask);
}

}  // namespace luxrl::rl
