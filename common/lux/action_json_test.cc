#include "common/lux/action_json.h"

#include <nlohmann/json.hpp>

#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::lux {
namespace {

using Json = nlohmann::ordered_json;
using Target = ActionEntry::Target;

ActionEntry OneEntry(const char* json) {
  const MainAction a = MainActionFromJson(Json::parse(json), EnvConfig{});
  EXPECT_EQ(a.kind, MainAction::Kind::kObject);
  EXPECT_EQ(a.entries.size(), 1u);
  return a.entries.empty() ? ActionEntry{} : a.entries[0];
}

TEST(MainActionJsonTest, PlainQueueIsFormattedAndNormalised) {
  const ActionEntry e =
      OneEntry(R"({"unit_12": [[0, 2, 3, 4, 0, 5], [2, 1, 4, 50, 1, 1]]})");
  EXPECT_EQ(e.target, Target::kUnit);
  EXPECT_EQ(e.id, 12);
  EXPECT_TRUE(e.value_in_space);
  EXPECT_FALSE(e.unit_format_raises);
  ASSERT_EQ(e.queue.size(), 2u);
  EXPECT_EQ(e.queue[0],
            (UnitAction{0, 2, 0, 0, 0, 5}));  // move keeps dir, repeat, n
  EXPECT_EQ(e.queue[1],
            (UnitAction{2, 0, 4, 50, 1, 1}));  // pickup drops the direction
}

TEST(MainActionJsonTest, FloatsTruncateTowardZeroAndNumericStringsPass) {
  ActionEntry e = OneEntry(R"({"unit_1": [[0, 2.9, 0, 0, -0.5, 1.99]]})");
  EXPECT_TRUE(e.value_in_space);
  EXPECT_EQ(e.queue[0], (UnitAction{0, 2, 0, 0, 0, 1}));
  e = OneEntry(R"({"unit_1": [[0, "2", 0, 0, 0, "3"]]})");
  EXPECT_TRUE(e.value_in_space);
  EXPECT_EQ(e.queue[0], (UnitAction{0, 2, 0, 0, 0, 3}));
  // A string array cannot hold "-0.5" as an integer: raises when formatted.
  e = OneEntry(R"({"unit_1": [[0, "2", 0, 0, -0.5, "3"]]})");
  EXPECT_FALSE(e.value_in_space);
  EXPECT_TRUE(e.unit_format_raises);
  e = OneEntry(
      R"({"unit_1": [[0, 1, 0, 0, 0, 0.9]]})");  // n = 0 after the cast
  EXPECT_FALSE(e.value_in_space);
  EXPECT_FALSE(e.unit_format_raises);
  EXPECT_EQ(e.queue[0].n, 0);
}

TEST(MainActionJsonTest, SpaceViolationsAreRecordedButStillFormatted) {
  ActionEntry e = OneEntry(R"({"unit_1": [[1, 0, 0, 3002, 0, 1]]})");
  EXPECT_FALSE(e.value_in_space);
  EXPECT_EQ(e.queue[0].amount, 3002);
  e = OneEntry(R"({"unit_1": [[0, 5, 0, 0, 0, 1]]})");
  EXPECT_FALSE(e.value_in_space);
  EXPECT_EQ(e.queue[0].direction, 5);
  e = OneEntry(R"({"unit_1": [[0, 1, 7, 0, 0, 1]]})");  // resource dropped by
                                                        // normalisation
  EXPECT_FALSE(e.value_in_space);
  EXPECT_EQ(e.queue[0], (UnitAction{0, 1, 0, 0, 0, 1}));
  Json q = Json::array();
  for (int i = 0; i < 21; ++i) q.push_back(Json::array({0, 1, 0, 0, 0, 1}));
  const MainAction a = MainActionFromJson(Json{{"unit_3", q}}, EnvConfig{});
  EXPECT_FALSE(a.entries[0].value_in_space);
  EXPECT_EQ(a.entries[0].queue.size(), 20u);
}

TEST(MainActionJsonTest, MalformedUnitValues) {
  ActionEntry e = OneEntry(R"({"unit_1": [0, 1, 0, 0, 0, 1]})");  // flat vector
  EXPECT_FALSE(e.value_in_space);
  EXPECT_TRUE(e.unit_format_raises);
  e = OneEntry(R"({"unit_1": [[6, 0, 0, 0, 0, 1]]})");  // type 6
  EXPECT_TRUE(e.unit_format_raises);
  e = OneEntry(R"({"unit_1": [[0, 1, 0]]})");  // too short
  EXPECT_TRUE(e.unit_format_raises);
  e = OneEntry(R"({"unit_1": [[0, 1, 0, 0, 0, 1, 9]]})");  // too long: formats,
                                                           // not in space
  EXPECT_FALSE(e.unit_format_raises);
  EXPECT_FALSE(e.value_in_space);
  for (const char* v : {R"({"unit_1": 0})", R"({"unit_1": {"type": 0}})",
                        R"({"unit_1": null})", R"({"unit_1": "move"})"}) {
    e = OneEntry(v);
    EXPECT_FALSE(e.unit_value_is_list) << v;
    EXPECT_FALSE(e.value_in_space) << v;
  }
  for (const char* v :
       {R"({"unit_1": [[null, 1, 0, 0, 0, 1]]})",
        R"({"unit_1": [[[0], 1, 0, 0, 0, 1]]})",
        R"({"unit_1": [[1e300, 1, 0, 0, 0, 1]]})",
        R"({"unit_1": [[18446744073709551615, 1, 0, 0, 0, 1]]})",
        R"({"unit_1": [["x", 1, 0, 0, 0, 1]]})"}) {
    e = OneEntry(v);
    EXPECT_TRUE(e.unit_format_raises) << v;
    EXPECT_FALSE(e.value_in_space) << v;
  }
  e = OneEntry(R"({"unit_1": []})");  // clears the queue; valid
  EXPECT_TRUE(e.value_in_space);
  EXPECT_TRUE(e.queue.empty());
}

TEST(MainActionJsonTest, FactoryValuesFollowPythonEquality) {
  struct Case {
    const char* json;
    int8_t action;
    bool in_space;
  };
  for (const Case& c : {Case{R"({"factory_0": 0})", 0, true},
                        Case{R"({"factory_0": 2})", 2, true},
                        Case{R"({"factory_0": true})", 1, true},
                        Case{R"({"factory_0": false})", 0, true},
                        Case{R"({"factory_0": 1.0})", 1, false},
                        Case{R"({"factory_0": 1.5})", -1, false},
                        Case{R"({"factory_0": 3})", -1, false},
                        Case{R"({"factory_0": "1"})", -1, false},
                        Case{R"({"factory_0": null})", -1, false},
                        Case{R"({"factory_0": [1]})", -1, false}}) {
    const ActionEntry e = OneEntry(c.json);
    EXPECT_EQ(e.target, Target::kFactory) << c.json;
    EXPECT_EQ(e.factory_action, c.action) << c.json;
    EXPECT_EQ(e.value_in_space, c.in_space) << c.json;
  }
}

TEST(MainActionJsonTest, KeysAreClassifiedLikeTheReference) {
  EXPECT_EQ(OneEntry(R"({"unit_05": []})").id, -1);  // not f"unit_{id}"
  EXPECT_EQ(OneEntry(R"({"unit_0": []})").id, 0);
  EXPECT_EQ(OneEntry(R"({"unit_x": []})").target, Target::kUnit);
  EXPECT_EQ(OneEntry(R"({"my_factory_unit": 1})").target,
            Target::kFactory);  // "factory" first
  const ActionEntry other = OneEntry(R"({"robot_1": []})");
  EXPECT_EQ(other.target, Target::kOther);
  EXPECT_FALSE(other.value_in_space);
  EXPECT_EQ(MainActionFromJson(Json(nullptr), EnvConfig{}).kind,
            MainAction::Kind::kNull);
  EXPECT_EQ(MainActionFromJson(Json::array(), EnvConfig{}).kind,
            MainAction::Kind::kNotObject);
  // Submitted order is kept.
  const MainAction a = MainActionFromJson(
      Json::parse(R"({"unit_9": [], "factory_2": 1, "unit_3": []})"), {});
  ASSERT_EQ(a.entries.size(), 3u);
  EXPECT_EQ(a.entries[0].id, 9);
  EXPECT_EQ(a.entries[1].id, 2);
  EXPECT_EQ(a.entries[2].id, 3);
}

TEST(BidActionJsonTest, Shapes) {
  BidAction b = BidActionFromJson(
      Json::parse(R"({"faction": "MotherMars", "bid": -0.5})"));
  EXPECT_EQ(b.kind, BidAction::Kind::kValid);
  EXPECT_EQ(b.faction, 1);
  EXPECT_EQ(b.bid, JsonNumber::Float(-0.5));
  b = BidActionFromJson(Json::parse(R"({"faction": "FirstMars", "bid": 7})"));
  EXPECT_EQ(b.bid, JsonNumber::Int(7));
  EXPECT_EQ(
      BidActionFromJson(Json::parse(R"({"faction": "Nope", "bid": 0})")).kind,
      BidAction::Kind::kFailNoTeam);
  EXPECT_EQ(BidActionFromJson(Json::parse(R"({"faction": "FirstMars"})")).kind,
            BidAction::Kind::kFailNoTeam);
  EXPECT_EQ(BidActionFromJson(Json(nullptr)).kind,
            BidAction::Kind::kFailNoTeam);
  EXPECT_EQ(
      BidActionFromJson(Json::parse(R"({"faction": "FirstMars", "bid": "5"})"))
          .kind,
      BidAction::Kind::kFailWithTeam);
  EXPECT_EQ(
      BidActionFromJson(Json::parse(R"({"faction": "FirstMars", "bid": null})"))
          .kind,
      BidAction::Kind::kFailWithTeam);
}

TEST(PlacementActionJsonTest, Shapes) {
  PlacementAction p = PlacementActionFromJson(
      Json::parse(R"({"spawn": [10, 12], "water": 150.7, "metal": 3})"));
  EXPECT_EQ(p.kind, PlacementAction::Kind::kPlace);
  EXPECT_TRUE(p.spawn_is_int_pair);
  EXPECT_EQ(p.spawn_x, 10);
  EXPECT_EQ(p.water, JsonNumber::Float(150.7));
  p = PlacementActionFromJson(
      Json::parse(R"({"spawn": [10.0, 12], "water": 1, "metal": 1})"));
  EXPECT_FALSE(p.spawn_is_int_pair);
  p = PlacementActionFromJson(
      Json::parse(R"({"spawn": [1, 2], "water": "x", "metal": 1})"));
  EXPECT_FALSE(p.water_is_number);
  EXPECT_EQ(PlacementActionFromJson(Json::parse("{}")).kind,
            PlacementAction::Kind::kSkip);
  EXPECT_EQ(PlacementActionFromJson(Json::parse(R"({"spawn": [1, 2]})")).kind,
            PlacementAction::Kind::kSkip);
  EXPECT_EQ(PlacementActionFromJson(Json(nullptr)).kind,
            PlacementAction::Kind::kNull);
  EXPECT_EQ(PlacementActionFromJson(Json(5)).kind,
            PlacementAction::Kind::kRaises);
  EXPECT_EQ(PlacementActionFromJson(Json::parse("[1, 2]")).kind,
            PlacementAction::Kind::kSkip);
  EXPECT_EQ(PlacementActionFromJson(Json("spawn water metal")).kind,
            PlacementAction::Kind::kRaises);
}

TEST(JointActionJsonTest, MissingPlayerIsNullAndNonObjectIsAnError) {
  ASSERT_OK_AND_ASSIGN(JointAction j,
                       JointActionFromJson(Json::parse(R"({"player_0": {}})"),
                                           Phase::kMain, EnvConfig{}));
  EXPECT_EQ(j[0].main.kind, MainAction::Kind::kObject);
  EXPECT_EQ(j[1].main.kind, MainAction::Kind::kNull);
  EXPECT_THAT(JointActionFromJson(Json::array(), Phase::kMain, EnvConfig{}),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

}  // namespace
}  // namespace luxrl::lux
