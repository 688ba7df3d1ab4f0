// Scripted agents (common/agents/scripted_agent.h) as league anchors: entries
// without a checkpoint and with a fixed rating, against which evaluation
// games rate the learner's snapshots. The learner registers the anchors it
// evaluates against; actors find them by player id.
#ifndef LUXRL_LEAGUE_ANCHORS_H_
#define LUXRL_LEAGUE_ANCHORS_H_

#include <optional>
#include <string>
#include <string_view>

#include "league/trueskill.h"

namespace luxrl::league {

// "scripted:<name>", the anchor entry's player id.
std::string ScriptedAnchorPlayerId(std::string_view agent_name);
// The agent name of such a player id, or nullopt.
std::optional<std::string> ScriptedAgentOfPlayerId(std::string_view player_id);

// The fixed rating of a scripted anchor, from the measured win rates over the
// 200 public seeds (README "Evaluation"; TrueSkill's beta = 25/6, so a gap
// of 8 in mu is about a 91% win rate): idle and random 10 (they draw each
// other), ice_miner 25 (beats both in every game), lichen_grower 33 (beats
// ice_miner in 91.5% of games). sigma 1: anchors do not move. Unknown names
// get the league's new-player mu with sigma 1.
Rating ScriptedAnchorRating(std::string_view agent_name);

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_ANCHORS_H_
