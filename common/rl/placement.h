// Bidding and factory placement for RL games: bid 0, then a heuristic picks
// each spawn. `kPublished`: the published code's score (distance-weighted
// nearest 4 ice and 4 ore tiles, weights 1, 1/2, 1/3, 1/4, ice weighted more
// than ore), argmax over valid spawns. `kImproved`: the same plus the rubble
// around the spawn and the distance to enemy factories. Each factory gets water
// = metal = remaining pool / factories left. Pure; thread-safe.
#ifndef LUXRL_COMMON_RL_PLACEMENT_H_
#define LUXRL_COMMON_RL_PLACEMENT_H_

#include "absl/status/statusor.h"
#include "common/lux/game.h"

namespace luxrl::rl {

enum class PlacementPolicy { kPublished, kImproved };

struct PlacementConfig {
  PlacementPolicy policy = PlacementPolicy::kPublished;
  // Ice distances count this many times an ore distance.
  double ice_weight = 3.0;
  // kImproved: score penalty per unit of rubble within Manhattan distance 3.
  double rubble_weight = 0.05;
  // kImproved: penalty per tile closer than 10 to the nearest enemy factory
  // centre (spawns are at least 7 apart, so this weighs up to 3 tiles).
  double enemy_weight = 2.0;
};

// The spawn the heuristic picks for `player` now (a valid one), with its water
// and metal.
lux::PlayerAction ChoosePlacement(const lux::Game& game, int player,
                                  const PlacementConfig& config);

// Plays the bid step (bid 0, both players) and every placement step with the
// heuristic for both players, returning the game at main turn 0 (or an error if
// the game ended early).
absl::StatusOr<lux::Game> PlayBidAndPlacement(lux::Game game,
                                              const PlacementConfig& config);

}  // namespace luxrl::rl

#endif  // LUXRL_COMMON_RL_PLACEMENT_H_
