// Rewards: dense shaping from the engine's per-player statistics (coefficients
// are configuration; defaults = the published code), the sparse terminal reward
// (+1 win, -1 loss, 0 draw as the engine decides the winner, optionally plus a
// scaled final lichen difference), and the curriculum that switches dense ->
// sparse after a number of env steps and then uses gamma = lambda = 1. Value
// types; thread-safe.
#ifndef LUXRL_COMMON_RL_REWARD_H_
#define LUXRL_COMMON_RL_REWARD_H_

#include <array>
#include <cstdint>

#include "common/lux/state.h"

namespace luxrl::rl {

struct DenseRewardCoefficients {
  double ice_dug = 1.0 / 20;
  double water_produced = 1.0 / 10;
  double ore_dug = 1.0 / 40;
  double metal_produced = 1.0 / 10;
  double lights_built = 1.0 / 50;
  double heavies_built = 10.0 / 50;
  double lights_lost = -1.0 / 50;
  double heavies_lost = -10.0 / 50;
  double lichen = 1.0 / 100;
  double factories_lost = -3.0;
};

// The shaped reward of one step: coefficients times the change of each
// statistic between `before` and `after` (the same player's stats one step
// apart).
double DenseReward(const lux::Stats& before, const lux::Stats& after,
                   const DenseRewardCoefficients& c);

// Terminal outcome from the engine's final rewards (the lichen score or -1000
// when failed): +1 / -1 / 0 for `player`, plus `lichen_scale * (own -
// opponent)` when lichen_scale != 0 and neither failed.
double SparseReward(const std::array<int64_t, 2>& final_rewards, int player,
                    double lichen_scale);

struct CurriculumConfig {
  int64_t dense_until_env_steps = 100'000'000;  // then sparse
  double dense_gamma = 0.99460;
  double dense_lambda = 0.93223;
  double lichen_scale =
      0.0;  // sparse: scaled final lichen difference (0 = off)
  DenseRewardCoefficients dense;
};

struct CurriculumPhase {
  bool sparse = false;
  double gamma = 0;
  double lambda = 0;
};

// The phase in force after `env_steps` environment steps: dense with the
// configured gamma/lambda, then sparse with gamma = lambda = 1.
CurriculumPhase PhaseAt(const CurriculumConfig& config, int64_t env_steps);

}  // namespace luxrl::rl

#endif  // LUXRL_COMMON_RL_REWARD_H_
