// The Lux AI S2 engine: one game, stepped exactly like luxai_s2 2.1.9
// (`LuxAI_S2.step`).
//
// `Game` is a value type (copy it to branch a game; a copy steps identically).
// `Step` is the only way to advance it: it runs the bid step, a placement step
// or a main-phase turn depending on `phase()`, validates the submitted actions
// as the reference engine does (action-space violations fail the agent,
// game-invalid actions are skipped) and never fails on any input. Not
// thread-safe; distinct games may be stepped on distinct threads.
#ifndef LUXRL_COMMON_LUX_GAME_H_
#define LUXRL_COMMON_LUX_GAME_H_

#include <array>
#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "common/lux/action.h"
#include "common/lux/config.h"
#include "common/lux/state.h"

namespace luxrl::lux {

enum class Phase : uint8_t { kBid, kPlacement, kMain };

struct StepResult {
  std::array<int64_t, kNumPlayers> rewards = {};
  std::array<bool, kNumPlayers> failed = {};
  bool done = false;
};

class Game {
 public:
  // A game on `board` before the bid step (env_steps 0), like `reset` once the
  // map is made. The board's size must equal config.map_size.
  static absl::StatusOr<Game> FromBoard(const EnvConfig& config, Board board);
  // A game in any recorded state (see obs_json.h for building one from an
  // observation). Validates the state and rebuilds the derived indexes. The
  // factories' lichen caches are taken as they are in `state` (empty when it
  // comes from an observation, as in `State.from_obs`).
  static absl::StatusOr<Game> FromState(State state);

  Phase phase() const;
  const State& state() const { return state_; }
  const EnvConfig& config() const { return state_.config; }
  // Whether the last step ended the game (turn limit reached or an agent
  // failed).
  bool done() const { return done_; }
  // Whether it is `player`'s turn to place a factory at the current placement
  // step.
  bool IsPlacementTurn(int player) const;

  // Advances one engine step. Reads `actions[p].bid`, `.placement` or `.main`
  // by phase.
  StepResult Step(const JointAction& actions);

  // Each player's lichen: the sum over tiles whose strain is one of its
  // factories' (the main-phase reward unless the player failed).
  std::array<int64_t, kNumPlayers> LichenScores() const;

  // Lookup helpers (O(1)); nullptr when `id` is not a living unit / factory of
  // `player`.
  const Unit* FindUnit(int player, int32_t id) const;
  const Factory* FindFactory(int player, int32_t id) const;
  // The unit standing on a tile, or nullptr.
  const Unit* UnitAt(int x, int y) const;

 private:
  // What a global id names.
  enum class SlotKind : int8_t { kNone, kUnit, kFactory };
  struct Slot {
    SlotKind kind = SlotKind::kNone;
    int8_t team = 0;
    int32_t index = 0;
  };
  struct ActorRef {
    int team;
    int index;
  };
  struct MoveRef {
    int team;
    int index;
    int cost;
  };
  struct FactoryRef {
    int team;
    int index;
    int8_t action;
  };

  explicit Game(State state);

  void StepBid(const JointAction& actions, std::array<bool, 2>& failed);
  void StepPlacement(const JointAction& actions, std::array<bool, 2>& failed);
  void StepMain(const JointAction& actions, std::array<bool, 2>& failed);
  StepResult FinishStep(std::array<bool, 2> failed);

  bool ActionSpaceContains(int team, const MainAction& action) const;
  void ApplyQueueUpdates(int team, const MainAction& action, bool& failed);
  void CollectAndValidate(const std::array<bool, 2>& failed);
  void RunDigs();
  void RunSelfDestructs();
  void RunFactoryBuilds();
  void RunMovesAndCollisions();
  void RunRecharges();
  void ComputeLichenCaches();
  void ComputeWaterInfo(Factory& factory);
  void RunWatering();
  void RunTransfers();
  void RunPickups();
  void DecayLichen();
  void TrackLichenTile(int tile);
  void RefineAndConsume();
  void ChargeRobots();
  void ChargeFactories();

  bool PlaceFactory(int team, int64_t x, int64_t y, bool& raises);
  int32_t AddUnit(int team, UnitType type, Pos pos);
  void DestroyUnit(Unit& unit);
  void DestroyFactory(int team, int index);
  void RepeatAction(Unit& unit);
  int AddResource(Unit& unit, int64_t resource, int64_t amount);
  int SubResource(Unit& unit, int64_t resource, int64_t amount);
  int WaterCost(const Factory& factory) const;
  void RemoveDeadUnits();
  void RebuildIndexes();
  Unit* MutableUnit(int player, int32_t id);
  Factory* MutableFactory(int player, int32_t id);
  int FactoryOwnerAt(int tile) const;

  State state_;
  bool done_ = false;

  // Derived indexes, kept in sync with state_ (rebuilt by RebuildIndexes).
  std::vector<Slot> slots_;           // by global id
  std::vector<int32_t> unit_at_;      // by tile: unit id or -1
  std::vector<int8_t> strain_owner_;  // by strain id: team or -1
  std::vector<uint8_t> dead_;         // by global id: unit destroyed this step
  // Every tile with lichen > 0 or a strain (all others hold lichen 0 and strain
  // -1), so the decay and the lichen scores visit only those tiles.
  std::vector<int32_t> lichen_tiles_;
  std::vector<uint8_t> in_lichen_tiles_;  // by tile
  std::vector<std::array<int32_t, 4>>
      neighbors_;  // by tile: up, right, down, left; -1 off-map
  bool any_dead_ = false;

  // Per-step scratch, reused so that a step allocates nothing in steady state.
  std::vector<MoveRef> moves_;
  std::vector<ActorRef> transfers_, pickups_, digs_, self_destructs_,
      recharges_;
  std::vector<FactoryRef> builds_, waters_;
  std::vector<int32_t> tile_head_, tile_tail_, tile_count_, tile_heavy_in_,
      tile_light_in_;
  std::vector<int32_t> touched_tiles_;
  std::vector<int> transfer_amounts_;
  struct TileEntry {
    ActorRef unit;
    bool entered;
    int32_t next;
  };
  std::vector<TileEntry> tile_entries_;
  std::vector<uint32_t> seen_stamp_;
  uint32_t stamp_ = 0;
  std::vector<int32_t> bfs_queue_;
  std::vector<uint8_t> moved_;  // by unit: team 0's indices, then team 1's
};

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_GAME_H_
