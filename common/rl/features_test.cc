#include "common/rl/features.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <random>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/lux/action.h"
#include "common/lux/game.h"
#include "common/lux/state.h"
#include "common/lux/testing/state_builder.h"
#include "common/rl/spec.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::rl {
namespace {

using lux::testing::StateBuilder;
using ::testing::HasSubstr;

// Every plane, in enum order (so PlaneIndex(plane) == plane).
std::vector<std::string> AllPlaneNames() {
  std::vector<std::string> names;
  for (const PlaneInfo& p : PlaneTable()) names.emplace_back(p.name);
  return names;
}

Spec MakeSpec(int size, const std::vector<std::string>& names) {
  absl::StatusOr<Spec> spec = Spec::Create(size, names);
  EXPECT_TRUE(spec.ok()) << spec.status();
  return *std::move(spec);
}

// The value the planes should hold: k / scale computed as the encoding does.
float Q(int k, int scale) {
  return static_cast<float>(k) / static_cast<float>(scale);
}

// Planes of one player's view, with accessors by plane and board coordinates.
class View {
 public:
  View(const Spec& spec, const lux::Game& game, int player)
      : spec_(spec), data_(spec.obs_floats(), -7.0f) {
    WritePlanes(spec, game, player, data_.data());
  }
  float At(Plane plane, int x, int y) const {
    const int p = spec_.PlaneIndex(plane);
    EXPECT_GE(p, 0);
    return data_[(static_cast<size_t>(p) * spec_.height() + y) * spec_.width() +
                 x];
  }
  // Number of non-zero cells of a plane.
  int NonZero(Plane plane) const {
    const int p = spec_.PlaneIndex(plane);
    int count = 0;
    for (int i = 0; i < spec_.num_cells(); ++i)
      count += data_[p * spec_.num_cells() + i] != 0.0f;
    return count;
  }
  const std::vector<float>& data() const { return data_; }

 private:
  const Spec& spec_;
  std::vector<float> data_;
};

// ---- Board planes.

TEST(FeaturesTest, BoardPlanesUseBoardCoordinates) {
  StateBuilder sb(16, 0, 2);
  lux::Board& b = sb.board();
  b.rubble[b.Index(3, 5)] = 37;
  b.rubble[b.Index(15, 0)] = 100;
  b.ice[b.Index(2, 9)] = 1;
  b.ore[b.Index(9, 2)] = 1;
  const int32_t f0 = sb.AddFactory(0, 12, 12, {0, 0, 100, 0});
  const int32_t f1 = sb.AddFactory(1, 4, 12, {0, 0, 100, 0});
  b.lichen[b.Index(7, 1)] = 50;
  b.lichen_strains[b.Index(7, 1)] = f0;
  b.lichen[b.Index(1, 7)] = 20;
  b.lichen_strains[b.Index(1, 7)] = f1;
  const lux::Game game = sb.Build();
  const Spec spec = MakeSpec(16, AllPlaneNames());
  for (int player = 0; player < 2; ++player) {
    SCOPED_TRACE(player);
    const View v(spec, game, player);
    EXPECT_EQ(v.At(Plane::kRubble, 3, 5), Q(37, 100));
    EXPECT_EQ(v.At(Plane::kRubble, 5, 3), 0.0f);
    EXPECT_EQ(v.At(Plane::kRubble, 15, 0), 1.0f);
    EXPECT_EQ(v.NonZero(Plane::kRubble), 2);
    EXPECT_EQ(v.At(Plane::kIce, 2, 9), 1.0f);
    EXPECT_EQ(v.At(Plane::kIce, 9, 2), 0.0f);
    EXPECT_EQ(v.NonZero(Plane::kIce), 1);
    EXPECT_EQ(v.At(Plane::kOre, 9, 2), 1.0f);
    EXPECT_EQ(v.NonZero(Plane::kOre), 1);
    EXPECT_EQ(v.At(Plane::kIsResource, 2, 9), 1.0f);
    EXPECT_EQ(v.At(Plane::kIsResource, 9, 2), 1.0f);
    EXPECT_EQ(v.NonZero(Plane::kIsResource), 2);
    // Lichen of any strain is positive for both players.
    EXPECT_EQ(v.At(Plane::kLichen, 7, 1), Q(50, 100));
    EXPECT_EQ(v.At(Plane::kLichen, 1, 7), Q(20, 100));
    EXPECT_EQ(v.NonZero(Plane::kLichen), 2);
    // lichen_owner is signed by the strain's owner.
    const float own = player == 0 ? 1.0f : -1.0f;
    EXPECT_EQ(v.At(Plane::kOwnLichenStrain, 7, 1), own * Q(50, 100));
    EXPECT_EQ(v.At(Plane::kOwnLichenStrain, 1, 7), -own * Q(20, 100));
    EXPECT_EQ(v.NonZero(Plane::kOwnLichenStrain), 2);
  }
}

TEST(FeaturesTest, LichenOfAnUnknownStrainHasNoOwner) {
  StateBuilder sb(16, 0, 2);
  sb.AddFactory(0, 12, 12, {0, 0, 100, 0});
  sb.AddFactory(1, 4, 4, {0, 0, 100, 0});
  lux::Board& b = sb.board();
  b.lichen[b.Index(8, 8)] = 30;
  b.lichen_strains[b.Index(8, 8)] = 99;
  sb.state().global_id = 100;
  const lux::Game game = sb.Build();
  const Spec spec = MakeSpec(16, AllPlaneNames());
  const View v(spec, game, 0);
  EXPECT_EQ(v.At(Plane::kLichen, 8, 8), Q(30, 100));
  EXPECT_EQ(v.At(Plane::kOwnLichenStrain, 8, 8), 0.0f);
}

// ---- Robots.

TEST(FeaturesTest, RobotPlanesFromBothPlayersPointsOfView) {
  StateBuilder sb(16, 0, 2);
  sb.AddFactory(0, 3, 3, {0, 0, 100, 0});
  sb.AddFactory(1, 12, 12, {0, 0, 100, 0});
  // Own light robot on its factory (not the centre), carrying ice and ore, with
  // a queue.
  sb.AddUnit(0, lux::UnitType::kLight, 4, 2, 150,
             {lux::MakeMove(2), lux::MakeDig()}, {17, 3, 0, 0});
  // Opponent heavy robot off any factory, no cargo, a transfer queued.
  sb.AddUnit(1, lux::UnitType::kHeavy, 9, 6, 2999,
             {lux::MakeTransfer(3, 0, 10)});
  // Opponent light robot standing on its own factory centre, empty queue, only
  // ore.
  sb.AddUnit(1, lux::UnitType::kLight, 12, 12, 0, {}, {0, 40, 0, 0});
  const lux::Game game = sb.Build();
  const Spec spec = MakeSpec(16, AllPlaneNames());
  for (int player = 0; player < 2; ++player) {
    SCOPED_TRACE(player);
    const View v(spec, game, player);
    const float s0 = player == 0 ? 1.0f : -1.0f;  // sign of player 0's things
    const float s1 = -s0;
    EXPECT_EQ(v.At(Plane::kLightUnits, 4, 2), s0);
    EXPECT_EQ(v.At(Plane::kLightUnits, 2, 4), 0.0f);
    EXPECT_EQ(v.At(Plane::kLightUnits, 12, 12), s1);
    EXPECT_EQ(v.At(Plane::kLightUnits, 9, 6), 0.0f);
    EXPECT_EQ(v.NonZero(Plane::kLightUnits), 2);
    EXPECT_EQ(v.At(Plane::kHeavyUnits, 9, 6), s1);
    EXPECT_EQ(v.NonZero(Plane::kHeavyUnits), 1);

    EXPECT_EQ(v.At(Plane::kUnitIce, 4, 2), s0 * Q(17, 3000));
    EXPECT_EQ(v.At(Plane::kUnitOre, 4, 2), s0 * Q(3, 3000));
    EXPECT_EQ(v.At(Plane::kUnitOre, 12, 12), s1 * Q(40, 3000));
    EXPECT_EQ(v.NonZero(Plane::kUnitIce), 1);
    EXPECT_EQ(v.NonZero(Plane::kUnitOre), 2);
    EXPECT_EQ(v.At(Plane::kUnitPower, 4, 2), s0 * Q(150, 1000));
    EXPECT_EQ(v.At(Plane::kUnitPower, 9, 6), s1 * Q(2999, 1000));
    EXPECT_EQ(v.At(Plane::kUnitPower, 12, 12), 0.0f);
    EXPECT_EQ(v.NonZero(Plane::kUnitPower), 2);

    EXPECT_EQ(v.At(Plane::kUnitOnFactory, 4, 2), s0);
    EXPECT_EQ(v.At(Plane::kUnitOnFactory, 12, 12), s1);
    EXPECT_EQ(v.At(Plane::kUnitOnFactory, 9, 6), 0.0f);
    EXPECT_EQ(v.NonZero(Plane::kUnitOnFactory), 2);

    EXPECT_EQ(v.At(Plane::kUnitHasIce, 4, 2), s0);
    EXPECT_EQ(v.NonZero(Plane::kUnitHasIce), 1);
    EXPECT_EQ(v.At(Plane::kUnitHasOre, 4, 2), s0);
    EXPECT_EQ(v.At(Plane::kUnitHasOre, 12, 12), s1);
    EXPECT_EQ(v.NonZero(Plane::kUnitHasOre), 2);

    // Queue heads: move (type 0) right (2); transfer (type 1) down (3); empty.
    EXPECT_EQ(v.At(Plane::kQueueHeadType, 4, 2), s0 * Q(1, 6));
    EXPECT_EQ(v.At(Plane::kQueueHeadDirection, 4, 2), s0 * Q(2, 4));
    EXPECT_EQ(v.At(Plane::kQueueHeadType, 9, 6), s1 * Q(2, 6));
    EXPECT_EQ(v.At(Plane::kQueueHeadDirection, 9, 6), s1 * Q(3, 4));
    EXPECT_EQ(v.At(Plane::kQueueHeadType, 12, 12), 0.0f);
    EXPECT_EQ(v.NonZero(Plane::kQueueHeadType), 2);
    EXPECT_EQ(v.NonZero(Plane::kQueueHeadDirection), 2);

    // Own minus opponent robots: 1 - 2.
    EXPECT_EQ(v.At(Plane::kTeamUnitCount, 0, 0),
              (player == 0 ? -1.0f : 1.0f) * Q(1, 50));
    EXPECT_EQ(v.At(Plane::kTeamUnitCount, 15, 15),
              v.At(Plane::kTeamUnitCount, 0, 0));
  }
}

TEST(FeaturesTest, QueueHeadOfOtherActionTypes) {
  StateBuilder sb(16, 0, 2);
  sb.AddFactory(0, 3, 3, {0, 0, 100, 0});
  sb.AddFactory(1, 12, 12, {0, 0, 100, 0});
  sb.AddUnit(0, lux::UnitType::kHeavy, 8, 1, 100, {lux::MakeRecharge(50)});
  sb.AddUnit(0, lux::UnitType::kHeavy, 8, 2, 100, {lux::MakeSelfDestruct()});
  sb.AddUnit(0, lux::UnitType::kHeavy, 8, 3, 100, {lux::MakePickup(4, 20)});
  sb.AddUnit(0, lux::UnitType::kHeavy, 8, 4, 100,
             {lux::MakeDig(), lux::MakeMove(1)});
  const lux::Game game = sb.Build();
  const Spec spec = MakeSpec(16, {"queue_head_type", "queue_head_direction"});
  const View v(spec, game, 0);
  EXPECT_EQ(v.At(Plane::kQueueHeadType, 8, 1), Q(6, 6));
  EXPECT_EQ(v.At(Plane::kQueueHeadType, 8, 2), Q(5, 6));
  EXPECT_EQ(v.At(Plane::kQueueHeadType, 8, 3), Q(3, 6));
  EXPECT_EQ(v.At(Plane::kQueueHeadType, 8, 4), Q(4, 6));
  EXPECT_EQ(v.NonZero(Plane::kQueueHeadDirection), 0);
}

// ---- Factories.

TEST(FeaturesTest, FactoryPlanesCoverTheThreeByThree) {
  StateBuilder sb(16, /*turn=*/900, 2);
  sb.AddFactory(0, 3, 10,
                {45, 0, 100, 7});  // water 100 == 100 turns left: survives
  sb.AddFactory(1, 11, 2, {0, 12, 99, 0});  // 99 < 100: does not
  const lux::Game game = sb.Build();
  const Spec spec = MakeSpec(16, AllPlaneNames());
  for (int player = 0; player < 2; ++player) {
    SCOPED_TRACE(player);
    const View v(spec, game, player);
    const float s0 = player == 0 ? 1.0f : -1.0f;
    const float s1 = -s0;
    for (int dx = -1; dx <= 1; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        const int x0 = 3 + dx, y0 = 10 + dy, x1 = 11 + dx, y1 = 2 + dy;
        EXPECT_EQ(v.At(Plane::kFactories, x0, y0), s0);
        EXPECT_EQ(v.At(Plane::kFactories, x1, y1), s1);
        EXPECT_EQ(v.At(Plane::kFactoryIce, x0, y0), s0 * Q(45, 150));
        EXPECT_EQ(v.At(Plane::kFactoryIce, x1, y1), 0.0f);
        EXPECT_EQ(v.At(Plane::kFactoryOre, x0, y0), 0.0f);
        EXPECT_EQ(v.At(Plane::kFactoryOre, x1, y1), s1 * Q(12, 150));
        EXPECT_EQ(v.At(Plane::kFactoryWater, x0, y0), s0 * Q(100, 150));
        EXPECT_EQ(v.At(Plane::kFactoryWater, x1, y1), s1 * Q(99, 150));
        EXPECT_EQ(v.At(Plane::kFactoryMetal, x0, y0), s0 * Q(7, 150));
        EXPECT_EQ(v.At(Plane::kFactoryMetal, x1, y1), 0.0f);
        EXPECT_EQ(v.At(Plane::kFactoryHasIce, x0, y0), s0);
        EXPECT_EQ(v.At(Plane::kFactoryHasOre, x1, y1), s1);
        EXPECT_EQ(v.At(Plane::kFactoryWillSurvive, x0, y0), s0);
        EXPECT_EQ(v.At(Plane::kFactoryWillSurvive, x1, y1), 0.0f);
      }
    }
    EXPECT_EQ(v.NonZero(Plane::kFactories), 18);
    EXPECT_EQ(v.NonZero(Plane::kFactoryIce), 9);
    EXPECT_EQ(v.NonZero(Plane::kFactoryOre), 9);
    EXPECT_EQ(v.NonZero(Plane::kFactoryWater), 18);
    EXPECT_EQ(v.NonZero(Plane::kFactoryMetal), 9);
    EXPECT_EQ(v.NonZero(Plane::kFactoryHasIce), 9);
    EXPECT_EQ(v.NonZero(Plane::kFactoryHasOre), 9);
    EXPECT_EQ(v.NonZero(Plane::kFactoryWillSurvive), 9);
    // Nothing of a factory leaks into the robot planes.
    EXPECT_EQ(v.NonZero(Plane::kUnitOnFactory), 0);
    EXPECT_EQ(v.NonZero(Plane::kLightUnits), 0);
    // Team totals: water 100 - 99, metal 7 - 0, broadcast.
    EXPECT_EQ(v.At(Plane::kTeamWaterTotal, 0, 0), s0 * Q(1, 1000));
    EXPECT_EQ(v.At(Plane::kTeamMetalTotal, 7, 9), s0 * Q(7, 1000));
    EXPECT_EQ(v.NonZero(Plane::kTeamWaterTotal), 256);
  }
}

TEST(FeaturesTest, WillSurviveCountsTheUpkeepOfEveryRemainingTurn) {
  // At turn t, turns t..999 remain; a factory needs that much water (no
  // refining counted).
  for (const int turn : {0, 500, 999}) {
    StateBuilder sb(16, turn, 2);
    const int need = 1000 - turn;
    sb.AddFactory(0, 3, 3, {0, 0, need, 0});
    sb.AddFactory(0, 12, 12, {400, 0, need - 1, 0});
    sb.AddFactory(1, 3, 12, {0, 0, 0, 0});
    const lux::Game game = sb.Build();
    const Spec spec = MakeSpec(16, {"factory_will_survive"});
    const View v(spec, game, 0);
    EXPECT_EQ(v.At(Plane::kFactoryWillSurvive, 3, 3), 1.0f) << turn;
    EXPECT_EQ(v.At(Plane::kFactoryWillSurvive, 12, 12), 0.0f) << turn;
    EXPECT_EQ(v.At(Plane::kFactoryWillSurvive, 3, 12), 0.0f) << turn;
  }
}

// ---- Clock planes.

TEST(FeaturesTest, IsDayFollowsTheEnginesClock) {
  const Spec spec = MakeSpec(16, AllPlaneNames());
  struct Case {
    int turn;
    float day;
    int countdown;
  };
  for (const Case& c : {Case{0, 1, 30}, Case{1, 1, 29}, Case{29, 1, 1},
                        Case{30, 0, 20}, Case{49, 0, 1}, Case{50, 1, 30},
                        Case{79, 1, 1}, Case{80, 0, 20}, Case{999, 0, 1}}) {
    SCOPED_TRACE(c.turn);
    StateBuilder sb(16, c.turn, 3);
    sb.AddFactory(0, 3, 3, {0, 0, 100, 0});
    sb.AddFactory(1, 12, 12, {0, 0, 100, 0});
    const lux::Game game = sb.Build();
    ASSERT_EQ(game.state().real_env_steps(), c.turn);
    for (int player = 0; player < 2; ++player) {
      const View v(spec, game, player);
      EXPECT_EQ(v.At(Plane::kIsDay, 0, 0), c.day);
      EXPECT_EQ(v.At(Plane::kIsDay, 15, 7), c.day);
      EXPECT_EQ(v.NonZero(Plane::kIsDay), c.day != 0 ? 256 : 0);
      EXPECT_EQ(v.At(Plane::kDayCountdown, 5, 9), Q(c.countdown, 50));
      EXPECT_EQ(v.At(Plane::kTurnProgress, 9, 5), Q(c.turn, 1000));
      EXPECT_EQ(v.NonZero(Plane::kTurnProgress), c.turn != 0 ? 256 : 0);
    }
  }
}

TEST(FeaturesTest, IsDayMatchesTheEnginesRobotCharging) {
  // The engine charges robots on day turns only: a turn-29 step charges, a
  // turn-30 step not.
  for (const int turn : {29, 30, 49, 50}) {
    StateBuilder sb(16, turn, 2);
    sb.AddFactory(0, 3, 3, {0, 0, 100, 0});
    sb.AddFactory(1, 12, 12, {0, 0, 100, 0});
    sb.AddUnit(0, lux::UnitType::kLight, 8, 8, 10);
    lux::Game game = sb.Build();
    const Spec spec = MakeSpec(16, {"is_day"});
    const View v(spec, game, 0);
    game.Step({});
    const bool charged = game.state().units[0][0].power > 10;
    EXPECT_EQ(v.At(Plane::kIsDay, 0, 0), charged ? 1.0f : 0.0f) << turn;
  }
}

TEST(FeaturesTest, ClockPlanesFollowTheConfig) {
  StateBuilder sb(16, 37, 2);
  sb.state().config.cycle_length = 20;
  sb.state().config.day_length = 12;
  sb.state().config.max_episode_length = 400;
  sb.AddFactory(0, 3, 3, {0, 0, 100, 0});
  sb.AddFactory(1, 12, 12, {0, 0, 100, 0});
  const lux::Game game = sb.Build();
  const Spec spec = MakeSpec(16, AllPlaneNames());
  const View v(spec, game, 1);
  // 37 % 20 = 17 >= 12: night, 3 turns to the next day.
  EXPECT_EQ(v.At(Plane::kIsDay, 1, 1), 0.0f);
  EXPECT_EQ(v.At(Plane::kDayCountdown, 1, 1), Q(3, 20));
  EXPECT_EQ(v.At(Plane::kTurnProgress, 1, 1), Q(37, 400));
  // 400 - 37 = 363 turns left; 100 water does not last.
  EXPECT_EQ(v.NonZero(Plane::kFactoryWillSurvive), 0);
}

TEST(FeaturesTest, EarlyPhasesAreWrittenWithoutError) {
  // Bid step (no teams yet) and a placement step: the real turn is negative;
  // is_day uses Python's modulo as the reference engine's is_day() does.
  const Spec spec = MakeSpec(16, AllPlaneNames());
  for (const int env_steps : {0, 2}) {
    SCOPED_TRACE(env_steps);
    StateBuilder sb(16, 0, 2);
    sb.state().env_steps = env_steps;
    if (env_steps == 0) {
      sb.state().teams = {};
    } else {
      sb.AddFactory(0, 3, 3, {0, 0, 150, 150});
    }
    const lux::Game game = sb.Build();
    const int turn = game.state().real_env_steps();
    ASSERT_LT(turn, 0);
    const View v(spec, game, 1);
    const int phase = ((turn % 50) + 50) % 50;  // 45 or 47: night
    EXPECT_EQ(v.At(Plane::kIsDay, 0, 0), phase < 30 ? 1.0f : 0.0f);
    EXPECT_EQ(v.At(Plane::kDayCountdown, 0, 0), Q(50 - phase, 50));
    EXPECT_EQ(v.NonZero(Plane::kTurnProgress), 0);
    EXPECT_EQ(v.At(Plane::kFactories, 3, 3), env_steps == 0 ? 0.0f : -1.0f);
    EXPECT_EQ(v.At(Plane::kTeamWaterTotal, 9, 9),
              env_steps == 0 ? 0.0f : -Q(150, 1000));
  }
}

TEST(FeaturesTest, TeamTotalsSumEveryFactoryAndRobot) {
  StateBuilder sb(24, 0, 3);
  sb.AddFactory(0, 3, 3, {0, 0, 500, 20});
  sb.AddFactory(0, 3, 10, {0, 0, 250, 30});
  sb.AddFactory(1, 20, 20, {0, 0, 1000, 5});
  for (int i = 0; i < 7; ++i)
    sb.AddUnit(0, lux::UnitType::kLight, 10 + i, 1, /*power=*/0);
  for (int i = 0; i < 3; ++i)
    sb.AddUnit(1, lux::UnitType::kHeavy, 10 + i, 20, /*power=*/0);
  const lux::Game game = sb.Build();
  const Spec spec = MakeSpec(24, {"team_water", "team_metal", "team_units"});
  const View v0(spec, game, 0);
  const View v1(spec, game, 1);
  EXPECT_EQ(v0.At(Plane::kTeamWaterTotal, 5, 17), Q(-250, 1000));
  EXPECT_EQ(v1.At(Plane::kTeamWaterTotal, 17, 5), Q(250, 1000));
  EXPECT_EQ(v0.At(Plane::kTeamMetalTotal, 0, 23), Q(45, 1000));
  EXPECT_EQ(v1.At(Plane::kTeamMetalTotal, 23, 0), Q(-45, 1000));
  EXPECT_EQ(v0.At(Plane::kTeamUnitCount, 11, 11), Q(4, 50));
  EXPECT_EQ(v1.At(Plane::kTeamUnitCount, 11, 11), Q(-4, 50));
  EXPECT_EQ(v0.NonZero(Plane::kTeamUnitCount), 24 * 24);
}

TEST(FeaturesTest, FactoryCountsAreBroadcastPerSide) {
  StateBuilder sb(24, 0, 3);
  sb.AddFactory(0, 3, 3, {0, 0, 500, 20});
  sb.AddFactory(0, 3, 10, {0, 0, 250, 30});
  sb.AddFactory(1, 20, 20, {0, 0, 1000, 5});
  const lux::Game game = sb.Build();
  const Spec spec = MakeSpec(24, {"own_factories", "opponent_factories"});
  const View v0(spec, game, 0);
  const View v1(spec, game, 1);
  EXPECT_EQ(v0.At(Plane::kOwnFactoryCount, 0, 0), Q(2, 5));
  EXPECT_EQ(v0.At(Plane::kOpponentFactoryCount, 23, 23), -Q(1, 5));
  EXPECT_EQ(v1.At(Plane::kOwnFactoryCount, 12, 7), Q(1, 5));
  EXPECT_EQ(v1.At(Plane::kOpponentFactoryCount, 7, 12), -Q(2, 5));
  EXPECT_EQ(v0.NonZero(Plane::kOwnFactoryCount), 24 * 24);
  EXPECT_EQ(v1.NonZero(Plane::kOpponentFactoryCount), 24 * 24);
}

// ---- Whole-state properties.

// A random main-phase state: random board, 2..5 factories a side, up to
// `max_units` robots a side with random cargo, power and queues, lichen of all
// strains.
lux::Game RandomState(std::mt19937_64& rng, int size, int max_units) {
  auto uniform = [&](int lo, int hi) {
    return lo + static_cast<int>(rng() % static_cast<uint64_t>(hi - lo + 1));
  };
  const int n = uniform(2, 5);
  StateBuilder sb(size, uniform(0, 999), n);
  lux::Board& b = sb.board();
  for (int t = 0; t < b.NumCells(); ++t) {
    b.rubble[t] = uniform(0, 3) == 0 ? 0 : uniform(0, 100);
    const int r = uniform(0, 40);
    b.ice[t] = r == 0;
    b.ore[t] = r == 1;
  }
  // Factories on a coarse grid so that footprints never overlap.
  std::vector<std::pair<int, int>> slots;
  for (int x = 2; x + 2 < size; x += 4) {
    for (int y = 2; y + 2 < size; y += 4) slots.push_back({x, y});
  }
  std::shuffle(slots.begin(), slots.end(), rng);
  std::vector<int32_t> strains;
  for (int i = 0; i < 2 * n; ++i) {
    const int team = i % 2;
    lux::Cargo cargo{uniform(0, 600), uniform(0, 600), uniform(0, 2000),
                     uniform(0, 400)};
    if (uniform(0, 4) == 0) cargo = {};
    strains.push_back(sb.AddFactory(team, slots[i].first, slots[i].second,
                                    cargo, uniform(0, 5000)));
  }
  for (int t = 0; t < b.NumCells(); ++t) {
    if (b.factory_occupancy[t] >= 0 || uniform(0, 5) != 0) continue;
    b.lichen[t] = uniform(1, 100);
    b.rubble[t] = 0;
    b.lichen_strains[t] =
        strains[uniform(0, static_cast<int>(strains.size()) - 1)];
  }
  std::vector<uint8_t> taken(b.NumCells(), 0);
  for (int team = 0; team < 2; ++team) {
    const int count = uniform(0, max_units);
    for (int i = 0; i < count; ++i) {
      const int x = uniform(0, size - 1);
      const int y = uniform(0, size - 1);
      const int t = b.Index(x, y);
      if (taken[t]) continue;
      const int32_t occ = b.factory_occupancy[t];
      if (occ >= 0 && sb.state().factories[1 - team].end() !=
                          std::find_if(sb.state().factories[1 - team].begin(),
                                       sb.state().factories[1 - team].end(),
                                       [&](const lux::Factory& f) {
                                         return f.id == occ;
                                       })) {
        continue;  // robots never stand on an enemy factory
      }
      taken[t] = 1;
      const bool heavy = uniform(0, 3) == 0;
      lux::Cargo cargo{uniform(0, 1) ? uniform(0, 1000) : 0,
                       uniform(0, 1) ? uniform(0, 1000) : 0, 0, 0};
      std::vector<lux::UnitAction> queue;
      const int len = uniform(0, 3);
      for (int k = 0; k < len; ++k) {
        switch (uniform(0, 5)) {
          case 0:
            queue.push_back(lux::MakeMove(uniform(1, 4)));
            break;
          case 1:
            queue.push_back(
                lux::MakeTransfer(uniform(0, 4), uniform(0, 4), 10));
            break;
          case 2:
            queue.push_back(lux::MakePickup(uniform(0, 4), 10));
            break;
          case 3:
            queue.push_back(lux::MakeDig());
            break;
          case 4:
            queue.push_back(lux::MakeSelfDestruct());
            break;
          default:
            queue.push_back(lux::MakeRecharge(uniform(0, 100)));
            break;
        }
      }
      sb.AddUnit(team, heavy ? lux::UnitType::kHeavy : lux::UnitType::kLight, x,
                 y, uniform(0, heavy ? 3000 : 150), std::move(queue), cargo);
    }
  }
  return sb.Build();
}

// Random valid-ish main-phase actions: new single-action queues for some
// robots, random factory actions.
lux::JointAction RandomActions(const lux::Game& game, std::mt19937_64& rng) {
  lux::JointAction joint;
  for (int p = 0; p < 2; ++p) {
    lux::MainAction& main = joint[p].main;
    for (const lux::Unit& u : game.state().units[p]) {
      if (rng() % 3 != 0) continue;
      lux::UnitAction a;
      switch (rng() % 5) {
        case 0:
        case 1:
          a = lux::MakeMove(1 + static_cast<int>(rng() % 4), 1, 3);
          break;
        case 2:
          a = lux::MakeDig(1, 5);
          break;
        case 3:
          a = lux::MakeTransfer(static_cast<int>(rng() % 5),
                                static_cast<int>(rng() % 5),
                                static_cast<int64_t>(rng() % 200));
          break;
        default:
          a = lux::MakePickup(4, static_cast<int64_t>(rng() % 100));
          break;
      }
      main.entries.push_back(lux::MakeQueueEntry(u.id, {a}));
    }
    for (const lux::Factory& f : game.state().factories[p]) {
      const uint64_t r = rng() % 6;
      if (r < 3) {
        main.entries.push_back(lux::MakeFactoryEntry(
            f.id, static_cast<lux::FactoryAction>(static_cast<int>(r))));
      }
    }
  }
  return joint;
}

// Planes whose values are signed by owner (negated between the two points of
// view); the others are the same from both.
bool IsSigned(Plane plane) {
  switch (plane) {
    case Plane::kIsDay:
    case Plane::kRubble:
    case Plane::kOre:
    case Plane::kIce:
    case Plane::kLichen:
    case Plane::kIsResource:
    case Plane::kTurnProgress:
    case Plane::kDayCountdown:
      return false;
    default:
      return true;
  }
}

// Random states: hand-built ones and those reached by random play from them.
std::vector<lux::Game> RandomStates(uint64_t seed, int count, int size,
                                    int max_units) {
  std::mt19937_64 rng(seed);
  std::vector<lux::Game> games;
  while (static_cast<int>(games.size()) < count) {
    lux::Game game = RandomState(rng, size, max_units);
    games.push_back(game);
    const int steps = static_cast<int>(rng() % 40);
    for (int i = 0; i < steps && !game.done(); ++i)
      game.Step(RandomActions(game, rng));
    if (!game.done()) games.push_back(game);
  }
  return games;
}

// The plane that holds, in the other player's view, what `plane` holds in
// this one (itself except for the own/opponent pairs).
Plane MirrorOf(Plane plane) {
  switch (plane) {
    case Plane::kOwnFactoryCount:
      return Plane::kOpponentFactoryCount;
    case Plane::kOpponentFactoryCount:
      return Plane::kOwnFactoryCount;
    default:
      return plane;
  }
}

TEST(FeaturesTest, OpponentsViewNegatesTheSignedPlanes) {
  const Spec spec = MakeSpec(24, AllPlaneNames());
  for (const lux::Game& game : RandomStates(1, 20, 24, 40)) {
    const View v0(spec, game, 0);
    const View v1(spec, game, 1);
    for (int p = 0; p < spec.num_planes(); ++p) {
      const bool negated = IsSigned(spec.planes()[p]);
      const int mirror = spec.PlaneIndex(MirrorOf(spec.planes()[p]));
      ASSERT_GE(mirror, 0);
      for (int i = 0; i < spec.num_cells(); ++i) {
        const float a = v0.data()[p * spec.num_cells() + i];
        const float b = v1.data()[mirror * spec.num_cells() + i];
        ASSERT_EQ(a, negated ? -b : b) << PlaneTable()[p].name << " cell " << i;
      }
    }
  }
}

TEST(FeaturesTest, EveryCellIsWrittenAndFinite) {
  // The view buffer starts at -7 everywhere; no plane value can be -7.
  const Spec spec = MakeSpec(24, AllPlaneNames());
  for (const lux::Game& game : RandomStates(2, 10, 24, 40)) {
    for (int player = 0; player < 2; ++player) {
      const View v(spec, game, player);
      for (const float f : v.data()) {
        ASSERT_NE(f, -7.0f);
        ASSERT_TRUE(std::isfinite(f));
      }
    }
  }
}

TEST(FeaturesTest, SubsetsWriteTheSamePlanesAsTheFullSet) {
  const Spec all = MakeSpec(24, AllPlaneNames());
  const Spec some =
      MakeSpec(24, {"factory_water", "rubble", "queue_head_type", "is_day"});
  for (const lux::Game& game : RandomStates(3, 6, 24, 40)) {
    const View va(all, game, 1);
    const View vs(some, game, 1);
    for (int p = 0; p < some.num_planes(); ++p) {
      const int q = all.PlaneIndex(some.planes()[p]);
      ASSERT_EQ(0, std::memcmp(vs.data().data() + p * some.num_cells(),
                               va.data().data() + q * all.num_cells(),
                               some.num_cells() * sizeof(float)));
    }
  }
}

// ---- Transport encoding.

TEST(EncodingTest, DecodeReproducesTheFloatsBitForBit) {
  for (const std::vector<std::string>& names :
       {DefaultFeatureNames(), PublishedFeatureNames(), AllPlaneNames()}) {
    const Spec spec = MakeSpec(48, names);
    for (const lux::Game& game : RandomStates(4, 12, 48, 60)) {
      for (int player = 0; player < 2; ++player) {
        const View v(spec, game, player);
        const EncodedPlanes enc = EncodePlanes(spec, game, player);
        EXPECT_EQ(enc.num_planes, spec.num_planes());
        EXPECT_EQ(enc.num_cells, spec.num_cells());
        std::vector<float> decoded(spec.obs_floats(), 123.0f);
        ASSERT_OK(DecodePlanes(spec, enc, decoded.data()));
        ASSERT_EQ(0, std::memcmp(decoded.data(), v.data().data(),
                                 decoded.size() * sizeof(float)));
      }
    }
  }
}

TEST(EncodingTest, LargeAndNegativeNumeratorsRoundTrip) {
  StateBuilder sb(16, 10, 2);
  sb.AddFactory(0, 3, 3, {40000, 32767, 1 << 20, 32766});
  sb.AddFactory(1, 12, 12, {32768, 0, 70000, 1});
  sb.AddUnit(1, lux::UnitType::kHeavy, 8, 8, 32767, {}, {32767, 32768, 0, 0});
  const lux::Game game = sb.Build();
  const Spec spec = MakeSpec(16, AllPlaneNames());
  for (int player = 0; player < 2; ++player) {
    const View v(spec, game, player);
    EXPECT_EQ(v.At(Plane::kFactoryWater, 3, 3),
              (player == 0 ? 1 : -1) * Q(1 << 20, 150));
    const EncodedPlanes enc = EncodePlanes(spec, game, player);
    std::vector<float> decoded(spec.obs_floats());
    ASSERT_OK(DecodePlanes(spec, enc, decoded.data()));
    ASSERT_EQ(0, std::memcmp(decoded.data(), v.data().data(),
                             decoded.size() * sizeof(float)));
  }
}

TEST(EncodingTest, LongZeroRunsAreSplit) {
  // 30 planes of 128x128 with almost nothing in them: zero runs longer than
  // 65535.
  StateBuilder sb(128, 30, 2);  // night: is_day is all zero
  sb.AddFactory(0, 3, 3, /*cargo=*/{});
  sb.AddFactory(1, 120, 120, /*cargo=*/{});
  const lux::Game game = sb.Build();
  const Spec spec = MakeSpec(128, AllPlaneNames());
  const View v(spec, game, 0);
  const EncodedPlanes enc = EncodePlanes(spec, game, 0);
  std::vector<float> decoded(spec.obs_floats(), 5.0f);
  ASSERT_OK(DecodePlanes(spec, enc, decoded.data()));
  ASSERT_EQ(0, std::memcmp(decoded.data(), v.data().data(),
                           decoded.size() * sizeof(float)));
  EXPECT_LT(enc.ByteSize(), 2000u);
}

TEST(EncodingTest, DecodeRejectsForeignAndCorruptInput) {
  const Spec spec = MakeSpec(16, DefaultFeatureNames());
  std::mt19937_64 rng(5);
  const lux::Game game = RandomState(rng, 16, 10);
  const EncodedPlanes good = EncodePlanes(spec, game, 0);
  std::vector<float> out(spec.obs_floats());
  ASSERT_OK(DecodePlanes(spec, good, out.data()));

  EXPECT_THAT(
      DecodePlanes(MakeSpec(16, PublishedFeatureNames()), good, out.data()),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("spec wants")));
  EXPECT_THAT(
      DecodePlanes(MakeSpec(17, DefaultFeatureNames()), good, out.data()),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("spec wants")));

  EncodedPlanes e = good;
  e.values.clear();
  EXPECT_THAT(
      DecodePlanes(spec, e, out.data()),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("header")));

  e = good;
  e.values[1] = 0;  // the first plane's scale becomes 0
  e.values[0] = 0;
  EXPECT_THAT(DecodePlanes(spec, e, out.data()),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("scale")));

  // Hand-made bodies after the good header.
  const size_t total = spec.obs_floats();
  auto body = [&](std::vector<int16_t> tokens) {
    EncodedPlanes e = good;
    e.values.resize(2 * spec.num_planes());
    e.values.insert(e.values.end(), tokens.begin(), tokens.end());
    return e;
  };
  const int16_t all_but_one = static_cast<int16_t>(total - 1);
  ASSERT_LT(total, 32768u);
  EXPECT_OK(DecodePlanes(spec, body({-32768, all_but_one, 7}), out.data()));
  EXPECT_EQ(out[total - 1], 7.0f / 150.0f);  // the last plane is factory_metal
  EXPECT_OK(DecodePlanes(spec, body({3, -32766, all_but_one}), out.data()));
  EXPECT_EQ(out[0], 3.0f);  // is_day's scale is 1
  EXPECT_EQ(out[total - 1], 3.0f / 150.0f);
  EXPECT_OK(DecodePlanes(spec, body({-32767, 1, 0, -32766, all_but_one}),
                         out.data()));
  EXPECT_EQ(out[1], 65536.0f);

  EXPECT_THAT(DecodePlanes(spec, body({-32768, all_but_one}), out.data()),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("wants")));
  EXPECT_THAT(
      DecodePlanes(spec, body({-32768, all_but_one, 1, 2}), out.data()),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("more values")));
  EXPECT_THAT(
      DecodePlanes(spec, body({-32768, all_but_one, -32768}), out.data()),
      StatusIs(absl::StatusCode::kInvalidArgument,
               HasSubstr("truncated zero run")));
  EXPECT_THAT(DecodePlanes(spec, body({1, -32766}), out.data()),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("truncated repeat")));
  EXPECT_THAT(
      DecodePlanes(spec, body({-32768, 0}), out.data()),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("length 0")));
  EXPECT_THAT(DecodePlanes(spec, body({-32766, 5}), out.data()),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("repeat before any value")));
  EXPECT_THAT(
      DecodePlanes(spec, body({1, 2, -32768, -1}), out.data()),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("past the end")));
  EXPECT_THAT(
      DecodePlanes(spec, body({1, 2, -32766, all_but_one}), out.data()),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("past the end")));
  EXPECT_THAT(
      DecodePlanes(spec, body({-32768, all_but_one, -32767, 1}), out.data()),
      StatusIs(absl::StatusCode::kInvalidArgument,
               HasSubstr("truncated wide")));
}

TEST(EncodingTest, RandomCorruptionNeverCrashes) {
  const Spec spec = MakeSpec(16, AllPlaneNames());
  std::mt19937_64 rng(6);
  const lux::Game game = RandomState(rng, 16, 20);
  const EncodedPlanes good = EncodePlanes(spec, game, 1);
  std::vector<float> out(spec.obs_floats());
  int errors = 0;
  for (int trial = 0; trial < 3000; ++trial) {
    EncodedPlanes e = good;
    const int edits = 1 + static_cast<int>(rng() % 4);
    for (int k = 0; k < edits; ++k) {
      const size_t i = rng() % e.values.size();
      switch (rng() % 4) {
        case 0:
          e.values[i] = static_cast<int16_t>(rng());
          break;
        case 1:
          e.values[i] =
              static_cast<int16_t>(-32768 + static_cast<int>(rng() % 3));
          break;
        case 2:
          e.values.erase(e.values.begin() + static_cast<std::ptrdiff_t>(i));
          break;
        default:
          e.values.resize(i);
          break;
      }
      if (e.values.empty()) break;
    }
    errors += !DecodePlanes(spec, e, out.data()).ok();
  }
  EXPECT_GT(errors, 1000);
}

}  // namespace
}  // namespace luxrl::rl
