// Playing scripted (or any lux-level) agents against each other, and the
// statistics of a series of games. Torch-free; thread-safe (no shared state).
#ifndef LUXRL_COMMON_AGENTS_MATCH_H_
#define LUXRL_COMMON_AGENTS_MATCH_H_

#include <array>
#include <cstdint>
#include <functional>

#include "absl/status/statusor.h"
#include "nlohmann/json.hpp"
#include "common/agents/scripted_agent.h"
#include "common/lux/config.h"

namespace luxrl::agents {

struct GameOutcome {
  int winner = -1;                     // 0, 1, or -1 for a draw
  std::array<int64_t, 2> rewards = {};  // the engine's final rewards
  int turns = 0;                       // main-phase turns played
  std::array<int64_t, 2> lichen = {};  // lichen on the board at the end
  std::array<int, 2> factories = {};   // factories alive at the end
  std::array<int, 2> factories_placed = {};
  // The engine's flag at the end: an invalid action, or no factory left.
  std::array<bool, 2> failed = {};
};

// One game on the map of `seed` (lux::ResetGame), `first` as player_0 and
// `second` as player_1, to the end. Errors only when the map cannot be made.
// With `replay`, the game is also written there in the official runner's
// replay format (docs/kit-protocol-and-replays.md §6: observations, the
// first full and then deltas; actions as the kits send them; metadata with
// the seed and the agents' names; default_seed), which the Lux Eye viewer
// opens and the engine replays.
// With `after_step`, it is called with the game after every engine step
// (e.g. to draw frames).
absl::StatusOr<GameOutcome> PlayGame(
    const lux::EnvConfig& config, int64_t seed, Agent& first, Agent& second,
    nlohmann::ordered_json* replay = nullptr,
    const std::function<void(const lux::Game&)>& after_step = nullptr);

// The Wilson score interval of `wins` successes in `n` trials at `z`
// standard deviations (1.96: 95%); {0, 1} for n = 0. Draws count as half a
// win in callers that want a win rate.
struct Interval {
  double low = 0, high = 1;
};
Interval WilsonInterval(double wins, double n, double z = 1.96);

}  // namespace luxrl::agents

#endif  // LUXRL_COMMON_AGENTS_MATCH_H_
