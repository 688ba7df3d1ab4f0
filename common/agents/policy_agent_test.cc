#include "common/agents/policy_agent.h"

#include <filesystem>
#include <fstream>
#include <memory>
#include <string>
#include <vector>

#include "common/agents/match.h"
#include "common/config/run_config.h"
#include "common/config/text_config.h"
#include "common/lux/action_json.h"
#include "common/lux/testing/gzip_files.h"
#include "common/nn/policy_net.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::agents {
namespace {

using ::luxrl::StatusIs;

proto::RunConfig TinyConfig() {
  absl::StatusOr<proto::RunConfig> c = config::LoadRunConfig(
      "", {"model.stage_channels=4", "model.blocks_per_stage=1",
           "model.head_hidden=8", "model.critic_hidden=8"});
  EXPECT_OK(c.status());
  return *c;
}

// A run folder as the learner leaves it: config.textproto and
// checkpoints/ckpt-N/model.pt (an untrained net).
std::string WriteRun(const std::string& dir, const proto::RunConfig& c) {
  const std::string ckpt = dir + "/checkpoints/ckpt-00000001";
  std::filesystem::create_directories(ckpt);
  std::ofstream(dir + "/config.textproto") << config::ToTextConfig(c);
  torch::manual_seed(3);
  nn::PolicyNet net(*config::ModelShapeOf(c));
  EXPECT_OK(nn::SaveWeights(net, ckpt + "/model.pt"));
  return ckpt;
}

// A whole game of a network against idle: its actions never fail the
// engine (it only loses by running out of factories), and the same seed
// plays the same game.
TEST(PolicyAgentTest, PlaysAWholeGameValidlyAndReproducibly) {
  lux::testing::ScopedTestFolder folder;
  const proto::RunConfig c = TinyConfig();
  const std::string ckpt = WriteRun(folder.path() + "/run", c);
  ASSERT_OK_AND_ASSIGN(std::string found, FindRunConfig(ckpt + "/model.pt"));
  EXPECT_EQ(found, folder.path() + "/run/config.textproto");
  ASSERT_OK_AND_ASSIGN(std::string found_dir, FindRunConfig(ckpt));
  EXPECT_EQ(found_dir, found);
  // A BC epoch's checkpoint, one folder deeper (learner/bc.h).
  const std::string epoch =
      folder.path() + "/run/epochs/epoch-07/ckpt-00000000";
  std::filesystem::create_directories(epoch);
  ASSERT_OK_AND_ASSIGN(std::string found_epoch, FindRunConfig(epoch));
  EXPECT_EQ(found_epoch, found);
  EXPECT_FALSE(FindRunConfig(folder.path() + "/elsewhere/a/b/c/d").ok());

  auto play = [&] {
    PolicyAgentOptions o;
    o.model_path = ckpt;
    o.config = c;
    o.seed = 9;
    std::unique_ptr<Agent> net = *MakePolicyAgent(o);
    std::unique_ptr<Agent> idle = *MakeScriptedAgent("idle", 1);
    return PlayGame(lux::EnvConfig(), 4, *net, *idle);
  };
  ASSERT_OK_AND_ASSIGN(GameOutcome g, play());
  EXPECT_GT(g.turns, 100);
  for (int p = 0; p < 2; ++p) EXPECT_EQ(g.failed[p], g.factories[p] == 0);
  ASSERT_OK_AND_ASSIGN(GameOutcome again, play());
  EXPECT_EQ(again.turns, g.turns);
  EXPECT_EQ(again.rewards, g.rewards);
}

// An agent that writes down what the agent it wraps plays.
class RecordingAgent final : public Agent {
 public:
  RecordingAgent(std::unique_ptr<Agent> agent, std::vector<std::string>* log)
      : agent_(std::move(agent)), log_(log) {}
  const std::string& name() const override { return agent_->name(); }
  lux::PlayerAction Act(const lux::Game& game, int player) override {
    lux::PlayerAction a = agent_->Act(game, player);
    log_->push_back(lux::PlayerActionToJson(a, game.phase()).dump());
    return a;
  }

 private:
  std::unique_ptr<Agent> agent_;
  std::vector<std::string>* log_;
};

// An ensemble plays its members' averaged logits: a net with itself plays
// as the net alone, two different nets play otherwise than either (and in
// either order alike); a missing member is named.
TEST(PolicyAgentTest, AnEnsembleAveragesItsMembers) {
  lux::testing::ScopedTestFolder folder;
  const proto::RunConfig c = TinyConfig();
  const std::string a = WriteRun(folder.path() + "/run", c);
  const std::string b = folder.path() + "/run/epochs/epoch-02/ckpt-00000000";
  std::filesystem::create_directories(b);
  torch::manual_seed(4);
  nn::PolicyNet other_net(*config::ModelShapeOf(c));
  ASSERT_OK(nn::SaveWeights(other_net, b + "/model.pt"));
  auto play = [&](const std::vector<std::string>& members)
      -> absl::StatusOr<std::vector<std::string>> {
    PolicyAgentOptions o;
    o.model_path = members[0];
    o.more_model_paths.assign(members.begin() + 1, members.end());
    o.config = c;
    o.deterministic = true;
    absl::StatusOr<std::unique_ptr<Agent>> agent = MakePolicyAgent(o);
    if (!agent.ok()) return agent.status();
    std::vector<std::string> log;
    RecordingAgent recording(*std::move(agent), &log);
    std::unique_ptr<Agent> idle = *MakeScriptedAgent("idle", 1);
    absl::StatusOr<GameOutcome> g =
        PlayGame(lux::EnvConfig(), 4, recording, *idle);
    if (!g.ok()) return g.status();
    return log;
  };
  ASSERT_OK_AND_ASSIGN(const std::vector<std::string> alone, play({a}));
  EXPECT_GT(alone.size(), 100u);
  ASSERT_OK_AND_ASSIGN(const std::vector<std::string> twice, play({a, a}));
  EXPECT_EQ(twice, alone);
  ASSERT_OK_AND_ASSIGN(const std::vector<std::string> other, play({b}));
  ASSERT_OK_AND_ASSIGN(const std::vector<std::string> both, play({a, b}));
  ASSERT_OK_AND_ASSIGN(const std::vector<std::string> swapped, play({b, a}));
  EXPECT_NE(other, alone);
  EXPECT_NE(both, alone);
  EXPECT_NE(both, other);
  EXPECT_EQ(swapped, both);
  EXPECT_THAT(play({a, folder.path() + "/missing"}).status(),
              StatusIs(absl::StatusCode::kNotFound,
                       ::testing::HasSubstr(folder.path() + "/missing")));
}

TEST(PolicyAgentTest, MissingModelOrConfigIsAClearError) {
  PolicyAgentOptions o;
  o.model_path = "/nonexistent/model.pt";
  o.config = TinyConfig();
  EXPECT_THAT(MakePolicyAgent(o).status(),
              StatusIs(absl::StatusCode::kNotFound,
                       ::testing::HasSubstr("/nonexistent/model.pt")));
  EXPECT_THAT(FindRunConfig("/nonexistent/ckpt-1/model.pt").status(),
              StatusIs(absl::StatusCode::kNotFound));
  // Weights of another shape are refused, not half loaded.
  lux::testing::ScopedTestFolder folder;
  const std::string ckpt = WriteRun(folder.path() + "/run", TinyConfig());
  o.model_path = ckpt;
  o.config = *config::LoadRunConfig("", {"model.stage_channels=8",
                                         "model.blocks_per_stage=1"});
  EXPECT_THAT(MakePolicyAgent(o).status(),
              StatusIs(absl::StatusCode::kDataLoss));
}

}  // namespace
}  // namespace luxrl::agents
