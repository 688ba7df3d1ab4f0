// Scripted Lux AI S2 agents (evaluation baselines, league anchors): each
// plays one side of a lux::Game, bid, placement and main phase, on the
// engine alone (no torch).
//
//   random  uniform over the allowed per-cell actions (the masks of
//           common/rl/actions.h; a robot's action type weighted by how many
//           joint actions it has, as the training's uniform policy), bid 0,
//           factories placed by the published heuristic
//   idle    bid 0, factories placed by the published heuristic, nothing else
//   ice_miner  one heavy per factory brings ice home; waters only when the
//           water covers every remaining turn's upkeep
//   lichen_grower  heavies mine ice and ore, lights from the metal clear the
//           rubble next to the factories so that the lichen spreads, and the
//           factories water above a buffer (see scripted_agent.cc); a
//           function of the state of the turn
//
// Thread-safety: one agent per thread (agents hold their own RNG). Agents
// are deterministic given their seed and the games they see.
#ifndef LUXRL_COMMON_AGENTS_SCRIPTED_AGENT_H_
#define LUXRL_COMMON_AGENTS_SCRIPTED_AGENT_H_

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/status/statusor.h"
#include "common/lux/action.h"
#include "common/lux/game.h"
#include "common/rl/placement.h"

namespace luxrl::agents {

class Agent {
 public:
  virtual ~Agent() = default;
  virtual const std::string& name() const = 0;
  // `player`'s action for the game's current phase (Game::phase()).
  virtual lux::PlayerAction Act(const lux::Game& game, int player) = 0;
};

// Bid and placement as training games play them: bid 0, then `placement`'s
// spawn on the player's placement turns ({} on the other's); nullopt in the
// main phase.
std::optional<lux::PlayerAction> BidOrPlacement(
    const lux::Game& game, int player, const rl::PlacementConfig& placement);

// The names MakeScriptedAgent knows, in a stable order.
const std::vector<std::string>& ScriptedAgentNames();

// InvalidArgument naming the known agents for an unknown `name`.
absl::StatusOr<std::unique_ptr<Agent>> MakeScriptedAgent(const std::string& name,
                                                        uint64_t seed);

}  // namespace luxrl::agents

#endif  // LUXRL_COMMON_AGENTS_SCRIPTED_AGENT_H_
