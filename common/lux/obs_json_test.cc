#include "common/lux/obs_json.h"

#include <functional>
#include <nlohmann/json.hpp>
#include <vector>

#include "common/lux/action.h"
#include "common/lux/conformance.h"
#include "common/lux/game.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::lux {
namespace {

using Json = nlohmann::ordered_json;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

std::vector<std::string> Keys(const Json& j) {
  std::vector<std::string> keys;
  for (auto it = j.begin(); it != j.end(); ++it) keys.push_back(it.key());
  return keys;
}

EnvConfig SmallConfig() {
  EnvConfig c;
  c.map_size = 16;
  return c;
}

// A game after the bid and both placements on a 16x16 map with one factory per
// team.
Game PlacedGame() {
  const EnvConfig c = SmallConfig();
  Board b = Board::Empty(16, 1);
  b.rubble[b.Index(8, 8)] = 30;
  b.ice[b.Index(3, 12)] = 1;
  b.ComputeInitialSpawnMask();
  auto game = Game::FromBoard(c, b);
  EXPECT_TRUE(game.ok());
  Game g = *std::move(game);
  g.Step({MakeBid(0, 0), MakeBid(2, 0)});
  g.Step({MakePlacement(4, 4, 150, 150), PlayerAction{}});
  g.Step({PlayerAction{}, MakePlacement(11, 11, 100, 90)});
  EXPECT_EQ(g.phase(), Phase::kMain);
  return g;
}

TEST(ObservationTest, FullObservationHasTheReferenceShapeAndOrder) {
  const Game g = PlacedGame();
  const Json obs = FullObservation(g.state());
  EXPECT_THAT(Keys(obs), ElementsAre("units", "teams", "factories", "board",
                                     "real_env_steps", "global_id"));
  EXPECT_THAT(Keys(obs["board"]),
              ElementsAre("rubble", "ore", "ice", "lichen", "lichen_strains",
                          "valid_spawns_mask", "factories_per_team"));
  const Json& f = obs["factories"]["player_1"]["factory_1"];
  EXPECT_THAT(Keys(f), ElementsAre("pos", "power", "cargo", "unit_id",
                                   "strain_id", "team_id"));
  EXPECT_EQ(f["pos"], Json::array({11, 11}));
  EXPECT_EQ(f["cargo"]["water"], 100);
  EXPECT_EQ(f["cargo"]["metal"], 90);
  const Json& t = obs["teams"]["player_0"];
  EXPECT_THAT(Keys(t), ElementsAre("team_id", "faction", "water", "metal",
                                   "factories_to_place", "factory_strains",
                                   "place_first", "bid"));
  EXPECT_EQ(t["faction"], "AlphaStrike");
  EXPECT_EQ(obs["teams"]["player_1"]["water"], 50);
  EXPECT_EQ(obs["real_env_steps"], 0);
  EXPECT_EQ(obs["global_id"], 2);
  EXPECT_EQ(obs["board"]["rubble"][8][8], 30);
  EXPECT_EQ(obs["board"]["ice"][3][12], 1);
  EXPECT_EQ(obs["board"]["valid_spawns_mask"][4][10],
            false);  // within 6 of factory_0
  EXPECT_TRUE(obs["board"]["valid_spawns_mask"][13][2].is_boolean());
}

TEST(ObservationTest, UnitsAppearWithNormalisedQueues) {
  Game g = PlacedGame();
  JointAction a;
  a[0].main.entries.push_back(MakeFactoryEntry(0, FactoryAction::kBuildHeavy));
  g.Step(a);
  JointAction b;
  b[0].main.entries.push_back(MakeQueueEntry(
      2, {MakeMove(2, 1, 3), MakePickup(4, 50), MakeRecharge(100)}));
  g.Step(b);
  const Json u = FullObservation(g.state())["units"]["player_0"]["unit_2"];
  EXPECT_THAT(Keys(u), ElementsAre("team_id", "unit_id", "power", "unit_type",
                                   "pos", "cargo", "action_queue"));
  EXPECT_EQ(u["unit_type"], "HEAVY");
  EXPECT_EQ(u["pos"], Json::array({5, 4}));  // moved right once
  EXPECT_EQ(u["action_queue"],
            Json::parse("[[0,2,0,0,1,2],[2,0,4,50,0,1],[5,0,0,100,0,1]]"));
}

TEST(ObservationTest, StateFromObservationRoundTrips) {
  Game g = PlacedGame();
  JointAction a;
  a[1].main.entries.push_back(MakeFactoryEntry(1, FactoryAction::kBuildLight));
  g.Step(a);
  const Json obs = FullObservation(g.state());
  ASSERT_OK_AND_ASSIGN(Game back, GameFromObservation(obs, SmallConfig()));
  EXPECT_EQ(FirstJsonDifference(obs, FullObservation(back.state())),
            std::nullopt);
  // Both continue identically (no watering on this turn, so the empty lichen
  // caches of the rebuilt game do not matter).
  JointAction next;
  next[1].main.entries.push_back(MakeQueueEntry(2, {MakeMove(1)}));
  g.Step(next);
  back.Step(next);
  EXPECT_EQ(FirstJsonDifference(FullObservation(g.state()),
                                FullObservation(back.state())),
            std::nullopt);
}

TEST(ObservationTest, ChangeObservationIsSparseAndDropsStaticLayers) {
  Game g = PlacedGame();
  const Json before = FullObservation(g.state());
  JointAction a;
  a[0].main.entries.push_back(MakeFactoryEntry(0, FactoryAction::kWater));
  g.Step(a);
  const Json delta = ChangeObservation(g.state(), before);
  EXPECT_THAT(
      Keys(delta["board"]),
      ElementsAre("rubble", "lichen", "lichen_strains", "factories_per_team"));
  // Watering on turn 0 validates against the empty cache but grows the 12 seed
  // tiles.
  EXPECT_EQ(delta["board"]["lichen"].size(), 12u);
  EXPECT_EQ(delta["board"]["lichen"]["2,4"], 1);
  EXPECT_EQ(delta["board"]["lichen_strains"]["2,4"], 0);
  EXPECT_TRUE(delta["board"]["rubble"].empty());
  ASSERT_OK_AND_ASSIGN(Json rebuilt, ApplyChangeObservation(before, delta, 16));
  EXPECT_EQ(FirstJsonDifference(FullObservation(g.state()), rebuilt),
            std::nullopt);
}

// The last placement step of a 16x16 game with one factory per team: the
// full observations before and after it, and its delta.
struct LastPlacement {
  Json before;
  Json delta;
  Json after;
};

LastPlacement LastPlacementStep() {
  absl::StatusOr<Game> game =
      Game::FromBoard(SmallConfig(), Board::Empty(16, 1));
  EXPECT_TRUE(game.ok());
  Game g = *std::move(game);
  g.Step({MakeBid(0, 0), MakeBid(1, 0)});
  g.Step({MakePlacement(4, 4, 150, 150), PlayerAction{}});
  LastPlacement step;
  step.before = FullObservation(g.state());
  g.Step({PlayerAction{}, MakePlacement(11, 11, 150, 150)});
  step.delta = ChangeObservation(g.state(), step.before);
  step.after = FullObservation(g.state());
  return step;
}

TEST(ObservationTest,
     LastPlacementDeltaOmitsTheMaskAndTheRebuildClearsTheDiamond) {
  const LastPlacement step = LastPlacementStep();
  EXPECT_FALSE(step.delta["board"].contains("valid_spawns_mask"));
  ASSERT_OK_AND_ASSIGN(Json rebuilt,
                       ApplyChangeObservation(step.before, step.delta, 16));
  EXPECT_EQ(rebuilt["board"]["valid_spawns_mask"][11][5], false);
  EXPECT_EQ(FirstJsonDifference(step.after, rebuilt), std::nullopt);
}

// Wrong-shaped observations are errors, not nlohmann::json exceptions
// (lux_trace_check rebuilds full observations from recorded deltas).
TEST(ObservationTest, ApplyChangeObservationRejectsWrongShapedGrids) {
  // The delta has no mask and a new factory, whose spawn diamond the
  // rebuild clears in the previous mask.
  const LastPlacement step = LastPlacementStep();
  const Json& before = step.before;
  Json delta = step.delta;
  ASSERT_FALSE(delta["board"].contains("valid_spawns_mask"));
  for (const auto& edit : std::vector<std::function<void(Json&)>>{
           [](Json& board) { board["valid_spawns_mask"] = 5; },
           [](Json& board) { board["valid_spawns_mask"][11] = "column"; },
           [](Json& board) { board["valid_spawns_mask"][11] = {true}; },
       }) {
    Json previous = before;
    edit(previous["board"]);
    EXPECT_THAT(ApplyChangeObservation(previous, delta, 16),
                StatusIs(absl::StatusCode::kInvalidArgument,
                         HasSubstr("valid_spawns_mask")));
  }
  delta["board"]["rubble"]["3,4"] = 10;
  Json previous = before;
  previous["board"]["rubble"][3] = 0;
  EXPECT_THAT(ApplyChangeObservation(previous, delta, 16),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("previous.board.rubble")));
}

TEST(ObservationTest, MalformedObservationsAreRejected) {
  const Game g = PlacedGame();
  const Json good = FullObservation(g.state());
  auto broken = [&](auto edit) {
    Json j = good;
    edit(j);
    return StateFromObservation(j, SmallConfig()).status();
  };
  EXPECT_OK(StateFromObservation(good, SmallConfig()).status());
  EXPECT_THAT(broken([](Json& j) { j.erase("board"); }),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("board")));
  EXPECT_THAT(
      broken([](Json& j) { j["board"]["rubble"].erase(0); }),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("rubble")));
  EXPECT_THAT(broken([](Json& j) { j["board"]["ice"][0][0] = 2; }),
              StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("ice")));
  EXPECT_THAT(
      broken([](Json& j) {
        j["factories"]["player_0"]["factory_0"]["pos"] = {0, 0};
      }),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("off the map")));
  EXPECT_THAT(
      broken([](Json& j) {
        j["factories"]["player_1"]["factory_1"]["pos"] = {5, 5};
      }),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("overlaps")));
  EXPECT_THAT(
      broken([](Json& j) { j["teams"]["player_0"]["faction"] = "Nobody"; }),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("faction")));
  EXPECT_THAT(broken([](Json& j) { j["global_id"] = 1; }),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(GameFromObservation(good, EnvConfig{}).status(),
              StatusIs(absl::StatusCode::kInvalidArgument));  // 48 != 16
}

TEST(ObservationTest, StatsFollowTheReferenceShape) {
  Game g = PlacedGame();
  JointAction a;
  a[0].main.entries.push_back(MakeFactoryEntry(0, FactoryAction::kBuildLight));
  g.Step(a);
  const Json s = StatsToJson(g.state().stats[0]);
  EXPECT_EQ(s["generation"]["built"]["LIGHT"], 1);
  EXPECT_EQ(s["consumption"]["metal"], 10);
  EXPECT_EQ(s["consumption"]["power"]["FACTORY"], 50);
  EXPECT_EQ(s["generation"]["power"]["FACTORY"], 50);
  EXPECT_EQ(s["generation"]["power"]["LIGHT"],
            1);  // day-time charge of the new light
}

}  // namespace
}  // namespace luxrl::lux
