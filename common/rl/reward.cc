#include "common/rl/reward.h"

namespace luxrl::rl {
namespace {

double Delta(int64_t before, int64_t after) {
  return static_cast<double>(after - before);
}

}  // namespace

double DenseReward(const lux::Stats& before, const lux::Stats& after,
                   const DenseRewardCoefficients& c) {
  const auto& gb = before.generation;
  const auto& ga = after.generation;
  const auto& db = before.destroyed;
  const auto& da = after.destroyed;
  double r = 0;
  r += c.ice_dug *
       Delta(gb.ice.light + gb.ice.heavy, ga.ice.light + ga.ice.heavy);
  r += c.water_produced * Delta(gb.water, ga.water);
  r += c.ore_dug *
       Delta(gb.ore.light + gb.ore.heavy, ga.ore.light + ga.ore.heavy);
  r += c.metal_produced * Delta(gb.metal, ga.metal);
  r += c.lights_built * Delta(gb.built.light, ga.built.light);
  r += c.heavies_built * Delta(gb.built.heavy, ga.built.heavy);
  r += c.lights_lost * Delta(db.robots.light, da.robots.light);
  r += c.heavies_lost * Delta(db.robots.heavy, da.robots.heavy);
  r += c.lichen * Delta(gb.lichen, ga.lichen);
  r += c.factories_lost * Delta(db.factory, da.factory);
  return r;
}

double SparseReward(const std::array<int64_t, 2>& final_rewards, int player,
                    double lichen_scale) {
  constexpr int64_t kFailed = -1000;
  const int64_t own = final_rewards[player];
  const int64_t opp = final_rewards[1 - player];
  double r = own > opp ? 1.0 : (own < opp ? -1.0 : 0.0);
  if (lichen_scale != 0 && own != kFailed && opp != kFailed) {
    r += lichen_scale * static_cast<double>(own - opp);
  }
  return r;
}

CurriculumPhase PhaseAt(const CurriculumConfig& config, int64_t env_steps) {
  CurriculumPhase phase;
  if (env_steps < config.dense_until_env_steps) {
    phase.sparse = false;
    phase.gamma = config.dense_gamma;
    phase.lambda = config.dense_lambda;
  } else {
    phase.sparse = true;
    phase.gamma = 1.0;
    phase.lambda = 1.0;
  }
  return phase;
}

}  // namespace luxrl::rl
