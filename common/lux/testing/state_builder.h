// StateBuilder: hand-built main-phase States for focused engine and RL tests.
//
// Contract:
//  - The constructor makes a State at real turn `turn` (main phase: env_steps
//    = 2 * factories_per_team + 1 + turn) on an empty `size` x `size` board
//    (Board::Empty: no rubble, resources or lichen), with the default EnvConfig
//    but map_size = size, and both teams present (team_id and faction = the
//    player index), no factories and no units.
//  - AddFactory / AddUnit append to the team's list and take their ids from
//    the state's global counter, in call order; they return the id.
//  - Add*/Set* abort on an off-board cell or a bad team; nothing else is
//    validated before Build(), so tests may also edit state() and board()
//    freely (in any order with the Add*/Set* calls). Build() returns
//    Game::FromState(state()); if the state is invalid it prints the status
//    and aborts, which fails the test program loudly.
//
// Example:
//   StateBuilder b(/*size=*/12, /*turn=*/30);
//   const int f = b.AddFactory(0, 2, 2);  // 100 water, 1000 power
//   b.AddUnit(0, UnitType::kLight, 5, 5, /*power=*/50, {MakeDig()});
//   b.SetIce(5, 5);
//   Game game = b.Build();
#ifndef LUXRL_COMMON_LUX_TESTING_STATE_BUILDER_H_
#define LUXRL_COMMON_LUX_TESTING_STATE_BUILDER_H_

#include <cstdint>
#include <vector>

#include "common/lux/action.h"
#include "common/lux/game.h"
#include "common/lux/state.h"

namespace luxrl::lux::testing {

// AddFactory's defaults: enough water to survive its upkeep for 100 turns and
// enough power to build a heavy robot.
inline constexpr int kDefaultFactoryWater = 100;
inline constexpr int kDefaultFactoryPower = 1000;

class StateBuilder {
 public:
  explicit StateBuilder(int size, int turn, int factories_per_team = 1);

  // Adds a factory of `team` centred at (x, y) with the given cargo and power:
  // its 3x3 footprint (which must lie on the board) gets factory_occupancy =
  // its id and rubble 0, and the id joins the team's factory_strains.
  int32_t AddFactory(int team, int x, int y,
                     const Cargo& cargo = {0, 0, kDefaultFactoryWater, 0},
                     int power = kDefaultFactoryPower);

  // Adds a robot of `team` at (x, y) (on the board) with the given power,
  // preset action queue (so its first step pays no queue-update fee) and
  // cargo.
  int32_t AddUnit(int team, UnitType type, int x, int y, int power,
                  std::vector<UnitAction> queue = {}, const Cargo& cargo = {});

  // Board cells; (x, y) must lie on the board.
  void SetRubble(int x, int y, int rubble);
  void SetIce(int x, int y);  // ice = 1
  void SetOre(int x, int y);  // ore = 1
  void SetLichen(int x, int y, int amount, int32_t strain);

  State& state() { return state_; }
  const State& state() const { return state_; }
  Board& board() { return state_.board; }
  // The i-th factory `team` added.
  Factory& factory(int team, int i) { return state_.factories[team][i]; }

  // Game::FromState(state()); aborts with the status if the state is invalid.
  Game Build() const;

 private:
  // The board index of (x, y); aborts when it is off the board.
  int Cell(int x, int y) const;

  State state_;
};

}  // namespace luxrl::lux::testing

#endif  // LUXRL_COMMON_LUX_TESTING_STATE_BUILDER_H_
