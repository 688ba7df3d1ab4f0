#include "actor/evaluator.h"

#include <chrono>
#include <memory>
#include <set>
#include <thread>
#include <vector>

#include "common/config/run_config.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::actor {
namespace {

using ::testing::HasSubstr;

proto::RunConfig EvalConfig(const std::string& anchors) {
  absl::StatusOr<proto::RunConfig> c = config::LoadRunConfig(
      "", {"model.stage_channels=4", "model.blocks_per_stage=1",
           "model.head_hidden=8", "model.critic_hidden=8",
           "evaluation.every_updates=5", "evaluation.anchors=" + anchors,
           "evaluation.games_per_actor=2"});
  EXPECT_OK(c.status());
  return *c;
}

EvaluationJob JobOf(const proto::RunConfig& c, int64_t version) {
  torch::manual_seed(7);
  return {0xabcdULL, version, /*learner_entry_id=*/7,
          nn::PolicyNet(*config::ModelShapeOf(c))};
}

std::vector<proto::Segment> Evaluate(const proto::RunConfig& c,
                                     uint64_t actor_id) {
  EvaluatorOptions o;
  o.config = c;
  o.actor_id = actor_id;
  o.seed = 11;
  std::unique_ptr<Evaluator> evaluator = *Evaluator::Create(o);
  evaluator->Schedule(JobOf(c, 10));
  EXPECT_TRUE(evaluator->WaitIdle(120));
  EXPECT_FALSE(evaluator->busy());
  EXPECT_EQ(evaluator->games_played(), 4);
  return evaluator->TakeResults();
}

// A job plays games_per_actor games against each anchor, the learner's side
// alternating, each a step-less segment flagged evaluation with the game's
// result; the same options give the same games.
TEST(EvaluatorTest, PlaysEachAnchorOnBothSidesReproducibly) {
  const proto::RunConfig c = EvalConfig("idle,ice_miner");
  const std::vector<proto::Segment> games = Evaluate(c, 3);
  ASSERT_EQ(games.size(), 4u);
  std::set<int64_t> maps;
  for (size_t i = 0; i < games.size(); ++i) {
    const proto::Segment& s = games[i];
    SCOPED_TRACE(i);
    EXPECT_EQ(s.evaluation().anchor(), i < 2 ? "idle" : "ice_miner");
    EXPECT_EQ(s.policy_version(), 10);
    EXPECT_EQ(s.run_id(), 0xabcdULL);
    EXPECT_EQ(s.actor_id(), 3u);
    EXPECT_EQ(s.num_steps(), 0u);
    EXPECT_EQ(s.model_fingerprint(), config::ModelFingerprint(c));
    // Actor 3: the learner is player_1 in its even games.
    EXPECT_EQ(s.learner_sides(), i % 2 == 0 ? 2u : 1u);
    ASSERT_EQ(s.evaluation().final_rewards_size(), 2);
    ASSERT_EQ(s.evaluation().lichen_size(), 2);
    const int64_t r0 = s.evaluation().final_rewards(0);
    const int64_t r1 = s.evaluation().final_rewards(1);
    EXPECT_EQ(s.evaluation().winner(), r0 > r1 ? 0 : r1 > r0 ? 1 : -1);
    EXPECT_GT(s.evaluation().turns(), 0);
    EXPECT_EQ(s.evaluation().learner_entry_id(), 7);
    maps.insert(s.map_seed());
  }
  EXPECT_EQ(maps.size(), 4u);
  // An untrained net does not feed its factories: ice_miner beats it.
  for (size_t i = 2; i < 4; ++i) {
    const int anchor_player = games[i].learner_sides() == 1u ? 1 : 0;
    EXPECT_EQ(games[i].evaluation().winner(), anchor_player) << i;
  }
  const std::vector<proto::Segment> again = Evaluate(c, 3);
  ASSERT_EQ(again.size(), games.size());
  for (size_t i = 0; i < games.size(); ++i) {
    EXPECT_EQ(again[i].SerializeAsString(), games[i].SerializeAsString());
  }
}

TEST(EvaluatorTest, RefusesUnknownAnchorsAndAnOffSchedule) {
  absl::StatusOr<proto::RunConfig> bad = config::LoadRunConfig(
      "", {"evaluation.every_updates=5", "evaluation.anchors=idle,genius"});
  EXPECT_THAT(bad.status(),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("\"genius\" is no scripted agent")));
  EvaluatorOptions o;
  o.config = EvalConfig("idle");
  o.config.mutable_evaluation()->set_every_updates(0);
  EXPECT_THAT(Evaluator::Create(o).status(),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

// Finish in the middle of a job returns the games finished so far: the
// game in progress plays out without the policy and is dropped, the rest
// of the job is not played.
TEST(EvaluatorTest, FinishInTheMiddleOfAJobKeepsTheFinishedGames) {
  absl::StatusOr<proto::RunConfig> c = config::LoadRunConfig(
      "", {"model.stage_channels=4", "model.blocks_per_stage=1",
           "model.head_hidden=8", "model.critic_hidden=8",
           "evaluation.every_updates=5", "evaluation.anchors=ice_miner",
           "evaluation.games_per_actor=50"});
  ASSERT_OK(c.status());
  EvaluatorOptions o;
  o.config = *c;
  std::unique_ptr<Evaluator> evaluator = *Evaluator::Create(o);
  evaluator->Schedule(JobOf(*c, 1));
  // Polled with a deadline: the first game ends within seconds.
  const auto deadline =
      std::chrono::steady_clock::now() + std::chrono::seconds(120);
  while (evaluator->games_played() < 1 &&
         std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  ASSERT_GE(evaluator->games_played(), 1);
  EXPECT_TRUE(evaluator->busy());
  const std::vector<proto::Segment> finished = evaluator->Finish();
  EXPECT_EQ(static_cast<int64_t>(finished.size()), evaluator->games_played());
  EXPECT_LT(finished.size(), 50u);
  EXPECT_TRUE(evaluator->TakeResults().empty());
}

}  // namespace
}  // namespace luxrl::actor
