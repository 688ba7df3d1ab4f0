#include "common/lux/config.h"

#include <nlohmann/json.hpp>

#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::lux {
namespace {

using ::testing::HasSubstr;

TEST(EnvConfigTest, DefaultsAreTheKaggleRules) {
  const EnvConfig c;
  EXPECT_EQ(c.map_size, 48);
  EXPECT_EQ(c.max_episode_length, 1000);
  EXPECT_EQ(c.min_factories, 2);
  EXPECT_EQ(c.max_factories, 5);
  EXPECT_EQ(c.unit_action_queue_size, 20);
  EXPECT_EQ(c.Robot(UnitType::kHeavy).dig_cost, 60);
  EXPECT_EQ(c.Robot(UnitType::kLight).rubble_movement_cost, 0.05);
  EXPECT_EQ(c.power_loss_factor, 0.5);
}

TEST(EnvConfigTest, JsonRoundTripKeepsEveryField) {
  EnvConfig c;
  c.map_size = 64;
  c.max_factories = 10;
  c.robots[1].dig_cost = 61;
  c.power_loss_factor = 0.25;
  const std::string text = EnvConfigToJson(c);
  ASSERT_OK_AND_ASSIGN(EnvConfig back, EnvConfigFromJson(text));
  EXPECT_EQ(EnvConfigToJson(back), text);
  EXPECT_EQ(back.map_size, 64);
  EXPECT_EQ(back.robots[1].dig_cost, 61);
  // The reference engine's key order.
  const auto j = nlohmann::ordered_json::parse(text);
  EXPECT_EQ(j.begin().key(), "max_episode_length");
  EXPECT_EQ(j.items().begin().value(), 1000);
  EXPECT_TRUE(j["ROBOTS"]["HEAVY"].contains("ACTION_QUEUE_POWER_COST"));
}

TEST(EnvConfigTest, MissingKeysKeepDefaults) {
  ASSERT_OK_AND_ASSIGN(EnvConfig c,
                       EnvConfigFromJson(R"({"max_episode_length": 10})"));
  EXPECT_EQ(c.max_episode_length, 10);
  EXPECT_EQ(c.map_size, 48);
}

TEST(EnvConfigTest, RejectsBadInputWithClearErrors) {
  EXPECT_THAT(EnvConfigFromJson("{not json"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("not valid JSON")));
  EXPECT_THAT(
      EnvConfigFromJson(R"({"map_sise": 48})"),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("map_sise")));
  EXPECT_THAT(EnvConfigFromJson(R"({"map_size": "48"})"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("must be an integer")));
  EXPECT_THAT(EnvConfigFromJson(R"({"map_size": 0})"),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(
      EnvConfigFromJson(R"({"ROBOTS": {"MEDIUM": {}}})"),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("MEDIUM")));
  EXPECT_THAT(
      EnvConfigFromJson(R"({"ROBOTS": {"LIGHT": {"DIG_COST": 1.5}}})"),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("DIG_COST")));
  EXPECT_THAT(EnvConfigFromJson(R"({"BIDDING_SYSTEM": false})"),
              StatusIs(absl::StatusCode::kUnimplemented));
  EXPECT_THAT(EnvConfigFromJson(R"({"MIN_FACTORIES": 6})"),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(EnvConfigFromJson("[]"),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

}  // namespace
}  // namespace luxrl::lux
