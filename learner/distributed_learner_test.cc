#include "learner/distributed_learner.h"

#include <ATen/CPUGeneratorImpl.h>

#include <chrono>
#include <functional>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "common/config/run_config.h"
#include "common/net/zmq_util.h"
#include "common/rollout/policy.h"
#include "common/rollout/rollout_worker.h"
#include "common/rollout/segment_sink.h"
#include "common/trajectory/parameters.h"
#include "common/trajectory/segment.h"
#include "common/util/clock.h"
#include "common/util/status_matchers.h"
#include "gtest/gtest.h"
#include "league/league.h"
#include "league/testing/league_test_util.h"

namespace luxrl::learner {
namespace {

// Polls `done` until it holds or 20 s passed (the intake is a thread).
bool Eventually(const std::function<bool()>& done) {
  const double deadline = util::MonotonicSeconds() + 20;
  while (!done()) {
    if (util::MonotonicSeconds() > deadline) return false;
    std::this_thread::yield();
  }
  return true;
}

class DistributedLearnerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_OK_AND_ASSIGN(
        league_, league::League::Open(
                     league::testing::NewTestFolder("learner_league"),
                     league::OpenOptions()));
    league::ServerOptions server_options;
    server_options.endpoint = "tcp://127.0.0.1:0";
    ASSERT_OK(server_.Start(league_.get(), server_options, context_));
  }

  proto::RunConfig Config(const std::vector<std::string>& extra) {
    std::vector<std::string> sets = {
        "env.num_envs=2", "ppo.num_steps=8", "ppo.minibatch_size=16",
        "ppo.update_epochs=1", "model.stage_channels=4",
        "model.blocks_per_stage=1", "model.head_hidden=8",
        "model.critic_hidden=8", "torch_threads=1", "actor.segment_steps=8",
        "cluster.segment_endpoint=tcp://127.0.0.1:0",
        "cluster.parameter_endpoint=tcp://127.0.0.1:0",
        "cluster.parameter_request_endpoint=tcp://127.0.0.1:0",
        "league.endpoint=" + server_.endpoint(),
        "logging.run_dir=" + league::testing::NewTestFolder("learner_run")};
    sets.insert(sets.end(), extra.begin(), extra.end());
    absl::StatusOr<proto::RunConfig> c = config::LoadRunConfig("", sets);
    EXPECT_OK(c.status());
    return c.value_or(proto::RunConfig());
  }

  // Segments of 8 steps of both games of a rollout, as an actor of run
  // `run_id` at `version` would send them.
  std::vector<proto::Segment> Segments(const proto::RunConfig& c,
                                       uint64_t run_id, int64_t version) {
    absl::StatusOr<rl::BatchedEnvConfig> env_config =
        config::BatchedEnvConfigOf(c);
    EXPECT_OK(env_config.status());
    absl::StatusOr<std::unique_ptr<rl::BatchedEnv>> env =
        rl::BatchedEnv::Create(*env_config);
    EXPECT_OK(env.status());
    const rl::Spec spec = (*env)->spec();
    rollout::UniformPolicy uniform;
    rollout::FixedOpponent opponents(&uniform);
    rollout::RolloutWorker worker(*std::move(env), &uniform, &opponents);
    EXPECT_OK(worker.Reset());
    std::vector<proto::Segment> out;
    rollout::SegmentSink::Options options;
    options.segment_steps = 8;
    options.run_id = run_id;
    options.policy_version = version;
    options.model_fingerprint = config::ModelFingerprint(c);
    rollout::SegmentSink sink(spec, 2, options, [&](proto::Segment&& s) {
      out.push_back(std::move(s));
    });
    at::Generator gen = at::make_generator<at::CPUGeneratorImpl>(1);
    EXPECT_OK(worker.Collect(8, gen, &sink).status());
    EXPECT_EQ(out.size(), 2u);
    return out;
  }

  std::unique_ptr<net::Socket> Pusher(const std::string& endpoint) {
    absl::StatusOr<net::Socket> s =
        net::Socket::Create(context_, zmq::socket_type::push);
    EXPECT_OK(s.status());
    EXPECT_OK(s->Connect(endpoint));
    return std::make_unique<net::Socket>(*std::move(s));
  }

  zmq::context_t context_{1};
  std::unique_ptr<league::League> league_;
  league::testing::ServerThread server_;
};

TEST_F(DistributedLearnerTest, IntakeAndReplayDropWhatTheyCannotUse) {
  DistributedLearnerOptions options;
  options.config = Config({"learner.max_policy_lag=0"});
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<DistributedLearner> learner,
                       DistributedLearner::Create(options));
  const uint64_t run = learner->run_id();
  ASSERT_NE(run, 0u);
  // The fresh run registered its first snapshot.
  EXPECT_EQ(league_->size(), 1u);
  EXPECT_EQ(learner->state().latest_snapshot_id, league_->List()[0].id);

  std::vector<proto::Segment> good = Segments(options.config, run, 0);
  for (proto::Segment& g : good) g.set_learner_start(learner->learner_start());
  std::vector<std::string> bad;
  bad.push_back("\xff\xff not a segment");  // unparsable
  proto::Segment s = good[0];
  s.set_protocol_version(99);
  bad.push_back(s.SerializeAsString());  // protocol_version
  s = good[0];
  s.set_run_id(run + 1);
  bad.push_back(s.SerializeAsString());  // run_id
  s = good[0];
  s.set_model_fingerprint("other");
  bad.push_back(s.SerializeAsString());  // fingerprint
  s = good[0];
  s.set_policy_version(3);
  bad.push_back(s.SerializeAsString());  // future_version
  s = good[0];
  s.set_learner_start(learner->learner_start() + 1);
  s.set_policy_version(1);
  bad.push_back(s.SerializeAsString());  // lost_version (an earlier start's)
  s = good[0];
  s.set_end_state_hash(s.end_state_hash() ^ 1);
  bad.push_back(s.SerializeAsString());  // end_hash (found by the replay)
  s = good[0];
  s.set_num_steps(s.num_steps() + 1);
  bad.push_back(s.SerializeAsString());  // malformed (found by the replay)

  std::unique_ptr<net::Socket> push = Pusher(learner->endpoints().segments);
  for (const std::string& b : bad) ASSERT_OK(push->SendStrings({b}));
  ASSERT_OK(push->SendStrings({"two", "frames"}));  // malformed (intake)
  for (const proto::Segment& g : good) {
    ASSERT_OK(push->SendStrings({g.SerializeAsString()}));
  }
  ASSERT_OK(learner->RunUpdates(1));
  EXPECT_EQ(learner->state().update, 1);
  EXPECT_EQ(learner->state().env_steps, 16);
  IntakeCounters c = learner->counters();
  EXPECT_EQ(c.accepted, 2);
  for (const char* reason : {"unparsable", "protocol_version", "run_id",
                             "fingerprint", "future_version", "end_hash",
                             "lost_version"}) {
    EXPECT_EQ(c.dropped[reason], 1) << reason;
  }
  EXPECT_EQ(c.dropped["malformed"], 2);

  // Version 1 now: version 0 is too old with max_policy_lag 0.
  ASSERT_OK(push->SendStrings({good[0].SerializeAsString()}));
  ASSERT_TRUE(Eventually([&] {
    return learner->counters().dropped["policy_lag"] == 1;
  }));

  // A late joiner asks for the current version.
  ASSERT_OK_AND_ASSIGN(net::Socket dealer,
                       net::Socket::Create(context_, zmq::socket_type::dealer));
  ASSERT_OK(dealer.Connect(learner->endpoints().parameter_requests));
  proto::ParametersRequest request;
  request.set_protocol_version(trajectory::kTrajectoryProtocolVersion);
  ASSERT_OK(dealer.SendStrings({"", request.SerializeAsString()}));
  ASSERT_OK_AND_ASSIGN(net::Frames reply, dealer.Receive(20000));
  ASSERT_GE(reply.size(), 2u);
  std::vector<std::string_view> chunks;
  for (size_t i = 1; i < reply.size(); ++i) {
    chunks.push_back(net::FrameView(reply[i]));
  }
  ASSERT_OK_AND_ASSIGN(trajectory::DecodedParameters p,
                       trajectory::DecodeParameters(chunks, 1 << 30));
  EXPECT_EQ(p.info.version, 1);
  EXPECT_EQ(p.info.run_id, run);
  EXPECT_EQ(p.info.env_steps, 16);
  EXPECT_EQ(p.info.learner_start, learner->learner_start());
  EXPECT_EQ(p.weights, nn::SerializeWeights(learner->net()));

  // The heartbeat of an actor that holds the current version: an empty
  // reply; one that holds another start's version 1 gets the weights.
  request.set_have_version(1);
  request.set_have_learner_start(learner->learner_start());
  ASSERT_OK(dealer.SendStrings({"", request.SerializeAsString()}));
  ASSERT_OK_AND_ASSIGN(reply, dealer.Receive(20000));
  EXPECT_EQ(reply.size(), 1u);
  request.set_have_learner_start(learner->learner_start() ^ 1);
  ASSERT_OK(dealer.SendStrings({"", request.SerializeAsString()}));
  ASSERT_OK_AND_ASSIGN(reply, dealer.Receive(20000));
  EXPECT_GE(reply.size(), 2u);
}

TEST_F(DistributedLearnerTest, TheQueueIsBounded) {
  DistributedLearnerOptions options;
  options.config = Config({"learner.queue_segments=3"});
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<DistributedLearner> learner,
                       DistributedLearner::Create(options));
  const std::vector<proto::Segment> good =
      Segments(options.config, learner->run_id(), 0);
  std::unique_ptr<net::Socket> push = Pusher(learner->endpoints().segments);
  // More than fit; ZeroMQ holds some, the rest wait here (not sent).
  int sent = 0;
  for (int i = 0; i < 40; ++i) {
    if (push->SendStrings({good[i % 2].SerializeAsString()}, 0).ok()) ++sent;
  }
  EXPECT_GE(sent, 4);
  ASSERT_TRUE(Eventually([&] { return learner->counters().queued == 3; }));
  // With the queue full the intake reads nothing more.
  const IntakeCounters c = learner->counters();
  EXPECT_EQ(c.received, 3);
  EXPECT_EQ(c.queued, 3);
  // An update takes 16 steps (2 segments) and makes room.
  ASSERT_OK(learner->RunUpdates(1));
  ASSERT_TRUE(Eventually([&] { return learner->counters().received >= 5; }));
  EXPECT_LE(learner->counters().queued, 3);
}

TEST_F(DistributedLearnerTest, ResumeKeepsTheRunIdAndAFreshRunRefusesAnOldFolder) {
  DistributedLearnerOptions options;
  options.config = Config({"logging.checkpoint_every_updates=1"});
  uint64_t run = 0;
  {
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<DistributedLearner> learner,
                         DistributedLearner::Create(options));
    run = learner->run_id();
    std::unique_ptr<net::Socket> push = Pusher(learner->endpoints().segments);
    for (const proto::Segment& g : Segments(options.config, run, 0)) {
      ASSERT_OK(push->SendStrings({g.SerializeAsString()}));
    }
    ASSERT_OK(learner->RunUpdates(1));
  }
  EXPECT_FALSE(DistributedLearner::Create(options).ok());  // needs --resume
  options.resume = true;
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<DistributedLearner> resumed,
                       DistributedLearner::Create(options));
  EXPECT_EQ(resumed->run_id(), run);
  EXPECT_EQ(resumed->state().update, 1);
}

}  // namespace
}  // namespace luxrl::learner
