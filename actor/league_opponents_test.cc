// LeagueOpponentSource against a real league_server on a thread (loopback
// TCP on an ephemeral port, or inproc), with checkpoints of tiny networks.
#include "actor/league_opponents.h"

#include <unistd.h>

#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "common/nn/model_shape.h"
#include "common/nn/policy_net.h"
#include "common/rollout/opponents.h"
#include "common/rollout/policy.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "league/client.h"
#include "league/league.h"
#include "league/records.h"
#include "league/server.h"
#include "league/testing/league_test_util.h"
#include "proto/league.pb.h"
#include "torch/torch.h"
#include "zmq.hpp"

namespace luxrl::actor {
namespace {

using rollout::GameOutcome;
using rollout::GameResult;
using ::testing::HasSubstr;

nn::ModelShape TinyShape(int stage_channels = 4) {
  nn::ModelShape shape;
  shape.in_channels = 3;
  shape.height = 4;
  shape.width = 4;
  shape.stage_channels = {stage_channels};
  shape.blocks_per_stage = 1;
  shape.se_reduction = 4;
  shape.head_hidden = 8;
  shape.critic_hidden = 8;
  return shape;
}

// A freshly initialised net of `shape`, its weights drawn from `seed`.
nn::PolicyNet NewNet(uint64_t seed, const nn::ModelShape& shape = TinyShape()) {
  torch::manual_seed(seed);
  nn::PolicyNet net(shape);
  net->eval();
  return net;
}

league::CheckpointInfo Info(int64_t version) {
  return league::CheckpointInfo{"main", version, 1000 * version, "cfg"};
}

// B games' view with random planes and no units (all-zero masks).
rollout::PlayerBatch RandomBatch(int64_t games) {
  torch::manual_seed(99);
  const nn::ModelShape shape = TinyShape();
  rollout::PlayerBatch batch;
  batch.obs =
      torch::rand({games, shape.in_channels, shape.height, shape.width});
  const int64_t cells = int64_t{shape.height} * shape.width;
  batch.robot_mask = torch::zeros({games, cells}, torch::kLong);
  batch.factory_mask = torch::zeros({games, cells}, torch::kLong);
  return batch;
}

int64_t GamesOf(league::LeagueClient& client, int64_t id) {
  absl::StatusOr<std::vector<proto::EntryMsg>> pool = client.ListPool();
  EXPECT_OK(pool.status());
  if (!pool.ok()) return -1;
  for (const proto::EntryMsg& e : *pool) {
    if (e.id() == id) return e.games();
  }
  return -1;
}

// A league in a temp folder, served on a thread; a fake clock.
class LeagueOpponentsTest : public ::testing::Test {
 protected:
  void SetUp() override {
    ASSERT_OK_AND_ASSIGN(
        league_,
        league::League::Open(league::testing::NewTestFolder("actor_test"),
                             league::OpenOptions()));
  }

  // Serves the league at `endpoint` (default: an ephemeral loopback port).
  void StartServer(const std::string& endpoint = "tcp://127.0.0.1:0") {
    league::ServerOptions options;
    options.endpoint = endpoint;
    server_ = std::make_unique<league::testing::ServerThread>();
    ASSERT_OK(server_->Start(league_.get(), options, context_));
  }

  // Serves on a loopback port with client_ connected to it.
  void ServeWithClient() {
    ASSERT_NO_FATAL_FAILURE(StartServer());
    client_ = NewClient(server_->endpoint());
    ASSERT_NE(client_, nullptr);
  }

  std::unique_ptr<league::LeagueClient> NewClient(const std::string& endpoint,
                                                  int timeout_ms = 10000) {
    league::ClientOptions options;
    options.endpoint = endpoint;
    options.timeout_ms = timeout_ms;
    absl::StatusOr<std::unique_ptr<league::LeagueClient>> client =
        league::LeagueClient::Connect(context_, options);
    EXPECT_OK(client.status());
    return client.ok() ? *std::move(client) : nullptr;
  }

  LeagueOpponentOptions Options(league::LeagueClient* client) {
    LeagueOpponentOptions options;
    options.client = client;
    options.mixture = "1:uniform";
    options.shape = TinyShape();
    options.report_batch = 3;
    options.report_every_seconds = 10;
    options.retry_after_seconds = 5;
    options.clock = [this] { return now_; };
    return options;
  }

  std::unique_ptr<LeagueOpponentSource> NewSource(
      const LeagueOpponentOptions& options) {
    absl::StatusOr<std::unique_ptr<LeagueOpponentSource>> source =
        LeagueOpponentSource::Create(options, &self_);
    EXPECT_OK(source.status());
    return source.ok() ? *std::move(source) : nullptr;
  }

  // Registers `net`'s weights through the server; its id.
  int64_t Register(league::LeagueClient& client, nn::PolicyNet net,
                   int64_t version) {
    absl::StatusOr<proto::EntryMsg> entry =
        client.Register(Info(version), nn::SerializeWeights(net));
    EXPECT_OK(entry.status());
    return entry.ok() ? entry->id() : -1;
  }

  // Declared first: destroyed after every socket that uses it.
  zmq::context_t context_;
  std::unique_ptr<league::League> league_;
  std::unique_ptr<league::testing::ServerThread> server_;
  std::unique_ptr<league::LeagueClient> client_;
  rollout::UniformPolicy self_;
  double now_ = 100;
};

TEST_F(LeagueOpponentsTest, BadOptionsAreInvalidArgument) {
  ASSERT_NO_FATAL_FAILURE(ServeWithClient());
  auto invalid = [&](const LeagueOpponentOptions& options,
                     rollout::Policy* self) {
    return LeagueOpponentSource::Create(options, self).status();
  };
  const auto kInvalid = absl::StatusCode::kInvalidArgument;
  EXPECT_OK(invalid(Options(client_.get()), &self_));
  EXPECT_THAT(invalid(Options(client_.get()), nullptr), StatusIs(kInvalid));
  EXPECT_THAT(invalid(Options(nullptr), &self_), StatusIs(kInvalid));
  LeagueOpponentOptions o = Options(client_.get());
  o.mixture = "1:no_such_mode";
  EXPECT_THAT(invalid(o, &self_), StatusIs(kInvalid, HasSubstr("mixture")));
  o = Options(client_.get());
  o.report_batch = 0;
  EXPECT_THAT(invalid(o, &self_), StatusIs(kInvalid));
  o = Options(client_.get());
  o.max_buffered = 2;  // below report_batch 3
  EXPECT_THAT(invalid(o, &self_), StatusIs(kInvalid));
  o = Options(client_.get());
  o.max_cached = 0;
  EXPECT_THAT(invalid(o, &self_), StatusIs(kInvalid));
  o = Options(client_.get());
  o.retry_after_seconds = -1;
  EXPECT_THAT(invalid(o, &self_), StatusIs(kInvalid));
}

TEST_F(LeagueOpponentsTest, NoSnapshotOrEmptyPoolPlaysSelf) {
  ASSERT_NO_FATAL_FAILURE(ServeWithClient());
  auto source = NewSource(Options(client_.get()));
  ASSERT_NE(source, nullptr);

  // No learner snapshot yet: nothing asked.
  EXPECT_THAT(source->Sample(), IsOkAndHolds(-1));
  EXPECT_THAT(source->PolicyOf(-1), IsOkAndHolds(&self_));
  EXPECT_EQ(source->last_error(), "");

  // A learner entry the (empty) league does not hold.
  source->set_learner_entry(0);
  EXPECT_THAT(source->Sample(), IsOkAndHolds(-1));
  EXPECT_THAT(source->last_error(), HasSubstr("nothing to sample"));
  EXPECT_EQ(source->counters().samples, 2);
  EXPECT_EQ(source->counters().self_fallbacks, 2);
  EXPECT_EQ(source->counters().transport_errors, 0);
  EXPECT_EQ(source->counters().fetches, 0);
  EXPECT_THAT(source->PolicyOf(-2), StatusIs(absl::StatusCode::kNotFound));
}

TEST_F(LeagueOpponentsTest, SampledCheckpointsActAsTheirNets) {
  ASSERT_NO_FATAL_FAILURE(ServeWithClient());
  std::map<int64_t, nn::PolicyNet> nets;
  for (int64_t v = 0; v < 2; ++v) {
    nn::PolicyNet net = NewNet(v + 1);
    nets.emplace(Register(*client_, net, v), net);
  }
  ASSERT_EQ(nets.size(), 2u);
  auto source = NewSource(Options(client_.get()));
  ASSERT_NE(source, nullptr);
  source->set_learner_entry(1);

  const rollout::PlayerBatch batch = RandomBatch(3);
  std::set<int64_t> seen;
  for (int k = 0; k < 30; ++k) {
    ASSERT_OK_AND_ASSIGN(int64_t id, source->Sample());
    ASSERT_EQ(nets.count(id), 1u) << id;
    seen.insert(id);
    ASSERT_OK_AND_ASSIGN(rollout::Policy * policy, source->PolicyOf(id));
    ASSERT_NE(policy, nullptr);
    EXPECT_EQ(policy->Name(), absl::StrCat("league:", id));
    rollout::NetPolicy reference(nets.at(id), /*sum_all_components=*/false);
    EXPECT_TRUE(torch::equal(policy->Value(batch), reference.Value(batch)));
    at::Generator generator = at::make_generator<at::CPUGeneratorImpl>(7);
    const rollout::PolicyStep step = policy->Act(batch, generator);
    EXPECT_EQ(step.log_prob.size(0), 3);
  }
  // Both drawn (uniform, the service's fixed seed), each fetched once.
  EXPECT_EQ(seen.size(), 2u);
  EXPECT_EQ(source->counters().fetches, 2);
  EXPECT_EQ(source->counters().self_fallbacks, 0);
  EXPECT_EQ(source->cached(), 2u);
  EXPECT_EQ(source->last_error(), "");
}

TEST_F(LeagueOpponentsTest, UnloadableCheckpointFallsBackToSelfOnce) {
  ASSERT_NO_FATAL_FAILURE(ServeWithClient());
  // Another shape than the source's: the only candidate.
  const int64_t id = Register(*client_, NewNet(1, TinyShape(6)), 0);
  auto source = NewSource(Options(client_.get()));
  ASSERT_NE(source, nullptr);
  source->set_learner_entry(id);

  EXPECT_THAT(source->Sample(), IsOkAndHolds(-1));
  EXPECT_EQ(source->counters().fetches, 1);
  EXPECT_EQ(source->counters().fetch_errors, 1);
  EXPECT_THAT(source->last_error(),
              HasSubstr(absl::StrCat("GetCheckpoint ", id)));
  // Not fetched again: ids are never reused.
  EXPECT_THAT(source->Sample(), IsOkAndHolds(-1));
  EXPECT_EQ(source->counters().fetches, 1);
  EXPECT_EQ(source->counters().self_fallbacks, 2);
  EXPECT_EQ(source->counters().transport_errors, 0);
  EXPECT_FALSE(source->PolicyOf(id).ok());
  EXPECT_EQ(source->cached(), 0u);
}

TEST_F(LeagueOpponentsTest, ReportsInBatchesAndSkipsGamesAgainstSelf) {
  ASSERT_NO_FATAL_FAILURE(ServeWithClient());
  const int64_t old_id = Register(*client_, NewNet(1), 0);
  const int64_t learner_id = Register(*client_, NewNet(2), 1);
  auto source = NewSource(Options(client_.get()));  // report_batch 3
  ASSERT_NE(source, nullptr);
  source->set_learner_entry(learner_id);

  ASSERT_OK(source->Report(
      {{old_id, GameOutcome::kWin}, {old_id, GameOutcome::kLoss}}));
  EXPECT_EQ(source->buffered(), 2u);
  EXPECT_EQ(GamesOf(*client_, old_id), 0);
  // Against the learner's own policy or its own entry: not rated.
  ASSERT_OK(source->Report(
      {{-1, GameOutcome::kWin}, {learner_id, GameOutcome::kDraw}}));
  EXPECT_EQ(source->counters().unrated, 2);
  EXPECT_EQ(source->buffered(), 2u);
  ASSERT_OK(source->Report({{old_id, GameOutcome::kDraw}}));
  EXPECT_EQ(source->buffered(), 0u);
  EXPECT_EQ(source->counters().reported, 3);
  EXPECT_EQ(GamesOf(*client_, old_id), 3);
  EXPECT_EQ(GamesOf(*client_, learner_id), 3);

  // By age: flushed once the oldest waited report_every_seconds.
  ASSERT_OK(source->Report({{old_id, GameOutcome::kWin}}));
  source->MaybeFlush();
  EXPECT_EQ(source->buffered(), 1u);
  now_ += 10;
  source->MaybeFlush();
  EXPECT_EQ(source->buffered(), 0u);
  EXPECT_EQ(GamesOf(*client_, old_id), 4);

  // A result the league refuses (no such entry) is counted, not an error.
  ASSERT_OK(source->Report({{99, GameOutcome::kWin}}));
  EXPECT_OK(source->Flush());
  EXPECT_EQ(source->counters().reported, 4);
  EXPECT_EQ(source->counters().rejected, 1);
  EXPECT_EQ(source->counters().transport_errors, 0);
  EXPECT_EQ(source->buffered(), 0u);
}

TEST_F(LeagueOpponentsTest, EvictsLeastRecentlyUsedNetsNotInUse) {
  ASSERT_NO_FATAL_FAILURE(ServeWithClient());
  const int64_t a = Register(*client_, NewNet(1), 0);
  const int64_t b = Register(*client_, NewNet(2), 1);
  LeagueOpponentOptions options = Options(client_.get());
  options.max_cached = 1;
  auto source = NewSource(options);
  ASSERT_NE(source, nullptr);

  ASSERT_OK_AND_ASSIGN(rollout::Policy * policy_a, source->PolicyOf(a));
  ASSERT_OK(source->PolicyOf(b).status());
  EXPECT_EQ(source->cached(), 2u);  // both handed out: both kept
  source->Retain({a});
  EXPECT_EQ(source->cached(), 1u);
  EXPECT_THAT(source->PolicyOf(a), IsOkAndHolds(policy_a));
  EXPECT_EQ(source->counters().fetches, 2);
  ASSERT_OK(source->PolicyOf(b).status());  // fetched again
  EXPECT_EQ(source->counters().fetches, 3);
  // Neither in use: a, used less recently, goes.
  source->Retain({});
  EXPECT_EQ(source->cached(), 1u);
  ASSERT_OK(source->PolicyOf(b).status());
  EXPECT_EQ(source->counters().fetches, 3);
}

TEST_F(LeagueOpponentsTest, LeagueAwayKeepsResultsUntilItIsBack) {
  // inproc: the client may connect before the server binds, and the name is
  // this process's own (no port to race for).
  const std::string endpoint =
      absl::StrCat("inproc://actor_test_away_", getpid());
  auto client = NewClient(endpoint, /*timeout_ms=*/200);
  ASSERT_NE(client, nullptr);
  LeagueOpponentOptions options = Options(client.get());
  options.report_batch = 2;
  options.max_buffered = 3;
  auto source = NewSource(options);
  ASSERT_NE(source, nullptr);
  // Entries the league will hold once it is back.
  nn::PolicyNet old_net = NewNet(1), learner_net = NewNet(2);
  ASSERT_OK_AND_ASSIGN(
      int64_t old_id,
      league_->Register(Info(0), nn::SerializeWeights(old_net)));
  ASSERT_OK_AND_ASSIGN(
      int64_t learner_id,
      league_->Register(Info(1), nn::SerializeWeights(learner_net)));
  source->set_learner_entry(learner_id);

  EXPECT_THAT(source->Sample(), IsOkAndHolds(-1));
  EXPECT_EQ(source->counters().transport_errors, 1);
  EXPECT_THAT(source->last_error(), HasSubstr("DEADLINE_EXCEEDED"));
  // Waiting out retry_after_seconds: self at once, no call.
  EXPECT_THAT(source->Sample(), IsOkAndHolds(-1));
  ASSERT_OK(source->Report(
      {{old_id, GameOutcome::kWin}, {old_id, GameOutcome::kLoss}}));
  EXPECT_EQ(source->counters().transport_errors, 1);
  EXPECT_EQ(source->buffered(), 2u);

  // An explicit flush calls, fails, and keeps the results.
  EXPECT_THAT(source->Flush(), StatusIs(absl::StatusCode::kDeadlineExceeded));
  EXPECT_EQ(source->counters().transport_errors, 2);
  EXPECT_EQ(source->buffered(), 2u);
  // The buffer is bounded: the oldest goes.
  ASSERT_OK(source->Report(
      {{old_id, GameOutcome::kDraw}, {old_id, GameOutcome::kDraw}}));
  EXPECT_EQ(source->buffered(), 3u);
  EXPECT_EQ(source->counters().dropped, 1);
  EXPECT_EQ(source->counters().self_fallbacks, 2);

  // The league comes back at the same endpoint.
  ASSERT_NO_FATAL_FAILURE(StartServer(endpoint));
  now_ += 5;
  EXPECT_OK(source->Flush());
  EXPECT_EQ(source->buffered(), 0u);
  EXPECT_EQ(source->counters().reported, 3);
  ASSERT_OK_AND_ASSIGN(int64_t id, source->Sample());
  EXPECT_TRUE(id == old_id || id == learner_id) << id;
  EXPECT_OK(source->PolicyOf(id).status());
  ASSERT_OK(server_->Stop());
  // At least once: ZeroMQ keeps inproc requests sent before the bind and
  // delivers them once the server binds, even from a socket the client has
  // since replaced, so the 2 results of the flush that timed out may count
  // twice (as when a slow league answers after the timeout).
  EXPECT_GE(league_->counters().games_reported, 3);
  EXPECT_LE(league_->counters().games_reported, 5);
}

// With nothing to report, MaybeFlush sends a heartbeat every
// heartbeat_seconds: the league knows the actor is there by name.
TEST_F(LeagueOpponentsTest, HeartbeatTellsTheLeagueTheActorIsThere) {
  ASSERT_NO_FATAL_FAILURE(ServeWithClient());
  league::ClientOptions named_options;
  named_options.endpoint = server_->endpoint();
  named_options.client_name = "actor-7";
  ASSERT_OK_AND_ASSIGN(auto named,
                       league::LeagueClient::Connect(context_, named_options));
  auto source = NewSource(Options(named.get()));  // heartbeat_seconds 10
  ASSERT_NE(source, nullptr);
  // Stats requests the league got (this one included) and its liveness
  // counters.
  std::map<std::string, int64_t> counters;
  const auto stats_requests = [&] {
    absl::StatusOr<proto::StatsReply> stats = client_->Stats();
    EXPECT_OK(stats.status());
    counters.clear();
    int64_t n = -1;
    for (const auto& c : stats->counters()) {
      counters[c.name()] = c.value();
      if (absl::EndsWith(c.name(), "requests.stats")) n = c.value();
    }
    return n;
  };
  const int64_t before = stats_requests();
  EXPECT_EQ(counters.count("league.seconds_since.actor-7"), 0u);
  source->MaybeFlush();  // never called the league: a heartbeat
  EXPECT_EQ(stats_requests(), before + 2);
  EXPECT_EQ(counters["league.seconds_since.actor-7"], 0);
  EXPECT_GE(counters["league.clients_live_60s"], 1);
  now_ += 5;
  source->MaybeFlush();  // too soon
  EXPECT_EQ(stats_requests(), before + 3);
  now_ += 5;
  source->MaybeFlush();
  EXPECT_EQ(stats_requests(), before + 5);
}

}  // namespace
}  // namespace luxrl::actor
