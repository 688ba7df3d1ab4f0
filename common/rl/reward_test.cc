#include "common/rl/reward.h"

#include <array>

#include "gtest/gtest.h"

namespace luxrl::rl {
namespace {

// Stats with every field that the dense reward reads set to distinct values.
lux::Stats MakeStats(int64_t k) {
  lux::Stats s;
  s.generation.ice.light = 30 * k;
  s.generation.ice.heavy = 10 * k;
  s.generation.water = 5 * k;
  s.generation.ore.light = 15 * k;
  s.generation.ore.heavy = 25 * k;
  s.generation.metal = 3 * k;
  s.generation.built.light = 2 * k;
  s.generation.built.heavy = 1 * k;
  s.destroyed.robots.light = 1 * k;
  s.destroyed.robots.heavy = 1 * k;
  s.generation.lichen = 50 * k;
  s.destroyed.factory = 1 * k;
  return s;
}

TEST(DenseRewardTest, PublishedCoefficientsOnHandSetStats) {
  const DenseRewardCoefficients c;
  // ice 40/20 + water 5/10 + ore 40/40 + metal 3/10 + lights 2/50 + heavies
  // 10/50
  // - lights lost 1/50 - heavies lost 10/50 + lichen 50/100 - 3 factories lost.
  const double expected =
      2.0 + 0.5 + 1.0 + 0.3 + 0.04 + 0.2 - 0.02 - 0.2 + 0.5 - 3.0;
  EXPECT_NEAR(DenseReward(lux::Stats{}, MakeStats(1), c), expected, 1e-12);
  // Deltas, not totals.
  EXPECT_NEAR(DenseReward(MakeStats(2), MakeStats(3), c), expected, 1e-12);
  EXPECT_NEAR(DenseReward(MakeStats(3), MakeStats(3), c), 0.0, 1e-12);
  EXPECT_NEAR(DenseReward(MakeStats(3), MakeStats(2), c), -expected, 1e-12);
}

TEST(DenseRewardTest, EachCoefficientReadsItsOwnStatistic) {
  const lux::Stats before = MakeStats(1);
  const lux::Stats after = MakeStats(2);  // every delta = the k = 1 value
  struct Case {
    double DenseRewardCoefficients::*field;
    double delta;
  };
  const Case cases[] = {
      {&DenseRewardCoefficients::ice_dug, 40},
      {&DenseRewardCoefficients::water_produced, 5},
      {&DenseRewardCoefficients::ore_dug, 40},
      {&DenseRewardCoefficients::metal_produced, 3},
      {&DenseRewardCoefficients::lights_built, 2},
      {&DenseRewardCoefficients::heavies_built, 1},
      {&DenseRewardCoefficients::lights_lost, 1},
      {&DenseRewardCoefficients::heavies_lost, 1},
      {&DenseRewardCoefficients::lichen, 50},
      {&DenseRewardCoefficients::factories_lost, 1},
  };
  for (const Case& tc : cases) {
    DenseRewardCoefficients c{0, 0, 0, 0, 0, 0, 0, 0, 0, 0};
    c.*tc.field = 7.0;
    EXPECT_DOUBLE_EQ(DenseReward(before, after, c), 7.0 * tc.delta);
  }
}

TEST(DenseRewardTest, IgnoresOtherStatistics) {
  lux::Stats before, after;
  after.consumption.water = 100;
  after.consumption.metal = 50;
  after.generation.power.light = 10;
  after.destroyed.rubble.heavy = 20;
  after.destroyed.lichen.light = 4;
  after.pickup[4] = 300;
  after.transfer[0] = 12;
  after.action_queue_updates_total = 3;
  EXPECT_EQ(DenseReward(before, after, DenseRewardCoefficients{}), 0.0);
}

TEST(DenseRewardTest, ShapingOfALostHeavyAndAFactory) {
  lux::Stats before, after;
  after.destroyed.robots.heavy = 2;
  after.destroyed.factory = 1;
  EXPECT_NEAR(DenseReward(before, after, DenseRewardCoefficients{}), -0.4 - 3.0,
              1e-12);
}

TEST(SparseRewardTest, WinLossDraw) {
  EXPECT_EQ(SparseReward({100, 50}, 0, 0.0), 1.0);
  EXPECT_EQ(SparseReward({100, 50}, 1, 0.0), -1.0);
  EXPECT_EQ(SparseReward({0, 3}, 0, 0.0), -1.0);
  EXPECT_EQ(SparseReward({0, 3}, 1, 0.0), 1.0);
  EXPECT_EQ(SparseReward({30, 30}, 0, 0.0), 0.0);
  EXPECT_EQ(SparseReward({30, 30}, 1, 0.0), 0.0);
  EXPECT_EQ(SparseReward({0, 0}, 0, 0.0), 0.0);
}

TEST(SparseRewardTest, FailedPlayerLoses) {
  EXPECT_EQ(SparseReward({-1000, 0}, 0, 0.0), -1.0);
  EXPECT_EQ(SparseReward({-1000, 0}, 1, 0.0), 1.0);
  EXPECT_EQ(SparseReward({250, -1000}, 0, 0.0), 1.0);
  // Both failed: a draw.
  EXPECT_EQ(SparseReward({-1000, -1000}, 0, 0.0), 0.0);
  EXPECT_EQ(SparseReward({-1000, -1000}, 1, 0.0), 0.0);
  // No lichen term when someone failed.
  EXPECT_EQ(SparseReward({-1000, 40}, 0, 0.01), -1.0);
  EXPECT_EQ(SparseReward({-1000, 40}, 1, 0.01), 1.0);
  EXPECT_EQ(SparseReward({-1000, -1000}, 0, 0.01), 0.0);
}

TEST(SparseRewardTest, LichenScale) {
  EXPECT_DOUBLE_EQ(SparseReward({100, 50}, 0, 0.01), 1.0 + 0.5);
  EXPECT_DOUBLE_EQ(SparseReward({100, 50}, 1, 0.01), -1.0 - 0.5);
  EXPECT_DOUBLE_EQ(SparseReward({30, 30}, 0, 0.01), 0.0);
  EXPECT_DOUBLE_EQ(SparseReward({0, 400}, 0, 0.001), -1.0 - 0.4);
  EXPECT_DOUBLE_EQ(SparseReward({0, 400}, 1, 0.001), 1.0 + 0.4);
}

TEST(CurriculumTest, SwitchesExactlyAtTheThreshold) {
  CurriculumConfig c;
  c.dense_until_env_steps = 1000;
  c.dense_gamma = 0.99;
  c.dense_lambda = 0.95;
  for (int64_t steps : {int64_t{0}, int64_t{1}, int64_t{999}}) {
    const CurriculumPhase p = PhaseAt(c, steps);
    EXPECT_FALSE(p.sparse) << steps;
    EXPECT_EQ(p.gamma, 0.99);
    EXPECT_EQ(p.lambda, 0.95);
  }
  for (int64_t steps : {int64_t{1000}, int64_t{1001}, int64_t{1} << 40}) {
    const CurriculumPhase p = PhaseAt(c, steps);
    EXPECT_TRUE(p.sparse) << steps;
    EXPECT_EQ(p.gamma, 1.0);
    EXPECT_EQ(p.lambda, 1.0);
  }
}

TEST(CurriculumTest, Defaults) {
  const CurriculumConfig c;
  EXPECT_FALSE(PhaseAt(c, 99'999'999).sparse);
  EXPECT_EQ(PhaseAt(c, 0).gamma, 0.99460);
  EXPECT_EQ(PhaseAt(c, 0).lambda, 0.93223);
  EXPECT_TRUE(PhaseAt(c, 100'000'000).sparse);
  // Sparse from the start.
  CurriculumConfig s;
  s.dense_until_env_steps = 0;
  EXPECT_TRUE(PhaseAt(s, 0).sparse);
}

}  // namespace
}  // namespace luxrl::rl
