// Focused rule tests on small hand-built states (12x12 boards) for
// lux-s2-rules.md §2.4, §2.5, §3, §4, §7 and §7b. Expected values are worked
// out by hand from the spec in the comments.
//
// Unless a test says otherwise, states are at main-phase turn 30 (night: no
// solar charge), and robots get their actions from a queue preset in the state
// (no queue-update fee).

#include <cstdlib>
#include <nlohmann/json.hpp>
#include <string>
#include <utility>
#include <vector>

#include "common/lux/action.h"
#include "common/lux/action_json.h"
#include "common/lux/config.h"
#include "common/lux/game.h"
#include "common/lux/state.h"
#include "common/lux/testing/state_builder.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::lux {
namespace {

using Json = nlohmann::ordered_json;
using Entries = std::vector<ActionEntry>;
using lux::testing::StateBuilder;
using ::testing::ElementsAre;
using ::testing::IsEmpty;

constexpr int kSize = 12;
constexpr int kNight = 30;  // real_env_steps % 50 >= 30
constexpr int kDay = 0;
constexpr UnitType kLight = UnitType::kLight;
constexpr UnitType kHeavy = UnitType::kHeavy;
constexpr int kUp = 1, kRight = 2, kDown = 3, kLeft = 4;
constexpr int kIce = 0, kOre = 1, kWater = 2, kMetal = 3, kPower = 4;

EnvConfig SmallConfig() {
  EnvConfig c;
  c.map_size = kSize;
  return c;
}

// Runs one main-phase step with the given entries (an empty list is `{}`).
StepResult Step(Game& g, Entries p0 = {}, Entries p1 = {}) {
  JointAction a;
  a[0].main.entries = std::move(p0);
  a[1].main.entries = std::move(p1);
  return g.Step(a);
}

// Runs one step from a JSON joint action ({"player_0": ..., "player_1": ...}).
StepResult StepJson(Game& g, const std::string& json) {
  absl::StatusOr<JointAction> a =
      JointActionFromJson(Json::parse(json), g.phase(), g.config());
  if (!a.ok()) {
    ADD_FAILURE() << a.status();
    std::abort();
  }
  return g.Step(*a);
}

const Unit& U(const Game& g, int player, int id) {
  const Unit* u = g.FindUnit(player, id);
  if (u == nullptr) {
    ADD_FAILURE() << "unit_" << id << " of player " << player
                  << " is not alive";
    std::abort();
  }
  return *u;
}

const Factory& F(const Game& g, int player, int id) {
  const Factory* f = g.FindFactory(player, id);
  if (f == nullptr) {
    ADD_FAILURE() << "factory_" << id << " of player " << player
                  << " is not alive";
    std::abort();
  }
  return *f;
}

bool Alive(const Game& g, int player, int id) {
  return g.FindUnit(player, id) != nullptr;
}

int Rubble(const Game& g, int x, int y) {
  return g.state().board.rubble[g.state().board.Index(x, y)];
}
int Lichen(const Game& g, int x, int y) {
  return g.state().board.lichen[g.state().board.Index(x, y)];
}
int Strain(const Game& g, int x, int y) {
  return g.state().board.lichen_strains[g.state().board.Index(x, y)];
}

// The standard pair of factories that keeps both teams alive: player_0 at (2,2)
// (footprint 1..3 x 1..3), player_1 at (9,9) (footprint 8..10 x 8..10).
std::pair<int, int> AddStandardFactories(StateBuilder& w) {
  const int f0 = w.AddFactory(0, 2, 2);
  const int f1 = w.AddFactory(1, 9, 9);
  return {f0, f1};
}

// ---------------------------------------------------------------------------------------------
// §2.4 step 8 and §7.1-7.5: movement and collisions.

TEST(CollisionTest, HeavyTopTwoQuirkEnteringPowers15_20_10LeaveSurvivorAt15) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  // Three p0 heavies enter (6,6) in move order; heavy move cost is 20 on rubble
  // 0, so their powers on the tile are 35-20=15, 40-20=20, 30-20=10.
  const int a = w.AddUnit(0, kHeavy, 5, 6, 35, {MakeMove(kRight)});
  const int b = w.AddUnit(0, kHeavy, 7, 6, 40, {MakeMove(kLeft)});
  const int c = w.AddUnit(0, kHeavy, 6, 5, 30, {MakeMove(kDown)});
  Game g = w.Build();
  Step(g);
  // Quirky top two: best = b (20); second_p is never raised by the first
  // branch, so c (10) becomes second. Winner loses ceil(10/2)=5 -> 15 (a
  // correct top-two would give 20-8=12).
  EXPECT_FALSE(Alive(g, 0, a));
  EXPECT_FALSE(Alive(g, 0, c));
  const Unit& s = U(g, 0, b);
  EXPECT_EQ(s.pos, (Pos{6, 6}));
  EXPECT_EQ(s.power, 15);
  EXPECT_THAT(s.action_queue, IsEmpty());
  EXPECT_EQ(Rubble(g, 6, 6), 20);  // two dead heavies, +10 each
}

TEST(CollisionTest, EqualPowerHeavyTieDestroysEveryUnitOnTheTile) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int a =
      w.AddUnit(0, kHeavy, 5, 6, 50, {MakeMove(kRight)});  // 30 on the tile
  const int b =
      w.AddUnit(1, kHeavy, 7, 6, 50, {MakeMove(kLeft)});  // 30 on the tile
  const int c = w.AddUnit(1, kLight, 6, 6, 100);          // stationary
  Game g = w.Build();
  Step(g);
  EXPECT_FALSE(Alive(g, 0, a));
  EXPECT_FALSE(Alive(g, 1, b));
  EXPECT_FALSE(Alive(g, 1, c));
  EXPECT_EQ(g.UnitAt(6, 6), nullptr);
  EXPECT_EQ(Rubble(g, 6, 6), 21);  // 10 + 10 + 1
}

TEST(CollisionTest,
     OneEnteringHeavyBeatsStrongerStationaryHeavyAndPaysNothing) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int mover = w.AddUnit(0, kHeavy, 5, 6, 100, {MakeMove(kRight)});
  const int standing = w.AddUnit(1, kHeavy, 6, 6, 3000);
  Game g = w.Build();
  Step(g);
  EXPECT_FALSE(Alive(g, 1, standing));
  EXPECT_EQ(U(g, 0, mover).pos, (Pos{6, 6}));
  EXPECT_EQ(U(g, 0, mover).power, 80);  // 100 - move 20, no collision loss
  EXPECT_EQ(Rubble(g, 6, 6), 10);
}

TEST(CollisionTest, TwoEnteringHeaviesLoseToStrongerStationaryHeavy) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int a = w.AddUnit(0, kHeavy, 5, 6, 50, {MakeMove(kRight)});  // 30
  const int b = w.AddUnit(0, kHeavy, 7, 6, 60, {MakeMove(kLeft)});   // 40
  const int s = w.AddUnit(1, kHeavy, 6, 6, 100);
  Game g = w.Build();
  Step(g);
  // Tile order: movers a(30), b(40), then stationary s(100): best = s, second =
  // b (40), so s loses ceil(40/2) = 20.
  EXPECT_FALSE(Alive(g, 0, a));
  EXPECT_FALSE(Alive(g, 0, b));
  EXPECT_EQ(U(g, 1, s).power, 80);
  EXPECT_EQ(Rubble(g, 6, 6), 20);
}

TEST(CollisionTest, StationaryHeavyBeatsEnteringLights) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int h = w.AddUnit(1, kHeavy, 6, 6, 5);
  const int a = w.AddUnit(0, kLight, 5, 6, 100, {MakeMove(kRight)});
  const int b = w.AddUnit(0, kLight, 7, 6, 100, {MakeMove(kLeft)});
  Game g = w.Build();
  Step(g);
  EXPECT_FALSE(Alive(g, 0, a));
  EXPECT_FALSE(Alive(g, 0, b));
  EXPECT_EQ(U(g, 1, h).power, 5);  // no loss
  EXPECT_EQ(Rubble(g, 6, 6), 2);
}

TEST(CollisionTest,
     HeavyBuiltUnderStandingHeavyBothDieAndEnteringLightSurvives) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 2, 2, {0, 0, /*water=*/100, /*metal=*/100},
                              /*power=*/1000);
  w.AddFactory(1, 9, 9);
  const int standing = w.AddUnit(0, kHeavy, 2, 2, 1000);
  const int light = w.AddUnit(0, kLight, 2, 3, 50, {MakeMove(kUp)});
  const int new_id = w.state().global_id;
  Game g = w.Build();
  Step(g, {MakeFactoryEntry(f0, FactoryAction::kBuildHeavy)});
  // Two stationary heavies and no entering heavy: both die; the single entering
  // light wins.
  EXPECT_FALSE(Alive(g, 0, standing));
  EXPECT_FALSE(Alive(g, 0, new_id));
  EXPECT_EQ(g.state().global_id, new_id + 1);
  EXPECT_EQ(U(g, 0, light).pos, (Pos{2, 2}));
  EXPECT_EQ(U(g, 0, light).power, 49);
  EXPECT_EQ(g.state().units[0].size(), 1u);
  EXPECT_EQ(F(g, 0, f0).cargo.metal, 0);
  EXPECT_EQ(F(g, 0, f0).power, 1000 - 500 + 50);
  EXPECT_EQ(Rubble(g, 2, 2),
            0);  // death rubble on a live factory is wiped (step 18)
}

TEST(CollisionTest, LightTopTwoQuirkEnteringPowers15_20_10LeaveSurvivorAt15) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  // Light move cost on rubble 0 is 1.
  const int a = w.AddUnit(0, kLight, 5, 6, 16, {MakeMove(kRight)});
  const int b = w.AddUnit(0, kLight, 7, 6, 21, {MakeMove(kLeft)});
  const int c = w.AddUnit(1, kLight, 6, 5, 11, {MakeMove(kDown)});
  Game g = w.Build();
  Step(g);
  EXPECT_FALSE(Alive(g, 0, a));
  EXPECT_FALSE(Alive(g, 1, c));
  EXPECT_EQ(U(g, 0, b).power, 15);  // 20 - ceil(10/2)
  EXPECT_EQ(Rubble(g, 6, 6), 2);
}

TEST(CollisionTest, EqualPowerLightTieLeavesNoSurvivor) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int a =
      w.AddUnit(0, kLight, 5, 6, 11, {MakeMove(kRight)});  // 10 on the tile
  const int b =
      w.AddUnit(1, kLight, 7, 6, 11, {MakeMove(kLeft)});  // 10 on the tile
  Game g = w.Build();
  Step(g);
  EXPECT_FALSE(Alive(g, 0, a));
  EXPECT_FALSE(Alive(g, 1, b));
  EXPECT_EQ(Rubble(g, 6, 6), 2);
}

TEST(CollisionTest, TwoEnteringLightsLoseToStrongerStationaryLight) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int a = w.AddUnit(0, kLight, 5, 6, 11, {MakeMove(kRight)});  // 10
  const int b = w.AddUnit(1, kLight, 7, 6, 11, {MakeMove(kLeft)});   // 10
  const int s = w.AddUnit(1, kLight, 6, 6, 150);
  Game g = w.Build();
  Step(g);
  // Tile order a(10), b(10), s(150): a -> best; b -> second (10 >= -1); s ->
  // best, second = a. No tie (150 != 10): s survives and loses ceil(10/2) = 5.
  EXPECT_FALSE(Alive(g, 0, a));
  EXPECT_FALSE(Alive(g, 1, b));
  EXPECT_EQ(U(g, 1, s).power, 145);
  EXPECT_EQ(Rubble(g, 6, 6), 2);
}

TEST(CollisionTest, OneEnteringLightBeatsStrongerStationaryLight) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int mover = w.AddUnit(0, kLight, 5, 6, 10, {MakeMove(kRight)});
  const int s = w.AddUnit(1, kLight, 6, 6, 150);
  Game g = w.Build();
  Step(g);
  EXPECT_FALSE(Alive(g, 1, s));
  EXPECT_EQ(U(g, 0, mover).power, 9);
  EXPECT_EQ(U(g, 0, mover).pos, (Pos{6, 6}));
}

TEST(CollisionTest, SwappingPlacesNeverCollides) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int a = w.AddUnit(0, kLight, 5, 6, 10, {MakeMove(kRight)});
  const int b = w.AddUnit(1, kHeavy, 6, 6, 100, {MakeMove(kLeft)});
  Game g = w.Build();
  Step(g);
  EXPECT_EQ(U(g, 0, a).pos, (Pos{6, 6}));
  EXPECT_EQ(U(g, 0, a).power, 9);
  EXPECT_EQ(U(g, 1, b).pos, (Pos{5, 6}));
  EXPECT_EQ(U(g, 1, b).power, 80);
}

TEST(CollisionTest, MovingIntoAVacatedTileNeverCollides) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int a = w.AddUnit(0, kHeavy, 5, 6, 100, {MakeMove(kRight)});
  const int b = w.AddUnit(1, kLight, 6, 6, 10, {MakeMove(kRight)});
  Game g = w.Build();
  Step(g);
  EXPECT_EQ(U(g, 0, a).pos, (Pos{6, 6}));
  EXPECT_EQ(U(g, 1, b).pos, (Pos{7, 6}));
  EXPECT_EQ(U(g, 1, b).power, 9);
  EXPECT_EQ(Rubble(g, 6, 6), 0);
}

TEST(CollisionTest, MoveCenterIsNotEntering) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  // A light doing move-center on (6,6) is stationary; the single entering light
  // wins.
  const int s = w.AddUnit(0, kLight, 6, 6, 100, {MakeMove(0)});
  const int mover = w.AddUnit(1, kLight, 5, 6, 10, {MakeMove(kRight)});
  Game g = w.Build();
  Step(g);
  EXPECT_FALSE(Alive(g, 0, s));
  EXPECT_EQ(U(g, 1, mover).power, 9);
}

// §7.5: a unit built this turn stands at the factory centre as a stationary
// unit.
struct BuildOutcome {
  bool old_alive = false;
  bool mover_alive = false;
  bool new_alive = false;
};

// Factory of p0 at (2,2) builds `built`; optionally a unit of type `standing`
// stands on the centre, and optionally a unit of type `mover` enters it from
// (2,3).
BuildOutcome BuildAtCentre(UnitType built, const UnitType* standing,
                           const UnitType* mover) {
  StateBuilder w(kSize, kNight);
  const int f0 =
      w.AddFactory(0, 2, 2, {0, 0, 100, /*metal=*/1000}, /*power=*/5000);
  w.AddFactory(1, 9, 9);
  const int old_id = standing ? w.AddUnit(0, *standing, 2, 2, 1000) : -1;
  const int mover_id =
      mover ? w.AddUnit(0, *mover, 2, 3, 1000, {MakeMove(kUp)}) : -1;
  const int new_id = w.state().global_id;
  Game g = w.Build();
  Step(g, {MakeFactoryEntry(f0, built == kLight ? FactoryAction::kBuildLight
                                                : FactoryAction::kBuildHeavy)});
  BuildOutcome o;
  o.old_alive = standing && Alive(g, 0, old_id);
  o.mover_alive = mover && Alive(g, 0, mover_id);
  o.new_alive = Alive(g, 0, new_id);
  return o;
}

TEST(CollisionTest, UnitBuiltAtCentreIsStationary) {
  // A heavy mover kills the new unit whatever its class.
  BuildOutcome o = BuildAtCentre(kHeavy, nullptr, &kHeavy);
  EXPECT_TRUE(o.mover_alive);
  EXPECT_FALSE(o.new_alive);
  o = BuildAtCentre(kLight, nullptr, &kHeavy);
  EXPECT_TRUE(o.mover_alive);
  EXPECT_FALSE(o.new_alive);
  // A light mover kills a new light but dies to a new heavy.
  o = BuildAtCentre(kLight, nullptr, &kLight);
  EXPECT_TRUE(o.mover_alive);
  EXPECT_FALSE(o.new_alive);
  o = BuildAtCentre(kHeavy, nullptr, &kLight);
  EXPECT_FALSE(o.mover_alive);
  EXPECT_TRUE(o.new_alive);
  // Standing unit of the same class: both die. Different class: the heavy
  // survives.
  o = BuildAtCentre(kLight, &kLight, nullptr);
  EXPECT_FALSE(o.old_alive);
  EXPECT_FALSE(o.new_alive);
  o = BuildAtCentre(kHeavy, &kHeavy, nullptr);
  EXPECT_FALSE(o.old_alive);
  EXPECT_FALSE(o.new_alive);
  o = BuildAtCentre(kHeavy, &kLight, nullptr);
  EXPECT_FALSE(o.old_alive);
  EXPECT_TRUE(o.new_alive);
  o = BuildAtCentre(kLight, &kHeavy, nullptr);
  EXPECT_TRUE(o.old_alive);
  EXPECT_FALSE(o.new_alive);
}

TEST(CollisionTest, OneMoverBeatsAnyNumberOfStationaryUnitsOfItsClass) {
  // Light built under a standing light, a light enters: the mover survives
  // (§7.3).
  BuildOutcome o = BuildAtCentre(kLight, &kLight, &kLight);
  EXPECT_TRUE(o.mover_alive);
  EXPECT_FALSE(o.old_alive);
  EXPECT_FALSE(o.new_alive);
  // Heavy built under a standing heavy, a heavy enters: the mover survives.
  o = BuildAtCentre(kHeavy, &kHeavy, &kHeavy);
  EXPECT_TRUE(o.mover_alive);
  EXPECT_FALSE(o.old_alive);
  EXPECT_FALSE(o.new_alive);
  // Light built under a standing heavy, a light enters: the lone stationary
  // heavy wins.
  o = BuildAtCentre(kLight, &kHeavy, &kLight);
  EXPECT_TRUE(o.old_alive);
  EXPECT_FALSE(o.mover_alive);
  EXPECT_FALSE(o.new_alive);
}

// ---------------------------------------------------------------------------------------------
// §2.4 steps 12-13 and §7.6-7.8: transfers and pickups.

TEST(TransferPickupTest, RobotKilledInMovementStillTransfersAndPicksUp) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 2, 2, {0, 0, /*water=*/100, 0});
  w.AddFactory(1, 9, 9);
  // Pickup: a light on the factory tile (3,2) is run over by an own heavy.
  const int picker = w.AddUnit(0, kLight, 3, 2, 50, {MakePickup(kWater, 50)});
  const int h1 = w.AddUnit(0, kHeavy, 4, 2, 100, {MakeMove(kLeft)});
  // Transfer: a light at (6,6) gives 10 ice to the p1 light at (7,6), and is
  // run over.
  const int giver = w.AddUnit(0, kLight, 6, 6, 50,
                              {MakeTransfer(kRight, kIce, 10)}, {10, 0, 0, 0});
  const int receiver = w.AddUnit(1, kLight, 7, 6, 50);
  const int h2 = w.AddUnit(0, kHeavy, 6, 7, 100, {MakeMove(kUp)});
  Game g = w.Build();
  Step(g);
  EXPECT_FALSE(Alive(g, 0, picker));
  EXPECT_FALSE(Alive(g, 0, giver));
  EXPECT_EQ(U(g, 0, h1).pos, (Pos{3, 2}));
  EXPECT_EQ(U(g, 0, h2).pos, (Pos{6, 6}));
  // The dead picker still drained 50 water: 100 - 50 - 1 (upkeep) = 49.
  EXPECT_EQ(F(g, 0, f0).cargo.water, 49);
  // The dead giver still delivered.
  EXPECT_EQ(U(g, 1, receiver).cargo.ice, 10);
  EXPECT_EQ(Rubble(g, 6, 6), 1);
  EXPECT_EQ(Rubble(g, 3, 2), 0);  // factory tile
}

TEST(TransferPickupTest, PickupWastesWhatTheRobotCannotHold) {
  StateBuilder w(kSize, kNight);
  const int f0 =
      w.AddFactory(0, 2, 2, {0, 0, /*water=*/200, /*metal=*/0}, /*power=*/1000);
  w.AddFactory(1, 9, 9);
  const int a = w.AddUnit(0, kLight, 1, 1, 100, {MakePickup(kWater, 150)});
  const int b = w.AddUnit(0, kLight, 3, 3, 100, {MakePickup(kPower, 1000)});
  Game g = w.Build();
  Step(g);
  EXPECT_EQ(U(g, 0, a).cargo.water, 100);  // cargo space 100
  EXPECT_EQ(F(g, 0, f0).cargo.water,
            200 - 150 - 1);                        // loses all 150, then upkeep
  EXPECT_EQ(U(g, 0, b).power, 150);                // battery 150
  EXPECT_EQ(F(g, 0, f0).power, 1000 - 1000 + 50);  // loses all 1000, then +50
}

TEST(TransferPickupTest, PickupsRunSequentiallyInUnitOrder) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 2, 2, {0, 0, /*water=*/100, /*metal=*/30});
  w.AddFactory(1, 9, 9);
  const int a = w.AddUnit(0, kLight, 1, 1, 100, {MakePickup(kMetal, 20)});
  const int b = w.AddUnit(0, kLight, 3, 3, 100, {MakePickup(kMetal, 20)});
  Game g = w.Build();
  Step(g);
  EXPECT_EQ(U(g, 0, a).cargo.metal, 20);
  EXPECT_EQ(U(g, 0, b).cargo.metal, 10);  // min(10 left, 20)
  EXPECT_EQ(F(g, 0, f0).cargo.metal, 0);
}

TEST(TransferPickupTest, TransferOverflowEmptyTileAndEnemyFactoryAreLost) {
  StateBuilder w(kSize, kNight);
  const auto [f0, f1] = AddStandardFactories(w);
  // 50 ice into a light holding 80: 20 fit, 30 are lost.
  const int a = w.AddUnit(0, kLight, 6, 6, 50, {MakeTransfer(kRight, kIce, 50)},
                          {50, 0, 0, 0});
  const int b = w.AddUnit(0, kLight, 7, 6, 50, {}, {80, 0, 0, 0});
  // Into an empty tile: lost. The amount is capped by what the sender has (10
  // of 50).
  const int c = w.AddUnit(0, kLight, 6, 4, 50, {MakeTransfer(kRight, kIce, 50)},
                          {10, 0, 0, 0});
  // Onto the enemy factory tile (8,9) with no unit on it: lost.
  const int d = w.AddUnit(0, kLight, 7, 9, 50,
                          {MakeTransfer(kRight, kMetal, 20)}, {0, 0, 0, 20});
  // Power into a light at 145/150: 5 fit.
  const int e =
      w.AddUnit(0, kHeavy, 4, 8, 500, {MakeTransfer(kDown, kPower, 10)});
  const int r = w.AddUnit(0, kLight, 4, 9, 145);
  Game g = w.Build();
  Step(g);
  EXPECT_EQ(U(g, 0, a).cargo.ice, 0);
  EXPECT_EQ(U(g, 0, b).cargo.ice, 100);
  EXPECT_EQ(U(g, 0, c).cargo.ice, 0);
  EXPECT_EQ(U(g, 0, d).cargo.metal, 0);
  EXPECT_EQ(F(g, 1, f1).cargo.metal, 0);
  EXPECT_EQ(U(g, 0, e).power, 490);
  EXPECT_EQ(U(g, 0, r).power, 150);
  EXPECT_EQ(F(g, 0, f0).cargo.metal, 0);
  EXPECT_THAT(U(g, 0, a).action_queue, IsEmpty());
}

TEST(TransferPickupTest,
     TransferToEnemyRobotOwnFactoryPriorityAndDirectionZero) {
  StateBuilder w(kSize, kNight);
  const auto [f0, f1] = AddStandardFactories(w);
  // To an enemy robot on open ground.
  const int a = w.AddUnit(0, kLight, 5, 5, 50, {MakeTransfer(kRight, kIce, 10)},
                          {10, 0, 0, 0});
  const int b = w.AddUnit(1, kLight, 6, 5, 50);
  // Onto an own factory tile with an own unit on it: the factory takes it all.
  const int c = w.AddUnit(0, kLight, 4, 2, 50,
                          {MakeTransfer(kLeft, kWater, 30)}, {0, 0, 30, 0});
  const int d = w.AddUnit(0, kLight, 3, 2, 50);
  // Onto an enemy robot standing on its own factory: the robot gets it, not the
  // factory.
  const int e = w.AddUnit(0, kLight, 7, 9, 50,
                          {MakeTransfer(kRight, kMetal, 10)}, {0, 0, 0, 10});
  const int r = w.AddUnit(1, kLight, 8, 9, 50);
  // Direction 0 on an own factory tile deposits.
  const int h = w.AddUnit(0, kLight, 1, 1, 50, {MakeTransfer(0, kMetal, 7)},
                          {0, 0, 0, 7});
  // Direction 0 elsewhere gives the cargo back to itself, and still counts as
  // executed.
  const int i = w.AddUnit(0, kLight, 5, 9, 50,
                          {MakeTransfer(0, kIce, 10, 0, 2)}, {10, 0, 0, 0});
  Game g = w.Build();
  Step(g);
  EXPECT_EQ(U(g, 0, a).cargo.ice, 0);
  EXPECT_EQ(U(g, 1, b).cargo.ice, 10);
  EXPECT_EQ(U(g, 0, c).cargo.water, 0);
  EXPECT_EQ(U(g, 0, d).cargo.water, 0);
  EXPECT_EQ(F(g, 0, f0).cargo.water, 100 + 30 - 1);
  EXPECT_EQ(U(g, 0, e).cargo.metal, 0);
  EXPECT_EQ(U(g, 1, r).cargo.metal, 10);
  EXPECT_EQ(F(g, 1, f1).cargo.metal, 0);
  EXPECT_EQ(U(g, 0, h).cargo.metal, 0);
  EXPECT_EQ(F(g, 0, f0).cargo.metal, 7);
  EXPECT_EQ(U(g, 0, i).cargo.ice, 10);
  EXPECT_THAT(U(g, 0, i).action_queue,
              ElementsAre(MakeTransfer(0, kIce, 10, 0, 1)));
}

TEST(TransferPickupTest, TransfersAreSimultaneous) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int a = w.AddUnit(0, kLight, 5, 5, 50, {MakeTransfer(kRight, kIce, 10)},
                          {10, 0, 0, 0});
  const int b = w.AddUnit(0, kLight, 6, 5, 50, {MakeTransfer(kLeft, kIce, 10)});
  Game g = w.Build();
  Step(g);
  // Pass 1: a gives up 10, b gives up 0. Pass 2: b receives 10, a receives 0.
  EXPECT_EQ(U(g, 0, a).cargo.ice, 0);
  EXPECT_EQ(U(g, 0, b).cargo.ice, 10);
}

TEST(TransferPickupTest, IceDeliveredThisTurnIsRefinedAndCanSaveAFactory) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 2, 2, {0, 0, /*water=*/0, 0});
  w.AddFactory(1, 9, 9);
  w.AddUnit(0, kLight, 2, 2, 50, {MakeTransfer(0, kIce, 4)}, {4, 0, 0, 0});
  Game g = w.Build();
  const StepResult r = Step(g);
  // 4 ice -> 1 water, then upkeep -1: water 0, not < 0, so it survives.
  EXPECT_EQ(F(g, 0, f0).cargo.water, 0);
  EXPECT_EQ(F(g, 0, f0).cargo.ice, 0);
  EXPECT_FALSE(r.failed[0]);
  EXPECT_FALSE(r.done);
}

// ---------------------------------------------------------------------------------------------
// §7.9-7.13 and §3.1: costs, queues and their timing.

TEST(MoveTest, MoveCostUsesStartOfTurnRubble) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  w.SetRubble(6, 6, 19);
  // The light self-destructs first (+1 rubble -> 20), then the heavy moves in;
  // its cost is 20 + 19 from the start-of-turn rubble, not 20 + 20.
  const int s = w.AddUnit(0, kLight, 6, 6, 50, {MakeSelfDestruct()});
  const int m = w.AddUnit(0, kHeavy, 5, 6, 100, {MakeMove(kRight)});
  Game g = w.Build();
  Step(g);
  EXPECT_FALSE(Alive(g, 0, s));
  EXPECT_EQ(U(g, 0, m).pos, (Pos{6, 6}));
  EXPECT_EQ(U(g, 0, m).power, 61);
  EXPECT_EQ(Rubble(g, 6, 6), 20);
}

TEST(MoveTest, MoveCostFormulaAndTooLittlePower) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  w.SetRubble(6, 5, 40);
  w.SetRubble(6, 7, 40);
  w.SetRubble(6, 9, 40);
  w.SetRubble(6, 3, 39);
  // Light: floor(1 + 0.05 * 40) = 3; heavy: floor(20 + 40) = 60; light on 39:
  // floor(2.95) = 2.
  const int a = w.AddUnit(0, kLight, 5, 5, 10, {MakeMove(kRight)});
  const int b = w.AddUnit(0, kHeavy, 5, 7, 100, {MakeMove(kRight)});
  const int c =
      w.AddUnit(0, kLight, 5, 9, 2, {MakeMove(kRight)});  // 2 < 3: invalid
  const int d = w.AddUnit(0, kLight, 5, 3, 10, {MakeMove(kRight)});
  Game g = w.Build();
  Step(g);
  EXPECT_EQ(U(g, 0, a).power, 7);
  EXPECT_EQ(U(g, 0, b).power, 40);
  EXPECT_EQ(U(g, 0, c).power, 2);
  EXPECT_EQ(U(g, 0, c).pos, (Pos{5, 9}));
  EXPECT_THAT(U(g, 0, c).action_queue, ElementsAre(MakeMove(kRight)));
  EXPECT_EQ(U(g, 0, d).power, 8);
}

TEST(MoveTest, PowerIsCheckedAfterTheQueueFee) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int h = w.AddUnit(0, kHeavy, 5, 6, 29);
  const int l = w.AddUnit(0, kLight, 5, 8, 1);
  Game g = w.Build();
  Step(g, {MakeQueueEntry(h, {MakeMove(kRight)}),
           MakeQueueEntry(l, {MakeMove(kRight)})});
  // Heavy: 29 - 10 fee = 19 < 20; light: 1 - 1 fee = 0 < 1. Both stay, queues
  // kept.
  EXPECT_EQ(U(g, 0, h).power, 19);
  EXPECT_EQ(U(g, 0, h).pos, (Pos{5, 6}));
  EXPECT_THAT(U(g, 0, h).action_queue, ElementsAre(MakeMove(kRight)));
  EXPECT_EQ(U(g, 0, l).power, 0);
  EXPECT_EQ(U(g, 0, l).pos, (Pos{5, 8}));
  EXPECT_THAT(U(g, 0, l).action_queue, ElementsAre(MakeMove(kRight)));
}

TEST(MoveTest, OwnFactoryTileIsEnterableEnemyFactoryTileAndOffMapAreNot) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int own = w.AddUnit(0, kLight, 4, 2, 10, {MakeMove(kLeft)});
  const int enemy = w.AddUnit(0, kLight, 7, 9, 10, {MakeMove(kRight, 0, 2)});
  const int edge = w.AddUnit(0, kLight, 0, 5, 10, {MakeMove(kLeft, 0, 3)});
  Game g = w.Build();
  Step(g);
  Step(g);
  EXPECT_EQ(U(g, 0, own).pos, (Pos{3, 2}));
  EXPECT_EQ(U(g, 0, own).power, 9);
  // §7.11: invalid actions stay at the front with n unchanged, forever.
  EXPECT_EQ(U(g, 0, enemy).pos, (Pos{7, 9}));
  EXPECT_EQ(U(g, 0, enemy).power, 10);
  EXPECT_THAT(U(g, 0, enemy).action_queue, ElementsAre(MakeMove(kRight, 0, 2)));
  EXPECT_EQ(U(g, 0, edge).pos, (Pos{0, 5}));
  EXPECT_EQ(U(g, 0, edge).power, 10);
  EXPECT_THAT(U(g, 0, edge).action_queue, ElementsAre(MakeMove(kLeft, 0, 3)));
}

TEST(QueueTest, UpdateRefusedAtLowPowerKeepsRunningTheOldQueue) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  // Heavy at 9 < 10: the new queue is refused at no cost; the old transfer
  // still runs.
  const int h = w.AddUnit(0, kHeavy, 5, 6, 9, {MakeTransfer(kRight, kIce, 5)},
                          {5, 0, 0, 0});
  const int r = w.AddUnit(0, kLight, 6, 6, 50);
  // Light at 0 < 1: refused; its old (invalid) move stays.
  const int l = w.AddUnit(0, kLight, 5, 8, 0, {MakeMove(kRight)});
  Game g = w.Build();
  Step(g, {MakeQueueEntry(h, {MakeDig()}), MakeQueueEntry(l, {MakeDig()})});
  EXPECT_EQ(U(g, 0, h).power, 9);
  EXPECT_THAT(U(g, 0, h).action_queue, IsEmpty());
  EXPECT_EQ(U(g, 0, r).cargo.ice, 5);
  EXPECT_EQ(U(g, 0, l).power, 0);
  EXPECT_THAT(U(g, 0, l).action_queue, ElementsAre(MakeMove(kRight)));
}

TEST(QueueTest, LowPowerRefusalComesBeforeTheFormatCheck) {
  // "[0, "2", 0, 0, -0.5, "3"]" is outside the action space (the agent fails)
  // and raises when formatted, which abandons the rest of the object. A unit
  // below the fee is skipped before formatting, so the next entry is still
  // applied (§2.4 step 2, §7.10, §7b.5).
  const std::string json =
      R"({"player_0": {"unit_2": [[0, "2", 0, 0, -0.5, "3"]], "unit_3": [[0, 1, 0, 0, 0, 1]]},
          "player_1": {}})";
  for (const int heavy_power : {5, 100}) {
    SCOPED_TRACE(heavy_power);
    StateBuilder w(kSize, kNight);
    AddStandardFactories(w);
    const int a = w.AddUnit(0, kHeavy, 5, 6, heavy_power);
    const int b = w.AddUnit(0, kLight, 5, 8, 100);
    ASSERT_EQ(a, 2);
    ASSERT_EQ(b, 3);
    Game g = w.Build();
    const StepResult r = StepJson(g, json);
    EXPECT_TRUE(r.failed[0]);
    EXPECT_FALSE(r.failed[1]);
    EXPECT_EQ(r.rewards[0], -1000);
    EXPECT_TRUE(r.done);
    EXPECT_EQ(U(g, 0, a).power, heavy_power);
    EXPECT_THAT(U(g, 0, a).action_queue, IsEmpty());
    if (heavy_power == 5) {
      // Applied (fee paid) but not run: the failing agent's robots do not act.
      EXPECT_EQ(U(g, 0, b).power, 99);
      EXPECT_THAT(U(g, 0, b).action_queue, ElementsAre(MakeMove(kUp)));
    } else {
      EXPECT_EQ(U(g, 0, b).power, 100);
      EXPECT_THAT(U(g, 0, b).action_queue, IsEmpty());
    }
    EXPECT_EQ(U(g, 0, b).pos, (Pos{5, 8}));
  }
}

TEST(QueueTest, RepeatAndNSemantics) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int u = w.AddUnit(0, kLight, 5, 5, 100,
                          {MakeMove(kRight, /*repeat=*/1, /*n=*/2), MakeDig()});
  Game g = w.Build();
  Step(g);  // move, n 2 -> 1
  EXPECT_EQ(U(g, 0, u).pos, (Pos{6, 5}));
  EXPECT_THAT(U(g, 0, u).action_queue,
              ElementsAre(MakeMove(kRight, 1, 1), MakeDig()));
  Step(g);  // move, n 1 -> 0: popped and re-appended with n = repeat = 1
  EXPECT_EQ(U(g, 0, u).pos, (Pos{7, 5}));
  EXPECT_THAT(U(g, 0, u).action_queue,
              ElementsAre(MakeDig(), MakeMove(kRight, 1, 1)));
  Step(g);  // dig on an empty tile (power spent), popped for good (repeat 0)
  EXPECT_EQ(U(g, 0, u).power, 100 - 2 - 5);
  EXPECT_THAT(U(g, 0, u).action_queue, ElementsAre(MakeMove(kRight, 1, 1)));
  Step(g);
  EXPECT_EQ(U(g, 0, u).pos, (Pos{8, 5}));
  EXPECT_EQ(U(g, 0, u).power, 100 - 2 - 5 - 1);
  EXPECT_THAT(U(g, 0, u).action_queue, ElementsAre(MakeMove(kRight, 1, 1)));
}

TEST(QueueTest, SubmittedQueueRunsTheSameTurnAndCostsTheFee) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int l = w.AddUnit(0, kLight, 5, 5, 10, {MakeDig()});
  const int h = w.AddUnit(0, kHeavy, 5, 8, 100, {MakeDig()});
  Game g = w.Build();
  Step(g, {MakeQueueEntry(l, {MakeMove(kRight)}), MakeQueueEntry(h, {})});
  EXPECT_EQ(U(g, 0, l).pos, (Pos{6, 5}));
  EXPECT_EQ(U(g, 0, l).power, 10 - 1 - 1);
  // An empty list is a valid update: it clears the queue and costs the fee.
  EXPECT_EQ(U(g, 0, h).power, 90);
  EXPECT_THAT(U(g, 0, h).action_queue, IsEmpty());
}

TEST(QueueTest, RechargeTiming) {
  StateBuilder w(kSize, kDay);
  AddStandardFactories(w);
  // Already at X: completes at once, using up the turn's action (no move this
  // turn).
  const int a =
      w.AddUnit(0, kLight, 5, 5, 10, {MakeRecharge(10), MakeMove(kRight)});
  // Reaches X only through this turn's solar charge: completes next turn.
  const int b = w.AddUnit(0, kLight, 5, 7, 9, {MakeRecharge(10)});
  // Submitted with power 10: the fee makes it 9 < 10 at the check.
  const int c = w.AddUnit(0, kLight, 5, 9, 10);
  Game g = w.Build();
  Step(g, {MakeQueueEntry(c, {MakeRecharge(10)})});
  EXPECT_EQ(U(g, 0, a).pos, (Pos{5, 5}));
  EXPECT_EQ(U(g, 0, a).power, 11);
  EXPECT_THAT(U(g, 0, a).action_queue, ElementsAre(MakeMove(kRight)));
  EXPECT_EQ(U(g, 0, b).power, 10);
  EXPECT_THAT(U(g, 0, b).action_queue, ElementsAre(MakeRecharge(10)));
  EXPECT_EQ(U(g, 0, c).power, 10);
  EXPECT_THAT(U(g, 0, c).action_queue, ElementsAre(MakeRecharge(10)));
  Step(g);
  EXPECT_EQ(U(g, 0, a).pos, (Pos{6, 5}));
  EXPECT_EQ(U(g, 0, a).power, 11);  // 11 - 1 + 1
  EXPECT_EQ(U(g, 0, b).power, 11);
  EXPECT_THAT(U(g, 0, b).action_queue, IsEmpty());
  EXPECT_THAT(U(g, 0, c).action_queue, IsEmpty());
}

TEST(FactoryActionTest, FactoryQueueIsPoppedEvenWhenInvalid) {
  StateBuilder w(kSize, kNight);
  const auto [f0, f1] = AddStandardFactories(w);
  w.state().factories[0][0].cargo.metal = 5;
  w.state().factories[0][0].cargo.ore = 50;
  Game g = w.Build();
  Step(g, {MakeFactoryEntry(
              f0, FactoryAction::kBuildLight)});  // metal 5 < 10: invalid
  EXPECT_THAT(g.state().units[0], IsEmpty());
  EXPECT_THAT(F(g, 0, f0).action_queue, IsEmpty());
  EXPECT_EQ(F(g, 0, f0).cargo.metal, 15);  // 50 ore -> 10 metal
  EXPECT_EQ(F(g, 0, f0).cargo.ore, 0);
  Step(g);  // the build is not retried although the factory could now afford it
  EXPECT_THAT(g.state().units[0], IsEmpty());
  EXPECT_EQ(F(g, 0, f0).cargo.metal, 15);
}

TEST(FactoryActionTest, BuildChecksMetalAndPowerAndPaysBoth) {
  StateBuilder w(kSize, kDay);
  const int f0 = w.AddFactory(0, 2, 2, {0, 0, 100, /*metal=*/10}, /*power=*/50);
  const int f1 =
      w.AddFactory(1, 9, 9, {0, 0, 100, /*metal=*/1000}, /*power=*/49);
  const int new_id = w.state().global_id;
  Game g = w.Build();
  Step(g, {MakeFactoryEntry(f0, FactoryAction::kBuildLight)},
       {MakeFactoryEntry(f1, FactoryAction::kBuildLight)});
  const Unit& u = U(g, 0, new_id);
  EXPECT_EQ(u.pos, (Pos{2, 2}));
  EXPECT_EQ(u.type, kLight);
  EXPECT_EQ(u.power, 51);  // INIT_POWER 50 + this turn's day charge (§7.28)
  EXPECT_THAT(u.action_queue, IsEmpty());
  EXPECT_EQ(F(g, 0, f0).cargo.metal, 0);
  EXPECT_EQ(F(g, 0, f0).power, 0 + 50);
  EXPECT_THAT(g.state().units[1], IsEmpty());  // power 49 < 50
  EXPECT_EQ(F(g, 1, f1).cargo.metal, 1000);
  EXPECT_EQ(F(g, 1, f1).power, 99);
}

// ---------------------------------------------------------------------------------------------
// §2.5 and §7.14-7.16, §7.30: lichen growth, watering and plant power. The p0
// factory sits at (5,5): its 12 seeds are (3,4..6), (7,4..6), (4..6,3) and
// (4..6,7).

// Sum of lichen over the 12 seeds of a factory centred at (5,5).
int SeedLichenSum(const Game& g) {
  int sum = 0;
  for (int d = -1; d <= 1; ++d) {
    sum += Lichen(g, 3, 5 + d) + Lichen(g, 7, 5 + d) + Lichen(g, 5 + d, 3) +
           Lichen(g, 5 + d, 7);
  }
  return sum;
}

TEST(LichenTest, WaterCostIsCeilOfGrowSetOverTenAndNewTilesEndAtOne) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 5, 5, {0, 0, /*water=*/10, 0});
  w.AddFactory(1, 9, 9);
  Game g = w.Build();
  StepResult r = Step(g, {MakeFactoryEntry(f0, FactoryAction::kWater)});
  // Grow set = 12 seeds: cost ceil(12/10) = 2. Each seed: 0 + 2 - 1 = 1.
  EXPECT_EQ(F(g, 0, f0).cargo.water, 10 - 2 - 1);
  EXPECT_EQ(Lichen(g, 3, 5), 1);
  EXPECT_EQ(Strain(g, 3, 5), f0);
  EXPECT_EQ(Lichen(g, 6, 7), 1);
  EXPECT_EQ(SeedLichenSum(g), 12);
  EXPECT_EQ(Lichen(g, 2, 5), 0);
  EXPECT_EQ(r.rewards[0], 12);
  EXPECT_EQ(F(g, 0, f0).power, 1000 + 50);  // nothing connected before watering
  r = Step(g, {MakeFactoryEntry(f0, FactoryAction::kWater)});
  // Seeds at 1 (< 20) do not spread: still 12 tiles, cost 2; each 1 + 2 - 1
  // = 2.
  EXPECT_EQ(F(g, 0, f0).cargo.water, 7 - 2 - 1);
  EXPECT_EQ(SeedLichenSum(g), 24);
  EXPECT_EQ(r.rewards[0], 24);
  EXPECT_EQ(F(g, 0, f0).power,
            1050 + 50 + 12);  // 12 connected tiles before watering
}

TEST(LichenTest, FirstTurnValidationSeesAnEmptyCacheButExecutionRechecks) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 5, 5, {0, 0, /*water=*/1, 0});
  w.AddFactory(1, 9, 9);
  Game g = w.Build();
  const StepResult r = Step(g, {MakeFactoryEntry(f0, FactoryAction::kWater)});
  // Validation: cached cost 0 <= 1 passes. Execution: fresh cost 2 > 1,
  // skipped.
  EXPECT_EQ(SeedLichenSum(g), 0);
  EXPECT_EQ(F(g, 0, f0).cargo.water, 0);
  EXPECT_THAT(F(g, 0, f0).action_queue, IsEmpty());
  EXPECT_FALSE(r.failed[0]);
}

TEST(LichenTest, WaterValidationUsesThePreviousTurnsGrowSet) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 5, 5, {0, 0, /*water=*/2, 0});
  w.AddFactory(1, 9, 9);
  const int a = w.AddUnit(0, kLight, 3, 4, 50);
  const int b = w.AddUnit(0, kLight, 3, 5, 50);
  const int c = w.AddUnit(0, kLight, 3, 6, 50);
  Game g = w.Build();
  Step(g);  // caches the 12-seed grow set (cost 2); water 2 - 1 = 1
  ASSERT_EQ(F(g, 0, f0).cargo.water, 1);
  // The three lights self-destruct on seeds, so the fresh grow set would be 9
  // (cost 1 <= 1), but validation uses the cached cost 2 > 1: the water action
  // is dropped.
  Step(g, {MakeQueueEntry(a, {MakeSelfDestruct()}),
           MakeQueueEntry(b, {MakeSelfDestruct()}),
           MakeQueueEntry(c, {MakeSelfDestruct()}),
           MakeFactoryEntry(f0, FactoryAction::kWater)});
  EXPECT_THAT(g.state().units[0], IsEmpty());
  EXPECT_EQ(Rubble(g, 3, 5), 1);
  EXPECT_EQ(SeedLichenSum(g), 0);
  EXPECT_EQ(F(g, 0, f0).cargo.water, 0);
}

TEST(LichenTest,
     WateringAddsTwoThenDecayClipsAt100AndSpreadsFromTilesAtLeast20) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 5, 5, {0, 0, /*water=*/100, 0});
  w.AddFactory(1, 9, 9);
  w.SetLichen(3, 5, 100, f0);
  w.SetLichen(3, 4, 50, f0);
  w.SetLichen(0, 0, 30, f0);  // disconnected: decays, still scores
  Game g = w.Build();
  const StepResult r = Step(g, {MakeFactoryEntry(f0, FactoryAction::kWater)});
  // Grow: 12 seeds + (2,5) (from (3,5)) + (2,4) and (3,3) (from (3,4)) = 15,
  // cost 2. Connected before watering: (3,4), (3,5) -> power + 50 + 2.
  EXPECT_EQ(Lichen(g, 3, 5), 100);  // 100 + 2 - 1 = 101, clipped to 100
  EXPECT_EQ(Lichen(g, 3, 4), 51);
  EXPECT_EQ(Lichen(g, 2, 5), 1);
  EXPECT_EQ(Lichen(g, 2, 4), 1);
  EXPECT_EQ(Lichen(g, 3, 3), 1);
  EXPECT_EQ(Strain(g, 3, 3), f0);
  EXPECT_EQ(Lichen(g, 1, 5), 0);  // a new tile does not spread in the same turn
  EXPECT_EQ(Lichen(g, 0, 0), 29);
  EXPECT_EQ(Strain(g, 0, 0), f0);
  EXPECT_EQ(F(g, 0, f0).cargo.water, 100 - 2 - 1);
  EXPECT_EQ(F(g, 0, f0).power, 1000 + 50 + 2);
  // 100 + 51 + 10 other seeds + 3 new tiles + 29.
  EXPECT_EQ(r.rewards[0], 100 + 51 + 10 + 3 + 29);
  EXPECT_EQ(r.rewards[1], 0);
}

TEST(LichenTest, PlantPowerCountsConnectedTilesBeforeDecay) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 5, 5, {0, 0, /*water=*/100, 0});
  w.AddFactory(1, 9, 9);
  w.SetLichen(3, 5, 1, f0);
  Game g = w.Build();
  const StepResult r = Step(g);
  EXPECT_EQ(F(g, 0, f0).power, 1000 + 50 + 1);  // counted, then it decays to 0
  EXPECT_EQ(Lichen(g, 3, 5), 0);
  EXPECT_EQ(Strain(g, 3, 5), -1);
  EXPECT_EQ(r.rewards[0], 0);
}

TEST(LichenTest, NoSpreadOntoRubbleIceOreOrFromTilesBelow20) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 5, 5, {0, 0, /*water=*/100, 0});
  w.AddFactory(1, 9, 9);
  w.SetLichen(3, 5, 20, f0);  // spreads to (2,5)
  w.SetLichen(3, 4, 19, f0);  // does not spread to (2,4) or (3,3)
  w.SetRubble(7, 5, 5);
  w.SetIce(5, 3);
  w.SetOre(5, 7);
  Game g = w.Build();
  const StepResult r = Step(g, {MakeFactoryEntry(f0, FactoryAction::kWater)});
  // Grow: 12 - 3 forbidden seeds + (2,5) = 10, cost 1.
  EXPECT_EQ(Lichen(g, 3, 5), 21);
  EXPECT_EQ(Lichen(g, 3, 4), 20);
  EXPECT_EQ(Lichen(g, 2, 5), 1);
  EXPECT_EQ(Lichen(g, 2, 4), 0);
  EXPECT_EQ(Lichen(g, 3, 3), 0);
  EXPECT_EQ(Lichen(g, 7, 5), 0);
  EXPECT_EQ(Strain(g, 7, 5), -1);
  EXPECT_EQ(Rubble(g, 7, 5), 5);
  EXPECT_EQ(Lichen(g, 5, 3), 0);
  EXPECT_EQ(Lichen(g, 5, 7), 0);
  EXPECT_EQ(Lichen(g, 3, 6), 1);
  EXPECT_EQ(F(g, 0, f0).cargo.water, 100 - 1 - 1);
  EXPECT_EQ(F(g, 0, f0).power, 1000 + 50 + 2);
  EXPECT_EQ(r.rewards[0], 21 + 20 + 1 + 7);
}

TEST(LichenTest, NoSpreadNextToAnotherStrainButOwnBlockedTilesAreStillWatered) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 5, 5, {0, 0, /*water=*/100, 0});
  const int f1 = w.AddFactory(1, 9, 9);
  w.SetLichen(2, 6, 40, f1);  // enemy lichen next to seed (3,6) and to (2,5)
  w.SetLichen(3, 6, 30, f0);
  w.SetLichen(3, 5, 50, f0);
  Game g = w.Build();
  const StepResult r = Step(g, {MakeFactoryEntry(f0, FactoryAction::kWater)});
  // (2,5) is reached from (3,5) but touches enemy lichen: not grown. (3,6)
  // touches it too but already carries the own strain: grown, and it spreads to
  // (3,7). Grow = 12 seeds + (3,7) = 13, cost 2.
  EXPECT_EQ(Lichen(g, 2, 5), 0);
  EXPECT_EQ(Strain(g, 2, 5), -1);
  EXPECT_EQ(Lichen(g, 3, 6), 31);
  EXPECT_EQ(Lichen(g, 3, 5), 51);
  EXPECT_EQ(Lichen(g, 3, 7), 1);
  EXPECT_EQ(Lichen(g, 2, 6), 39);
  EXPECT_EQ(Strain(g, 2, 6), f1);
  EXPECT_EQ(F(g, 0, f0).cargo.water, 100 - 2 - 1);
  EXPECT_EQ(r.rewards[0], 51 + 31 + 1 + 10);
  EXPECT_EQ(r.rewards[1], 39);  // rewards = lichen of own strains
}

TEST(LichenTest, NoSpreadNextToAnotherFactory) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 5, 5, {0, 0, /*water=*/100, 0});
  w.AddFactory(1, 9, 5);  // footprint 8..10 x 4..6, next to seeds (7,4..6)
  Game g = w.Build();
  const StepResult r = Step(g, {MakeFactoryEntry(f0, FactoryAction::kWater)});
  // Grow = 9 seeds, cost 1.
  EXPECT_EQ(Lichen(g, 7, 4), 0);
  EXPECT_EQ(Lichen(g, 7, 5), 0);
  EXPECT_EQ(Lichen(g, 7, 6), 0);
  EXPECT_EQ(SeedLichenSum(g), 9);
  EXPECT_EQ(F(g, 0, f0).cargo.water, 100 - 1 - 1);
  EXPECT_EQ(r.rewards[0], 9);
}

TEST(LichenTest, DisconnectedOwnLichenIsNotWateredOrCountedButScores) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 5, 5, {0, 0, /*water=*/100, 0});
  w.AddFactory(1, 9, 9);
  w.SetRubble(3, 5, 10);  // the seed between (2,5) and the factory is blocked
  w.SetLichen(2, 5, 30, f0);  // reachable only through (3,5)
  Game g = w.Build();
  const StepResult r = Step(g, {MakeFactoryEntry(f0, FactoryAction::kWater)});
  // Grow = 11 seeds, cost 2; connected = 0.
  EXPECT_EQ(Lichen(g, 2, 5), 29);
  EXPECT_EQ(Strain(g, 2, 5), f0);
  EXPECT_EQ(Lichen(g, 3, 5), 0);
  EXPECT_EQ(SeedLichenSum(g), 11);
  EXPECT_EQ(F(g, 0, f0).cargo.water, 100 - 2 - 1);
  EXPECT_EQ(F(g, 0, f0).power, 1000 + 50);
  EXPECT_EQ(r.rewards[0], 29 + 11);
}

TEST(LichenTest, WaterWithEmptyGrowSetIsValidAtCostZero) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 5, 5, {0, 0, /*water=*/5, 0});
  w.AddFactory(1, 9, 9);
  for (int d = -1; d <= 1; ++d) {
    w.SetRubble(3, 5 + d, 1);
    w.SetRubble(7, 5 + d, 1);
    w.SetRubble(5 + d, 3, 1);
    w.SetRubble(5 + d, 7, 1);
  }
  Game g = w.Build();
  Step(g);
  Step(g, {MakeFactoryEntry(f0, FactoryAction::kWater)});
  EXPECT_EQ(F(g, 0, f0).cargo.water, 3);  // upkeep only
  EXPECT_EQ(SeedLichenSum(g), 0);
}

// ---------------------------------------------------------------------------------------------
// §2.4 steps 5-6 and §7.17-7.19: digging and robot death.

TEST(DigTest, DiggingTheLastLichenSetsRubbleToDigResourceGain) {
  StateBuilder w(kSize, kNight);
  const auto [f0, f1] = AddStandardFactories(w);
  w.SetLichen(6, 6, 10, f1);  // enemy lichen can be dug
  w.SetLichen(6, 8, 50, f0);
  w.SetLichen(6, 4, 30, f0);
  const int a = w.AddUnit(0, kLight, 6, 6, 50, {MakeDig()});
  const int b = w.AddUnit(0, kHeavy, 6, 8, 100, {MakeDig()});
  const int c = w.AddUnit(0, kLight, 6, 4, 50, {MakeDig()});
  Game g = w.Build();
  const StepResult r = Step(g);
  // Light: 10 - 10 = 0 -> rubble set to 2; heavy: max(50 - 100, 0) = 0 ->
  // rubble 20.
  EXPECT_EQ(Lichen(g, 6, 6), 0);
  EXPECT_EQ(Rubble(g, 6, 6), 2);
  EXPECT_EQ(Strain(g, 6, 6), -1);  // cleared by the decay sweep
  EXPECT_EQ(Lichen(g, 6, 8), 0);
  EXPECT_EQ(Rubble(g, 6, 8), 20);
  EXPECT_EQ(Strain(g, 6, 8), -1);
  // Partial dig keeps the strain: 30 - 10 = 20, then decay 19.
  EXPECT_EQ(Lichen(g, 6, 4), 19);
  EXPECT_EQ(Rubble(g, 6, 4), 0);
  EXPECT_EQ(Strain(g, 6, 4), f0);
  EXPECT_EQ(U(g, 0, a).power, 45);
  EXPECT_EQ(U(g, 0, b).power, 40);
  EXPECT_EQ(U(g, 0, c).power, 45);
  EXPECT_EQ(r.rewards[0], 19);
  EXPECT_EQ(r.rewards[1], 0);
}

TEST(DigTest, DigPriorityPowerSpentOnNothingAndFactoryTilesInvalid) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  w.SetRubble(5, 5, 5);
  w.SetIce(5, 5);
  w.SetIce(5, 7);
  w.SetIce(5, 9);
  w.SetOre(5, 9);
  w.SetOre(7, 5);
  w.SetIce(7, 9);
  w.SetRubble(9, 5, 30);
  w.SetIce(3, 7);
  w.SetLichen(3, 7, 30, 0);
  const int a = w.AddUnit(0, kLight, 5, 5, 50, {MakeDig()});  // rubble first
  const int b = w.AddUnit(0, kLight, 5, 7, 50, {MakeDig()});  // ice
  const int c = w.AddUnit(0, kLight, 5, 9, 50, {MakeDig()});  // ice before ore
  const int d = w.AddUnit(0, kLight, 7, 5, 50, {MakeDig()});  // ore
  const int e = w.AddUnit(0, kLight, 7, 7, 50,
                          {MakeDig()});  // nothing: power still spent
  const int f =
      w.AddUnit(0, kLight, 1, 1, 50, {MakeDig()});  // own factory tile: invalid
  const int h =
      w.AddUnit(0, kLight, 7, 9, 50, {MakeDig()}, {99, 0, 0, 0});  // cargo cap
  const int i = w.AddUnit(0, kHeavy, 9, 5, 100, {MakeDig()});
  const int j = w.AddUnit(0, kLight, 9, 3, 4, {MakeDig()});  // 4 < 5: invalid
  const int k = w.AddUnit(0, kLight, 8, 8, 50,
                          {MakeDig()});  // enemy factory tile: invalid
  const int l =
      w.AddUnit(0, kLight, 3, 7, 50, {MakeDig()});  // lichen before ice
  Game g = w.Build();
  Step(g);
  EXPECT_EQ(Rubble(g, 5, 5), 3);
  EXPECT_EQ(U(g, 0, a).cargo.ice, 0);
  EXPECT_EQ(U(g, 0, a).power, 45);
  EXPECT_EQ(U(g, 0, b).cargo.ice, 2);
  EXPECT_EQ(U(g, 0, c).cargo.ice, 2);
  EXPECT_EQ(U(g, 0, c).cargo.ore, 0);
  EXPECT_EQ(U(g, 0, d).cargo.ore, 2);
  EXPECT_EQ(U(g, 0, e).power, 45);
  EXPECT_THAT(U(g, 0, e).action_queue, IsEmpty());
  EXPECT_EQ(U(g, 0, f).power, 50);
  EXPECT_THAT(U(g, 0, f).action_queue, ElementsAre(MakeDig()));
  EXPECT_EQ(U(g, 0, h).cargo.ice, 100);
  EXPECT_EQ(Rubble(g, 9, 5), 10);
  EXPECT_EQ(U(g, 0, i).power, 40);
  EXPECT_EQ(U(g, 0, j).power, 4);
  EXPECT_THAT(U(g, 0, j).action_queue, ElementsAre(MakeDig()));
  EXPECT_EQ(U(g, 0, k).power, 50);
  EXPECT_THAT(U(g, 0, k).action_queue, ElementsAre(MakeDig()));
  EXPECT_EQ(Lichen(g, 3, 7), 19);  // 30 - 10, decay -1
  EXPECT_EQ(U(g, 0, l).cargo.ice, 0);
}

TEST(DeathTest, RobotDeathAddsRubbleCappedAndWipesLichen) {
  StateBuilder w(kSize, kNight);
  const auto [f0, f1] = AddStandardFactories(w);
  w.SetLichen(6, 6, 50, f0);
  w.SetRubble(6, 8, 95);
  w.SetLichen(8, 5, 40, f1);
  const int a =
      w.AddUnit(0, kLight, 6, 6, 10, {MakeSelfDestruct()});  // 10 >= 10: valid
  const int b =
      w.AddUnit(0, kHeavy, 6, 8, 100, {MakeSelfDestruct()});  // rubble capped
  const int c =
      w.AddUnit(0, kLight, 6, 4, 9, {MakeSelfDestruct()});  // 9 < 10: invalid
  const int e = w.AddUnit(0, kLight, 8, 5, 50);             // run over
  const int m = w.AddUnit(1, kHeavy, 8, 4, 100, {MakeMove(kDown)});
  Game g = w.Build();
  const StepResult r = Step(g);
  EXPECT_FALSE(Alive(g, 0, a));
  EXPECT_EQ(Rubble(g, 6, 6), 1);
  EXPECT_EQ(Lichen(g, 6, 6), 0);
  EXPECT_EQ(Strain(g, 6, 6), -1);
  EXPECT_FALSE(Alive(g, 0, b));
  EXPECT_EQ(Rubble(g, 6, 8), 100);
  EXPECT_EQ(U(g, 0, c).power, 9);  // nothing deducted
  EXPECT_THAT(U(g, 0, c).action_queue, ElementsAre(MakeSelfDestruct()));
  EXPECT_FALSE(Alive(g, 0, e));
  EXPECT_EQ(U(g, 1, m).pos, (Pos{8, 5}));
  EXPECT_EQ(Rubble(g, 8, 5), 1);
  EXPECT_EQ(Lichen(g, 8, 5), 0);
  EXPECT_EQ(Strain(g, 8, 5), -1);
  EXPECT_EQ(r.rewards[0], 0);
  EXPECT_EQ(r.rewards[1], 0);
}

// ---------------------------------------------------------------------------------------------
// §2.4 steps 15-20 and §7.20-7.23: factory upkeep, death, failure, day/night.

TEST(FactoryDeathTest,
     FactoryWith150WaterSurvives150StepsAndExplodesOnThe151st) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 2, 2, {0, 0, /*water=*/150, 0});
  w.AddFactory(1, 9, 9, {0, 0, /*water=*/1000, 0});
  Game g = w.Build();
  for (int i = 1; i <= 150; ++i) {
    const StepResult r = Step(g);
    ASSERT_FALSE(r.done) << "step " << i;
  }
  EXPECT_EQ(F(g, 0, f0).cargo.water, 0);
  const StepResult r = Step(g);
  EXPECT_EQ(g.FindFactory(0, f0), nullptr);
  EXPECT_EQ(Rubble(g, 1, 1), 50);
  EXPECT_EQ(Rubble(g, 2, 2), 50);
  EXPECT_EQ(g.state().board.factory_occupancy[g.state().board.Index(2, 2)], -1);
  // §7.22: no factory left at the end of a main turn: failed, -1000, game over
  // for both.
  EXPECT_TRUE(r.failed[0]);
  EXPECT_FALSE(r.failed[1]);
  EXPECT_EQ(r.rewards[0], -1000);
  EXPECT_EQ(r.rewards[1], 0);
  EXPECT_TRUE(r.done);
  EXPECT_TRUE(g.done());
}

TEST(FactoryDeathTest, ExplodedFactoryLichenStillScoresAndItsTilesKeepRubble) {
  StateBuilder w(kSize, kNight);
  const int fa = w.AddFactory(0, 5, 5, {0, 0, /*water=*/0, /*metal=*/0});
  const int fb = w.AddFactory(0, 2, 9, {0, 0, /*water=*/100, 0});
  w.AddFactory(1, 9, 2);
  w.SetLichen(3, 5, 30, fa);
  const int stay = w.AddUnit(0, kLight, 4, 4, 50);
  const int boom = w.AddUnit(0, kLight, 6, 6, 50, {MakeSelfDestruct()});
  Game g = w.Build();
  const StepResult r = Step(g);
  EXPECT_EQ(g.FindFactory(0, fa), nullptr);
  EXPECT_NE(g.FindFactory(0, fb), nullptr);
  EXPECT_TRUE(Alive(g, 0, stay));  // units on an exploded factory survive
  EXPECT_FALSE(Alive(g, 0, boom));
  EXPECT_EQ(Rubble(g, 4, 4), 50);
  EXPECT_EQ(Rubble(g, 5, 5), 50);
  EXPECT_EQ(Rubble(g, 6, 6), 51);  // +1 robot death, +50 explosion, not reset
  EXPECT_EQ(Lichen(g, 3, 5), 29);
  EXPECT_EQ(Strain(g, 3, 5), fa);
  EXPECT_THAT(g.state().teams[0].factory_strains, ElementsAre(fa, fb));
  EXPECT_FALSE(r.failed[0]);
  EXPECT_FALSE(r.done);
  EXPECT_EQ(r.rewards[0], 29);  // the dead factory's lichen still counts
}

TEST(FactoryDeathTest, TeamWithNoFactoriesFailsAtTheEndOfAMainTurn) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 2, 2);
  w.SetLichen(6, 6, 10, f0);
  Game g = w.Build();
  const StepResult r = Step(g);
  EXPECT_FALSE(r.failed[0]);
  EXPECT_TRUE(r.failed[1]);
  EXPECT_EQ(r.rewards[0], 9);
  EXPECT_EQ(r.rewards[1], -1000);
  EXPECT_TRUE(r.done);
}

TEST(DayNightTest, ChargeUsesTheStepBeforeTheIncrement) {
  struct Case {
    int turn;
    bool day;
  };
  for (const Case& c :
       {Case{0, true}, Case{29, true}, Case{30, false}, Case{49, false},
        Case{50, true}, Case{79, true}, Case{80, false}}) {
    SCOPED_TRACE(c.turn);
    StateBuilder w(kSize, c.turn);
    AddStandardFactories(w);
    const int l = w.AddUnit(0, kLight, 5, 5, 100);
    const int h = w.AddUnit(1, kHeavy, 6, 6, 100);
    const int full = w.AddUnit(0, kLight, 7, 7, 150);
    Game g = w.Build();
    Step(g);
    EXPECT_EQ(g.state().real_env_steps(), c.turn + 1);
    EXPECT_EQ(U(g, 0, l).power, c.day ? 101 : 100);
    EXPECT_EQ(U(g, 1, h).power, c.day ? 110 : 100);
    EXPECT_EQ(U(g, 0, full).power, 150);  // capped at the battery
  }
}

TEST(FactoryPowerTest, FactoriesGainFiftyDayAndNight) {
  for (const int turn : {kDay, kNight}) {
    StateBuilder w(kSize, turn);
    const auto [f0, f1] = AddStandardFactories(w);
    Game g = w.Build();
    Step(g);
    EXPECT_EQ(F(g, 0, f0).power, 1050);
    EXPECT_EQ(F(g, 1, f1).power, 1050);
    EXPECT_EQ(F(g, 0, f0).cargo.water, 99);
  }
}

TEST(FactoryRefineTest, RefiningRatesAndRatios) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 2, 2, {0, 0, /*water=*/10, /*metal=*/0});
  w.AddFactory(1, 9, 9);
  w.state().factories[0][0].cargo.ice = 103;  // uses 100 -> 25 water, 3 left
  w.state().factories[0][0].cargo.ore = 57;   // uses 50 -> 10 metal, 7 left
  Game g = w.Build();
  Step(g);
  EXPECT_EQ(F(g, 0, f0).cargo.water, 10 + 25 - 1);
  EXPECT_EQ(F(g, 0, f0).cargo.ice, 3);
  EXPECT_EQ(F(g, 0, f0).cargo.metal, 10);
  EXPECT_EQ(F(g, 0, f0).cargo.ore, 7);
}

// ---------------------------------------------------------------------------------------------
// §3.3, §7.26 and §7b.1-7b.5: action-space violations fail the whole agent.
//
// Standard world: factory_0 (p0, metal 100) at (2,2), factory_1 (p1) at (9,9),
// unit_2 (p0 light, power 100) at (5,5), unit_3 (p1 light, power 100) at (7,7),
// unit_4 (p0 light, power 100) at (5,8). Player 1 always moves unit_3 right and
// must be unaffected.

Game ViolationWorld() {
  StateBuilder w(kSize, kNight);
  w.AddFactory(0, 2, 2, {0, 0, /*water=*/100, /*metal=*/100});
  w.AddFactory(1, 9, 9);
  w.AddUnit(0, kLight, 5, 5, 100);
  w.AddUnit(1, kLight, 7, 7, 100);
  w.AddUnit(0, kLight, 5, 8, 100);
  return w.Build();
}

StepResult StepPlayer0(Game& g, const std::string& p0_json) {
  return StepJson(g, R"({"player_0": )" + p0_json +
                         R"(, "player_1": {"unit_3": [[0, 2, 0, 0, 0, 1]]}})");
}

void ExpectPlayer1ActedNormally(const Game& g) {
  EXPECT_EQ(U(g, 1, 3).pos, (Pos{8, 7}));
  EXPECT_EQ(U(g, 1, 3).power, 98);  // fee 1 + move 1
  EXPECT_EQ(F(g, 1, 1).power, 1050);
  EXPECT_EQ(F(g, 0, 0).power,
            1050);  // end-of-turn processing runs for everyone
}

void ExpectPlayer0Failed(const StepResult& r) {
  EXPECT_TRUE(r.failed[0]);
  EXPECT_FALSE(r.failed[1]);
  EXPECT_EQ(r.rewards[0], -1000);
  EXPECT_EQ(r.rewards[1], 0);
  EXPECT_TRUE(r.done);
}

TEST(ActionSpaceTest, NumericStringsPass) {
  Game g = ViolationWorld();
  const StepResult r =
      StepPlayer0(g, R"({"unit_2": [[0, "2", 0, 0, 0, "3"]]})");
  EXPECT_FALSE(r.failed[0]);
  EXPECT_FALSE(r.done);
  EXPECT_EQ(U(g, 0, 2).pos, (Pos{6, 5}));
  EXPECT_EQ(U(g, 0, 2).power, 98);
  EXPECT_THAT(U(g, 0, 2).action_queue, ElementsAre(MakeMove(kRight, 0, 2)));
  ExpectPlayer1ActedNormally(g);
}

TEST(ActionSpaceTest, FieldsThatDoNotApplyAreNormalisedToZero) {
  Game g = ViolationWorld();
  const StepResult r = StepPlayer0(
      g,
      R"({"unit_2": [[5, 3, 1, 400, 0, 1], [3, 2, 4, 50, 1, 2], [4, 1, 1, 1, 0, 1]]})");
  EXPECT_FALSE(r.failed[0]);
  // The recharge to 400 waits (power 99); the dig and self-destruct lose their
  // extra fields.
  EXPECT_THAT(
      U(g, 0, 2).action_queue,
      ElementsAre(UnitAction{5, 0, 0, 400, 0, 1}, UnitAction{3, 0, 0, 0, 1, 2},
                  UnitAction{4, 0, 0, 0, 0, 1}));
}

TEST(ActionSpaceTest, FloatsTruncateTowardZero) {
  Game g = ViolationWorld();
  // direction 2.9 -> 2, repeat -0.5 -> 0, n 1.99 -> 1.
  const StepResult r =
      StepPlayer0(g, R"({"unit_2": [[0, 2.9, 0, 0, -0.5, 1.99]]})");
  EXPECT_FALSE(r.failed[0]);
  EXPECT_EQ(U(g, 0, 2).pos, (Pos{6, 5}));
  EXPECT_THAT(U(g, 0, 2).action_queue, IsEmpty());
}

TEST(ActionSpaceTest, NTruncatedToZeroFailsButTheQueueIsApplied) {
  Game g = ViolationWorld();
  const StepResult r = StepPlayer0(g, R"({"unit_2": [[0, 2, 0, 0, 0, 0.9]]})");
  ExpectPlayer0Failed(r);
  EXPECT_EQ(U(g, 0, 2).pos, (Pos{5, 5}));  // failing agents' robots do not act
  EXPECT_EQ(U(g, 0, 2).power, 99);         // but the fee is charged
  EXPECT_THAT(U(g, 0, 2).action_queue,
              ElementsAre(UnitAction{0, 2, 0, 0, 0, 0}));
  ExpectPlayer1ActedNormally(g);
}

TEST(ActionSpaceTest, OutOfBoundsVectorsFailAndAreStoredAsGiven) {
  struct Case {
    const char* json;
    UnitAction stored;
  };
  for (const Case& c : {
           Case{R"({"unit_2": [[0, 1, 0, 0, 0, 0]]})",
                UnitAction{0, 1, 0, 0, 0, 0}},  // n = 0
           Case{R"({"unit_2": [[0, 1, 0, 0, -1, 1]]})",
                UnitAction{0, 1, 0, 0, -1, 1}},  // repeat
           Case{R"({"unit_2": [[0, 5, 0, 0, 0, 1]]})",
                UnitAction{0, 5, 0, 0, 0, 1}},  // dir 5
           Case{R"({"unit_2": [[1, 2, 0, 3002, 0, 1]]})",
                UnitAction{1, 2, 0, 3002, 0, 1}},
       }) {
    SCOPED_TRACE(c.json);
    Game g = ViolationWorld();
    const StepResult r = StepPlayer0(g, c.json);
    ExpectPlayer0Failed(r);
    EXPECT_EQ(U(g, 0, 2).pos, (Pos{5, 5}));
    EXPECT_EQ(U(g, 0, 2).power, 99);
    EXPECT_THAT(U(g, 0, 2).action_queue, ElementsAre(c.stored));
    ExpectPlayer1ActedNormally(g);
  }
}

TEST(ActionSpaceTest, TwentyOneLongQueueFailsAndIsTruncatedToTwenty) {
  Json q = Json::array();
  for (int i = 0; i < 21; ++i) q.push_back(Json::array({0, 1, 0, 0, 0, i + 1}));
  Game g = ViolationWorld();
  const StepResult r = StepPlayer0(g, Json{{"unit_2", q}}.dump());
  ExpectPlayer0Failed(r);
  const Unit& u = U(g, 0, 2);
  EXPECT_EQ(u.power, 99);
  ASSERT_EQ(u.action_queue.size(), 20u);
  EXPECT_EQ(u.action_queue.front(), MakeMove(kUp, 0, 1));
  EXPECT_EQ(u.action_queue.back(), MakeMove(kUp, 0, 20));
  ExpectPlayer1ActedNormally(g);
}

TEST(ActionSpaceTest, TwentyLongQueueIsFine) {
  Json q = Json::array();
  for (int i = 0; i < 20; ++i) q.push_back(Json::array({0, 1, 0, 0, 0, 1}));
  Game g = ViolationWorld();
  const StepResult r = StepPlayer0(g, Json{{"unit_2", q}}.dump());
  EXPECT_FALSE(r.failed[0]);
  EXPECT_EQ(U(g, 0, 2).action_queue.size(), 19u);
  EXPECT_EQ(U(g, 0, 2).pos, (Pos{5, 4}));
}

TEST(ActionSpaceTest, BoolFactoryActionsAreValidFloatIsNot) {
  {
    Game g = ViolationWorld();
    const int new_id = g.state().global_id;
    const StepResult r = StepPlayer0(g, R"({"factory_0": true})");
    EXPECT_FALSE(r.failed[0]);
    EXPECT_EQ(U(g, 0, new_id).type, kHeavy);
  }
  {
    Game g = ViolationWorld();
    const int new_id = g.state().global_id;
    const StepResult r = StepPlayer0(g, R"({"factory_0": false})");
    EXPECT_FALSE(r.failed[0]);
    EXPECT_EQ(U(g, 0, new_id).type, kLight);
  }
  for (const char* bad : {R"({"factory_0": 1.0})", R"({"factory_0": "1"})",
                          R"({"factory_0": 3})", R"({"factory_0": -1})"}) {
    SCOPED_TRACE(bad);
    Game g = ViolationWorld();
    const int new_id = g.state().global_id;
    const StepResult r = StepPlayer0(g, bad);
    ExpectPlayer0Failed(r);
    EXPECT_FALSE(Alive(g, 0, new_id));
    EXPECT_EQ(F(g, 0, 0).cargo.metal, 100);
    ExpectPlayer1ActedNormally(g);
  }
}

TEST(ActionSpaceTest, BadKeysAndValuesFailTheAgent) {
  for (const char* bad : {
           R"({"unit_99": [[0, 1, 0, 0, 0, 1]]})",  // unknown id
           R"({"unit_3": [[0, 1, 0, 0, 0, 1]]})",   // the opponent's unit
           R"({"factory_1": 0})",                   // the opponent's factory
           R"({"unit_2": 0})",                      // bare integer (§7b.1)
           R"({"unit_2": [0, 1, 0, 0, 0, 1]})",     // flat vector
           R"({"unit_2": [[0, 1, 0, 0, 0]]})",      // 5-vector
           R"({"unit_2": [[6, 0, 0, 0, 0, 1]]})",   // type 6
           R"({"unit_2": [[0, 1, 0, 0, 0, 1]], "foo": 1})",  // neither unit nor
                                                             // factory
           R"(null)",
           R"([])",
       }) {
    SCOPED_TRACE(bad);
    Game g = ViolationWorld();
    const StepResult r = StepPlayer0(g, bad);
    ExpectPlayer0Failed(r);
    EXPECT_EQ(U(g, 0, 2).pos, (Pos{5, 5}));
    EXPECT_EQ(U(g, 1, 3).pos, (Pos{8, 7}));
  }
}

TEST(ActionSpaceTest, BareIntegerLeavesTheQueueAndPowerAlone) {
  Game g = ViolationWorld();
  const StepResult r =
      StepPlayer0(g, R"({"unit_2": 0, "unit_4": [[0, 1, 0, 0, 0, 1]]})");
  ExpectPlayer0Failed(r);
  EXPECT_EQ(U(g, 0, 2).power, 100);
  EXPECT_THAT(U(g, 0, 2).action_queue, IsEmpty());
  // A non-list value does not abandon the rest of the object.
  EXPECT_EQ(U(g, 0, 4).power, 99);
  EXPECT_THAT(U(g, 0, 4).action_queue, ElementsAre(MakeMove(kUp)));
  EXPECT_EQ(U(g, 0, 4).pos, (Pos{5, 8}));
}

TEST(ActionSpaceTest, QueueUpdatesAreAppliedUntilAnEntryRaises) {
  {
    // Factory value 3 raises: unit_2 (before it) is updated, unit_4 (after it)
    // is not.
    Game g = ViolationWorld();
    const StepResult r = StepPlayer0(
        g,
        R"({"unit_2": [[0, 1, 0, 0, 0, 1]], "factory_0": 3, "unit_4": [[0, 1, 0, 0, 0, 1]]})");
    ExpectPlayer0Failed(r);
    EXPECT_EQ(U(g, 0, 2).power, 99);
    EXPECT_THAT(U(g, 0, 2).action_queue, ElementsAre(MakeMove(kUp)));
    EXPECT_EQ(U(g, 0, 2).pos, (Pos{5, 5}));
    EXPECT_EQ(U(g, 0, 4).power, 100);
    EXPECT_THAT(U(g, 0, 4).action_queue, IsEmpty());
    ExpectPlayer1ActedNormally(g);
  }
  {
    // A missing id raises too.
    Game g = ViolationWorld();
    const StepResult r = StepPlayer0(
        g,
        R"({"unit_2": [[0, 1, 0, 0, 0, 1]], "unit_99": [[0, 1, 0, 0, 0, 1]], "unit_4": [[0, 1, 0, 0, 0, 1]]})");
    ExpectPlayer0Failed(r);
    EXPECT_THAT(U(g, 0, 2).action_queue, ElementsAre(MakeMove(kUp)));
    EXPECT_THAT(U(g, 0, 4).action_queue, IsEmpty());
  }
  {
    // A valid factory action of a failing agent is not executed.
    Game g = ViolationWorld();
    const int new_id = g.state().global_id;
    const StepResult r =
        StepPlayer0(g, R"({"factory_0": 0, "unit_99": [[0, 1, 0, 0, 0, 1]]})");
    ExpectPlayer0Failed(r);
    EXPECT_FALSE(Alive(g, 0, new_id));
    EXPECT_EQ(F(g, 0, 0).cargo.metal, 100);
  }
}

TEST(ActionSpaceTest, ActionForAUnitThatDiedLastTurnFails) {
  Game g = ViolationWorld();
  StepResult r = StepPlayer0(g, R"({"unit_2": [[4, 0, 0, 0, 0, 1]]})");
  ASSERT_FALSE(r.failed[0]);
  ASSERT_FALSE(Alive(g, 0, 2));
  r = StepJson(
      g, R"({"player_0": {"unit_2": [[0, 1, 0, 0, 0, 1]]}, "player_1": {}})");
  ExpectPlayer0Failed(r);
}

TEST(ActionSpaceTest, BothPlayersFailingIsADraw) {
  Game g = ViolationWorld();
  const StepResult r =
      StepJson(g, R"({"player_0": null, "player_1": {"unit_2": []}})");
  EXPECT_TRUE(r.failed[0]);
  EXPECT_TRUE(r.failed[1]);
  EXPECT_EQ(r.rewards[0], -1000);
  EXPECT_EQ(r.rewards[1], -1000);
  EXPECT_TRUE(r.done);
}

// ---------------------------------------------------------------------------------------------
// §4.1, §7.24, §7b.6, §7b.8: the bid step.

Game BidGame(int factories_per_team) {
  absl::StatusOr<Game> g =
      Game::FromBoard(SmallConfig(), Board::Empty(kSize, factories_per_team));
  if (!g.ok()) {
    ADD_FAILURE() << g.status();
    std::abort();
  }
  EXPECT_EQ(g->phase(), Phase::kBid);
  return *std::move(g);
}

std::string Bids(const std::string& b0, const std::string& b1) {
  return R"({"player_0": {"faction": "AlphaStrike", "bid": )" + b0 +
         R"(}, "player_1": {"faction": "MotherMars", "bid": )" + b1 + "}}";
}

TEST(BidTest, TieGoesToPlayer0WhoPaysAndPlacesFirst) {
  Game g = BidGame(2);  // pool 300
  const StepResult r = StepJson(g, Bids("10", "10"));
  EXPECT_FALSE(r.failed[0] || r.failed[1] || r.done);
  const auto& t = g.state().teams;
  EXPECT_EQ(t[0].init_water, 290);
  EXPECT_EQ(t[0].init_metal, 290);
  EXPECT_EQ(t[1].init_water, 300);  // the loser pays nothing
  EXPECT_EQ(t[1].init_metal, 300);
  EXPECT_EQ(t[0].factories_to_place, 2);
  EXPECT_TRUE(t[0].place_first);
  EXPECT_EQ(t[1].faction, 1);
  EXPECT_EQ(g.phase(), Phase::kPlacement);
  EXPECT_TRUE(g.IsPlacementTurn(0));  // env_steps 1: odd
  EXPECT_FALSE(g.IsPlacementTurn(1));
}

TEST(BidTest, HigherBidWins) {
  Game g = BidGame(2);
  StepJson(g, Bids("5", "7"));
  EXPECT_EQ(g.state().teams[0].init_water, 300);
  EXPECT_EQ(g.state().teams[1].init_water, 293);
  EXPECT_EQ(g.state().teams[1].init_metal, 293);
  EXPECT_TRUE(g.IsPlacementTurn(1));
  EXPECT_FALSE(g.IsPlacementTurn(0));
}

TEST(BidTest, NegativeRawBidMeansGoSecondAndComparesByFloorOfAbs) {
  {
    // floor(|-3|) = 3 ties with 3: player_0 wins, pays 3 and places second.
    Game g = BidGame(2);
    StepJson(g, Bids("-3", "3"));
    EXPECT_EQ(g.state().teams[0].init_water, 297);
    EXPECT_EQ(g.state().teams[1].init_water, 300);
    EXPECT_FALSE(g.state().teams[0].place_first);
    EXPECT_FALSE(g.IsPlacementTurn(0));
    EXPECT_TRUE(g.IsPlacementTurn(1));
  }
  {
    // -0.5: b = 0, ties with 0, pays 0, but still goes second. The raw bid is
    // kept.
    Game g = BidGame(2);
    StepJson(g, Bids("-0.5", "0"));
    EXPECT_EQ(g.state().teams[0].init_water, 300);
    EXPECT_FALSE(g.IsPlacementTurn(0));
    EXPECT_TRUE(g.IsPlacementTurn(1));
    EXPECT_DOUBLE_EQ(g.state().teams[0].bid.AsDouble(), -0.5);
  }
  {
    // floor(|-7.9|) = 7 ties with floor(7.5) = 7: player_0 wins, pays 7, goes
    // second.
    Game g = BidGame(2);
    StepJson(g, Bids("-7.9", "7.5"));
    EXPECT_EQ(g.state().teams[0].init_water, 293);
    EXPECT_EQ(g.state().teams[1].init_water, 300);
    EXPECT_TRUE(g.IsPlacementTurn(1));
  }
}

TEST(BidTest, BidAbovePoolFailsAndNobodyPlacesFirst) {
  Game g = BidGame(1);  // pool 150
  const StepResult r = StepJson(g, Bids("151", "0"));
  EXPECT_TRUE(r.failed[0]);
  EXPECT_FALSE(r.failed[1]);
  EXPECT_EQ(r.rewards[0], -1000);
  EXPECT_TRUE(r.done);
  EXPECT_FALSE(g.state().teams[0].place_first);
  EXPECT_FALSE(g.state().teams[1].place_first);
}

TEST(BidTest, StringBidFailsButLeavesATeamWithBidZero) {
  Game g = BidGame(1);
  const StepResult r =
      StepJson(g, R"({"player_0": {"faction": "AlphaStrike", "bid": "5"},
             "player_1": {"faction": "MotherMars", "bid": 3}})");
  EXPECT_TRUE(r.failed[0]);
  EXPECT_TRUE(r.done);
  EXPECT_TRUE(g.state().teams[0].exists);
  EXPECT_DOUBLE_EQ(g.state().teams[0].bid.AsDouble(), 0.0);
  EXPECT_FALSE(g.state().teams[0].place_first);
  EXPECT_FALSE(
      g.state().teams[1].place_first);  // a failed bid: nobody places first
}

TEST(BidTest, UnknownFactionOrNullFailsWithoutATeam) {
  for (const char* json : {R"({"player_0": {"faction": "Nope", "bid": 0},
                                "player_1": {"faction": "MotherMars", "bid": 0}})",
                           R"({"player_0": null,
                                "player_1": {"faction": "MotherMars", "bid": 0}})",
                           R"({"player_0": {"bid": 0},
                                "player_1": {"faction": "MotherMars", "bid": 0}})"}) {
    SCOPED_TRACE(json);
    Game g = BidGame(1);
    const StepResult r = StepJson(g, json);
    EXPECT_TRUE(r.failed[0]);
    EXPECT_FALSE(r.failed[1]);
    EXPECT_EQ(r.rewards[0], -1000);
    EXPECT_TRUE(r.done);
    EXPECT_FALSE(g.state().teams[0].exists);
  }
}

TEST(BidTest, BidOfPoolPlusPointNineIsValidAndTheWinnerStarvesOnTurnZero) {
  Game g = BidGame(1);
  StepResult r = StepJson(g, Bids("150.9", "0"));  // floor(150.9) = 150 = pool
  ASSERT_FALSE(r.failed[0]);
  EXPECT_EQ(g.state().teams[0].init_water, 0);
  EXPECT_EQ(g.state().teams[0].init_metal, 0);
  ASSERT_TRUE(g.IsPlacementTurn(0));
  r = StepJson(g, R"({"player_0": {"spawn": [3, 3], "water": 150, "metal": 150},
                      "player_1": {}})");
  ASSERT_FALSE(r.failed[0]);
  ASSERT_EQ(g.state().factories[0].size(), 1u);
  EXPECT_EQ(g.state().factories[0][0].cargo.water,
            0);  // clipped to the empty pool
  EXPECT_EQ(g.state().factories[0][0].cargo.metal, 0);
  r = StepJson(g, R"({"player_0": {},
                      "player_1": {"spawn": [8, 8], "water": 150, "metal": 150}})");
  ASSERT_EQ(g.phase(), Phase::kMain);
  r = StepJson(g, R"({"player_0": {}, "player_1": {}})");
  EXPECT_THAT(g.state().factories[0], IsEmpty());
  EXPECT_TRUE(r.failed[0]);
  EXPECT_FALSE(r.failed[1]);
  EXPECT_EQ(r.rewards[0], -1000);
  EXPECT_TRUE(r.done);
}

// ---------------------------------------------------------------------------------------------
// §4.2, §7.25, §7b.2: factory placement. Player_0 wins the bid (0 vs 0) and
// places on odd env_steps; N = 2, pool 300.

Game PlacementGame(Board board) {
  absl::StatusOr<Game> g = Game::FromBoard(SmallConfig(), std::move(board));
  if (!g.ok()) {
    ADD_FAILURE() << g.status();
    std::abort();
  }
  const StepResult r = StepJson(*g, Bids("0", "0"));
  EXPECT_FALSE(r.done);
  EXPECT_EQ(g->phase(), Phase::kPlacement);
  EXPECT_TRUE(g->IsPlacementTurn(0));
  return *std::move(g);
}

bool SpawnMask(const Game& g, int x, int y) {
  return g.state().board.valid_spawns_mask[g.state().board.Index(x, y)] != 0;
}

TEST(PlacementTest, PlacesFactoryFloorsWaterAndIgnoresTheWrongTurn) {
  Board b = Board::Empty(kSize, 2);
  b.rubble[b.Index(4, 4)] = 30;  // under the footprint: cleared
  b.rubble[b.Index(3, 3)] = 30;  // outside: kept
  Game g = PlacementGame(std::move(b));
  const StepResult r =
      StepJson(g, R"({"player_0": {"spawn": [5, 5], "water": 10.7, "metal": 20},
                      "player_1": {"spawn": [8, 8], "water": 10, "metal": 10}})");
  EXPECT_FALSE(r.failed[0] || r.failed[1] || r.done);
  ASSERT_EQ(g.state().factories[0].size(), 1u);
  const Factory& f = g.state().factories[0][0];
  EXPECT_EQ(f.id, 0);
  EXPECT_EQ(f.pos, (Pos{5, 5}));
  EXPECT_EQ(f.cargo.water, 10);
  EXPECT_EQ(f.cargo.metal, 20);
  EXPECT_EQ(f.power, 1000);
  const Team& t = g.state().teams[0];
  EXPECT_EQ(t.init_water, 290);
  EXPECT_EQ(t.init_metal, 280);
  EXPECT_EQ(t.factories_to_place, 1);
  EXPECT_THAT(t.factory_strains, ElementsAre(0));
  EXPECT_EQ(g.state().global_id, 1);
  EXPECT_EQ(g.state().board.factory_occupancy[g.state().board.Index(4, 6)], 0);
  EXPECT_EQ(g.state().board.factory_occupancy[g.state().board.Index(3, 5)], -1);
  EXPECT_EQ(Rubble(g, 4, 4), 0);
  EXPECT_EQ(Rubble(g, 3, 3), 30);
  // Player_1's placement on player_0's turn is ignored.
  EXPECT_THAT(g.state().factories[1], IsEmpty());
  EXPECT_EQ(g.state().teams[1].factories_to_place, 2);
  EXPECT_EQ(g.state().teams[1].init_water, 300);
  EXPECT_EQ(g.state().global_id, 1);
}

TEST(PlacementTest, SpawnMaskIsClearedInAManhattanDiamondOfRadiusSix) {
  Game g = PlacementGame(Board::Empty(kSize, 2));
  StepJson(
      g,
      R"({"player_0": {"spawn": [5, 5], "water": 10, "metal": 10}, "player_1": {}})");
  EXPECT_FALSE(SpawnMask(g, 5, 5));
  EXPECT_FALSE(SpawnMask(g, 8, 8));   // |3| + |3| = 6
  EXPECT_TRUE(SpawnMask(g, 8, 9));    // 7
  EXPECT_FALSE(SpawnMask(g, 2, 2));   // 6
  EXPECT_TRUE(SpawnMask(g, 1, 2));    // 7
  EXPECT_FALSE(SpawnMask(g, 10, 4));  // 6
  EXPECT_TRUE(SpawnMask(g, 10, 3));   // 7
  EXPECT_FALSE(SpawnMask(g, 5, 10));  // 5
  EXPECT_TRUE(SpawnMask(g, 9, 2));    // 7
}

TEST(PlacementTest, WaterAndMetalAreClippedToThePool) {
  Game g = PlacementGame(Board::Empty(kSize, 2));
  StepJson(
      g,
      R"({"player_0": {"spawn": [5, 5], "water": 500, "metal": 12.9}, "player_1": {}})");
  ASSERT_EQ(g.state().factories[0].size(), 1u);
  EXPECT_EQ(g.state().factories[0][0].cargo.water, 300);
  EXPECT_EQ(g.state().factories[0][0].cargo.metal, 12);
  EXPECT_EQ(g.state().teams[0].init_water, 0);
  EXPECT_EQ(g.state().teams[0].init_metal, 288);
}

TEST(PlacementTest, NegativeWaterOrEmptyDictIsIgnored) {
  for (const char* p0 :
       {R"({"spawn": [5, 5], "water": -1, "metal": 10})", R"({})"}) {
    SCOPED_TRACE(p0);
    Game g = PlacementGame(Board::Empty(kSize, 2));
    const StepResult r = StepJson(
        g, std::string(R"({"player_0": )") + p0 + R"(, "player_1": {}})");
    EXPECT_FALSE(r.failed[0]);
    EXPECT_THAT(g.state().factories[0], IsEmpty());
    EXPECT_EQ(g.state().teams[0].factories_to_place, 2);
    EXPECT_EQ(g.state().teams[0].init_water, 300);
  }
}

TEST(PlacementTest, FailedSpawnWastesTheTurnForGood) {
  Game g = PlacementGame(Board::Empty(kSize, 2));
  // env_steps 1, p0: (0,5) is on the border, the mask is false: ignored, not
  // failed.
  StepResult r = StepJson(
      g,
      R"({"player_0": {"spawn": [0, 5], "water": 10, "metal": 10}, "player_1": {}})");
  EXPECT_FALSE(r.failed[0]);
  EXPECT_THAT(g.state().factories[0], IsEmpty());
  // env_steps 2, p1 places at (8,8).
  r = StepJson(
      g,
      R"({"player_0": {}, "player_1": {"spawn": [8, 8], "water": 10, "metal": 10}})");
  ASSERT_EQ(g.state().factories[1].size(), 1u);
  // env_steps 3, p0: (6,6) is within 6 of (8,8): ignored too.
  r = StepJson(
      g,
      R"({"player_0": {"spawn": [6, 6], "water": 10, "metal": 10}, "player_1": {}})");
  EXPECT_FALSE(r.failed[0]);
  EXPECT_THAT(g.state().factories[0], IsEmpty());
  // env_steps 4, p1 places again; then the main phase starts with no retry for
  // p0.
  r = StepJson(
      g,
      R"({"player_0": {}, "player_1": {"spawn": [3, 3], "water": 10, "metal": 10}})");
  EXPECT_EQ(g.state().factories[1].size(), 2u);
  EXPECT_EQ(g.phase(), Phase::kMain);
  EXPECT_EQ(g.state().teams[0].factories_to_place, 2);
  // §4.2: a team that placed nothing fails at the end of real turn 0.
  r = StepJson(g, R"({"player_0": {}, "player_1": {}})");
  EXPECT_TRUE(r.failed[0]);
  EXPECT_FALSE(r.failed[1]);
  EXPECT_TRUE(r.done);
}

TEST(PlacementTest, FloatOrOffMapSpawnOrNullFailsTheAgent) {
  for (const char* p0 :
       {R"({"spawn": [5.0, 5], "water": 10, "metal": 10})",
        R"({"spawn": [12, 5], "water": 10, "metal": 10})",
        R"({"spawn": [5, 12], "water": 10, "metal": 10})", R"(null)"}) {
    SCOPED_TRACE(p0);
    Game g = PlacementGame(Board::Empty(kSize, 2));
    const StepResult r = StepJson(
        g, std::string(R"({"player_0": )") + p0 + R"(, "player_1": {}})");
    EXPECT_TRUE(r.failed[0]);
    EXPECT_FALSE(r.failed[1]);
    EXPECT_EQ(r.rewards[0], -1000);
    EXPECT_TRUE(r.done);
    EXPECT_THAT(g.state().factories[0], IsEmpty());
  }
}

// ---------------------------------------------------------------------------------------------
// §7.27: processing order.

TEST(OrderTest, MoveListRunsPlayer0UnitsBeforePlayer1Units) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  // p1's heavy has the smallest id, but the move list is p0 (ascending id),
  // then p1: the tile order is 15 (p0), 20 (p0), 10 (p1) and the quirky top two
  // leaves 20 - ceil(10/2) = 15. (In id order, 10, 15, 20, the survivor would
  // lose ceil(15/2) = 8.)
  const int c = w.AddUnit(1, kHeavy, 6, 5, 30, {MakeMove(kDown)});
  const int a = w.AddUnit(0, kHeavy, 5, 6, 35, {MakeMove(kRight)});
  const int b = w.AddUnit(0, kHeavy, 7, 6, 40, {MakeMove(kLeft)});
  Game g = w.Build();
  Step(g);
  EXPECT_FALSE(Alive(g, 1, c));
  EXPECT_FALSE(Alive(g, 0, a));
  EXPECT_EQ(U(g, 0, b).power, 15);
}

// ---------------------------------------------------------------------------------------------
// Further edge cases.

TEST(CollisionTest, WinnerLosesCeilOfHalfTheSecondPower) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int a =
      w.AddUnit(0, kHeavy, 5, 6, 41, {MakeMove(kRight)});  // 21 on the tile
  const int b =
      w.AddUnit(1, kHeavy, 7, 6, 60, {MakeMove(kLeft)});  // 40 on the tile
  Game g = w.Build();
  Step(g);
  EXPECT_FALSE(Alive(g, 0, a));
  EXPECT_EQ(U(g, 1, b).power, 40 - 11);  // ceil(21 / 2) = 11
}

TEST(CollisionTest, SingleEnteringHeavyKillsEnteringAndStationaryLights) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int h = w.AddUnit(1, kHeavy, 6, 5, 100, {MakeMove(kDown)});
  const int a = w.AddUnit(0, kLight, 5, 6, 150, {MakeMove(kRight)});
  const int b = w.AddUnit(0, kLight, 7, 6, 150, {MakeMove(kLeft)});
  const int s = w.AddUnit(0, kLight, 6, 6, 150);
  Game g = w.Build();
  Step(g);
  EXPECT_FALSE(Alive(g, 0, a));
  EXPECT_FALSE(Alive(g, 0, b));
  EXPECT_FALSE(Alive(g, 0, s));
  EXPECT_EQ(U(g, 1, h).power, 80);
  EXPECT_EQ(Rubble(g, 6, 6), 3);
}

TEST(CollisionTest, FailedAgentsUnitsStayStationaryAndCanBeRunOver) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int l = w.AddUnit(0, kLight, 6, 6, 100, {MakeMove(kRight)});
  const int h = w.AddUnit(1, kHeavy, 5, 6, 100, {MakeMove(kRight)});
  Game g = w.Build();
  JointAction a;
  a[0].main.kind = MainAction::Kind::kNull;
  const StepResult r = g.Step(a);
  EXPECT_TRUE(r.failed[0]);
  EXPECT_FALSE(
      Alive(g, 0, l));  // did not move away: killed by the entering heavy
  EXPECT_EQ(U(g, 1, h).pos, (Pos{6, 6}));
}

TEST(TransferPickupTest, PickupOffAFactoryAndTransferOffTheMapAreInvalid) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int p = w.AddUnit(0, kLight, 5, 5, 50, {MakePickup(kPower, 10)});
  const int t = w.AddUnit(0, kLight, 0, 5, 50, {MakeTransfer(kLeft, kIce, 5)},
                          {5, 0, 0, 0});
  Game g = w.Build();
  Step(g);
  EXPECT_EQ(U(g, 0, p).power, 50);
  EXPECT_THAT(U(g, 0, p).action_queue, ElementsAre(MakePickup(kPower, 10)));
  EXPECT_EQ(U(g, 0, t).cargo.ice, 5);
  EXPECT_THAT(U(g, 0, t).action_queue,
              ElementsAre(MakeTransfer(kLeft, kIce, 5)));
}

TEST(QueueTest, FeeExactlyAffordableIsAccepted) {
  StateBuilder w(kSize, kNight);
  AddStandardFactories(w);
  const int h = w.AddUnit(0, kHeavy, 5, 5, 10);
  Game g = w.Build();
  Step(g, {MakeQueueEntry(h, {MakeRecharge(5)})});
  EXPECT_EQ(U(g, 0, h).power, 0);
  EXPECT_THAT(U(g, 0, h).action_queue,
              ElementsAre(MakeRecharge(5)));  // 0 < 5: waits
}

TEST(LichenTest, ExplodedFactoryNoLongerBlocksOtherFactoriesLichen) {
  StateBuilder w(kSize, kNight);
  const int f0 = w.AddFactory(0, 5, 5, {0, 0, /*water=*/100, 0});
  const int fc = w.AddFactory(
      1, 9, 5, {0, 0, /*water=*/0, 0});  // explodes at the end of turn 1
  w.AddFactory(1, 9, 10, {0, 0, /*water=*/100, 0});
  Game g = w.Build();
  Step(g, {MakeFactoryEntry(f0, FactoryAction::kWater)});
  // Turn 1: seeds (7,4..6) touch factory fc: grow = 9, cost 1.
  ASSERT_EQ(g.FindFactory(1, fc), nullptr);
  EXPECT_EQ(Lichen(g, 7, 5), 0);
  EXPECT_EQ(F(g, 0, f0).cargo.water, 98);
  EXPECT_EQ(Rubble(g, 8, 5), 50);
  const StepResult r = Step(g, {MakeFactoryEntry(f0, FactoryAction::kWater)});
  // Turn 2: fc is gone (its tiles only carry rubble): grow = 12, cost 2.
  EXPECT_EQ(Lichen(g, 7, 5), 1);
  EXPECT_EQ(Lichen(g, 3, 5), 2);
  EXPECT_EQ(Lichen(g, 8, 5), 0);  // rubble 50
  EXPECT_EQ(F(g, 0, f0).cargo.water, 98 - 2 - 1);
  EXPECT_EQ(r.rewards[0], 9 * 2 + 3);
}

TEST(EpisodeTest, GameEndsWhenRealEnvStepsReachesTheEpisodeLength) {
  for (const int turn : {998, 999}) {
    StateBuilder w(kSize, turn);
    const auto [f0, f1] = AddStandardFactories(w);
    w.SetLichen(6, 6, 10, f1);
    Game g = w.Build();
    const StepResult r = Step(g);
    EXPECT_EQ(r.done, turn == 999);
    EXPECT_FALSE(r.failed[0] || r.failed[1]);
    EXPECT_EQ(r.rewards[0], 0);
    EXPECT_EQ(r.rewards[1], 9);
  }
}

}  // namespace
}  // namespace luxrl::lux
