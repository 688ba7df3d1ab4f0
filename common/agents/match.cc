#include "common/agents/match.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "common/lux/game.h"
#include "common/lux/mapgen.h"

namespace luxrl::agents {

absl::StatusOr<GameOutcome> PlayGame(const lux::EnvConfig& config, int64_t seed,
                                     Agent& first, Agent& second) {
  absl::StatusOr<lux::Game> made = lux::ResetGame(config, seed);
  if (!made.ok()) return made.status();
  lux::Game game = *std::move(made);
  Agent* agents[2] = {&first, &second};
  GameOutcome outcome;
  while (!game.done()) {
    lux::JointAction actions;
    for (int p = 0; p < 2; ++p) actions[p] = agents[p]->Act(game, p);
    const lux::StepResult r = game.Step(actions);
    outcome.rewards = r.rewards;
    outcome.failed = r.failed;
  }
  const lux::State& s = game.state();
  outcome.turns = std::max(0, s.real_env_steps());
  outcome.winner = outcome.rewards[0] > outcome.rewards[1]   ? 0
                   : outcome.rewards[1] > outcome.rewards[0] ? 1
                                                             : -1;
  for (int p = 0; p < 2; ++p) {
    outcome.factories[p] = static_cast<int>(s.factories[p].size());
    const std::vector<int32_t>& strains = s.teams[p].factory_strains;
    outcome.factories_placed[p] = static_cast<int>(strains.size());
    for (size_t i = 0; i < s.board.lichen.size(); ++i) {
      if (std::find(strains.begin(), strains.end(),
                    s.board.lichen_strains[i]) != strains.end()) {
        outcome.lichen[p] += s.board.lichen[i];
      }
    }
  }
  return outcome;
}

Interval WilsonInterval(double wins, double n, double z) {
  if (n <= 0) return {};
  const double p = wins / n;
  const double z2 = z * z;
  const double centre = (p + z2 / (2 * n)) / (1 + z2 / n);
  const double half =
      z * std::sqrt(p * (1 - p) / n + z2 / (4 * n * n)) / (1 + z2 / n);
  return {std::max(0.0, centre - half), std::min(1.0, centre + half)};
}

}  // namespace luxrl::agents
