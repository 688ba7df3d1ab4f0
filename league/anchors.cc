#include "league/anchors.h"


namespace luxrl::league {
namespace {

constexpr std::string_view kPrefix = "scripted:";

}  // namespace

std::string ScriptedAnchorPlayerId(std::string_view agent_name) {
  return std::string(kPrefix) + std::string(agent_name);
}

std::optional<std::string> ScriptedAgentOfPlayerId(std::string_view player_id) {
  if (player_id.size() <= kPrefix.size() ||
      player_id.substr(0, kPrefix.size()) != kPrefix) {
    return std::nullopt;
  }
  return std::string(player_id.substr(kPrefix.size()));
}

Rating ScriptedAnchorRating(std::string_view agent_name) {
  double mu = Rating().mu;
  if (agent_name == "idle" || agent_name == "random") mu = 10;
  if (agent_name == "ice_miner") mu = 25;
  if (agent_name == "lichen_grower") mu = 33;
  return {mu, 1.0};
}

}  // namespace luxrl::league
