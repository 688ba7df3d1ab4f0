#include "common/agents/policy_agent.h"

#include <filesystem>
#include <fstream>
#include <memory>

#include "common/agents/match.h"
#include "common/config/run_config.h"
#include "common/config/text_config.h"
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
