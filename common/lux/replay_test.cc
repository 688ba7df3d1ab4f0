// The official runner's replays (shared/conformance/lux/replays, format in
// docs/kit-protocol-and-replays.md §6): the engine, reset with the replay's
// seed and fed its actions in order, reproduces every recorded observation
// (deltas; teams.*.factory_strains left out, the runner's quirk 2) and ends
// exactly after the last action with the recorded rewards.
#include <string>
#include <vector>

#include "absl/strings/str_join.h"
#include "common/lux/action_json.h"
#include "common/lux/mapgen.h"
#include "common/lux/obs_json.h"
#include "common/lux/trace.h"
#include "common/util/status_matchers.h"
#include "common/util/testing/shared_data.h"
#include "gtest/gtest.h"
#include "nlohmann/json.hpp"

namespace luxrl::lux {
namespace {

// The observation without teams.*.factory_strains (the runner stores a live
// list there: every step shows the final one).
nlohmann::json Comparable(const nlohmann::ordered_json& obs) {
  nlohmann::json j = nlohmann::json::parse(obs.dump());
  if (j.contains("teams")) {
    for (auto& [name, team] : j["teams"].items()) team.erase("factory_strains");
  }
  return j;
}

struct ReplayCase {
  const char* file;
  size_t steps;
  int last_real_env_steps;
  std::array<int64_t, 2> rewards;
};

class OfficialReplayTest : public ::testing::TestWithParam<ReplayCase> {};

TEST_P(OfficialReplayTest, EngineReplaysEveryObservationToTheEnd) {
  const ReplayCase& c = GetParam();
  const std::string path =
      shared_data::SharedPath(std::string("conformance/lux/replays/") + c.file);
  LUXRL_SKIP_OR_FAIL_IF_MISSING(path, "official replays");
  ASSERT_OK_AND_ASSIGN(std::vector<std::string> lines, ReadGzipLines(path));
  const nlohmann::ordered_json replay =
      nlohmann::ordered_json::parse(absl::StrJoin(lines, "\n"));
  const auto& observations = replay.at("observations");
  const auto& actions = replay.at("actions");
  ASSERT_EQ(actions.size(), c.steps);
  ASSERT_EQ(observations.size(), c.steps + 1);

  const EnvConfig config;
  ASSERT_OK_AND_ASSIGN(
      Game game, ResetGame(config, replay.at("metadata").at("seed").get<int64_t>()));
  nlohmann::ordered_json previous = FullObservation(game.state());
  ASSERT_EQ(Comparable(previous), Comparable(observations[0]));
  StepResult result;
  for (size_t k = 0; k < actions.size(); ++k) {
    SCOPED_TRACE(::testing::Message() << "step " << k);
    ASSERT_FALSE(game.done());
    ASSERT_OK_AND_ASSIGN(JointAction joint,
                         JointActionFromJson(actions[k], game.phase(), config));
    result = game.Step(joint);
    nlohmann::ordered_json full = FullObservation(game.state());
    const nlohmann::ordered_json delta = ChangeObservation(game.state(), previous);
    ASSERT_EQ(Comparable(delta), Comparable(observations[k + 1]));
    previous = std::move(full);
  }
  EXPECT_TRUE(game.done());
  EXPECT_EQ(game.state().real_env_steps(), c.last_real_env_steps);
  EXPECT_EQ(result.rewards, c.rewards);
  // Quirk 2: the recorded strains are the final ones, as the engine's.
  for (const char* p : {"player_0", "player_1"}) {
    const int team = p[7] - '0';
    EXPECT_EQ(observations.back()["teams"][p]["factory_strains"].get<std::vector<int32_t>>(),
              game.state().teams[team].factory_strains);
  }
}

INSTANTIATE_TEST_SUITE_P(
    Replays, OfficialReplayTest,
    ::testing::Values(
        ReplayCase{"official-kit-vs-kit-seed42.json.gz", 180, 171, {-1000, 0}},
        ReplayCase{"official-cppkit-vs-pykit-seed42.json.gz", 163, 154,
                   {-1000, 0}}),
    [](const ::testing::TestParamInfo<ReplayCase>& info) {
      return info.index == 0 ? std::string("KitVsKit") : std::string("CppKitVsPyKit");
    });

}  // namespace
}  // namespace luxrl::lux
