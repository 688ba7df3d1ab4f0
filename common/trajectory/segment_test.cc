#include "common/trajectory/segment.h"

#include <cstdint>
#include <cstring>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "common/lux/game_codec.h"
#include "common/rl/batched_env.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::trajectory {
namespace {

using ::testing::HasSubstr;

constexpr uint64_t kRunId = 0x1234abcd5678ef00ull;

// Plays two games in a BatchedEnv with random choices, recording segments of
// up to 16 steps (game 0: the learner as player 0; game 1: both sides), and
// keeps what the env produced for comparison.
struct Recorded {
  proto::Segment segment;
  std::vector<std::vector<float>> obs;  // [step * sides + k]
  std::vector<std::vector<uint32_t>> robot_mask;
  std::vector<float> rewards;
  std::vector<bool> dones;
};

class SegmentTest : public ::testing::Test {
 protected:
  void SetUp() override {
    config_.num_envs = 2;
    config_.seed = 21;
    ASSERT_OK_AND_ASSIGN(env_, rl::BatchedEnv::Create(config_));
    options_ = {config_.decode, config_.masks, config_.curriculum};
  }

  std::vector<Recorded> Record(int steps, int segment_length) {
    const rl::Spec& spec = env_->spec();
    const int cells = spec.num_cells();
    rl::BatchedStep step;
    EXPECT_OK(env_->Reset({}, step));
    std::mt19937_64 rng(21);
    std::vector<rl::RobotChoice> robot(2 * 2 * cells);
    std::vector<int8_t> factory(2 * 2 * cells);
    std::vector<Recorded> done_segments;
    std::vector<std::optional<SegmentRecorder>> recorder(2);
    std::vector<Recorded> open(2);
    const uint32_t sides_of[2] = {1, 3};
    uint64_t sequence = 0;
    for (int t = 0; t < steps; ++t) {
      for (int e = 0; e < 2; ++e) {
        if (!recorder[e].has_value()) {
          SegmentHeader header;
          header.run_id = kRunId;
          header.sequence = sequence++;
          header.learner_sides = sides_of[e];
          header.model_fingerprint = "fp";
          recorder[e].emplace(spec, header, env_->game(e));
          open[e] = Recorded();
        }
      }
      for (rl::RobotChoice& c : robot) {
        c = rl::RobotChoiceFromIndex(static_cast<int>(rng() % 1440));
      }
      for (int8_t& f : factory) {
        f = static_cast<int8_t>(rng() % rl::kFactoryActions);
      }
      for (int e = 0; e < 2; ++e) {
        std::vector<float> log_probs, values;
        for (int p = 0; p < 2; ++p) {
          if ((sides_of[e] & (1u << p)) == 0) continue;
          const size_t row = static_cast<size_t>(e * 2 + p);
          open[e].obs.emplace_back(
              step.obs.begin() + row * spec.obs_floats(),
              step.obs.begin() + (row + 1) * spec.obs_floats());
          open[e].robot_mask.emplace_back(
              step.robot_mask.begin() + row * cells,
              step.robot_mask.begin() + (row + 1) * cells);
          log_probs.push_back(-static_cast<float>(t + p));
          values.push_back(0.5f * static_cast<float>(e));
        }
        const size_t at0 = static_cast<size_t>(e * 2) * cells;
        recorder[e]->AddStep(env_->game(e), {&robot[at0], &robot[at0 + cells]},
                             {&factory[at0], &factory[at0 + cells]},
                             step.phase.sparse, log_probs, values);
      }
      EXPECT_OK(env_->Step(robot, factory, step));
      for (int e = 0; e < 2; ++e) {
        for (int p = 0; p < 2; ++p) {
          if ((sides_of[e] & (1u << p)) == 0) continue;
          open[e].rewards.push_back(step.rewards[e * 2 + p]);
          open[e].dones.push_back(step.dones[e] != 0);
        }
        const bool ended = step.dones[e] != 0;
        if (ended || recorder[e]->steps() == segment_length || t + 1 == steps) {
          const lux::Game* last = &env_->game(e);
          proto::GameEnd end;
          for (const rl::FinishedGame& f : step.finished) {
            if (f.env == e) {
              last = &*f.last_state;
              end.set_winner(f.winner);
              end.set_length(f.length);
            }
          }
          open[e].segment = recorder[e]->Finish(*last, ended ? &end : nullptr);
          done_segments.push_back(std::move(open[e]));
          recorder[e].reset();
        }
      }
    }
    return done_segments;
  }

  rl::BatchedEnvConfig config_;
  std::unique_ptr<rl::BatchedEnv> env_;
  rl::GameStepOptions options_;
  const ReplayExpectations expect_{kRunId, "fp"};
};

TEST_F(SegmentTest, ReplayGivesWhatTheActorsEnvProduced) {
  const std::vector<Recorded> recorded = Record(/*steps=*/400,
                                                /*segment_length=*/16);
  const rl::Spec& spec = env_->spec();
  int game_ends = 0;
  int64_t bytes = 0, learner_steps = 0;
  for (const Recorded& r : recorded) {
    RejectReason reason;
    ASSERT_OK_AND_ASSIGN(ReplayedSegment replay,
                         ReplaySegment(r.segment, spec, options_,
                                       config_.env, expect_, &reason));
    ASSERT_EQ(replay.steps.size(), r.obs.size());
    for (size_t i = 0; i < replay.steps.size(); ++i) {
      const ReplayedStep& s = replay.steps[i];
      ASSERT_EQ(s.obs, r.obs[i]) << "step " << i;
      ASSERT_EQ(s.robot_mask, r.robot_mask[i]) << "step " << i;
      ASSERT_EQ(s.reward, r.rewards[i]) << "step " << i;
      ASSERT_EQ(s.done, r.dones[i]) << "step " << i;
    }
    game_ends += r.segment.has_end() ? 1 : 0;
    bytes += static_cast<int64_t>(r.segment.ByteSizeLong());
    learner_steps += static_cast<int64_t>(replay.steps.size());
  }
  EXPECT_GT(recorded.size(), 40u);
  EXPECT_GE(game_ends, 2);
  // The wire cost per learner step (random play keeps few robots alive).
  EXPECT_LT(bytes / learner_steps, 1024) << bytes << " / " << learner_steps;
  RecordProperty("bytes_per_learner_step",
                 static_cast<int>(bytes / learner_steps));
}

TEST_F(SegmentTest, EveryRejectionHasItsReason) {
  const std::vector<Recorded> recorded = Record(40, 16);
  ASSERT_FALSE(recorded.empty());
  const proto::Segment good = recorded.front().segment;
  const rl::Spec& spec = env_->spec();
  auto reason_of = [&](const proto::Segment& s,
                       const ReplayExpectations& expect) {
    RejectReason reason = RejectReason::kNone;
    const absl::Status status =
        ReplaySegment(s, spec, options_, config_.env, expect, &reason)
            .status();
    EXPECT_FALSE(status.ok());
    EXPECT_THAT(std::string(status.message()),
                HasSubstr(std::string(RejectReasonName(reason))));
    return reason;
  };
  ASSERT_OK(
      ReplaySegment(good, spec, options_, config_.env, expect_).status());
  proto::Segment s = good;
  s.set_protocol_version(2);
  EXPECT_EQ(reason_of(s, expect_), RejectReason::kProtocolVersion);
  EXPECT_EQ(reason_of(good, {kRunId + 1, "fp"}), RejectReason::kRunId);
  EXPECT_EQ(reason_of(good, {kRunId, "other"}), RejectReason::kFingerprint);
  s = good;
  s.set_learner_sides(0);
  EXPECT_EQ(reason_of(s, expect_), RejectReason::kMalformed);
  s = good;
  s.add_log_prob(0);
  EXPECT_EQ(reason_of(s, expect_), RejectReason::kMalformed);
  ReplayExpectations short_segments = expect_;
  short_segments.max_steps = good.num_steps() - 1;
  EXPECT_EQ(reason_of(good, short_segments), RejectReason::kMalformed);
  s = good;
  s.set_choices(s.choices().substr(0, s.choices().size() / 2));
  EXPECT_EQ(reason_of(s, expect_), RejectReason::kMalformed);
  s = good;
  s.set_choices(s.choices() + "x");
  EXPECT_EQ(reason_of(s, expect_), RejectReason::kMalformed);
  s = good;
  s.set_start_state("garbage");
  EXPECT_EQ(reason_of(s, expect_), RejectReason::kBadState);
  s = good;
  s.set_end_state_hash(good.end_state_hash() ^ 1);
  EXPECT_EQ(reason_of(s, expect_), RejectReason::kEndHash);
  // Other choices than the actor's lead elsewhere: caught by the end hash.
  s = good;
  std::string choices = s.choices();
  choices[0] = static_cast<char>(choices[0] ^ 0x01);
  s.set_choices(choices);
  const RejectReason flipped = reason_of(s, expect_);
  EXPECT_TRUE(flipped == RejectReason::kEndHash ||
              flipped == RejectReason::kMalformed)
      << RejectReasonName(flipped);
}

}  // namespace
}  // namespace luxrl::trajectory
