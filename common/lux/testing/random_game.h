// Random boards, random actions (in-space and malformed) and random games for
// property tests, fuzzing and benchmarks of the Lux engine.
//
// Every function draws all of its randomness from an explicitly seeded
// std::mt19937_64 (passed in, or owned and seeded from a `seed` argument), and
// only through the portable helpers in random_game.cc (no std::*_distribution),
// so a seed gives the same boards, actions and games on every platform and
// standard library.
//
// Example:
//   EnvConfig config;
//   RandomGameRecord a = RunRandomGame(config, /*seed=*/7);
//   RandomGameRecord b = RunRandomGame(config, /*seed=*/7);
//   // a.hashes == b.hashes (the engine is deterministic)
#ifndef LUXRL_COMMON_LUX_TESTING_RANDOM_GAME_H_
#define LUXRL_COMMON_LUX_TESTING_RANDOM_GAME_H_

#include <cstdint>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "common/lux/action.h"
#include "common/lux/config.h"
#include "common/lux/game.h"
#include "common/lux/state.h"

namespace luxrl::lux::testing {

// ---- Boards.

// A random board of size `config.map_size` (which must be >= 18): smooth random
// rubble in 0..max_rubble with several rubble-free areas, clusters of ice and
// ore, no lichen, no factories, the spawn mask of
// `Board::ComputeInitialSpawnMask`, and factories_per_team drawn from
// [min_factories, max_factories]. The mask always has more than 85 * (2N - 1)
// valid tiles, so any sequence of valid placements can place all 2N factories
// (a placed factory clears at most 85 tiles); resources (and then N, down to
// min_factories) are reduced until that holds.
Board RandomBoard(const EnvConfig& config, uint64_t seed);
Board RandomBoard(const EnvConfig& config, std::mt19937_64& rng);

// ---- In-space random actions.

// Knobs of the random policy. Probabilities are in [0, 1].
struct PolicyOptions {
  // Bid step: chance of a bid other than 0 (negative, float, bool, up to the
  // whole pool).
  double nonzero_bid_prob = 0.3;
  // Placement step: chance of a game-invalid attempt on the player's turn (a
  // spawn outside the mask, negative water, a skip), and of an (ignored)
  // attempt when it is not the player's turn.
  double bad_placement_prob = 0.1;
  double out_of_turn_placement_prob = 0.3;
  // Main phase: per unit, the chance of submitting a new queue this turn; of
  // those, the share that is goal-directed (mine ice/ore, bring it home, fetch
  // power) rather than fully random. It is also the chance that a placement
  // picks a spawn near ice.
  double unit_update_prob = 0.3;
  double goal_directed_prob = 0.5;
  // Main phase: per factory, the chance of a random factory action (0, 1 or 2).
  // Goal-directed watering and building come on top of it.
  double factory_action_prob = 0.25;
  // Whether factory actions may water (2). Rebuilding a game from an
  // observation changes the water validation of its first turn (empty lichen
  // caches, lux-s2-rules.md 7.14), so comparisons with a rebuilt game turn
  // watering off for that turn.
  bool allow_water = true;
};

// A random action of `player` for `game.phase()`, always inside the action
// space (it never fails the agent by itself): a bid of at most the pool,
// placements with on-map integer spawns and number amounts, and main-phase
// objects keyed by the player's living units and factories only, with queues of
// at most unit_action_queue_size in-bounds vectors. Only the member of
// `PlayerAction` that matches the phase is set. Game-invalid choices (spawns
// outside the mask, moves off the map or into enemy factories, unaffordable
// builds, ...) are included on purpose.
PlayerAction RandomPlayerAction(const Game& game, int player,
                                std::mt19937_64& rng,
                                const PolicyOptions& options = {});

// The same policy, returned as the JSON an agent would send (the phase's member
// rendered by `PlayerActionToJson` with random but equivalent encodings).
nlohmann::ordered_json RandomPlayerActionJson(
    const Game& game, int player, std::mt19937_64& rng,
    const PolicyOptions& options = {});

// Renders the member of `action` that matches `phase` as agent JSON. `action`
// must be in space (as RandomPlayerAction makes them). With `rng` null the
// rendering is canonical (plain integers, fields a type ignores as 0);
// otherwise it varies the encoding without changing how the engine treats it:
// floats with a fraction in place of non-negative integers inside action
// vectors and placement amounts, decimal strings inside vectors, random
// in-bounds values in the fields a type ignores, `true`/`false` for factory
// actions 1/0, extra ignored keys in bid and placement objects, and various
// "skip" containers. `JointActionFromJson` of the result yields the same engine
// behaviour as `action` itself.
nlohmann::ordered_json PlayerActionToJson(const PlayerAction& action,
                                          Phase phase, const EnvConfig& config,
                                          std::mt19937_64* rng = nullptr);

// `{"player_0": ..., "player_1": ...}` for two JSON actions.
nlohmann::ordered_json JointJson(nlohmann::ordered_json player_0,
                                 nlohmann::ordered_json player_1);

// Owns a seeded generator and the options; convenience over the free functions
// above.
class RandomPolicy {
 public:
  explicit RandomPolicy(uint64_t seed, PolicyOptions options = {});

  PlayerAction Act(const Game& game, int player);
  nlohmann::ordered_json ActJson(const Game& game, int player);
  // Both players, player_0 drawn first.
  JointAction ActJoint(const Game& game);

  PolicyOptions& options() { return options_; }
  std::mt19937_64& rng() { return rng_; }

 private:
  std::mt19937_64 rng_;
  PolicyOptions options_;
};

// ---- Malformed actions.

struct MalformedAction {
  nlohmann::ordered_json value;
  // True when `value` is certainly outside the action space (or otherwise fails
  // the agent) for the current phase and state, so with validate_action_space
  // the step must fail `player` (reward -1000, done). False means nothing is
  // promised beyond "the engine does not crash": the value may be valid,
  // ignored or failing.
  bool must_fail = false;
  // What was done to it, for failure messages.
  std::string description;
};

// A random malformed (or borderline) action of `player` for `game.phase()`:
// null, values of the wrong JSON type (numbers, strings, booleans, nested
// lists, objects), unknown, enemy, dead and malformed ids, empty keys, huge
// numbers (1e300, 2^63, -2^63), floats, numeric strings, queues longer than the
// queue size, flat vectors, vectors of the wrong length, bare integers,
// out-of-bounds fields, factory values outside {0, 1, 2} and so on, often mixed
// into an otherwise valid action so that part of it is applied before the
// failure.
MalformedAction RandomMalformedAction(const Game& game, int player,
                                      std::mt19937_64& rng);

// ---- Whole games.

// A 64-bit FNV-1a hash of everything in `state` that determines the game's
// future: the board (not the config), units (with queues), factories, teams,
// env_steps, global_id and the stats, plus the factories' lichen caches when
// `include_lichen_caches` (caches are unordered sets in the reference; the hash
// takes them as sorted).
uint64_t StateHash(const State& state, bool include_lichen_caches = true);

// FNV-1a of `FullObservation(state).dump()`.
uint64_t FullObservationHash(const State& state);

struct RandomGameOptions {
  // Engine steps to play at most; 0 = until the game is done.
  int max_steps = 0;
  // Send the policy's actions through PlayerActionToJson (random encodings) and
  // JointActionFromJson instead of stepping with the typed actions.
  bool json_actions = false;
  // Record FullObservationHash instead of StateHash (much slower: it builds the
  // JSON).
  bool hash_full_observation = false;
  PolicyOptions policy;
};

struct RandomGameRecord {
  // hashes[0] is the initial state, hashes[i] the state after step i.
  std::vector<uint64_t> hashes;
  // results[i - 1] is the result of step i.
  std::vector<StepResult> results;
  State final_state;
};

// Plays a game with the random policy for both players, seeded by `seed` (the
// board comes from RandomBoard(config, seed), the policy from a generator
// derived from `seed`).
RandomGameRecord RunRandomGame(const EnvConfig& config, uint64_t seed,
                               const RandomGameOptions& options = {});
// The same from a given game (any phase), with the policy seeded by
// `policy_seed`.
RandomGameRecord RunRandomGame(Game game, uint64_t policy_seed,
                               const RandomGameOptions& options = {});

// ---- Small portable random helpers (exposed for tests that want the same
// streams).

// Uniform integer in [lo, hi] (lo <= hi).
int64_t UniformInt(std::mt19937_64& rng, int64_t lo, int64_t hi);
// Uniform double in [0, 1).
double UniformDouble(std::mt19937_64& rng);
// True with probability p.
bool Chance(std::mt19937_64& rng, double p);

}  // namespace luxrl::lux::testing

#endif  // LUXRL_COMMON_LUX_TESTING_RANDOM_GAME_H_
