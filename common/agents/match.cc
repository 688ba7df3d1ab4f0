#include "common/agents/match.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "common/lux/action_json.h"
#include "common/lux/game.h"
#include "common/lux/mapgen.h"
#include "common/lux/obs_json.h"

namespace luxrl::agents {

absl::StatusOr<GameOutcome> PlayGame(
    const lux::EnvConfig& config, int64_t seed, Agent& first, Agent& second,
    nlohmann::ordered_json* replay,
    const std::function<void(const lux::Game&)>& after_step) {
  absl::StatusOr<lux::Game> made = lux::ResetGame(config, seed);
  if (!made.ok()) return made.status();
  lux::Game game = *std::move(made);
  Agent* agents[2] = {&first, &second};
  GameOutcome outcome;
  nlohmann::ordered_json observations = nlohmann::ordered_json::array();
  nlohmann::ordered_json recorded = nlohmann::ordered_json::array();
  nlohmann::ordered_json previous;
  if (replay != nullptr) {
    previous = lux::FullObservation(game.state());
    observations.push_back(previous);
  }
  while (!game.done()) {
    lux::JointAction actions;
    for (int p = 0; p < 2; ++p) actions[p] = agents[p]->Act(game, p);
    if (replay != nullptr) {
      recorded.push_back(
          {{"player_0", lux::PlayerActionToJson(actions[0], game.phase())},
           {"player_1", lux::PlayerActionToJson(actions[1], game.phase())}});
    }
    const lux::StepResult r = game.Step(actions);
    outcome.rewards = r.rewards;
    outcome.failed = r.failed;
    if (after_step) after_step(game);
    if (replay != nullptr) {
      nlohmann::ordered_json full = lux::FullObservation(game.state());
      observations.push_back(lux::ChangeObservation(game.state(), previous));
      previous = std::move(full);
    }
  }
  if (replay != nullptr) {
    *replay = nlohmann::ordered_json::object();
    (*replay)["observations"] = std::move(observations);
    (*replay)["actions"] = std::move(recorded);
    (*replay)["metadata"] = {
        {"seed", seed},
        {"players", {{"player_0", first.name()}, {"player_1", second.name()}}}};
    (*replay)["default_seed"] = seed;
  }
  const lux::State& s = game.state();
  outcome.turns = std::max(0, s.real_env_steps());
  outcome.winner = outcome.rewards[0] > outcome.rewards[1]   ? 0
                   : outcome.rewards[1] > outcome.rewards[0] ? 1
                                                             : -1;
  outcome.lichen = game.LichenScores();
  for (int p = 0; p < 2; ++p) {
    outcome.factories[p] = static_cast<int>(s.factories[p].size());
    outcome.factories_placed[p] =
        static_cast<int>(s.teams[p].factory_strains.size());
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
