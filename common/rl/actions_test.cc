// Tests of the per-cell action decoding and the invalid-action masks
// (actions.h):
//  (a) every mask rule on small hand-built states, for either player;
//  (b) decoding: every choice decodes to the documented Lux vector (and
//      back), DecodeActions per player, skip_unchanged_queue;
//  (b') encoding engine actions back to choices: every mapping of
//      EncodeRobotAction, EncodeActions' entries and queue fronts;
//  (c) property tests on random main-phase states from random games: every
//      allowed action, decoded and stepped (both players at once), is
//      accepted and executed; every forbidden action is invalid or pointless
//      as the rules say; encoding the decoded choices gives them back.
// Hand-built states are 12x12 at main-phase turn 30 (night: no solar charge).

#include "common/rl/actions.h"

#include <algorithm>
#include <array>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <initializer_list>
#include <optional>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "common/lux/action.h"
#include "common/lux/config.h"
#include "common/lux/game.h"
#include "common/lux/state.h"
#include "common/lux/testing/random_game.h"
#include "common/lux/testing/state_builder.h"
#include "common/rl/spec.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::rl {
namespace {

using lux::Cargo;
using lux::Game;
using lux::State;
using lux::Unit;
using lux::UnitAction;
using lux::UnitType;
using lux::testing::StateBuilder;
using Queue = std::vector<UnitAction>;

constexpr int kSize = 12;
constexpr int kNight = 30;
constexpr UnitType kLight = UnitType::kLight;
constexpr UnitType kHeavy = UnitType::kHeavy;

// Move-direction component indices and transfer-direction component indices.
constexpr int kMUp = 0, kMRight = 1, kMDown = 2, kMLeft = 3;
constexpr int kTCenter = 0, kTUp = 1, kTRight = 2, kTDown = 3, kTLeft = 4;
constexpr int kRIce = 0, kROre = 1, kRPower = 2;

Spec MakeSpec(int size) {
  absl::StatusOr<Spec> spec = Spec::Create(size, DefaultFeatureNames());
  if (!spec.ok()) {
    ADD_FAILURE() << spec.status();
    std::abort();
  }
  return *std::move(spec);
}

// The bits of one component of a robot mask, shifted down to bit 0.
uint32_t Comp(uint32_t mask, RobotComponent c) {
  const int i = static_cast<int>(c);
  return (mask >> kRobotComponentOffset[i]) &
         ((1u << kRobotComponentSize[i]) - 1u);
}
uint32_t Types(uint32_t mask) { return Comp(mask, RobotComponent::kType); }
uint32_t Bits(std::initializer_list<int> bits) {
  uint32_t m = 0;
  for (int b : bits) m |= 1u << b;
  return m;
}
constexpr uint32_t kAllAmounts = 0xF;

Cargo MakeCargo(int ice, int ore, int water = 0, int metal = 0) {
  Cargo c;
  c.ice = ice;
  c.ore = ore;
  c.water = water;
  c.metal = metal;
  return c;
}

int Cell(int x, int y, int size = kSize) { return y * size + x; }

// The paper's masks (section 3); the extra "pointless" rules have their own
// tests (PointlessMaskTest).
constexpr MaskOptions kPaperMasks{/*forbid_pointless=*/false};

ActionMasks Masks(const Game& game, int player,
                  const MaskOptions& options = kPaperMasks) {
  ActionMasks m;
  ComputeMasks(MakeSpec(game.state().board.size), game, player, m, options);
  return m;
}

// Robot mask of the unit at (x, y) for `player`.
uint32_t RobotMaskAt(const Game& game, int player, int x, int y) {
  return Masks(game, player).robot[Cell(x, y, game.state().board.size)];
}
uint8_t FactoryMaskAt(const Game& game, int player, int x, int y) {
  return Masks(game, player).factory[Cell(x, y, game.state().board.size)];
}

// ---------------------------------------------------------------------------
// (a) Mask rules, for either player (the parameter is the player under test).

class MaskTest : public ::testing::TestWithParam<int> {
 protected:
  int me() const { return GetParam(); }
  int opp() const { return 1 - GetParam(); }
};

INSTANTIATE_TEST_SUITE_P(BothPlayers, MaskTest, ::testing::Values(0, 1),
                         [](const auto& info) {
                           return "player_" + std::to_string(info.param);
                         });

TEST_P(MaskTest, OnlyOwnRobotAndFactoryCentreCellsHaveBits) {
  StateBuilder w(kSize, kNight);
  w.AddFactory(me(), 3, 3);
  w.AddFactory(opp(), 8, 3);
  w.AddUnit(me(), kLight, 8, 8, 50);
  w.AddUnit(me(), kHeavy, 4, 4, 500);  // on its own factory
  w.AddUnit(opp(), kLight, 2, 9, 50);
  w.AddUnit(opp(), kHeavy, 8, 4, 500);
  const Game g = w.Build();
  const ActionMasks m = Masks(g, me());
  ASSERT_EQ(m.robot.size(), static_cast<size_t>(kSize * kSize));
  ASSERT_EQ(m.factory.size(), static_cast<size_t>(kSize * kSize));
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) {
      const bool robot = (x == 8 && y == 8) || (x == 4 && y == 4);
      EXPECT_EQ(m.robot[Cell(x, y)] != 0, robot) << x << "," << y;
      EXPECT_EQ(m.factory[Cell(x, y)] != 0, x == 3 && y == 3) << x << "," << y;
    }
  }
  // The opponent's masks mark the opponent's things only.
  const ActionMasks o = Masks(g, opp());
  EXPECT_NE(o.robot[Cell(2, 9)], 0u);
  EXPECT_NE(o.robot[Cell(8, 4)], 0u);
  EXPECT_EQ(o.robot[Cell(8, 8)], 0u);
  EXPECT_NE(o.factory[Cell(8, 3)], 0u);
  EXPECT_EQ(o.factory[Cell(3, 3)], 0u);
}

TEST_P(MaskTest, NoopAndAmountsAreAlwaysAllowed) {
  StateBuilder w(kSize, kNight);
  w.AddUnit(me(), kLight, 5, 5, /*power=*/0);
  w.AddUnit(me(), kHeavy, 9, 9, /*power=*/0);
  w.AddUnit(opp(), kLight, 9, 8, 50);  // above the heavy
  const Game g = w.Build();
  const uint32_t light = RobotMaskAt(g, me(), 5, 5);
  EXPECT_EQ(Types(light), Bits({kRobotNoop}));
  EXPECT_EQ(Comp(light, RobotComponent::kAmount), kAllAmounts);
  EXPECT_EQ(light,
            Bits({kRobotNoop}) | (kAllAmounts << kRobotComponentOffset[3]));
  const uint32_t heavy = RobotMaskAt(g, me(), 9, 9);
  EXPECT_EQ(Types(heavy), Bits({kRobotNoop}));
  EXPECT_EQ(Comp(heavy, RobotComponent::kAmount), kAllAmounts);
  // Component rules still apply to the direction bits (a unit above), the type
  // is forbidden.
  EXPECT_EQ(Comp(heavy, RobotComponent::kTransferDirection), Bits({kTUp}));
}

TEST_P(MaskTest, EverythingButNoopNeedsMoreThanTheQueueCost) {
  // On an own factory tile, with ice: transfer (to the factory) and pickup
  // are possible; moves cost 1 (light) / 20 (heavy).
  for (UnitType type : {kLight, kHeavy}) {
    const int qc = type == kLight ? 1 : 10;
    for (int power : {0, qc - 1, qc, qc + 1}) {
      if (power < 0) continue;
      StateBuilder w(kSize, kNight);
      w.AddFactory(me(), 3, 3);
      w.AddUnit(me(), type, 4, 3, power, {}, MakeCargo(10, 0, 0, 0));
      const Game g = w.Build();
      const uint32_t m = RobotMaskAt(g, me(), 4, 3);
      SCOPED_TRACE(testing::Message()
                   << "type " << static_cast<int>(type) << " power " << power);
      if (power <= qc) {
        EXPECT_EQ(Types(m), Bits({kRobotNoop}));
      } else {
        EXPECT_EQ(Types(m), Bits({kRobotNoop, kRobotTransfer, kRobotPickup}));
      }
      EXPECT_EQ(Comp(m, RobotComponent::kAmount), kAllAmounts);
    }
  }
}

TEST_P(MaskTest, MoveOffTheMapIsForbidden) {
  StateBuilder w(kSize, kNight);
  w.AddUnit(me(), kLight, 0, 0, 100);
  w.AddUnit(me(), kLight, kSize - 1, kSize - 1, 100);
  w.AddUnit(me(), kLight, 0, 6, 100);
  const Game g = w.Build();
  uint32_t m = RobotMaskAt(g, me(), 0, 0);
  EXPECT_EQ(Comp(m, RobotComponent::kMoveDirection), Bits({kMRight, kMDown}));
  EXPECT_TRUE(Types(m) & Bits({kRobotMove}));
  m = RobotMaskAt(g, me(), kSize - 1, kSize - 1);
  EXPECT_EQ(Comp(m, RobotComponent::kMoveDirection), Bits({kMUp, kMLeft}));
  m = RobotMaskAt(g, me(), 0, 6);
  EXPECT_EQ(Comp(m, RobotComponent::kMoveDirection),
            Bits({kMUp, kMRight, kMDown}));
}

TEST_P(MaskTest, MoveIntoAnOpponentFactoryIsForbiddenIntoAnOwnOneAllowed) {
  StateBuilder w(kSize, kNight);
  w.AddFactory(me(), 3, 3);             // tiles x 2..4
  w.AddFactory(opp(), 8, 3);            // tiles x 7..9
  w.AddUnit(me(), kLight, 5, 3, 100);   // left: own factory
  w.AddUnit(me(), kHeavy, 6, 2, 1000);  // right: opponent factory
  w.AddUnit(me(), kLight, 8, 5, 100);   // up: opponent factory
  const Game g = w.Build();
  EXPECT_EQ(Comp(RobotMaskAt(g, me(), 5, 3), RobotComponent::kMoveDirection),
            Bits({kMUp, kMRight, kMDown, kMLeft}));
  EXPECT_EQ(Comp(RobotMaskAt(g, me(), 6, 2), RobotComponent::kMoveDirection),
            Bits({kMUp, kMDown, kMLeft}));
  EXPECT_EQ(Comp(RobotMaskAt(g, me(), 8, 5), RobotComponent::kMoveDirection),
            Bits({kMRight, kMDown, kMLeft}));
}

TEST_P(MaskTest, MoveNeedsMoreThanMoveCostPlusQueueCost) {
  // Light: cost = floor(1 + 0.05 * rubble): up 0 -> 1, right 60 -> 4,
  // down 19 -> 1, left 100 -> 6. Allowed iff power > cost + 1.
  const std::vector<std::pair<int, uint32_t>> light_cases = {
      {2, 0},
      {3, Bits({kMUp, kMDown})},
      {5, Bits({kMUp, kMDown})},
      {6, Bits({kMUp, kMRight, kMDown})},
      {7, Bits({kMUp, kMRight, kMDown})},
      {8, Bits({kMUp, kMRight, kMDown, kMLeft})},
  };
  for (const auto& [power, expected] : light_cases) {
    StateBuilder w(kSize, kNight);
    w.AddUnit(me(), kLight, 5, 5, power);
    w.SetRubble(6, 5, 60);
    w.SetRubble(5, 6, 19);
    w.SetRubble(4, 5, 100);
    const Game g = w.Build();
    const uint32_t m = RobotMaskAt(g, me(), 5, 5);
    EXPECT_EQ(Comp(m, RobotComponent::kMoveDirection), expected)
        << "power " << power;
    EXPECT_EQ((Types(m) >> kRobotMove) & 1, expected != 0 ? 1u : 0u)
        << "power " << power;
  }
  // Heavy: cost = 20 + rubble; right rubble 30 -> 50; allowed iff power > 60.
  for (int power : {60, 61}) {
    StateBuilder w(kSize, kNight);
    w.AddUnit(me(), kHeavy, 5, 5, power);
    w.SetRubble(6, 5, 30);
    w.SetRubble(5, 4, 100);  // up: 120
    w.SetRubble(5, 6, 100);  // down
    w.SetRubble(4, 5, 100);  // left
    const Game g = w.Build();
    const uint32_t m = RobotMaskAt(g, me(), 5, 5);
    EXPECT_EQ(Comp(m, RobotComponent::kMoveDirection),
              power > 60 ? Bits({kMRight}) : 0u);
    EXPECT_EQ((Types(m) >> kRobotMove) & 1, power > 60 ? 1u : 0u);
  }
}

// Units next to own / opponent factories and units, for the transfer
// direction rules (see the comments).
Game TransferLayout(int me, int opp) {
  StateBuilder w(kSize, kNight);
  w.AddFactory(me, 3, 3);   // tiles 2..4 x 2..4
  w.AddFactory(opp, 8, 3);  // tiles 7..9 x 2..4
  // A at (5,3): up (5,2) own unit B, right (6,3) empty, down (5,4) opponent
  // unit C, left (4,3) own factory tile; centre: not on a factory.
  w.AddUnit(me, kLight, 5, 3, 100);
  w.AddUnit(me, kLight, 5, 2, 100);
  w.AddUnit(opp, kLight, 5, 4, 100);
  // D at (6,4): right (7,4) an opponent factory tile holding an opponent unit
  // E; up (6,3) empty; down (6,5) empty; left (5,4) unit C.
  w.AddUnit(me, kLight, 6, 4, 100);
  w.AddUnit(opp, kLight, 7, 4, 100);
  // F at (6,2): right (7,2) an opponent factory tile without a unit; left (5,2)
  // unit B; up (6,1) empty; down (6,3) empty.
  w.AddUnit(me, kLight, 6, 2, 100);
  // G on its own factory (4,4): centre allowed; up (4,3) and left (3,4) own
  // factory tiles; right (5,4) unit C; down (4,5) empty.
  w.AddUnit(me, kLight, 4, 4, 100);
  // H at (0,6): left off the map, all others empty.
  w.AddUnit(me, kLight, 0, 6, 100);
  return w.Build();
}

TEST_P(MaskTest, TransferDirections) {
  const Game g = TransferLayout(me(), opp());
  const ActionMasks m = Masks(g, me());
  auto dirs = [&](int x, int y) {
    return Comp(m.robot[Cell(x, y)], RobotComponent::kTransferDirection);
  };
  EXPECT_EQ(dirs(5, 3), Bits({kTUp, kTDown, kTLeft}));
  EXPECT_EQ(dirs(6, 4), Bits({kTRight, kTLeft}));
  EXPECT_EQ(dirs(6, 2), Bits({kTLeft}));
  EXPECT_EQ(dirs(4, 4), Bits({kTCenter, kTUp, kTRight, kTLeft}));
  EXPECT_EQ(dirs(0, 6), 0u);
  // With power 100 (resource power allowed), the transfer type follows the
  // directions.
  EXPECT_TRUE(Types(m.robot[Cell(5, 3)]) & Bits({kRobotTransfer}));
  EXPECT_FALSE(Types(m.robot[Cell(0, 6)]) & Bits({kRobotTransfer}));
}

TEST_P(MaskTest, TransferResources) {
  struct Case {
    int power;
    Cargo cargo;
    uint32_t resources;
  };
  const std::vector<Case> cases = {
      {4, {}, 0u},
      {5, {}, Bits({kRPower})},
      {4, MakeCargo(1, 0, 0, 0), Bits({kRIce})},
      {4, MakeCargo(0, 3, 0, 0), Bits({kROre})},
      {100, MakeCargo(7, 2, 5, 5), Bits({kRIce, kROre, kRPower})},
      {4, MakeCargo(0, 0, 5, 5),
       0u},  // water and metal are not in the action space
  };
  for (const Case& c : cases) {
    StateBuilder w(kSize, kNight);
    w.AddUnit(me(), kLight, 5, 5, c.power, {}, c.cargo);
    w.AddUnit(me(), kLight, 5, 6, 50);  // a receiver below
    const Game g = w.Build();
    const uint32_t m = RobotMaskAt(g, me(), 5, 5);
    SCOPED_TRACE(testing::Message()
                 << "power " << c.power << " ice " << c.cargo.ice);
    EXPECT_EQ(Comp(m, RobotComponent::kResource), c.resources);
    EXPECT_EQ(Comp(m, RobotComponent::kTransferDirection), Bits({kTDown}));
    EXPECT_EQ((Types(m) >> kRobotTransfer) & 1, c.resources != 0 ? 1u : 0u);
  }
}

TEST_P(MaskTest, TransferTypeNeedsADirectionAndAResource) {
  // Resources but no direction (alone, off any factory).
  {
    StateBuilder w(kSize, kNight);
    w.AddUnit(me(), kHeavy, 5, 5, 1000, {}, MakeCargo(100, 100, 0, 0));
    const Game g = w.Build();
    const uint32_t m = RobotMaskAt(g, me(), 5, 5);
    EXPECT_EQ(Comp(m, RobotComponent::kResource),
              Bits({kRIce, kROre, kRPower}));
    EXPECT_EQ(Comp(m, RobotComponent::kTransferDirection), 0u);
    EXPECT_FALSE(Types(m) & Bits({kRobotTransfer}));
  }
  // A direction but no resource (power 4, empty cargo).
  {
    StateBuilder w(kSize, kNight);
    w.AddUnit(me(), kLight, 5, 5, 4);
    w.AddUnit(opp(), kLight, 4, 5, 4);
    const Game g = w.Build();
    const uint32_t m = RobotMaskAt(g, me(), 5, 5);
    EXPECT_EQ(Comp(m, RobotComponent::kTransferDirection), Bits({kTLeft}));
    EXPECT_EQ(Comp(m, RobotComponent::kResource), 0u);
    EXPECT_FALSE(Types(m) & Bits({kRobotTransfer}));
  }
}

TEST_P(MaskTest, PickupOnlyOnAnOwnFactory) {
  StateBuilder w(kSize, kNight);
  w.AddFactory(me(), 3, 3);
  w.AddFactory(opp(), 8, 8);
  w.AddUnit(me(), kLight, 3, 3, 10);  // centre
  w.AddUnit(me(), kLight, 2, 4, 10);  // corner tile
  w.AddUnit(me(), kLight, 5, 3, 10);  // next to it
  w.AddUnit(me(), kHeavy, 2, 2, 10);  // on the factory, power == queue cost
  w.AddUnit(me(), kLight, 8, 8,
            100);  // on the opponent's factory (unreachable in play)
  const Game g = w.Build();
  const ActionMasks m = Masks(g, me());
  auto pickup = [&](int x, int y) {
    return (Types(m.robot[Cell(x, y)]) >> kRobotPickup) & 1;
  };
  EXPECT_EQ(pickup(3, 3), 1u);
  EXPECT_EQ(pickup(2, 4), 1u);
  EXPECT_EQ(pickup(5, 3), 0u);
  EXPECT_EQ(pickup(2, 2), 0u);
  EXPECT_EQ(pickup(8, 8), 0u);
  // Not on an own factory: no transfer to the centre either.
  EXPECT_EQ(Comp(m.robot[Cell(8, 8)], RobotComponent::kTransferDirection) & 1u,
            0u);
  EXPECT_EQ(Comp(m.robot[Cell(3, 3)], RobotComponent::kTransferDirection) & 1u,
            1u);
}

// The default masks also forbid legal actions that cannot help.
using PointlessMaskTest = MaskTest;
INSTANTIATE_TEST_SUITE_P(BothPlayers, PointlessMaskTest,
                         ::testing::Values(0, 1), [](const auto& info) {
                           return "player_" + std::to_string(info.param);
                         });

TEST_P(PointlessMaskTest, NoTransferOntoAnOpponentRobot) {
  const Game g = TransferLayout(me(), opp());
  const ActionMasks m = Masks(g, me(), MaskOptions{});
  auto dirs = [&](int x, int y) {
    return Comp(m.robot[Cell(x, y)], RobotComponent::kTransferDirection);
  };
  EXPECT_EQ(dirs(5, 3), Bits({kTUp, kTLeft}));  // not down: opponent C
  // Right is an opponent factory tile with an opponent unit, left unit C.
  EXPECT_EQ(dirs(6, 4), 0u);
  EXPECT_FALSE(Types(m.robot[Cell(6, 4)]) & Bits({kRobotTransfer}));
  EXPECT_EQ(dirs(6, 2), Bits({kTLeft}));                  // own unit B
  EXPECT_EQ(dirs(4, 4), Bits({kTCenter, kTUp, kTLeft}));  // not C
}

TEST_P(PointlessMaskTest, NoAmountThatMovesNothing) {
  constexpr uint32_t k50 = 1u << 1, k75 = 1u << 2, k95 = 1u << 3;
  struct Case {
    int power;
    int ice;
    uint32_t resources, amounts;
  };
  const std::vector<Case> cases = {
      {4, 1, 0u, kAllAmounts},  // 95 % of 1 is 0: no resource, no transfer
      {4, 2, Bits({kRIce}), k50 | k75 | k95},  // 25 % of 2 or 3 is 0
      {4, 3, Bits({kRIce}), k50 | k75 | k95},
      {4, 4, Bits({kRIce}), kAllAmounts},               // 25 % of 4 is 1
      {5, 0, Bits({kRPower}), kAllAmounts},             // 25 % of 5 power is 1
      {5, 2, Bits({kRIce, kRPower}), k50 | k75 | k95},  // for every resource
      {100, 1, Bits({kRPower}), kAllAmounts},           // ice 1 is no resource
  };
  for (const Case& c : cases) {
    StateBuilder w(kSize, kNight);
    w.AddUnit(me(), kLight, 5, 5, c.power, {}, MakeCargo(c.ice, 0, 0, 0));
    w.AddUnit(me(), kLight, 5, 6, 50);  // a receiver below
    const Game g = w.Build();
    const uint32_t m = Masks(g, me(), MaskOptions{}).robot[Cell(5, 5)];
    SCOPED_TRACE(testing::Message() << "power " << c.power << " ice " << c.ice);
    EXPECT_EQ(Comp(m, RobotComponent::kResource), c.resources);
    EXPECT_EQ(Comp(m, RobotComponent::kAmount), c.amounts);
    EXPECT_EQ((Types(m) >> kRobotTransfer) & 1, c.resources != 0 ? 1u : 0u);
    // Every allowed (amount, resource) pair decodes to a positive amount.
    for (int r = 0; r < kTransferResources; ++r) {
      if (!((Comp(m, RobotComponent::kResource) >> r) & 1)) continue;
      for (int k = 0; k < kTransferAmounts; ++k) {
        if (!((Comp(m, RobotComponent::kAmount) >> k) & 1)) continue;
        const RobotChoice choice{kRobotTransfer, 0, kTDown,
                                 static_cast<int8_t>(k),
                                 static_cast<int8_t>(r)};
        const std::optional<lux::UnitAction> a = DecodeRobotChoice(
            MakeSpec(g.state().board.size), g, *g.UnitAt(5, 5), choice);
        ASSERT_TRUE(a.has_value());
        EXPECT_GT(a->amount, 0) << "amount " << k << " resource " << r;
      }
    }
  }
}

TEST_P(PointlessMaskTest, NoPickupWithAFullBattery) {
  StateBuilder w(kSize, kNight);
  w.AddFactory(me(), 3, 3);
  w.AddUnit(me(), kLight, 3, 3, 150);  // light battery capacity 150
  w.AddUnit(me(), kLight, 2, 3, 149);
  w.AddUnit(me(), kHeavy, 4, 4, 3000);  // heavy battery capacity 3000
  const Game g = w.Build();
  const ActionMasks m = Masks(g, me(), MaskOptions{});
  auto pickup = [&](int x, int y) {
    return (Types(m.robot[Cell(x, y)]) >> kRobotPickup) & 1;
  };
  EXPECT_EQ(pickup(3, 3), 0u);
  EXPECT_EQ(pickup(2, 3), 1u);
  EXPECT_EQ(pickup(4, 4), 0u);
  // The paper's masks allow all three.
  const ActionMasks paper = Masks(g, me());
  EXPECT_NE(Types(paper.robot[Cell(3, 3)]) & Bits({kRobotPickup}), 0u);
  EXPECT_NE(Types(paper.robot[Cell(4, 4)]) & Bits({kRobotPickup}), 0u);
}

TEST_P(MaskTest, DigNeedsSomethingToDigNoFactoryAndPower) {
  struct Tile {
    int x, y;
    bool allowed;
  };
  StateBuilder w(kSize, kNight);
  w.AddFactory(me(), 3, 3);
  w.AddFactory(opp(), 9, 9);
  w.SetIce(4, 4);  // under the own factory (hand-built): the factory rule wins
  w.SetRubble(6, 1, 1);
  w.SetLichen(6, 3, 5, /*strain=*/w.state().factories[opp()][0].id);
  w.SetLichen(6, 5, 1, /*strain=*/w.state().factories[me()][0].id);
  w.SetIce(6, 7);
  w.SetOre(6, 9);
  const std::vector<Tile> tiles = {{4, 4, false}, {2, 2, false}, {6, 1, true},
                                   {6, 3, true},  {6, 5, true},  {6, 7, true},
                                   {6, 9, true},  {0, 11, false}};
  for (const Tile& t : tiles) w.AddUnit(me(), kLight, t.x, t.y, 100);
  const Game g = w.Build();
  const ActionMasks m = Masks(g, me());
  for (const Tile& t : tiles) {
    EXPECT_EQ((Types(m.robot[Cell(t.x, t.y)]) >> kRobotDig) & 1,
              t.allowed ? 1u : 0u)
        << t.x << "," << t.y;
  }
  // Power: light needs power - 1 > 5, heavy power - 10 > 60.
  for (auto [type, power, allowed] :
       std::vector<std::tuple<UnitType, int, bool>>{{kLight, 6, false},
                                                    {kLight, 7, true},
                                                    {kHeavy, 70, false},
                                                    {kHeavy, 71, true}}) {
    StateBuilder w2(kSize, kNight);
    w2.SetRubble(5, 5, 50);
    w2.AddUnit(me(), type, 5, 5, power);
    const Game g2 = w2.Build();
    EXPECT_EQ((Types(RobotMaskAt(g2, me(), 5, 5)) >> kRobotDig) & 1,
              allowed ? 1u : 0u)
        << "power " << power;
  }
}

TEST_P(MaskTest, SelfDestructNeedsPowerAboveItsCost) {
  for (auto [type, power, allowed] :
       std::vector<std::tuple<UnitType, int, bool>>{{kLight, 11, false},
                                                    {kLight, 12, true},
                                                    {kHeavy, 110, false},
                                                    {kHeavy, 111, true}}) {
    StateBuilder w(kSize, kNight);
    w.AddUnit(me(), type, 5, 5, power);
    const Game g = w.Build();
    EXPECT_EQ((Types(RobotMaskAt(g, me(), 5, 5)) >> kRobotSelfDestruct) & 1,
              allowed ? 1u : 0u)
        << "power " << power;
  }
}

TEST_P(MaskTest, FactoryBuildsNeedMetalAndPower) {
  struct Case {
    int metal, power;
    bool light, heavy;
  };
  const std::vector<Case> cases = {
      {9, 10000, false, false}, {10, 49, false, false},  {10, 50, true, false},
      {99, 500, true, false},   {100, 499, true, false}, {100, 500, true, true},
      {0, 0, false, false},
  };
  for (const Case& c : cases) {
    StateBuilder w(kSize, kNight);
    w.AddFactory(me(), 5, 5, MakeCargo(0, 0, /*water=*/0, c.metal), c.power);
    const Game g = w.Build();
    const uint8_t m = FactoryMaskAt(g, me(), 5, 5);
    SCOPED_TRACE(testing::Message()
                 << "metal " << c.metal << " power " << c.power);
    EXPECT_EQ(m & 1, 1);  // NOOP
    EXPECT_EQ((m >> kFactoryBuildLight) & 1, c.light ? 1 : 0);
    EXPECT_EQ((m >> kFactoryBuildHeavy) & 1, c.heavy ? 1 : 0);
    EXPECT_EQ((m >> kFactoryWater) & 1, 0);  // water 0
  }
}

TEST_P(MaskTest, WaterNeedsMoreThanTheOwnedLichenCostPlusOne) {
  struct Case {
    int water;
    int owned;      // tiles with this factory's strain
    int other_own;  // tiles with the team's other factory's strain
    int opponent;   // tiles with the opponent's strain
    bool allowed;
  };
  const std::vector<Case> cases = {
      {0, 0, 0, 0, false},  {1, 0, 0, 0, false},  {2, 0, 0, 0, true},
      {2, 10, 0, 0, false}, {3, 10, 0, 0, true},  {3, 11, 0, 0, false},
      {4, 11, 0, 0, true},  {2, 0, 30, 30, true}, {3, 20, 40, 40, false},
  };
  for (const Case& c : cases) {
    StateBuilder w(24, kNight);
    w.AddFactory(me(), 3, 3, MakeCargo(0, 0, c.water));
    w.AddFactory(me(), 20, 3, MakeCargo(0, 0, 100));
    w.AddFactory(opp(), 3, 20, MakeCargo(0, 0, 100));
    const int mine = w.state().factories[me()][0].id;
    const int other = w.state().factories[me()][1].id;
    const int theirs = w.state().factories[opp()][0].id;
    int k = 0;
    auto place = [&](int count, int strain) {
      for (int i = 0; i < count; ++i, ++k)
        w.SetLichen(6 + k % 12, 6 + k / 12, 10, strain);
    };
    place(c.owned, mine);
    place(c.other_own, other);
    place(c.opponent, theirs);
    const Game g = w.Build();
    const uint8_t m = FactoryMaskAt(g, me(), 3, 3);
    EXPECT_EQ((m >> kFactoryWater) & 1, c.allowed ? 1 : 0)
        << "water " << c.water << " owned " << c.owned;
  }
}

TEST_P(MaskTest, WaterNeedsTheCachedGrowSetToBeAffordable) {
  // The engine validates watering with the factory's cached grow set:
  // ceil(35 / 10) = 4.
  for (auto [water, allowed] :
       std::vector<std::pair<int, bool>>{{3, false}, {4, true}}) {
    StateBuilder w(kSize, kNight);
    w.AddFactory(me(), 5, 5, MakeCargo(0, 0, water));
    for (int i = 0; i < 35; ++i)
      w.factory(me(), 0).grow_lichen_positions.push_back(i);
    const Game g = w.Build();
    EXPECT_EQ((FactoryMaskAt(g, me(), 5, 5) >> kFactoryWater) & 1,
              allowed ? 1 : 0)
        << "water " << water;
  }
}

TEST_P(MaskTest, MasksMatchInAMirroredState) {
  // The same situation for both teams, mirrored left/right: the masks mirror
  // too.
  StateBuilder w(kSize, kNight);
  w.AddFactory(me(), 2, 5, MakeCargo(0, 0, 50, 100), 600);
  w.AddFactory(opp(), 9, 5, MakeCargo(0, 0, 50, 100), 600);
  w.AddUnit(me(), kHeavy, 3, 5, 200, {}, MakeCargo(20, 0, 0, 0));
  w.AddUnit(opp(), kHeavy, 8, 5, 200, {}, MakeCargo(20, 0, 0, 0));
  w.AddUnit(me(), kLight, 5, 2, 30);
  w.AddUnit(opp(), kLight, 6, 2, 30);
  w.SetRubble(5, 1, 40);
  w.SetRubble(6, 1, 40);
  const Game g = w.Build();
  const ActionMasks a = Masks(g, me());
  const ActionMasks b = Masks(g, opp());
  auto mirror_move = [](uint32_t m) {  // swap right/left
    uint32_t d = Comp(m, RobotComponent::kMoveDirection);
    return (d & 0b0101) | ((d & 0b0010) << 2) | ((d & 0b1000) >> 2);
  };
  auto mirror_tdir = [](uint32_t m) {
    uint32_t d = Comp(m, RobotComponent::kTransferDirection);
    return (d & 0b01011) | ((d & 0b00100) << 2) | ((d & 0b10000) >> 2);
  };
  for (auto [x, y] : std::vector<std::pair<int, int>>{{3, 5}, {5, 2}}) {
    const uint32_t ma = a.robot[Cell(x, y)];
    const uint32_t mb = b.robot[Cell(kSize - 1 - x, y)];
    EXPECT_EQ(Types(ma), Types(mb));
    EXPECT_EQ(mirror_move(ma), Comp(mb, RobotComponent::kMoveDirection));
    EXPECT_EQ(mirror_tdir(ma), Comp(mb, RobotComponent::kTransferDirection));
    EXPECT_EQ(Comp(ma, RobotComponent::kResource),
              Comp(mb, RobotComponent::kResource));
  }
  EXPECT_EQ(a.factory[Cell(2, 5)], b.factory[Cell(9, 5)]);
  EXPECT_EQ(a.factory[Cell(2, 5)], Bits({kFactoryNoop, kFactoryBuildLight,
                                         kFactoryBuildHeavy, kFactoryWater}));
}

TEST_P(MaskTest, AllowedWaterCanStillBeSkippedWithTheFreshGrowSet) {
  // The documented exception: validation uses the cached grow set (empty
  // here, as after FromState), execution the fresh one. Water 3, 9 owned
  // tiles: 3 - 1 > ceil(9 / 10) and ceil(0 / 10) <= 3, so watering is
  // allowed. The fresh grow set is the 12 seeds, the 7 owned tiles off the
  // seeds and the 15 empty tiles next to the owned lichen (>= 20): 34 tiles,
  // cost 4 > 3, so the engine skips the watering at execution.
  StateBuilder w(kSize, kNight);
  const int id = w.AddFactory(me(), 5, 5, MakeCargo(0, 0, /*water=*/3));
  for (int x = 7; x <= 11; ++x) w.SetLichen(x, 5, 30, id);
  for (int y = 7; y <= 10; ++y) w.SetLichen(5, y, 30, id);
  Game g = w.Build();
  ASSERT_EQ((FactoryMaskAt(g, me(), 5, 5) >> kFactoryWater) & 1, 1);
  const Spec spec = MakeSpec(kSize);
  std::vector<RobotChoice> robot(spec.num_cells());
  std::vector<int8_t> factory(spec.num_cells(), kFactoryNoop);
  factory[Cell(5, 5)] = kFactoryWater;
  lux::JointAction joint;
  joint[me()] = DecodeActions(spec, g, me(), robot.data(), factory.data());
  ASSERT_EQ(joint[me()].main.entries.size(), 1u);
  const int64_t lichen_before = g.state().stats[me()].generation.lichen;
  g.Step(joint);
  const lux::Factory& f = *g.FindFactory(me(), id);
  EXPECT_EQ(f.grow_lichen_positions.size(), 34u);
  EXPECT_EQ(f.cargo.water, 2);  // not watered: only the upkeep
  EXPECT_EQ(g.state().stats[me()].generation.lichen, lichen_before);
  EXPECT_EQ(g.state().board.lichen[g.state().board.Index(7, 5)], 29);
  // Next turn the cached set is the fresh one: now forbidden (and invalid).
  EXPECT_EQ((FactoryMaskAt(g, me(), 5, 5) >> kFactoryWater) & 1, 0);
}

// ---------------------------------------------------------------------------
// (b) Decoding.

// The documented vector of a choice, computed independently of actions.cc.
std::optional<std::array<int64_t, 6>> Documented(const RobotChoice& c,
                                                 const Unit& u,
                                                 const lux::EnvConfig& config) {
  switch (c.type) {
    case kRobotNoop:
      return std::nullopt;
    case kRobotMove:
      return std::array<int64_t, 6>{0, c.move_direction + 1, 0, 0, 0, 1};
    case kRobotTransfer: {
      const int res = std::array<int, 3>{0, 1, 4}[c.resource];
      const double frac =
          std::array<double, 4>{0.25, 0.5, 0.75, 0.95}[c.amount];
      const int held = res == 0   ? u.cargo.ice
                       : res == 1 ? u.cargo.ore
                                  : u.power;
      // floor(frac * held), with a guard against the binary representation of
      // 0.95 etc.
      const int64_t amount =
          static_cast<int64_t>(std::floor(frac * held + 1e-9));
      return std::array<int64_t, 6>{1, c.transfer_direction, res, amount, 0, 1};
    }
    case kRobotPickup:
      return std::array<int64_t, 6>{
          2, 0, 4, config.Robot(u.type).battery_capacity - u.power, 0, 1};
    case kRobotDig:
      return std::array<int64_t, 6>{3, 0, 0, 0, 0, 1};
    case kRobotSelfDestruct:
      return std::array<int64_t, 6>{4, 0, 0, 0, 0, 1};
  }
  return std::nullopt;
}

std::array<int64_t, 6> Vec(const UnitAction& a) {
  return {a.type, a.direction, a.resource, a.amount, a.repeat, a.n};
}

// The inverse of decoding (for round trips): the choice a Lux one-action queue
// came from, with the components that the type does not use set to 0. The
// amount index is the one whose decoded amount matches.
std::optional<RobotChoice> Encode(const UnitAction& a, const Unit& u,
                                  const lux::EnvConfig& config) {
  RobotChoice c;
  switch (a.type) {
    case 0:
      c.type = kRobotMove;
      c.move_direction = static_cast<int8_t>(a.direction - 1);
      return c;
    case 1: {
      c.type = kRobotTransfer;
      c.transfer_direction = static_cast<int8_t>(a.direction);
      c.resource = static_cast<int8_t>(a.resource == 4 ? 2 : a.resource);
      const int held = a.resource == 0   ? u.cargo.ice
                       : a.resource == 1 ? u.cargo.ore
                                         : u.power;
      for (int8_t k = 0; k < kTransferAmounts; ++k) {
        if (held * std::array<int, 4>{25, 50, 75, 95}[k] / 100 == a.amount) {
          c.amount = k;
          return c;
        }
      }
      return std::nullopt;
    }
    case 2:
      if (a.resource != 4 ||
          a.amount != config.Robot(u.type).battery_capacity - u.power) {
        return std::nullopt;
      }
      c.type = kRobotPickup;
      return c;
    case 3:
      c.type = kRobotDig;
      return c;
    case 4:
      c.type = kRobotSelfDestruct;
      return c;
  }
  return std::nullopt;
}

// The choice with the components its type does not use zeroed.
RobotChoice Canonical(RobotChoice c) {
  if (c.type != kRobotMove) c.move_direction = 0;
  if (c.type != kRobotTransfer)
    c.transfer_direction = c.amount = c.resource = 0;
  return c;
}

TEST(DecodeTest, EveryChoiceDecodesToTheDocumentedVectorAndBack) {
  StateBuilder w(kSize, kNight);
  w.AddUnit(0, kLight, 5, 5, 150, {}, MakeCargo(100, 7, 0, 0));
  w.AddUnit(1, kHeavy, 6, 6, 3000, {}, MakeCargo(1000, 1, 0, 0));
  w.AddUnit(0, kHeavy, 7, 7, 37, {}, MakeCargo(19, 20, 0, 0));
  w.AddUnit(1, kLight, 8, 8, 0);
  const Game g = w.Build();
  int decoded = 0;
  for (int p = 0; p < 2; ++p) {
    for (const Unit& u : g.state().units[p]) {
      for (int8_t t = 0; t < kRobotActionTypes; ++t) {
        for (int8_t md = 0; md < kMoveDirections; ++md) {
          for (int8_t td = 0; td < kTransferDirections; ++td) {
            for (int8_t am = 0; am < kTransferAmounts; ++am) {
              for (int8_t r = 0; r < kTransferResources; ++r) {
                const RobotChoice c{t, md, td, am, r};
                const std::optional<UnitAction> a =
                    DecodeRobotChoice(MakeSpec(g.state().board.size), g, u, c);
                const auto expected = Documented(c, u, g.config());
                ASSERT_EQ(a.has_value(), expected.has_value());
                if (!a) continue;
                ++decoded;
                ASSERT_EQ(Vec(*a), *expected)
                    << "unit " << u.id << " choice " << int{t} << int{md}
                    << int{td} << int{am} << int{r};
                ASSERT_TRUE(lux::UnitVectorInSpace(
                    Vec(*a), g.config().max_transfer_amount));
                const std::optional<RobotChoice> back =
                    Encode(*a, u, g.config());
                ASSERT_TRUE(back.has_value());
                // Amount indices are ambiguous when two fractions floor to the
                // same amount.
                if (c.type == kRobotTransfer) {
                  const auto again = DecodeRobotChoice(
                      MakeSpec(g.state().board.size), g, u, *back);
                  ASSERT_TRUE(again.has_value());
                  EXPECT_EQ(*again, *a);
                } else {
                  EXPECT_EQ(*back, Canonical(c));
                }
              }
            }
          }
        }
      }
    }
  }
  EXPECT_EQ(decoded, 4 * (6 * 4 * 5 * 4 * 3 - 4 * 5 * 4 * 3));
}

TEST(DecodeTest, DocumentedExamples) {
  StateBuilder w(kSize, kNight);
  const int light =
      w.AddUnit(0, kLight, 5, 5, 150, {}, MakeCargo(100, 7, 0, 0));
  const int heavy = w.AddUnit(0, kHeavy, 6, 6, 40);
  const Game g = w.Build();
  const Unit& l = *g.FindUnit(0, light);
  const Unit& h = *g.FindUnit(0, heavy);
  auto dec = [&](const Unit& u, RobotChoice c) {
    return Vec(*DecodeRobotChoice(MakeSpec(g.state().board.size), g, u, c));
  };
  using V = std::array<int64_t, 6>;
  EXPECT_EQ(dec(l, {kRobotMove, 0, 0, 0, 0}), (V{0, 1, 0, 0, 0, 1}));
  EXPECT_EQ(dec(l, {kRobotMove, 3, 0, 0, 0}), (V{0, 4, 0, 0, 0, 1}));
  EXPECT_EQ(dec(l, {kRobotTransfer, 0, 2, 0, kRIce}), (V{1, 2, 0, 25, 0, 1}));
  EXPECT_EQ(dec(l, {kRobotTransfer, 0, 0, 3, kRIce}), (V{1, 0, 0, 95, 0, 1}));
  EXPECT_EQ(dec(l, {kRobotTransfer, 0, 4, 1, kROre}), (V{1, 4, 1, 3, 0, 1}));
  EXPECT_EQ(dec(l, {kRobotTransfer, 0, 1, 2, kRPower}),
            (V{1, 1, 4, 112, 0, 1}));
  EXPECT_EQ(dec(l, {kRobotTransfer, 0, 1, 3, kRPower}),
            (V{1, 1, 4, 142, 0, 1}));
  EXPECT_EQ(dec(l, {kRobotPickup, 0, 0, 0, 0}), (V{2, 0, 4, 0, 0, 1}));
  EXPECT_EQ(dec(h, {kRobotPickup, 0, 0, 0, 0}), (V{2, 0, 4, 2960, 0, 1}));
  EXPECT_EQ(dec(h, {kRobotDig, 2, 3, 1, 1}), (V{3, 0, 0, 0, 0, 1}));
  EXPECT_EQ(dec(h, {kRobotSelfDestruct, 2, 3, 1, 1}), (V{4, 0, 0, 0, 0, 1}));
  EXPECT_FALSE(DecodeRobotChoice(MakeSpec(g.state().board.size), g, l,
                                 {kRobotNoop, 1, 1, 1, 1})
                   .has_value());
}

TEST(DecodeTest, OutOfRangeChoicesAreNoop) {
  StateBuilder w(kSize, kNight);
  const int id = w.AddUnit(0, kLight, 5, 5, 150, {}, MakeCargo(100, 0, 0, 0));
  const Game g = w.Build();
  const Unit& u = *g.FindUnit(0, id);
  for (const RobotChoice c :
       std::vector<RobotChoice>{{-1, 0, 0, 0, 0},
                                {6, 0, 0, 0, 0},
                                {kRobotMove, 4, 0, 0, 0},
                                {kRobotMove, -1, 0, 0, 0},
                                {kRobotTransfer, 0, 5, 0, 0},
                                {kRobotTransfer, 0, 0, 4, 0},
                                {kRobotTransfer, 0, 0, 0, 3},
                                {kRobotTransfer, 0, -1, 0, 0}}) {
    EXPECT_FALSE(
        DecodeRobotChoice(MakeSpec(g.state().board.size), g, u, c).has_value())
        << int{c.type};
  }
}

TEST(DecodeActionsTest, OneEntryPerActingOwnRobotAndFactoryInCreationOrder) {
  for (int me = 0; me < 2; ++me) {
    StateBuilder w(kSize, kNight);
    const int f0 = w.AddFactory(me, 3, 8, MakeCargo(0, 0, 100, 100), 1000);
    const int f1 = w.AddFactory(me, 8, 3, MakeCargo(0, 0, 100, 100), 1000);
    w.AddFactory(1 - me, 8, 8);
    const int a = w.AddUnit(me, kLight, 2, 5, 100);
    const int b = w.AddUnit(me, kHeavy, 6, 1, 1000);
    const int c = w.AddUnit(me, kLight, 0, 0, 100);  // NOOP
    const int d =
        w.AddUnit(me, kLight, 10, 10, 100, {}, MakeCargo(0, 40, 0, 0));
    w.AddUnit(1 - me, kLight, 5, 5, 100);  // opponent's: never decoded
    const Game g = w.Build();
    const Spec spec = MakeSpec(kSize);
    std::vector<RobotChoice> robot(spec.num_cells());
    std::vector<int8_t> factory(spec.num_cells(), 0);
    robot[Cell(2, 5)] = {kRobotMove, kMRight, 0, 0, 0};
    robot[Cell(6, 1)] = {kRobotDig, 0, 0, 0, 0};
    robot[Cell(0, 0)] = {kRobotNoop, 1, 1, 1, 1};
    robot[Cell(10, 10)] = {kRobotTransfer, 0, kTUp, 1, kROre};
    robot[Cell(5, 5)] = {kRobotMove, kMUp, 0, 0, 0};
    factory[Cell(3, 8)] = kFactoryWater;
    factory[Cell(8, 3)] = kFactoryBuildHeavy;
    factory[Cell(8, 8)] = kFactoryBuildLight;  // opponent's
    factory[Cell(9, 3)] = kFactoryBuildLight;  // not a centre
    const lux::PlayerAction act =
        DecodeActions(spec, g, me, robot.data(), factory.data());
    ASSERT_EQ(act.main.kind, lux::MainAction::Kind::kObject);
    const auto& e = act.main.entries;
    ASSERT_EQ(e.size(), 5u);
    using T = lux::ActionEntry::Target;
    EXPECT_EQ(e[0].target, T::kUnit);
    EXPECT_EQ(e[0].id, a);
    ASSERT_EQ(e[0].queue.size(), 1u);
    EXPECT_EQ(e[0].queue[0], lux::MakeMove(2));
    EXPECT_EQ(e[1].id, b);
    EXPECT_EQ(e[1].queue, Queue{lux::MakeDig()});
    EXPECT_EQ(e[2].id, d);
    EXPECT_EQ(e[2].queue, Queue{lux::MakeTransfer(1, 1, 20)});
    EXPECT_EQ(e[3].target, T::kFactory);
    EXPECT_EQ(e[3].id, f0);
    EXPECT_EQ(e[3].factory_action,
              static_cast<int8_t>(lux::FactoryAction::kWater));
    EXPECT_EQ(e[4].id, f1);
    EXPECT_EQ(e[4].factory_action,
              static_cast<int8_t>(lux::FactoryAction::kBuildHeavy));
    for (const auto& entry : e) EXPECT_NE(entry.id, c);

    // The decoded action steps without failing the player; every action runs.
    lux::JointAction joint;
    joint[me] = act;
    Game next = g;
    const lux::StepResult r = next.Step(joint);
    EXPECT_FALSE(r.failed[me]);
    EXPECT_EQ(next.FindUnit(me, a)->pos, (lux::Pos{3, 5}));
    EXPECT_TRUE(next.FindUnit(me, a)->action_queue.empty());
    EXPECT_TRUE(next.FindUnit(me, b)->action_queue.empty());
    EXPECT_EQ(next.FindUnit(me, d)->cargo.ore, 20);
    EXPECT_EQ(next.state().units[me].size(), 5u);  // + the heavy built at (8,3)
    EXPECT_EQ(next.state().units[me].back().pos, (lux::Pos{8, 3}));
    EXPECT_EQ(next.state().units[me].back().type, kHeavy);
  }
}

TEST(DecodeActionsTest, SkipUnchangedQueue) {
  StateBuilder w(kSize, kNight);
  const int same =
      w.AddUnit(0, kLight, 2, 2, 100, Queue{lux::MakeMove(3), lux::MakeDig()});
  const int other_n = w.AddUnit(0, kLight, 4, 4, 100,
                                Queue{lux::MakeMove(3, /*repeat=*/0, /*n=*/2)});
  const int other_repeat =
      w.AddUnit(0, kLight, 6, 6, 100, Queue{lux::MakeMove(3, 1, 1)});
  const int empty = w.AddUnit(0, kLight, 8, 8, 100);
  const int transfer =
      w.AddUnit(0, kLight, 9, 2, 100, Queue{lux::MakeTransfer(2, 0, 20)},
                MakeCargo(40, 0, 0, 0));
  const int transfer_same_amount =
      w.AddUnit(0, kLight, 9, 5, 100, Queue{lux::MakeTransfer(2, 0, 20)},
                MakeCargo(41, 0, 0, 0));
  const Game g = w.Build();
  const Spec spec = MakeSpec(kSize);
  std::vector<RobotChoice> robot(spec.num_cells());
  std::vector<int8_t> factory(spec.num_cells(), 0);
  for (auto [x, y] :
       std::vector<std::pair<int, int>>{{2, 2}, {4, 4}, {6, 6}, {8, 8}}) {
    robot[Cell(x, y)] = {kRobotMove, kMDown, 0, 0, 0};
  }
  robot[Cell(9, 2)] = {kRobotTransfer, 0, kTRight, 1, kRIce};  // 50% of 40 = 20
  robot[Cell(9, 5)] = {kRobotTransfer, 0, kTRight, 1,
                       kRIce};  // 50% of 41 = 20 too
  auto ids = [](const lux::PlayerAction& a) {
    std::vector<int> v;
    for (const auto& e : a.main.entries) v.push_back(e.id);
    return v;
  };
  EXPECT_THAT(ids(DecodeActions(spec, g, 0, robot.data(), factory.data())),
              ::testing::ElementsAre(other_n, other_repeat, empty));
  (void)same;
  (void)transfer;
  (void)transfer_same_amount;
  DecodeOptions resend;
  resend.skip_unchanged_queue = false;
  EXPECT_THAT(
      ids(DecodeActions(spec, g, 0, robot.data(), factory.data(), resend)),
      ::testing::ElementsAre(same, other_n, other_repeat, empty, transfer,
                             transfer_same_amount));
}

// ---------------------------------------------------------------------------
// (b') Encoding engine actions (EncodeRobotAction, EncodeActions).

RobotChoice MoveChoice(int d) { return {kRobotMove, static_cast<int8_t>(d)}; }
RobotChoice TransferChoice(int dir, int amount, int resource) {
  return {kRobotTransfer, 0, static_cast<int8_t>(dir),
          static_cast<int8_t>(amount), static_cast<int8_t>(resource)};
}
RobotChoice TypeChoice(int8_t type) { return {type}; }

TEST(EncodeTest, EveryEngineActionMapsToTheNearestChoice) {
  StateBuilder w(kSize, kNight);
  const int id = w.AddUnit(0, kLight, 5, 5, 150, {}, MakeCargo(100, 7, 0, 0));
  const int one = w.AddUnit(0, kHeavy, 7, 7, 1000, {}, MakeCargo(1, 0, 0, 0));
  const Game g = w.Build();
  const Unit& u = *g.FindUnit(0, id);
  auto enc = [&](const UnitAction& a) {
    return EncodeRobotAction(MakeSpec(g.state().board.size), g, u, a);
  };
  const RobotChoice noop;

  EXPECT_EQ(enc(lux::MakeMove(0)), noop);  // move centre: stays
  for (int d = 1; d <= 4; ++d) {
    EXPECT_EQ(enc(lux::MakeMove(d)), MoveChoice(d - 1));
  }
  // n and repeat do not matter: only this turn's action is encoded.
  EXPECT_EQ(enc(lux::MakeMove(3, /*repeat=*/1, /*n=*/7)), MoveChoice(kMDown));

  // Amounts: the smallest bucket that moves at least the request, else the
  // largest. 100 ice: 25 / 50 / 75 / 95.
  const std::vector<std::pair<int, int>> ice = {
      {0, 0},  {25, 0}, {26, 1}, {50, 1},  {51, 2},
      {75, 2}, {76, 3}, {95, 3}, {100, 3}, {1000, 3}};
  for (auto [amount, bucket] : ice) {
    EXPECT_EQ(enc(lux::MakeTransfer(kTRight, 0, amount)),
              TransferChoice(kTRight, bucket, kRIce))
        << amount;
  }
  // 7 ore: 1 / 3 / 5 / 6.
  EXPECT_EQ(enc(lux::MakeTransfer(kTCenter, 1, 1)),
            TransferChoice(kTCenter, 0, kROre));
  EXPECT_EQ(enc(lux::MakeTransfer(kTCenter, 1, 2)),
            TransferChoice(kTCenter, 1, kROre));
  EXPECT_EQ(enc(lux::MakeTransfer(kTCenter, 1, 7)),
            TransferChoice(kTCenter, 3, kROre));
  // 150 power: 37 / 75 / 112 / 142.
  EXPECT_EQ(enc(lux::MakeTransfer(kTLeft, 4, 100)),
            TransferChoice(kTLeft, 2, kRPower));
  EXPECT_EQ(enc(lux::MakeTransfer(kTUp, 4, 150)),
            TransferChoice(kTUp, 3, kRPower));
  // Robots carry no water or metal.
  EXPECT_EQ(enc(lux::MakeTransfer(kTCenter, 2, 10)), noop);
  EXPECT_EQ(enc(lux::MakeTransfer(kTCenter, 3, 10)), noop);

  // The RL pickup fills the battery, whatever was asked for; only power.
  EXPECT_EQ(enc(lux::MakePickup(4, 10)), TypeChoice(kRobotPickup));
  EXPECT_EQ(enc(lux::MakePickup(4, 0)), TypeChoice(kRobotPickup));
  for (int r = 0; r < 4; ++r) EXPECT_EQ(enc(lux::MakePickup(r, 10)), noop);

  EXPECT_EQ(enc(lux::MakeDig(0, 50)), TypeChoice(kRobotDig));
  EXPECT_EQ(enc(lux::MakeSelfDestruct()), TypeChoice(kRobotSelfDestruct));
  EXPECT_EQ(enc(lux::MakeRecharge(100)), noop);
  // Outside the action space (a failing agent's stored queue): NOOP.
  UnitAction bad = lux::MakeMove(1);
  bad.direction = 5;
  EXPECT_EQ(enc(bad), noop);
  bad = lux::MakeTransfer(0, 0, 10);
  bad.direction = 5;
  EXPECT_EQ(enc(bad), noop);
  bad.type = 7;
  EXPECT_EQ(enc(bad), noop);

  // Lossy: the last unit of ice cannot be handed over (95 % of 1 is 0).
  const Unit& h = *g.FindUnit(0, one);
  const RobotChoice last = EncodeRobotAction(MakeSpec(g.state().board.size), g,
                                             h, lux::MakeTransfer(0, 0, 1));
  EXPECT_EQ(last, TransferChoice(kTCenter, 3, kRIce));
  EXPECT_EQ(DecodeRobotChoice(MakeSpec(g.state().board.size), g, h, last),
            lux::MakeTransfer(0, 0, 0));
}

// With whole_cargo_transfers the largest ice / ore bucket is 100 %: "all of
// it" round-trips, the last unit can be handed over (and is not masked as
// pointless); power keeps 95 %.
TEST(EncodeTest, WholeCargoTransfersMoveTheLastUnit) {
  ActionSpaceOptions actions;
  actions.whole_cargo_transfers = true;
  ASSERT_OK_AND_ASSIGN(Spec spec,
                       Spec::Create(kSize, DefaultFeatureNames(), actions));
  EXPECT_EQ(spec.TransferPercent(kRIce, 3), 100);
  EXPECT_EQ(spec.TransferPercent(kROre, 3), 100);
  EXPECT_EQ(spec.TransferPercent(kRPower, 3), 95);
  EXPECT_EQ(spec.TransferPercent(kRIce, 1), 50);
  EXPECT_EQ(MakeSpec(kSize).TransferPercent(kRIce, 3), 95);

  StateBuilder w(kSize, kNight);
  const int one = w.AddUnit(0, kHeavy, 7, 7, 1000, {}, MakeCargo(1, 0, 0, 0));
  const int many = w.AddUnit(0, kHeavy, 7, 8, 1000, {}, MakeCargo(0, 37, 0, 0));
  w.AddFactory(0, 3, 3);
  const Game g = w.Build();
  const Unit& h = *g.FindUnit(0, one);
  const RobotChoice last =
      EncodeRobotAction(spec, g, h, lux::MakeTransfer(1, 0, 1));
  EXPECT_EQ(last, TransferChoice(kTUp, 3, kRIce));
  EXPECT_EQ(DecodeRobotChoice(spec, g, h, last), lux::MakeTransfer(1, 0, 1));
  const Unit& m = *g.FindUnit(0, many);
  const RobotChoice all_ore =
      EncodeRobotAction(spec, g, m, lux::MakeTransfer(2, 1, 37));
  EXPECT_EQ(DecodeRobotChoice(spec, g, m, all_ore),
            lux::MakeTransfer(2, 1, 37));
  // 36 of 37 still takes the 100 % bucket (75 % moves 27), and decodes to
  // the whole cargo: the smallest bucket that moves at least what is asked.
  EXPECT_EQ(EncodeRobotAction(spec, g, m, lux::MakeTransfer(2, 1, 36)).amount,
            3);

  // The pointless-action mask lets the single unit of ice go.
  ActionMasks masks;
  ComputeMasks(spec, g, 0, masks);
  const uint32_t robot = masks.robot[spec.Cell(7, 7)];
  EXPECT_NE(robot & (1u << (kRobotComponentOffset[static_cast<int>(
                                RobotComponent::kResource)] +
                            kRIce)),
            0u);
  ComputeMasks(MakeSpec(kSize), g, 0, masks);
  EXPECT_EQ(masks.robot[spec.Cell(7, 7)] &
                (1u << (kRobotComponentOffset[static_cast<int>(
                            RobotComponent::kResource)] +
                        kRIce)),
            0u);
}

// CheckEncoding names what the choices lose, robot by robot.
TEST(CheckEncodingTest, NamesEveryLossAndNothingElse) {
  for (const bool whole_cargo : {false, true}) {
    SCOPED_TRACE(whole_cargo);
    ActionSpaceOptions actions;
    actions.whole_cargo_transfers = whole_cargo;
    ASSERT_OK_AND_ASSIGN(Spec spec,
                         Spec::Create(kSize, DefaultFeatureNames(), actions));
    StateBuilder w(kSize, kNight);
    w.AddFactory(0, 3, 3, MakeCargo(0, 0, 100, 100), 1000);
    // On the factory: transfers of ice, pickups.
    const int all_ice =
        w.AddUnit(0, kHeavy, 3, 3, 1000, {}, MakeCargo(1, 0, 0, 0));
    const int half_ore =
        w.AddUnit(0, kHeavy, 2, 3, 1000, {}, MakeCargo(0, 40, 0, 0));
    const int odd_ore =
        w.AddUnit(0, kHeavy, 4, 3, 1000, {}, MakeCargo(0, 40, 0, 0));
    const int water = w.AddUnit(0, kLight, 3, 2, 100);
    const int pickup_ice = w.AddUnit(0, kLight, 3, 4, 100);
    const int fill = w.AddUnit(0, kLight, 2, 2, 100);
    // Off the factory.
    const int recharge = w.AddUnit(0, kLight, 8, 8, 100);
    const int centre = w.AddUnit(0, kLight, 8, 9, 100);
    const int cancel =
        w.AddUnit(0, kLight, 8, 10, 100, Queue{lux::MakeMove(1)});
    const int keeps = w.AddUnit(0, kLight, 9, 8, 100, Queue{lux::MakeDig()});
    const int moves = w.AddUnit(0, kLight, 9, 9, 100);
    const int idle = w.AddUnit(0, kLight, 9, 10, 100);
    const int theirs = w.AddUnit(1, kLight, 10, 10, 100);
    const Game g = w.Build();
    const int battery =
        g.config().Robot(lux::UnitType::kLight).battery_capacity;

    lux::PlayerAction action;
    action.main.kind = lux::MainAction::Kind::kObject;
    auto unit = [&](int id, Queue queue) {
      action.main.entries.push_back(lux::MakeQueueEntry(id, std::move(queue)));
    };
    unit(all_ice, {lux::MakeTransfer(0, 0, 1)});
    unit(half_ore, {lux::MakeTransfer(2, 1, 20)});  // 50 % exactly
    unit(odd_ore, {lux::MakeTransfer(4, 1, 21)});
    unit(water, {lux::MakeTransfer(3, 2, 5)});
    unit(pickup_ice, {lux::MakePickup(0, 10)});
    unit(fill, {lux::MakePickup(4, battery - 100)});
    unit(recharge, {lux::MakeRecharge(50)});
    unit(centre, {lux::MakeMove(0)});
    unit(cancel, {});
    unit(moves, {lux::MakeMove(2), lux::MakeMove(2)});
    unit(theirs, {lux::MakeDig()});  // not this player's: ignored
    std::vector<RobotChoice> robot(spec.num_cells());
    std::vector<int8_t> factory(spec.num_cells());
    EncodeActions(spec, g, 0, action, robot.data(), factory.data());
    std::vector<EncodingLoss> loss(spec.num_cells(), EncodingLoss::kOther);
    CheckEncoding(spec, g, 0, action, robot.data(), loss.data());
    auto at = [&](int id) {
      const Unit& u = *g.FindUnit(0, id);
      return loss[spec.Cell(u.pos.x, u.pos.y)];
    };
    EXPECT_EQ(at(all_ice), whole_cargo ? EncodingLoss::kNone
                                       : EncodingLoss::kTransferAmount);
    EXPECT_EQ(at(half_ore), EncodingLoss::kNone);
    EXPECT_EQ(at(odd_ore), EncodingLoss::kTransferAmount);
    EXPECT_EQ(at(water), EncodingLoss::kTransferResource);
    EXPECT_EQ(at(pickup_ice), EncodingLoss::kPickup);
    EXPECT_EQ(at(fill), EncodingLoss::kNone);
    EXPECT_EQ(at(recharge), EncodingLoss::kRecharge);
    EXPECT_EQ(at(centre), EncodingLoss::kMoveCentre);
    EXPECT_EQ(at(cancel), EncodingLoss::kQueueCancel);
    EXPECT_EQ(at(keeps), EncodingLoss::kNone);  // runs its queue either way
    EXPECT_EQ(at(moves), EncodingLoss::kNone);  // n and repeat aside
    EXPECT_EQ(at(idle), EncodingLoss::kNone);
    int lossy = 0;
    for (EncodingLoss l : loss) lossy += l != EncodingLoss::kNone;
    EXPECT_EQ(lossy, whole_cargo ? 6 : 7);  // nothing on other cells
    EXPECT_STREQ(EncodingLossName(EncodingLoss::kQueueCancel), "queue_cancel");
  }
}

TEST(EncodeActionsTest, EntriesOverrideQueueFrontsPerCell) {
  for (int me = 0; me < 2; ++me) {
    SCOPED_TRACE(me);
    StateBuilder w(kSize, kNight);
    const int f0 = w.AddFactory(me, 3, 8, MakeCargo(0, 0, 100, 100), 1000);
    const int f1 = w.AddFactory(me, 8, 3, MakeCargo(0, 0, 100, 100), 1000);
    const int fo = w.AddFactory(1 - me, 8, 8);
    // New queue: its first action counts.
    const int a = w.AddUnit(me, kLight, 2, 5, 100,
                            Queue{lux::MakeMove(2), lux::MakeDig()});
    // No entry: the current front (a multi-turn dig) runs.
    w.AddUnit(me, kHeavy, 6, 1, 1000, Queue{lux::MakeDig(0, 5)});
    // An empty queue: cancelled, NOOP.
    const int c = w.AddUnit(me, kLight, 0, 0, 100, Queue{lux::MakeMove(1)});
    // Nothing queued, no entry.
    w.AddUnit(me, kLight, 10, 10, 100);
    // A recharge front: NOOP.
    w.AddUnit(me, kLight, 10, 1, 100, Queue{lux::MakeRecharge(50)});
    // Two entries: the last counts.
    const int g2 = w.AddUnit(me, kLight, 1, 10, 100);
    const int opp = w.AddUnit(1 - me, kLight, 5, 5, 100, Queue{lux::MakeDig()});
    const Game g = w.Build();
    const Spec spec = MakeSpec(kSize);

    lux::PlayerAction act;
    auto& e = act.main.entries;
    e.push_back(lux::MakeQueueEntry(a, {lux::MakeDig(), lux::MakeMove(1)}));
    e.push_back(lux::MakeQueueEntry(c, {}));
    e.push_back(lux::MakeQueueEntry(g2, {lux::MakeMove(1)}));
    e.push_back(lux::MakeQueueEntry(g2, {lux::MakeMove(4)}));
    e.push_back(lux::MakeQueueEntry(opp, {lux::MakeMove(1)}));  // not ours
    e.push_back(lux::MakeQueueEntry(999, {lux::MakeMove(1)}));  // unknown
    e.push_back(lux::MakeFactoryEntry(f0, lux::FactoryAction::kWater));
    e.push_back(lux::MakeFactoryEntry(f1, lux::FactoryAction::kBuildLight));
    e.push_back(lux::MakeFactoryEntry(fo, lux::FactoryAction::kBuildHeavy));

    // Every cell is written, whatever the arrays held.
    std::vector<RobotChoice> robot(spec.num_cells(), MoveChoice(kMLeft));
    std::vector<int8_t> factory(spec.num_cells(), kFactoryWater);
    EncodeActions(spec, g, me, act, robot.data(), factory.data());
    std::vector<RobotChoice> want_robot(spec.num_cells());
    std::vector<int8_t> want_factory(spec.num_cells(), kFactoryNoop);
    want_robot[Cell(2, 5)] = TypeChoice(kRobotDig);
    want_robot[Cell(6, 1)] = TypeChoice(kRobotDig);
    want_robot[Cell(1, 10)] = MoveChoice(kMLeft);
    want_factory[Cell(3, 8)] = kFactoryWater;
    want_factory[Cell(8, 3)] = kFactoryBuildLight;
    EXPECT_EQ(robot, want_robot);
    EXPECT_EQ(factory, want_factory);

    // A failing (non-object) action applies no entry: the fronts run.
    lux::PlayerAction null_action;
    null_action.main.kind = lux::MainAction::Kind::kNull;
    EncodeActions(spec, g, me, null_action, robot.data(), factory.data());
    want_robot[Cell(2, 5)] = MoveChoice(kMRight);
    want_robot[Cell(0, 0)] = MoveChoice(kMUp);
    want_robot[Cell(1, 10)] = RobotChoice{};
    EXPECT_EQ(robot, want_robot);
    EXPECT_EQ(factory, std::vector<int8_t>(spec.num_cells(), kFactoryNoop));
  }
}

// ---------------------------------------------------------------------------
// (c) Property tests on random main-phase states of random 48x48 games.
//
// Games: a random board (lux::testing::RandomBoard), bid and placement by the
// random policy, then main-phase turns in which both players play random
// *allowed* choices (every component sampled among its allowed bits, types by
// weight), with one turn in five played by the random policy instead (so that
// states also hold its multi-action, repeating queues).

using lux::testing::Chance;
using lux::testing::UniformDouble;
using lux::testing::UniformInt;

constexpr int kGames = 30;
constexpr int kMaxMainSteps = 1000;

struct Weights {
  std::array<double, kRobotActionTypes> robot = {2, 4, 1, 1, 2, 0.02};
  std::array<double, kFactoryActions> factory = {6, 1, 1, 0.5};
};

// One index among the set bits of `bits` (n of them), weighted (uniform when
// `weights` is null); -1 when no bit is set.
int SampleBit(uint32_t bits, int n, const double* weights,
              std::mt19937_64& rng) {
  double total = 0;
  for (int i = 0; i < n; ++i) {
    if ((bits >> i) & 1) total += weights != nullptr ? weights[i] : 1.0;
  }
  if (total <= 0) return -1;
  double r = UniformDouble(rng) * total;
  int last = -1;
  for (int i = 0; i < n; ++i) {
    if (!((bits >> i) & 1)) continue;
    last = i;
    r -= weights != nullptr ? weights[i] : 1.0;
    if (r < 0) return i;
  }
  return last;
}

int8_t SampleComponent(uint32_t mask, RobotComponent c, std::mt19937_64& rng) {
  const int v = SampleBit(
      Comp(mask, c), kRobotComponentSize[static_cast<int>(c)], nullptr, rng);
  return static_cast<int8_t>(v < 0 ? 0 : v);
}

RobotChoice SampleAllowed(uint32_t mask, const Weights& w,
                          std::mt19937_64& rng) {
  RobotChoice c;
  c.type = static_cast<int8_t>(
      SampleBit(Types(mask), kRobotActionTypes, w.robot.data(), rng));
  c.move_direction = SampleComponent(mask, RobotComponent::kMoveDirection, rng);
  c.transfer_direction =
      SampleComponent(mask, RobotComponent::kTransferDirection, rng);
  c.amount = SampleComponent(mask, RobotComponent::kAmount, rng);
  c.resource = SampleComponent(mask, RobotComponent::kResource, rng);
  return c;
}

// Both players' masks, sampled allowed choices and decoded actions for one
// turn.
struct Turn {
  std::array<ActionMasks, 2> masks;
  std::array<std::vector<RobotChoice>, 2> robot;
  std::array<std::vector<int8_t>, 2> factory;
  lux::JointAction joint;
};

void SampleTurn(const Spec& spec, const Game& game, const Weights& w,
                const DecodeOptions& options, std::mt19937_64& rng,
                Turn& turn) {
  const State& s = game.state();
  const int width = spec.width();
  for (int p = 0; p < 2; ++p) {
    // The default masks (with the pointless-action rules) allow a subset of
    // the paper's.
    ComputeMasks(spec, game, p, turn.masks[p]);
    ActionMasks paper;
    ComputeMasks(spec, game, p, paper, kPaperMasks);
    for (int cell = 0; cell < spec.num_cells(); ++cell) {
      ASSERT_EQ(turn.masks[p].robot[cell] & ~paper.robot[cell], 0u)
          << "cell " << cell;
      ASSERT_EQ(turn.masks[p].factory[cell], paper.factory[cell]);
    }
    turn.robot[p].assign(spec.num_cells(), RobotChoice{});
    turn.factory[p].assign(spec.num_cells(), kFactoryNoop);
    for (const Unit& u : s.units[p]) {
      const int cell = u.pos.y * width + u.pos.x;
      turn.robot[p][cell] = SampleAllowed(turn.masks[p].robot[cell], w, rng);
    }
    for (const lux::Factory& f : s.factories[p]) {
      const int cell = f.pos.y * width + f.pos.x;
      turn.factory[p][cell] = static_cast<int8_t>(SampleBit(
          turn.masks[p].factory[cell], kFactoryActions, w.factory.data(), rng));
    }
    turn.joint[p] = DecodeActions(spec, game, p, turn.robot[p].data(),
                                  turn.factory[p].data(), options);
  }
}

struct GameSetup {
  Weights weights;
  DecodeOptions options;
};

// Plays kGames random games; `on_main_turn(game, setup, rng)` must step the
// game once.
template <typename Fn>
void PlayGames(uint64_t seed_base, Fn&& on_main_turn) {
  for (int k = 0; k < kGames; ++k) {
    lux::EnvConfig config;
    const uint64_t seed = seed_base + static_cast<uint64_t>(k);
    absl::StatusOr<Game> created =
        Game::FromBoard(config, lux::testing::RandomBoard(config, seed));
    ASSERT_OK(created.status());
    Game game = *std::move(created);
    lux::testing::RandomPolicy policy(seed * 31 + 7);
    std::mt19937_64 rng(seed * 1000003 + 11);
    GameSetup setup;
    setup.options.skip_unchanged_queue = k % 3 != 2;
    setup.weights.robot[kRobotSelfDestruct] = k % 2 == 0 ? 0.02 : 0.2;
    setup.weights.factory[kFactoryWater] = k % 4 == 0 ? 3 : 0.5;
    int main_steps = 0;
    while (!game.done() && main_steps < kMaxMainSteps) {
      if (game.phase() != lux::Phase::kMain) {
        game.Step(policy.ActJoint(game));
        continue;
      }
      if (main_steps == 0 && k % 3 != 0) {
        // Two games in three get extra water and metal when the main phase
        // starts, so that they last longer (random play brings little ice home)
        // and build more robots.
        State s = game.state();
        for (auto& factories : s.factories) {
          for (lux::Factory& f : factories) {
            f.cargo.water += 600;
            f.cargo.metal += 400;
          }
        }
        absl::StatusOr<Game> topped = Game::FromState(std::move(s));
        ASSERT_OK(topped.status());
        game = *std::move(topped);
      }
      ++main_steps;
      if (Chance(rng, 0.2)) {
        game.Step(policy.ActJoint(game));
        continue;
      }
      on_main_turn(game, setup, rng);
      if (::testing::Test::HasFatalFailure()) return;
    }
  }
}

int CeilDiv(int a, int b) { return (a + b - 1) / b; }

const char* const kTypeNames[kRobotActionTypes] = {
    "noop", "move", "transfer", "pickup", "dig", "self-destruct"};

struct AllowedStats {
  int64_t turns = 0;
  int max_units = 0;
  std::array<int64_t, kRobotActionTypes> chosen = {}, sent = {},
                                         skipped_unchanged = {}, executed = {},
                                         died = {};
  std::array<int64_t, 2> builds = {};
  int64_t waters = 0, water_executed = 0, water_skipped_fresh = 0,
          water_unknown = 0;
  int64_t factory_turns_unchecked = 0;
};

// Checks player p's turn: every allowed robot action was accepted (queue update
// applied) and executed (a one-action queue is empty afterwards, a kept queue
// lost its front), unless the robot died; builds happened; watering ran unless
// its fresh grow set became too expensive.
void CheckAllowedTurn(const Game& before, const Game& after,
                      const lux::StepResult& result, const Turn& turn,
                      const DecodeOptions& options, int p, int width,
                      AllowedStats& st) {
  const State& b = before.state();
  const State& a = after.state();
  SCOPED_TRACE(testing::Message()
               << "player " << p << " env_steps " << b.env_steps);
  EXPECT_TRUE(!result.failed[p] || a.factories[p].empty());

  // Masks are set exactly on own robot cells and own factory centres.
  int robot_cells = 0, factory_cells = 0;
  for (size_t c = 0; c < turn.masks[p].robot.size(); ++c) {
    robot_cells += turn.masks[p].robot[c] != 0;
    factory_cells += turn.masks[p].factory[c] != 0;
  }
  EXPECT_EQ(robot_cells, static_cast<int>(b.units[p].size()));
  EXPECT_EQ(factory_cells, static_cast<int>(b.factories[p].size()));

  std::set<int32_t> sent;
  for (const lux::ActionEntry& e : turn.joint[p].main.entries) {
    if (e.target == lux::ActionEntry::Target::kUnit) sent.insert(e.id);
  }
  EXPECT_EQ(a.stats[p].action_queue_updates_total -
                b.stats[p].action_queue_updates_total,
            static_cast<int64_t>(sent.size()));
  EXPECT_EQ(a.stats[p].action_queue_updates_success -
                b.stats[p].action_queue_updates_success,
            static_cast<int64_t>(sent.size()))
      << "a queue update was refused";

  for (const Unit& u : b.units[p]) {
    const RobotChoice& c = turn.robot[p][u.pos.y * width + u.pos.x];
    if (c.type == kRobotNoop) continue;
    const int t = c.type;
    ++st.chosen[t];
    const std::optional<UnitAction> act =
        DecodeRobotChoice(MakeSpec(b.board.size), before, u, c);
    ASSERT_TRUE(act.has_value());
    const bool was_sent = sent.count(u.id) > 0;
    if (was_sent) {
      ++st.sent[t];
    } else {
      ++st.skipped_unchanged[t];
      EXPECT_TRUE(options.skip_unchanged_queue && !u.action_queue.empty() &&
                  u.action_queue.front() == *act);
    }
    const Unit* n = after.FindUnit(p, u.id);
    if (n == nullptr) {
      ++(t == kRobotSelfDestruct ? st.executed : st.died)[t];
      continue;
    }
    EXPECT_NE(t, kRobotSelfDestruct)
        << "unit " << u.id << " survived its self-destruct";
    const Queue expected =
        was_sent ? Queue{}
                 : Queue(u.action_queue.begin() + 1, u.action_queue.end());
    const bool ok = n->action_queue == expected;
    EXPECT_TRUE(ok) << "unit_" << u.id << " (" << lux::UnitTypeName(u.type)
                    << ", power " << u.power << ", at " << u.pos.x << ","
                    << u.pos.y << ") did not execute " << kTypeNames[t] << " ["
                    << act->type << "," << act->direction << ","
                    << act->resource << "," << act->amount << "]";
    if (ok) ++st.executed[t];
    if (t == kRobotMove) {
      const int d = act->direction;
      EXPECT_EQ(n->pos, (lux::Pos{u.pos.x + lux::kDeltaX[d],
                                  u.pos.y + lux::kDeltaY[d]}));
    }
  }

  // Factories. A factory queue left over from the random policy would run
  // first.
  bool queues_empty = true;
  for (const lux::Factory& f : b.factories[p])
    queues_empty &= f.action_queue.empty();
  if (!queues_empty) {
    ++st.factory_turns_unchecked;
    return;
  }
  std::array<int64_t, 2> builds = {};
  int64_t water_used = static_cast<int64_t>(b.factories[p].size()) *
                       b.config.factory_water_consumption;
  int64_t lichen_added = 0;
  bool water_known = true;
  for (const lux::Factory& f : b.factories[p]) {
    const int8_t choice = turn.factory[p][f.pos.y * width + f.pos.x];
    if (choice == kFactoryBuildLight || choice == kFactoryBuildHeavy) {
      ++builds[choice - kFactoryBuildLight];
    } else if (choice == kFactoryWater) {
      ++st.waters;
      // Validation used the cached set (allowed by the mask); execution the
      // fresh one.
      const lux::Factory* fa = after.FindFactory(p, f.id);
      if (fa ==
          nullptr) {  // exploded at the end of the turn: its fresh set is gone
        water_known = false;
        ++st.water_unknown;
        continue;
      }
      const int size = static_cast<int>(fa->grow_lichen_positions.size());
      const int cost = CeilDiv(size, b.config.lichen_watering_cost_factor);
      if (cost <= f.cargo.water) {
        ++st.water_executed;
        water_used += cost;
        lichen_added += 2 * size;
      } else {
        ++st.water_skipped_fresh;
      }
    }
  }
  EXPECT_EQ(
      a.stats[p].generation.built.light - b.stats[p].generation.built.light,
      builds[0]);
  EXPECT_EQ(
      a.stats[p].generation.built.heavy - b.stats[p].generation.built.heavy,
      builds[1]);
  st.builds[0] += builds[0];
  st.builds[1] += builds[1];
  if (water_known) {
    EXPECT_EQ(a.stats[p].consumption.water - b.stats[p].consumption.water,
              water_used);
    EXPECT_EQ(a.stats[p].generation.lichen - b.stats[p].generation.lichen,
              lichen_added);
  }
}

TEST(ActionsPropertyTest, AllowedActionsAreAcceptedAndExecuted) {
  const Spec spec = MakeSpec(48);
  AllowedStats st;
  PlayGames(/*seed_base=*/1000, [&](Game& game, const GameSetup& setup,
                                    std::mt19937_64& rng) {
    Turn turn;
    SampleTurn(spec, game, setup.weights, setup.options, rng, turn);
    const Game before = game;
    const lux::StepResult result = game.Step(turn.joint);
    ++st.turns;
    st.max_units = std::max<int>(
        st.max_units, static_cast<int>(before.state().units[0].size() +
                                       before.state().units[1].size()));
    for (int p = 0; p < 2; ++p) {
      CheckAllowedTurn(before, game, result, turn, setup.options, p,
                       spec.width(), st);
    }
  });
  std::printf(
      "allowed-action property: %lld checked turns (both players), max %d "
      "robots\n",
      static_cast<long long>(st.turns), st.max_units);
  std::printf("  %-14s %8s %8s %8s %8s %8s\n", "type", "chosen", "sent",
              "unchanged", "executed", "died");
  for (int t = 1; t < kRobotActionTypes; ++t) {
    std::printf("  %-14s %8lld %8lld %8lld %8lld %8lld\n", kTypeNames[t],
                static_cast<long long>(st.chosen[t]),
                static_cast<long long>(st.sent[t]),
                static_cast<long long>(st.skipped_unchanged[t]),
                static_cast<long long>(st.executed[t]),
                static_cast<long long>(st.died[t]));
  }
  std::printf(
      "  builds: light %lld heavy %lld; water: %lld chosen, %lld executed, "
      "%lld skipped "
      "at execution (fresh grow set), %lld unknown (factory exploded); %lld "
      "factory "
      "turns unchecked (leftover queues)\n",
      static_cast<long long>(st.builds[0]),
      static_cast<long long>(st.builds[1]), static_cast<long long>(st.waters),
      static_cast<long long>(st.water_executed),
      static_cast<long long>(st.water_skipped_fresh),
      static_cast<long long>(st.water_unknown),
      static_cast<long long>(st.factory_turns_unchecked));
  for (int t = 1; t < kRobotActionTypes; ++t)
    EXPECT_GT(st.executed[t], 100) << kTypeNames[t];
  EXPECT_GT(st.builds[0] + st.builds[1], 100);
  EXPECT_GT(st.water_executed, 100);
}

// The converse: forbidden actions are invalid or pointless. On sampled states,
// with all queues cleared, robots pairwise at Manhattan distance >= 3 (so that
// their actions cannot interact) each take one random forbidden choice; the
// turn is compared with the same turn in which those robots queue an idle
// recharge instead (same queue cost, never executes). Outcomes:
//   kEqual       the engine refuses the queue or skips the action: the same
//                state;
//   kDigNothing  a dig on a tile with nothing to dig: only DIG_COST more
//                power spent;
//   kLost        a transfer to a tile with no receiver: the amount is lost,
//                nothing else changes;
//   kSmallPower  a power transfer below 5: at most 4 power moves or is lost;
//   kBoundary    power exactly at the limit (p == qc, p - qc == cost): the
//                engine would run it but leave the robot with no power (the
//                masks' "<=" is one unit stricter than the engine's "<");
//                counted, not stepped;
//   kPaperRule   see below; counted, not stepped.
// Forbidden factory builds, and forbidden waterings that the engine would
// refuse, are stepped too (kEqual); waterings forbidden only by the paper's
// "water - 1 > ceil(owned / 10)" rule are counted (a rule of prudence, not of
// validity).

constexpr int kMinPowerTransferForTest = 5;

enum Outcome {
  kEqual,
  kDigNothing,
  kLost,
  kSmallPower,
  kBoundary,
  kPaperRule,
  kNumOutcomes
};
const char* const kOutcomeNames[kNumOutcomes] = {"invalid/same", "dig-nothing",
                                                 "lost",         "small-power",
                                                 "boundary",     "paper-rule"};
enum Category {
  kLowPower,
  kMoveDir,
  kTransferDir,
  kResource,
  kPickupCat,
  kDigCat,
  kSelfDestructCat,
  kBuildLightCat,
  kBuildHeavyCat,
  kWaterInvalidCat,
  kWaterHeuristicCat,
  kNumCategories
};
const char* const kCategoryNames[kNumCategories] = {
    "any type, power <= queue cost",
    "move direction",
    "transfer direction",
    "transfer resource",
    "pickup",
    "dig",
    "self-destruct",
    "build light",
    "build heavy",
    "water (engine-invalid)",
    "water (paper rule only)"};

struct Probe {
  int team = 0;
  int32_t id = 0;
  Category category = kLowPower;
  Outcome outcome = kEqual;
  RobotChoice choice;
};

struct ForbiddenStats {
  int64_t states = 0;
  std::array<std::array<int64_t, kNumOutcomes>, kNumCategories> counts = {};
};

int8_t RandomAllowedOrAny(uint32_t mask, RobotComponent c,
                          std::mt19937_64& rng) {
  const int n = kRobotComponentSize[static_cast<int>(c)];
  const int v = SampleBit(Comp(mask, c), n, nullptr, rng);
  return static_cast<int8_t>(v >= 0 ? v : UniformInt(rng, 0, n - 1));
}

// One random forbidden choice of unit u (nullopt when everything is allowed),
// with the category and the outcome the rules predict.
std::optional<Probe> ForbiddenProbe(const Game& game, int team, const Unit& u,
                                    uint32_t m, std::mt19937_64& rng) {
  const State& s = game.state();
  const lux::Board& b = s.board;
  const lux::UnitConfig& uc = s.config.Robot(u.type);
  const int qc = uc.action_queue_power_cost;
  const int p = u.power;
  const int tile = b.Index(u.pos);
  std::array<std::vector<Probe>, kNumCategories> cands;
  auto add = [&](Category cat, Outcome out, RobotChoice c) {
    cands[cat].push_back(Probe{team, u.id, cat, out, c});
  };
  auto random_choice = [&](int8_t type) {
    RobotChoice c;
    c.type = type;
    c.move_direction =
        static_cast<int8_t>(UniformInt(rng, 0, kMoveDirections - 1));
    c.transfer_direction =
        static_cast<int8_t>(UniformInt(rng, 0, kTransferDirections - 1));
    c.amount = static_cast<int8_t>(UniformInt(rng, 0, kTransferAmounts - 1));
    c.resource =
        static_cast<int8_t>(UniformInt(rng, 0, kTransferResources - 1));
    return c;
  };
  if (p <= qc) {
    EXPECT_EQ(Types(m), Bits({kRobotNoop}));
    for (int8_t t = kRobotMove; t <= kRobotSelfDestruct; ++t) {
      const bool runs_at_zero_power = t == kRobotTransfer || t == kRobotPickup;
      add(kLowPower, p < qc || !runs_at_zero_power ? kEqual : kBoundary,
          random_choice(t));
    }
  } else {
    const uint32_t types = Types(m);
    for (int d = 0; d < kMoveDirections; ++d) {
      if ((Comp(m, RobotComponent::kMoveDirection) >> d) & 1) continue;
      RobotChoice c = random_choice(kRobotMove);
      c.move_direction = static_cast<int8_t>(d);
      const int tx = u.pos.x + lux::kDeltaX[d + 1],
                ty = u.pos.y + lux::kDeltaY[d + 1];
      Outcome out = kEqual;
      if (b.OnMap(tx, ty)) {
        const int32_t occ = b.factory_occupancy[b.Index(tx, ty)];
        if (occ == -1 || game.FindFactory(team, occ) != nullptr) {
          const int cost = static_cast<int>(
              std::floor(uc.move_cost +
                         uc.rubble_movement_cost * b.rubble[b.Index(tx, ty)]));
          EXPECT_LE(p, cost + qc)
              << "move " << d << " forbidden without a reason";
          out = p == cost + qc ? kBoundary : kEqual;
        }
      }
      add(kMoveDir, out, c);
    }
    for (int d = 0; d < kTransferDirections; ++d) {
      if ((Comp(m, RobotComponent::kTransferDirection) >> d) & 1) continue;
      RobotChoice c = random_choice(kRobotTransfer);
      c.transfer_direction = static_cast<int8_t>(d);
      c.resource = RandomAllowedOrAny(m, RobotComponent::kResource, rng);
      const bool on_map =
          b.OnMap(u.pos.x + lux::kDeltaX[d], u.pos.y + lux::kDeltaY[d]);
      // Centre off an own factory: the robot gives the amount to itself.
      add(kTransferDir, d == 0 || !on_map ? kEqual : kLost, c);
    }
    for (int r = 0; r < kTransferResources; ++r) {
      if ((Comp(m, RobotComponent::kResource) >> r) & 1) continue;
      RobotChoice c = random_choice(kRobotTransfer);
      c.resource = static_cast<int8_t>(r);
      c.transfer_direction =
          RandomAllowedOrAny(m, RobotComponent::kTransferDirection, rng);
      add(kResource, r == kRPower ? kSmallPower : kEqual,
          c);  // ice/ore: amount 0
    }
    if (!((types >> kRobotPickup) & 1))
      add(kPickupCat, kEqual, random_choice(kRobotPickup));
    if (!((types >> kRobotDig) & 1)) {
      Outcome out;
      const bool nothing = b.rubble[tile] == 0 && b.lichen[tile] == 0 &&
                           b.ice[tile] == 0 && b.ore[tile] == 0;
      if (b.factory_occupancy[tile] != -1 || p - qc < uc.dig_cost) {
        out = kEqual;
      } else if (nothing) {
        out = kDigNothing;
      } else {
        EXPECT_EQ(p - qc, uc.dig_cost) << "dig forbidden without a reason";
        out = kBoundary;
      }
      add(kDigCat, out, random_choice(kRobotDig));
    }
    if (!((types >> kRobotSelfDestruct) & 1)) {
      EXPECT_LE(p - qc, uc.self_destruct_cost);
      add(kSelfDestructCat, p - qc < uc.self_destruct_cost ? kEqual : kBoundary,
          random_choice(kRobotSelfDestruct));
    }
  }
  std::vector<int> nonempty;
  for (int c = 0; c < kNumCategories; ++c) {
    if (!cands[c].empty()) nonempty.push_back(c);
  }
  if (nonempty.empty()) return std::nullopt;
  const auto& pick = cands[nonempty[UniformInt(
      rng, 0, static_cast<int64_t>(nonempty.size()) - 1)]];
  return pick[UniformInt(rng, 0, static_cast<int64_t>(pick.size()) - 1)];
}

// The first difference between two states in the board, factories (cargo,
// power) and units (positions, power, cargo), ignoring queues and statistics;
// units in `loose_units` and factories in `loose_factories` are compared by
// position / cargo only (their power and, for units, cargo may differ).
std::string Diff(const State& a, const State& b,
                 const std::set<int32_t>& loose_units,
                 const std::set<int32_t>& loose_factories) {
  std::ostringstream out;
  if (a.env_steps != b.env_steps || a.global_id != b.global_id)
    return "env_steps/global_id";
  const lux::Board& x = a.board;
  const lux::Board& y = b.board;
  for (int t = 0; t < x.NumCells(); ++t) {
    if (x.rubble[t] != y.rubble[t] || x.lichen[t] != y.lichen[t] ||
        x.lichen_strains[t] != y.lichen_strains[t] ||
        x.factory_occupancy[t] != y.factory_occupancy[t]) {
      out << "board tile " << t / x.size << "," << t % x.size;
      return out.str();
    }
  }
  for (int p = 0; p < 2; ++p) {
    if (a.units[p].size() != b.units[p].size()) return "unit count";
    for (size_t i = 0; i < a.units[p].size(); ++i) {
      const Unit& u = a.units[p][i];
      const Unit& v = b.units[p][i];
      if (u.id != v.id || u.pos != v.pos) {
        out << "unit_" << u.id << " position";
        return out.str();
      }
      if (loose_units.count(u.id)) continue;
      if (u.power != v.power || !(u.cargo == v.cargo)) {
        out << "unit_" << u.id << " power " << u.power << " vs " << v.power
            << " or cargo";
        return out.str();
      }
    }
    if (a.factories[p].size() != b.factories[p].size()) return "factory count";
    for (size_t i = 0; i < a.factories[p].size(); ++i) {
      const lux::Factory& f = a.factories[p][i];
      const lux::Factory& g = b.factories[p][i];
      if (f.id != g.id || !(f.cargo == g.cargo)) {
        out << "factory_" << f.id << " cargo";
        return out.str();
      }
      if (!loose_factories.count(f.id) && f.power != g.power) {
        out << "factory_" << f.id << " power";
        return out.str();
      }
    }
  }
  return "";
}

void CheckForbiddenOnState(const Spec& spec, const Game& game,
                           std::mt19937_64& rng, ForbiddenStats& st) {
  State s = game.state();
  for (auto& units : s.units) {
    for (Unit& u : units) u.action_queue.clear();
  }
  for (auto& factories : s.factories) {
    for (lux::Factory& f : factories) f.action_queue.clear();
  }
  absl::StatusOr<Game> created = Game::FromState(std::move(s));
  ASSERT_OK(created.status());
  const Game iso = *std::move(created);
  const State& is = iso.state();
  ++st.states;
  SCOPED_TRACE(testing::Message() << "env_steps " << is.env_steps);
  std::array<ActionMasks, 2> masks;
  for (int p = 0; p < 2; ++p) ComputeMasks(spec, iso, p, masks[p], kPaperMasks);
  const int width = spec.width();

  // Isolated robots, in random order.
  std::vector<std::pair<int, int>> order;
  for (int p = 0; p < 2; ++p) {
    for (int i = 0; i < static_cast<int>(is.units[p].size()); ++i)
      order.push_back({p, i});
  }
  for (int i = static_cast<int>(order.size()) - 1; i > 0; --i) {
    std::swap(order[i], order[UniformInt(rng, 0, i)]);
  }
  std::vector<lux::Pos> picked;
  std::vector<Probe> probes;
  for (auto [p, i] : order) {
    const Unit& u = is.units[p][i];
    bool isolated = true;
    for (const lux::Pos& q : picked) {
      isolated &= std::abs(q.x - u.pos.x) + std::abs(q.y - u.pos.y) >= 3;
    }
    if (!isolated) continue;
    std::optional<Probe> probe = ForbiddenProbe(
        iso, p, u, masks[p].robot[u.pos.y * width + u.pos.x], rng);
    if (!probe) continue;
    picked.push_back(u.pos);
    ++st.counts[probe->category][probe->outcome];
    if (probe->outcome != kBoundary) probes.push_back(*probe);
  }

  lux::JointAction forbidden, baseline;
  const UnitAction idle = lux::MakeRecharge(is.config.max_transfer_amount + 1);
  std::set<int32_t> loose_units, loose_factories;
  for (const Probe& pr : probes) {
    const Unit& u = *iso.FindUnit(pr.team, pr.id);
    const std::optional<UnitAction> a =
        DecodeRobotChoice(spec, iso, u, pr.choice);
    ASSERT_TRUE(a.has_value());
    forbidden[pr.team].main.entries.push_back(lux::MakeQueueEntry(u.id, {*a}));
    baseline[pr.team].main.entries.push_back(lux::MakeQueueEntry(u.id, {idle}));
    if (pr.outcome == kDigNothing || pr.outcome == kLost ||
        pr.outcome == kSmallPower) {
      loose_units.insert(u.id);
    }
    if (pr.outcome == kSmallPower) {  // the receiver, if any
      const int d = pr.choice.transfer_direction;
      const int tx = u.pos.x + lux::kDeltaX[d], ty = u.pos.y + lux::kDeltaY[d];
      if (is.board.OnMap(tx, ty)) {
        if (const Unit* r = iso.UnitAt(tx, ty)) loose_units.insert(r->id);
        const int32_t occ = is.board.factory_occupancy[is.board.Index(tx, ty)];
        if (occ != -1) loose_factories.insert(occ);
      }
    }
  }
  // Factories: one forbidden action each, when it is one the engine refuses.
  for (int p = 0; p < 2; ++p) {
    for (const lux::Factory& f : is.factories[p]) {
      const uint8_t fm = masks[p].factory[f.pos.y * width + f.pos.x];
      std::vector<std::pair<Category, lux::FactoryAction>> c;
      if (!((fm >> kFactoryBuildLight) & 1))
        c.push_back({kBuildLightCat, lux::FactoryAction::kBuildLight});
      if (!((fm >> kFactoryBuildHeavy) & 1))
        c.push_back({kBuildHeavyCat, lux::FactoryAction::kBuildHeavy});
      if (!((fm >> kFactoryWater) & 1)) {
        const int cached =
            CeilDiv(static_cast<int>(f.grow_lichen_positions.size()),
                    is.config.lichen_watering_cost_factor);
        if (cached > f.cargo.water) {
          c.push_back({kWaterInvalidCat, lux::FactoryAction::kWater});
        } else {
          ++st.counts[kWaterHeuristicCat][kPaperRule];
        }
      }
      if (c.empty()) continue;
      const auto& [cat, action] =
          c[UniformInt(rng, 0, static_cast<int64_t>(c.size()) - 1)];
      ++st.counts[cat][kEqual];
      forbidden[p].main.entries.push_back(lux::MakeFactoryEntry(f.id, action));
    }
  }

  Game g_forbidden = iso;
  Game g_baseline = iso;
  const lux::StepResult rf = g_forbidden.Step(forbidden);
  const lux::StepResult rb = g_baseline.Step(baseline);
  EXPECT_EQ(rf.failed, rb.failed);
  EXPECT_EQ(rf.rewards, rb.rewards);
  const State& sf = g_forbidden.state();
  const State& sb = g_baseline.state();
  const std::string diff = Diff(sf, sb, loose_units, loose_factories);
  EXPECT_EQ(diff, "") << "a forbidden action changed the game";

  // The loose ones.
  int64_t loose_power_f = 0, loose_power_b = 0;
  for (int32_t id : loose_units) {
    for (int p = 0; p < 2; ++p) {
      const Unit* uf = g_forbidden.FindUnit(p, id);
      const Unit* ub = g_baseline.FindUnit(p, id);
      if (uf == nullptr || ub == nullptr) continue;
      loose_power_f += uf->power;
      loose_power_b += ub->power;
    }
  }
  for (int32_t id : loose_factories) {
    for (int p = 0; p < 2; ++p) {
      const lux::Factory* ff = g_forbidden.FindFactory(p, id);
      const lux::Factory* fb = g_baseline.FindFactory(p, id);
      if (ff == nullptr || fb == nullptr) continue;
      loose_power_f += ff->power;
      loose_power_b += fb->power;
    }
  }
  EXPECT_LE(loose_power_f, loose_power_b) << "power was created";
  for (const Probe& pr : probes) {
    const Unit* uf = g_forbidden.FindUnit(pr.team, pr.id);
    const Unit* ub = g_baseline.FindUnit(pr.team, pr.id);
    ASSERT_TRUE(uf != nullptr && ub != nullptr);
    const lux::UnitConfig& uc = is.config.Robot(uf->type);
    SCOPED_TRACE(testing::Message()
                 << "unit_" << pr.id << " " << kCategoryNames[pr.category]);
    switch (pr.outcome) {
      case kDigNothing:
        EXPECT_EQ(uf->power, ub->power - uc.dig_cost);
        EXPECT_EQ(uf->cargo, ub->cargo);
        break;
      case kLost: {
        const int res = std::array<int, 3>{0, 1, 4}[pr.choice.resource];
        EXPECT_LE(uf->cargo.ice, ub->cargo.ice);
        EXPECT_LE(uf->cargo.ore, ub->cargo.ore);
        EXPECT_LE(uf->power, ub->power);
        if (res != 0) {
          EXPECT_EQ(uf->cargo.ice, ub->cargo.ice);
        }
        if (res != 1) {
          EXPECT_EQ(uf->cargo.ore, ub->cargo.ore);
        }
        if (res != 4) {
          EXPECT_EQ(uf->power, ub->power);
        }
        EXPECT_EQ(uf->cargo.water, ub->cargo.water);
        EXPECT_EQ(uf->cargo.metal, ub->cargo.metal);
        break;
      }
      case kSmallPower:
        EXPECT_EQ(uf->cargo, ub->cargo);
        EXPECT_LE(uf->power, ub->power);
        EXPECT_GE(uf->power, ub->power - (kMinPowerTransferForTest - 1));
        break;
      default:
        break;
    }
  }
}

TEST(ActionsPropertyTest, ForbiddenActionsAreInvalidOrPointless) {
  const Spec spec = MakeSpec(48);
  ForbiddenStats st;
  int64_t turn_index = 0;
  PlayGames(/*seed_base=*/5000,
            [&](Game& game, const GameSetup& setup, std::mt19937_64& rng) {
              if (turn_index++ % 3 == 0) {
                CheckForbiddenOnState(spec, game, rng, st);
                if (::testing::Test::HasFatalFailure()) return;
              }
              Turn turn;
              SampleTurn(spec, game, setup.weights, setup.options, rng, turn);
              game.Step(turn.joint);
            });
  std::printf("forbidden-action property: %lld states\n",
              static_cast<long long>(st.states));
  std::printf("  %-30s", "category");
  for (const char* o : kOutcomeNames) std::printf(" %12s", o);
  std::printf("\n");
  for (int c = 0; c < kNumCategories; ++c) {
    std::printf("  %-30s", kCategoryNames[c]);
    for (int o = 0; o < kNumOutcomes; ++o) {
      std::printf(" %12lld", static_cast<long long>(st.counts[c][o]));
    }
    std::printf("\n");
  }
  for (int c = 0; c < kNumCategories; ++c) {
    int64_t total = 0;
    for (int64_t n : st.counts[c]) total += n;
    // Factories low on water are rare in these games (the hand-built tests
    // cover them).
    EXPECT_GT(total, c == kWaterInvalidCat || c == kWaterHeuristicCat ? 0 : 20)
        << kCategoryNames[c];
  }
}

// EncodeActions inverts DecodeActions on allowed choices, up to what the
// decoding loses: a NOOP robot runs its queue's front (so it encodes as that
// front), and of amount buckets that decode to the same amount the smallest
// comes back. Random games as above, with either skip_unchanged_queue.
TEST(ActionsPropertyTest, EncodeInvertsDecodeOfAllowedChoices) {
  const Spec spec = MakeSpec(48);
  constexpr int kEncodeGames = 6;
  constexpr int kEncodeMainSteps = 300;
  int64_t robots = 0, fronts = 0, factories = 0;
  std::vector<RobotChoice> robot(spec.num_cells());
  std::vector<int8_t> factory(spec.num_cells());
  for (int k = 0; k < kEncodeGames; ++k) {
    lux::EnvConfig config;
    const uint64_t seed = 7000 + static_cast<uint64_t>(k);
    absl::StatusOr<Game> created =
        Game::FromBoard(config, lux::testing::RandomBoard(config, seed));
    ASSERT_OK(created.status());
    Game game = *std::move(created);
    lux::testing::RandomPolicy policy(seed * 31 + 7);
    std::mt19937_64 rng(seed * 1000003 + 11);
    const Weights weights;
    DecodeOptions options;
    options.skip_unchanged_queue = k % 2 == 0;
    int main_steps = 0;
    while (!game.done() && main_steps < kEncodeMainSteps) {
      if (game.phase() != lux::Phase::kMain) {
        game.Step(policy.ActJoint(game));
        continue;
      }
      ++main_steps;
      // Some turns by the random policy, so that queues hold its multi-action,
      // repeating queues.
      if (Chance(rng, 0.2)) {
        game.Step(policy.ActJoint(game));
        continue;
      }
      Turn turn;
      SampleTurn(spec, game, weights, options, rng, turn);
      ASSERT_FALSE(::testing::Test::HasFatalFailure());
      const State& s = game.state();
      for (int p = 0; p < 2; ++p) {
        EncodeActions(spec, game, p, turn.joint[p], robot.data(),
                      factory.data());
        std::vector<RobotChoice> want(spec.num_cells());
        for (const Unit& u : s.units[p]) {
          const int cell = spec.Cell(u.pos.x, u.pos.y);
          const RobotChoice c = turn.robot[p][cell];
          ++robots;
          if (c.type == kRobotNoop) {
            if (!u.action_queue.empty()) {
              ++fronts;
              want[cell] =
                  EncodeRobotAction(spec, game, u, u.action_queue.front());
            }
            continue;
          }
          want[cell] = Canonical(c);
          if (c.type == kRobotTransfer) {
            const int res = std::array<int, 3>{0, 1, 4}[c.resource];
            const int64_t held = res == 0   ? u.cargo.ice
                                 : res == 1 ? u.cargo.ore
                                            : u.power;
            auto amount = [&](int b) {
              return std::min<int64_t>(
                  held * std::array<int, 4>{25, 50, 75, 95}[b] / 100,
                  config.max_transfer_amount);
            };
            int8_t b = 0;
            while (amount(b) != amount(c.amount)) ++b;
            want[cell].amount = b;
          }
        }
        for (int cell = 0; cell < spec.num_cells(); ++cell) {
          ASSERT_EQ(robot[cell], want[cell])
              << "game " << k << " turn " << main_steps << " player " << p
              << " cell " << cell << " chosen type "
              << int{turn.robot[p][cell].type};
        }
        ASSERT_EQ(factory, turn.factory[p]);
        factories += static_cast<int64_t>(s.factories[p].size());
      }
      game.Step(turn.joint);
    }
  }
  // The games are long enough to cover many robots, some running a front.
  EXPECT_GT(robots, 5000);
  EXPECT_GT(fronts, 100);
  EXPECT_GT(factories, 1000);
}

}  // namespace
}  // namespace luxrl::rl
