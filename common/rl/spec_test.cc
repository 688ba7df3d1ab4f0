#include "common/rl/spec.h"

#include <algorithm>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::rl {
namespace {

using ::testing::ElementsAre;
using ::testing::HasSubstr;

TEST(PlaneTableTest, OneRowPerPlaneInEnumOrderWithUniqueNames) {
  const auto& table = PlaneTable();
  ASSERT_EQ(table.size(), static_cast<size_t>(Plane::kCount));
  std::set<std::string> names;
  for (size_t i = 0; i < table.size(); ++i) {
    EXPECT_EQ(static_cast<size_t>(table[i].plane), i);
    EXPECT_FALSE(table[i].name.empty());
    EXPECT_FALSE(table[i].value.empty());
    EXPECT_FALSE(table[i].scale.empty());
    EXPECT_TRUE(names.insert(std::string(table[i].name)).second)
        << table[i].name;
  }
}

TEST(SpecTest, DefaultsAreThePapersSeventeenPlanesInTableOneOrder) {
  EXPECT_THAT(
      DefaultFeatureNames(),
      ElementsAre("is_day", "rubble", "ore", "ice", "lichen", "is_resource",
                  "light_units", "heavy_units", "unit_ice", "unit_ore",
                  "unit_power", "unit_on_factory", "factories", "factory_ice",
                  "factory_ore", "factory_water", "factory_metal"));
  ASSERT_OK_AND_ASSIGN(Spec spec, Spec::Create(48, DefaultFeatureNames()));
  EXPECT_EQ(spec.num_planes(), 17);
  for (int i = 0; i < 17; ++i) EXPECT_EQ(static_cast<int>(spec.planes()[i]), i);
  EXPECT_EQ(spec.map_size(), 48);
  EXPECT_EQ(spec.height(), 48);
  EXPECT_EQ(spec.width(), 48);
  EXPECT_EQ(spec.num_cells(), 48 * 48);
  EXPECT_EQ(spec.obs_floats(), 17 * 48 * 48);
  EXPECT_EQ(spec.robot_logits(), 22 * 48 * 48);
  EXPECT_EQ(spec.factory_logits(), 4 * 48 * 48);
}

TEST(SpecTest, PublishedSetIsTwentyTwoPlanes) {
  const std::vector<std::string> names = PublishedFeatureNames();
  ASSERT_EQ(names.size(), 22u);
  EXPECT_EQ(names[17], "unit_has_ice");
  EXPECT_EQ(names[21], "factory_will_survive");
  ASSERT_OK_AND_ASSIGN(Spec spec, Spec::Create(48, names));
  EXPECT_EQ(spec.num_planes(), 22);
  EXPECT_EQ(spec.obs_floats(), 22 * 48 * 48);
  EXPECT_EQ(spec.PlaneIndex(Plane::kFactoryWillSurvive), 21);
  EXPECT_EQ(spec.PlaneIndex(Plane::kTurnProgress), -1);
}

TEST(SpecTest, EveryPlaneCanBeSelectedInAnyOrder) {
  std::vector<std::string> names;
  for (const PlaneInfo& p : PlaneTable()) names.emplace_back(p.name);
  std::reverse(names.begin(), names.end());
  ASSERT_OK_AND_ASSIGN(Spec spec, Spec::Create(32, names));
  EXPECT_EQ(spec.num_planes(), static_cast<int>(Plane::kCount));
  EXPECT_EQ(spec.obs_floats(), static_cast<int64_t>(Plane::kCount) * 32 * 32);
  for (int i = 0; i < spec.num_planes(); ++i) {
    EXPECT_EQ(spec.PlaneIndex(static_cast<Plane>(i)),
              spec.num_planes() - 1 - i);
  }
}

TEST(SpecTest, PlaneIndexFollowsTheGivenOrder) {
  ASSERT_OK_AND_ASSIGN(
      Spec spec, Spec::Create(16, {"unit_power", "is_day", "turn_progress"}));
  EXPECT_EQ(spec.num_planes(), 3);
  EXPECT_EQ(spec.PlaneIndex(Plane::kUnitPower), 0);
  EXPECT_EQ(spec.PlaneIndex(Plane::kIsDay), 1);
  EXPECT_EQ(spec.PlaneIndex(Plane::kTurnProgress), 2);
  EXPECT_EQ(spec.PlaneIndex(Plane::kRubble), -1);
  EXPECT_EQ(spec.obs_floats(), 3 * 256);
}

TEST(SpecTest, UnknownNameIsAClearError) {
  EXPECT_THAT(
      Spec::Create(48, {"rubble", "rubbel"}),
      StatusIs(absl::StatusCode::kInvalidArgument,
               ::testing::AllOf(HasSubstr("unknown feature plane 'rubbel'"),
                                HasSubstr("known planes: is_day, rubble"))));
}

TEST(SpecTest, DuplicateNameIsAClearError) {
  EXPECT_THAT(Spec::Create(48, {"rubble", "ice", "rubble"}),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("feature plane 'rubble' listed twice")));
}

TEST(SpecTest, EmptyListAndBadMapSizeAreErrors) {
  EXPECT_THAT(Spec::Create(48, {}),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("empty")));
  EXPECT_THAT(
      Spec::Create(4, DefaultFeatureNames()),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("map size 4")));
  EXPECT_THAT(Spec::Create(0, DefaultFeatureNames()),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

TEST(SpecTest, ActionLayoutConstants) {
  EXPECT_EQ(kRobotLogits, 22);
  EXPECT_EQ(kFactoryLogits, 4);
  EXPECT_EQ(kRobotComponentOffset[0], 0);
  EXPECT_EQ(kRobotComponentOffset[1], 6);
  EXPECT_EQ(kRobotComponentOffset[2], 10);
  EXPECT_EQ(kRobotComponentOffset[3], 15);
  EXPECT_EQ(kRobotComponentOffset[4], 19);
  EXPECT_EQ(kRobotComponentOffset[4] + kRobotComponentSize[4], kRobotLogits);
}

}  // namespace
}  // namespace luxrl::rl
