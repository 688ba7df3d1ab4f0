#include "league/server.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/types.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cstdint>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <sstream>
#include <string>
#include <string_view>
#include <thread>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/time/clock.h"
#include "absl/time/time.h"
#include "common/net/zmq_util.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "league/client.h"
#include "league/league.h"
#include "league/payoff.h"
#include "league/service.h"
#include "league/sha256.h"
#include "league/testing/league_test_util.h"
#include "league/trueskill.h"
#include "proto/league.pb.h"

namespace luxrl::league {
namespace {

namespace fs = std::filesystem;
using ::luxrl::league::testing::ServerThread;
using ::testing::HasSubstr;
using ::testing::IsEmpty;
using ::testing::SizeIs;
using ::testing::StartsWith;

// ---------------------------------------------------------------------------
// Helpers.
// ---------------------------------------------------------------------------

// A fresh, empty folder for this test (and `suffix`).
std::string NewFolder(const std::string& suffix = "") {
  return testing::NewTestFolder("league_server_test", suffix);
}

CheckpointInfo Info(int64_t version, std::string player = "main") {
  return CheckpointInfo{std::move(player), version, 1000 * version, "cfg-abc"};
}

std::string BlobFor(int64_t version, size_t size = 100) {
  std::string blob = absl::StrCat("weights of version ", version, ":");
  blob.resize(size, static_cast<char>('a' + version % 26));
  return blob;
}

int64_t Counter(const LeagueService& service, const std::string& name) {
  auto it = service.counters().find(name);
  return it == service.counters().end() ? 0 : it->second;
}

std::vector<std::string> Serialized(const std::vector<proto::EntryMsg>& msgs) {
  std::vector<std::string> out;
  for (const proto::EntryMsg& m : msgs) out.push_back(m.SerializeAsString());
  return out;
}

std::vector<std::string> Serialized(const League& league) {
  std::vector<std::string> out;
  for (const Entry& e : league.List()) {
    out.push_back(
        EntryToProto(e, league.config().trueskill).SerializeAsString());
  }
  return out;
}

ServerOptions LoopbackOptions() {
  ServerOptions options;
  options.endpoint = "tcp://127.0.0.1:0";
  return options;
}

// Fixture: a league in a temp folder served on an ephemeral loopback port.
class LeagueServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    folder_ = NewFolder();
    ASSERT_OK_AND_ASSIGN(league_, League::Open(folder_, OpenOptions()));
  }

  void StartServer(const ServerOptions& options = LoopbackOptions()) {
    server_ = std::make_unique<ServerThread>();
    ASSERT_OK(server_->Start(league_.get(), options, context_));
    EXPECT_THAT(server_->endpoint(), StartsWith("tcp://127.0.0.1:"));
    EXPECT_NE(server_->endpoint(), "tcp://127.0.0.1:0");
  }

  std::unique_ptr<LeagueClient> NewClient(int timeout_ms = 10000) {
    ClientOptions options;
    options.endpoint = server_->endpoint();
    options.timeout_ms = timeout_ms;
    absl::StatusOr<std::unique_ptr<LeagueClient>> client =
        LeagueClient::Connect(context_, options);
    EXPECT_OK(client.status());
    return client.ok() ? *std::move(client) : nullptr;
  }

  // Declared first: destroyed after every socket that uses it.
  zmq::context_t context_;
  std::string folder_;
  std::unique_ptr<League> league_;
  std::unique_ptr<ServerThread> server_;
};

// ---------------------------------------------------------------------------
// Creation.
// ---------------------------------------------------------------------------

TEST_F(LeagueServerTest, PublicBindNeedsTheFlagAndCurve) {
  const std::string keys_dir =
      absl::StrCat(::testing::TempDir(), "league_keys_", ::getpid());
  std::filesystem::remove_all(keys_dir);
  ASSERT_OK(net::WriteCurveKeys(keys_dir));
  ASSERT_OK_AND_ASSIGN(std::shared_ptr<const net::CurveKeys> keys,
                       net::LoadCurveKeys(keys_dir));
  ServerOptions options = LoopbackOptions();
  for (const char* endpoint : {"tcp://0.0.0.0:0", "tcp://*:0"}) {
    options.endpoint = endpoint;
    options.allow_public_bind = true;
    options.curve = nullptr;
    EXPECT_THAT(LeagueServer::Create(league_.get(), options, context_),
                StatusIs(absl::StatusCode::kInvalidArgument,
                         HasSubstr("CURVE")))
        << endpoint;
    options.allow_public_bind = false;
    options.curve = keys;
    EXPECT_THAT(LeagueServer::Create(league_.get(), options, context_),
                StatusIs(absl::StatusCode::kInvalidArgument,
                         HasSubstr("allow_public_bind")))
        << endpoint;
  }
  options.endpoint = "tcp://0.0.0.0:0";
  options.allow_public_bind = true;
  ASSERT_OK_AND_ASSIGN(auto server,
                       LeagueServer::Create(league_.get(), options, context_));
  EXPECT_THAT(server->endpoint(), StartsWith("tcp://0.0.0.0:"));
  EXPECT_NE(server->endpoint(), "tcp://0.0.0.0:0");
  const std::string port = server->endpoint().substr(strlen("tcp://0.0.0.0:"));
  std::thread serving([&] { (void)server->Serve(); });
  // A client of the run gets its answer; one without the keys gets nothing.
  ClientOptions client_options;
  client_options.endpoint = "tcp://127.0.0.1:" + port;
  client_options.timeout_ms = 300;
  ASSERT_OK_AND_ASSIGN(auto stranger,
                       LeagueClient::Connect(context_, client_options));
  EXPECT_THAT(stranger->Stats(), StatusIs(absl::StatusCode::kDeadlineExceeded));
  client_options.curve = keys;
  client_options.timeout_ms = 5000;
  ASSERT_OK_AND_ASSIGN(auto member,
                       LeagueClient::Connect(context_, client_options));
  EXPECT_OK(member->Stats());
  server->Stop();
  serving.join();
}

TEST_F(LeagueServerTest, BadOptionsAndAddressInUse) {
  const auto invalid = StatusIs(absl::StatusCode::kInvalidArgument);
  ServerOptions options = LoopbackOptions();
  options.max_batch = 0;
  EXPECT_THAT(LeagueServer::Create(league_.get(), options, context_), invalid);
  for (const auto& zero : std::vector<std::function<void(ServerOptions&)>>{
           [](ServerOptions& o) { o.receive_hwm = 0; },
           [](ServerOptions& o) { o.max_round_bytes = 0; },
           [](ServerOptions& o) { o.max_queued_reply_bytes_per_client = 0; },
           [](ServerOptions& o) { o.max_queued_reply_bytes = -1; }}) {
    options = LoopbackOptions();
    zero(options);
    EXPECT_THAT(LeagueServer::Create(league_.get(), options, context_),
                invalid);
  }
  options = LoopbackOptions();
  options.service.max_chunk_bytes = 0;
  EXPECT_THAT(LeagueServer::Create(league_.get(), options, context_), invalid);
  options = LoopbackOptions();
  options.service.default_sampler.mixture.clear();
  EXPECT_THAT(LeagueServer::Create(league_.get(), options, context_), invalid);
  for (const char* bad : {"udp://127.0.0.1:0", "127.0.0.1:0", "tcp://", ""}) {
    options = LoopbackOptions();
    options.endpoint = bad;
    EXPECT_THAT(LeagueServer::Create(league_.get(), options, context_), invalid)
        << bad;
  }
  ASSERT_OK_AND_ASSIGN(
      auto first,
      LeagueServer::Create(league_.get(), LoopbackOptions(), context_));
  options = LoopbackOptions();
  options.endpoint = first->endpoint();
  EXPECT_THAT(LeagueServer::Create(league_.get(), options, context_),
              StatusIs(absl::StatusCode::kUnavailable));
  // inproc is loopback.
  options.endpoint = absl::StrCat("inproc://league_server_test_", getpid());
  ASSERT_OK_AND_ASSIGN(auto inproc,
                       LeagueServer::Create(league_.get(), options, context_));
  EXPECT_EQ(inproc->endpoint(), options.endpoint);
}

// ---------------------------------------------------------------------------
// Serving.
// ---------------------------------------------------------------------------

TEST_F(LeagueServerTest, ClientRoundTripOfEveryCall) {
  ASSERT_NO_FATAL_FAILURE(StartServer());
  auto client = NewClient();
  ASSERT_NE(client, nullptr);
  const TrueSkillEnv env;

  ASSERT_OK_AND_ASSIGN(proto::EntryMsg e0,
                       client->Register(Info(0), BlobFor(0)));
  EXPECT_EQ(e0.id(), 0);
  EXPECT_EQ(e0.blob_sha256(), Sha256Hex(BlobFor(0)));
  EXPECT_EQ(e0.rating().mu(), env.mu);
  ASSERT_OK_AND_ASSIGN(proto::EntryMsg e1,
                       client->Register(Info(1), BlobFor(1), Rating{30, 3}));
  EXPECT_EQ(e1.id(), 1);
  EXPECT_EQ(e1.rating().mu(), 30);
  EXPECT_EQ(e1.rating().sigma(), 3);
  // Idempotent retry.
  EXPECT_THAT(client->Register(Info(1), BlobFor(1), Rating{30, 3}),
              IsOkAndHolds(::testing::Property(&proto::EntryMsg::id, 1)));
  ASSERT_OK_AND_ASSIGN(proto::EntryMsg bot,
                       client->AddAnchor(Info(0, "bot"), "", Rating{20, 1}));
  EXPECT_EQ(bot.id(), 2);
  EXPECT_TRUE(bot.anchor());
  EXPECT_EQ(bot.blob_size(), 0);

  proto::SampleOpponentRequest sample;
  sample.set_count(7);
  sample.set_mixture("1:uniform");
  sample.set_requester_id(0);
  sample.set_include_anchors(true);
  ASSERT_OK_AND_ASSIGN(std::vector<proto::SampledEntryMsg> opponents,
                       client->Sample(sample));
  ASSERT_THAT(opponents, SizeIs(7));
  for (const proto::SampledEntryMsg& s : opponents) {
    EXPECT_TRUE(s.entry().id() == 1 || s.entry().id() == 2) << s.entry().id();
  }

  ASSERT_OK_AND_ASSIGN(
      std::vector<absl::Status> statuses,
      client->Report({Report{0, 1, Outcome::kWin}, Report{2, 0, Outcome::kDraw},
                      Report{0, 9, Outcome::kLoss}}));
  ASSERT_THAT(statuses, SizeIs(3));
  EXPECT_OK(statuses[0]);
  EXPECT_OK(statuses[1]);
  EXPECT_THAT(statuses[2], StatusIs(absl::StatusCode::kNotFound));

  proto::EntryMsg fetched;
  EXPECT_THAT(client->GetCheckpoint(1, &fetched), IsOkAndHolds(BlobFor(1)));
  EXPECT_EQ(fetched.id(), 1);
  EXPECT_EQ(fetched.games(), 1);
  EXPECT_THAT(client->GetCheckpoint(2), IsOkAndHolds(""));
  EXPECT_THAT(client->GetCheckpoint(99), StatusIs(absl::StatusCode::kNotFound));

  ASSERT_OK_AND_ASSIGN(std::vector<proto::EntryMsg> pool, client->ListPool());
  EXPECT_THAT(pool, SizeIs(3));
  ASSERT_OK_AND_ASSIGN(std::vector<proto::LeaderboardRow> board,
                       client->Leaderboard());
  ASSERT_THAT(board, SizeIs(3));
  EXPECT_GE(board[0].entry().expose(), board[1].entry().expose());
  EXPECT_GE(board[1].entry().expose(), board[2].entry().expose());
  EXPECT_THAT(client->Leaderboard(1), IsOkAndHolds(SizeIs(1)));

  ASSERT_OK_AND_ASSIGN(proto::StatsReply stats, client->Stats());
  EXPECT_EQ(stats.pool_size(), 3);
  EXPECT_EQ(stats.anchors(), 1);
  EXPECT_EQ(stats.next_id(), 3);
  EXPECT_EQ(stats.league_folder(), folder_);

  // A raw call.
  proto::LeagueRequest raw;
  raw.mutable_list_pool();
  ASSERT_OK_AND_ASSIGN(proto::LeagueReply reply, client->Call(raw));
  EXPECT_EQ(reply.version(), kLeagueProtocolVersion);
  EXPECT_EQ(reply.list_pool().entries_size(), 3);
  // Errors come back as their status.
  EXPECT_THAT(client->Register(Info(5, ""), "x"),
              StatusIs(absl::StatusCode::kInvalidArgument));
  proto::SampleOpponentRequest bad_sample;
  bad_sample.set_count(0);
  EXPECT_THAT(client->Sample(bad_sample),
              StatusIs(absl::StatusCode::kInvalidArgument));

  ASSERT_OK(server_->Stop());
  EXPECT_EQ(Serialized(pool), Serialized(*league_));
  EXPECT_EQ(league_->size(), 3u);
  EXPECT_EQ(league_->counters().games_reported, 2);
  EXPECT_EQ(Counter(server_->service(), "reports.accepted"), 2);
}

TEST_F(LeagueServerTest, BigCheckpointInChunks) {
  ServerOptions options = LoopbackOptions();
  options.service.max_chunk_bytes = 2 << 20;
  ASSERT_NO_FATAL_FAILURE(StartServer(options));
  auto client = NewClient();
  ASSERT_NE(client, nullptr);
  std::string blob(5 << 20, '\0');
  std::mt19937_64 rng(5);
  for (char& c : blob) c = static_cast<char>(rng());
  ASSERT_OK_AND_ASSIGN(proto::EntryMsg entry, client->Register(Info(0), blob));
  EXPECT_EQ(entry.blob_size(), 5 << 20);
  proto::EntryMsg fetched;
  ASSERT_OK_AND_ASSIGN(std::string got,
                       client->GetCheckpoint(0, &fetched, 1 << 20));
  EXPECT_TRUE(got == blob) << "the fetched blob differs";
  EXPECT_EQ(fetched.blob_sha256(), Sha256Hex(blob));
  // In the server's chunks (2 MiB).
  ASSERT_OK_AND_ASSIGN(got, client->GetCheckpoint(0));
  EXPECT_TRUE(got == blob) << "the fetched blob differs";
  ASSERT_OK(server_->Stop());
  EXPECT_EQ(Counter(server_->service(), "requests.get_checkpoint"), 5 + 3);
}

// Sends `frames` from a raw DEALER and returns the reply's payload (the
// last frame) if one comes within 5 s.
absl::StatusOr<proto::LeagueReply> RawExchange(
    net::Socket& dealer, const std::vector<std::string_view>& frames) {
  if (absl::Status s = dealer.SendStrings(frames, 5000); !s.ok()) return s;
  absl::StatusOr<net::Frames> reply = dealer.Receive(5000);
  if (!reply.ok()) return reply.status();
  if (reply->empty()) return absl::InternalError("no frames");
  if (reply->size() == 2 && !reply->front().empty()) {
    return absl::InternalError("a two-frame reply without the delimiter");
  }
  proto::LeagueReply parsed;
  if (!parsed.ParseFromArray(reply->back().data(),
                             static_cast<int>(reply->back().size()))) {
    return absl::InternalError("the reply does not parse");
  }
  return parsed;
}

TEST_F(LeagueServerTest, BadFramingGetsAnErrorAndServingGoesOn) {
  ASSERT_NO_FATAL_FAILURE(StartServer());
  auto client = NewClient();
  ASSERT_NE(client, nullptr);
  ASSERT_OK(client->Register(Info(0), BlobFor(0)).status());
  ASSERT_OK_AND_ASSIGN(net::Socket dealer,
                       net::Socket::Create(context_, zmq::socket_type::dealer));
  ASSERT_OK(dealer.Connect(server_->endpoint()));
  proto::LeagueRequest list;
  list.set_version(kLeagueProtocolVersion);
  list.set_request_id(5);
  list.mutable_list_pool();
  const std::string request = list.SerializeAsString();

  const std::vector<std::vector<std::string_view>> bad = {
      {request},               // no empty delimiter
      {"", request, "extra"},  // three frames
      {"not empty", request},  // a delimiter that is not empty
      {""},                    // nothing after the delimiter
      {"", "", request, "x"},  // four frames
  };
  for (size_t i = 0; i < bad.size(); ++i) {
    SCOPED_TRACE(absl::StrCat("case ", i));
    absl::StatusOr<proto::LeagueReply> reply = RawExchange(dealer, bad[i]);
    ASSERT_OK(reply.status());
    EXPECT_TRUE(reply->has_error());
    EXPECT_EQ(reply->body_case(), proto::LeagueReply::BODY_NOT_SET);
    // And the server goes on.
    EXPECT_THAT(client->ListPool(), IsOkAndHolds(SizeIs(1)));
  }
  // Well framed, but not a protobuf: an ordinary rejection.
  ASSERT_OK_AND_ASSIGN(proto::LeagueReply junk,
                       RawExchange(dealer, {"", "\xff\xff\xff"}));
  EXPECT_EQ(junk.error().code(),
            static_cast<int>(absl::StatusCode::kInvalidArgument));
  // Well framed and valid from the same raw peer.
  ASSERT_OK_AND_ASSIGN(proto::LeagueReply good,
                       RawExchange(dealer, {"", request}));
  EXPECT_FALSE(good.has_error());
  EXPECT_EQ(good.request_id(), 5u);
  EXPECT_EQ(good.list_pool().entries_size(), 1);

  // A plain TCP peer that speaks no ZMTP at all.
  std::string_view address = server_->endpoint();
  address.remove_prefix(std::string_view("tcp://127.0.0.1:").size());
  int port = 0;
  ASSERT_TRUE(absl::SimpleAtoi(std::string(address), &port));
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  ASSERT_GE(fd, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_port = htons(static_cast<uint16_t>(port));
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(connect(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  const std::string garbage =
      "GET / HTTP/1.1\r\nHost: x\r\n\r\n\xff\xff\xff\xff";
  EXPECT_EQ(write(fd, garbage.data(), garbage.size()),
            static_cast<ssize_t>(garbage.size()));
  close(fd);
  EXPECT_THAT(client->ListPool(), IsOkAndHolds(SizeIs(1)));
  // Stats show the framing rejections.
  ASSERT_OK_AND_ASSIGN(proto::StatsReply stats, client->Stats());
  int64_t framing = -1;
  for (const proto::CounterMsg& c : stats.counters()) {
    if (c.name() == "rejected.framing") framing = c.value();
  }
  EXPECT_EQ(framing, static_cast<int64_t>(bad.size()));

  ASSERT_OK(server_->Stop());
  EXPECT_EQ(Counter(server_->service(), "rejected.framing"),
            static_cast<int64_t>(bad.size()));
  EXPECT_EQ(Counter(server_->service(), "rejected.malformed"), 1);
}

TEST_F(LeagueServerTest, OversizedRequests) {
  ServerOptions options = LoopbackOptions();
  options.service.max_request_bytes = 64 << 10;
  ASSERT_NO_FATAL_FAILURE(StartServer(options));
  auto client = NewClient(/*timeout_ms=*/300);
  ASSERT_NE(client, nullptr);
  ASSERT_OK(client->Register(Info(9), BlobFor(9)).status());
  // Between 1x and 2x the limit: an error reply.
  EXPECT_THAT(client->Register(Info(0), BlobFor(0, 100 << 10)),
              StatusIs(absl::StatusCode::kResourceExhausted));
  EXPECT_THAT(client->ListPool(), IsOkAndHolds(SizeIs(1)));
  // Over 2x: ZeroMQ drops the connection; no reply, and the client gets a
  // fresh connection for the next call.
  EXPECT_THAT(client->Register(Info(1), BlobFor(1, 200 << 10)),
              StatusIs(absl::StatusCode::kDeadlineExceeded));
  EXPECT_THAT(client->ListPool(), IsOkAndHolds(SizeIs(1)));
  ASSERT_OK(client->Register(Info(2), BlobFor(2, 10 << 10)).status());
  EXPECT_THAT(client->ListPool(), IsOkAndHolds(SizeIs(2)));
  ASSERT_OK(server_->Stop());
  EXPECT_EQ(Counter(server_->service(), "rejected.oversized"), 1);
  EXPECT_EQ(league_->size(), 2u);
}

// 8 client threads x 200 mixed operations against one server.
class LeagueServerLoadTest : public LeagueServerTest {
 protected:
  static constexpr int kEntries = 5;
  static constexpr int kThreads = 8;
  static constexpr int kOps = 200;

  // Runs the load, stops the server and checks the counts.
  void RunLoad(int max_batch);

  int64_t report_requests_ = 0;
};

void LeagueServerLoadTest::RunLoad(int max_batch) {
  ServerOptions server_options = LoopbackOptions();
  server_options.max_batch = max_batch;
  ASSERT_NO_FATAL_FAILURE(StartServer(server_options));
  {
    auto client = NewClient();
    ASSERT_NE(client, nullptr);
    for (int i = 0; i < kEntries; ++i) {
      ASSERT_OK(client->Register(Info(i), BlobFor(i)).status());
    }
  }
  struct Tally {
    int64_t ops_ok = 0;
    int64_t report_requests = 0;
    int64_t accepted = 0;
    int64_t rejected = 0;
    std::map<int64_t, int64_t> games;  // by id
    std::vector<std::string> failures;
  };
  std::vector<Tally> tallies(kThreads);
  std::vector<std::thread> threads;
  for (int t = 0; t < kThreads; ++t) {
    threads.emplace_back([this, t, &tallies] {
      Tally& tally = tallies[static_cast<size_t>(t)];
      const auto fail = [&](int op, const absl::Status& s) {
        tally.failures.push_back(absl::StrCat("op ", op, ": ", s.ToString()));
      };
      ClientOptions options;
      options.endpoint = server_->endpoint();
      options.timeout_ms = 20000;
      absl::StatusOr<std::unique_ptr<LeagueClient>> client =
          LeagueClient::Connect(context_, options);
      if (!client.ok()) {
        fail(-1, client.status());
        return;
      }
      std::mt19937_64 rng(1000 + static_cast<uint64_t>(t));
      for (int op = 0; op < kOps; ++op) {
        const uint64_t kind = rng() % 10;
        if (kind < 6) {
          std::vector<Report> reports(1 + rng() % 3);
          for (Report& r : reports) {
            r.a = static_cast<int64_t>(rng() % kEntries);
            r.b = static_cast<int64_t>((r.a + 1 + rng() % (kEntries - 1)) %
                                       kEntries);
            // Now and then an unknown id (a per-result NotFound).
            if (rng() % 10 == 0) r.b = 77;
            r.outcome = static_cast<Outcome>(rng() % 3);
          }
          absl::StatusOr<std::vector<absl::Status>> statuses =
              (*client)->Report(reports);
          ++tally.report_requests;
          if (!statuses.ok() || statuses->size() != reports.size()) {
            fail(op, statuses.status());
            continue;
          }
          for (size_t i = 0; i < reports.size(); ++i) {
            if ((*statuses)[i].ok()) {
              ++tally.accepted;
              ++tally.games[reports[i].a];
              ++tally.games[reports[i].b];
            } else {
              ++tally.rejected;
              if (reports[i].b != 77) fail(op, (*statuses)[i]);
            }
          }
        } else if (kind < 8) {
          proto::SampleOpponentRequest sample;
          sample.set_count(2);
          sample.set_requester_id(static_cast<int64_t>(rng() % kEntries));
          sample.set_mixture("0.5:pfsp_hard,0.5:paper");
          absl::StatusOr<std::vector<proto::SampledEntryMsg>> s =
              (*client)->Sample(sample);
          if (!s.ok() || s->size() != 2) {
            fail(op, s.status());
            continue;
          }
          for (const proto::SampledEntryMsg& o : *s) {
            if (o.entry().id() < 0 || o.entry().id() >= kEntries) {
              fail(op, absl::InternalError("sampled an unknown id"));
            }
          }
        } else if (kind < 9) {
          absl::StatusOr<std::vector<proto::EntryMsg>> pool =
              (*client)->ListPool();
          if (!pool.ok() || pool->size() != kEntries) {
            fail(op, pool.status());
            continue;
          }
        } else {
          absl::StatusOr<proto::StatsReply> stats = (*client)->Stats();
          if (!stats.ok() || stats->pool_size() != kEntries) {
            fail(op, stats.status());
            continue;
          }
        }
        ++tally.ops_ok;
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  ASSERT_OK(server_->Stop());

  int64_t accepted = 0;
  int64_t rejected = 0;
  int64_t report_requests = 0;
  std::map<int64_t, int64_t> games;
  for (const Tally& tally : tallies) {
    EXPECT_THAT(tally.failures, IsEmpty());
    EXPECT_EQ(tally.ops_ok, kOps);  // no lost replies
    accepted += tally.accepted;
    rejected += tally.rejected;
    report_requests += tally.report_requests;
    for (const auto& [id, n] : tally.games) games[id] += n;
  }
  EXPECT_GT(accepted, 0);
  EXPECT_EQ(league_->counters().games_reported, accepted);
  EXPECT_EQ(league_->counters().reports_rejected, rejected);
  EXPECT_EQ(league_->counters().requests_rejected, 0);
  int64_t total_games = 0;
  for (const Entry& e : league_->List()) {
    EXPECT_EQ(e.games, games[e.id]) << "entry " << e.id;
    total_games += e.games;
  }
  EXPECT_EQ(total_games, 2 * accepted);
  const LeagueService& service = server_->service();
  EXPECT_EQ(Counter(service, "reports.accepted"), accepted);
  EXPECT_EQ(Counter(service, "reports.rejected"), rejected);
  EXPECT_EQ(Counter(service, "requests.report_result"), report_requests);
  EXPECT_LE(Counter(service, "commits"), report_requests);
  RecordProperty("commits", static_cast<int>(Counter(service, "commits")));
  RecordProperty("report_requests", static_cast<int>(report_requests));
  RecordProperty("batches", static_cast<int>(Counter(service, "batches")));
  report_requests_ = report_requests;

  // The same after a restart.
  const std::string index = league_->SerializeIndex();
  league_.reset();
  OpenOptions reopen;
  reopen.create_if_missing = false;
  ASSERT_OK_AND_ASSIGN(league_, League::Open(folder_, reopen));
  EXPECT_EQ(league_->SerializeIndex(), index);
}

TEST_F(LeagueServerLoadTest, ConcurrentClientsLoseNothing) {
  ASSERT_NO_FATAL_FAILURE(RunLoad(/*max_batch=*/1024));
}

TEST_F(LeagueServerLoadTest, MaxBatchOneServesEveryMessageAlone) {
  ASSERT_NO_FATAL_FAILURE(RunLoad(/*max_batch=*/1));
  const LeagueService& service = server_->service();
  const int64_t messages = kEntries + kThreads * kOps;
  EXPECT_EQ(Counter(service, "batches"), messages);
  EXPECT_EQ(Counter(service, "batched_requests"), messages);
  EXPECT_EQ(Counter(service, "commits"), report_requests_);
}

TEST_F(LeagueServerTest, EmptyPool) {
  ASSERT_NO_FATAL_FAILURE(StartServer());
  auto client = NewClient();
  ASSERT_NE(client, nullptr);
  EXPECT_THAT(client->ListPool(), IsOkAndHolds(IsEmpty()));
  EXPECT_THAT(client->Leaderboard(), IsOkAndHolds(IsEmpty()));
  EXPECT_THAT(client->Stats(), IsOkAndHolds(::testing::Property(
                                   &proto::StatsReply::pool_size, 0)));
  proto::SampleOpponentRequest sample;
  sample.set_count(1);
  EXPECT_THAT(client->Sample(sample),
              StatusIs(absl::StatusCode::kFailedPrecondition));
  EXPECT_THAT(client->GetCheckpoint(0), StatusIs(absl::StatusCode::kNotFound));
}

TEST_F(LeagueServerTest, StopBeforeServeReturnsAtOnce) {
  ASSERT_OK_AND_ASSIGN(
      auto server,
      LeagueServer::Create(league_.get(), LoopbackOptions(), context_));
  server->Stop();
  server->Stop();  // twice is fine
  EXPECT_OK(server->Serve());
}

TEST_F(LeagueServerTest, StopFromAnotherThreadWhileIdle) {
  ASSERT_NO_FATAL_FAILURE(StartServer());
  auto client = NewClient();
  ASSERT_NE(client, nullptr);
  EXPECT_OK(client->Stats().status());
  EXPECT_OK(server_->Stop());
  // Stopped: no reply any more.
  auto late = NewClient(/*timeout_ms=*/100);
  ASSERT_NE(late, nullptr);
  EXPECT_THAT(late->Stats(), StatusIs(absl::StatusCode::kDeadlineExceeded));
}

// ---------------------------------------------------------------------------
// The client against a fake server.
// ---------------------------------------------------------------------------

// A ROUTER that answers each of `count` requests with the messages
// reply(request) (serialized payloads; usually one), on its own thread.
class FakeServer {
 public:
  using ReplyFn =
      std::function<std::vector<std::string>(const proto::LeagueRequest&)>;

  FakeServer(zmq::context_t& context, int count, ReplyFn reply) {
    absl::StatusOr<net::Socket> socket =
        net::Socket::Create(context, zmq::socket_type::router);
    EXPECT_OK(socket.status());
    if (!socket.ok()) return;
    absl::StatusOr<std::string> endpoint = socket->Bind("tcp://127.0.0.1:0");
    EXPECT_OK(endpoint.status());
    if (!endpoint.ok()) return;
    endpoint_ = *endpoint;
    socket_.emplace(*std::move(socket));
    thread_ = std::thread([this, count, reply = std::move(reply)] {
      for (int i = 0; i < count; ++i) {
        absl::StatusOr<net::Frames> frames = socket_->Receive(10000);
        if (!frames.ok() || frames->size() != 3) return;
        proto::LeagueRequest request;
        request.ParseFromArray((*frames)[2].data(),
                               static_cast<int>((*frames)[2].size()));
        const std::string identity(net::FrameView((*frames)[0]));
        for (const std::string& answer : reply(request)) {
          if (!socket_->SendStrings({identity, "", answer}, 10000).ok()) {
            return;
          }
        }
      }
    });
  }
  ~FakeServer() {
    if (thread_.joinable()) thread_.join();
  }
  const std::string& endpoint() const { return endpoint_; }

 private:
  std::optional<net::Socket> socket_;
  std::string endpoint_;
  std::thread thread_;
};

proto::LeagueReply ReplyTo(const proto::LeagueRequest& request) {
  proto::LeagueReply reply;
  reply.set_version(kLeagueProtocolVersion);
  reply.set_request_id(request.request_id());
  return reply;
}

TEST(LeagueServerClientTest, BadRepliesAreInternal) {
  zmq::context_t context;
  int call = 0;
  const std::string blob = "abc";
  FakeServer fake(context, 8, [&](const proto::LeagueRequest& request) {
    EXPECT_EQ(request.version(), kLeagueProtocolVersion);
    proto::LeagueReply reply = ReplyTo(request);
    switch (call++) {
      case 0:
        return std::vector<std::string>{
            std::string("\xff\xff\xff", 3)};  // not a protobuf
      case 1:
        reply.set_request_id(request.request_id() + 1);
        reply.mutable_list_pool();
        break;
      case 2:
        reply.set_version(2);
        reply.mutable_list_pool();
        break;
      case 3:
        break;  // no body
      case 4:
        reply.mutable_stats();  // the wrong body
        break;
      case 5:
        *reply.mutable_error() =
            StatusToProto(absl::NotFoundError("no such thing"));
        break;
      case 6: {  // a blob that does not match its hash
        proto::GetCheckpointReply* get = reply.mutable_get_checkpoint();
        get->mutable_entry()->set_id(0);
        get->mutable_entry()->set_blob_size(3);
        get->mutable_entry()->set_blob_sha256(Sha256Hex(blob));
        get->set_total_size(3);
        get->set_data("abd");
        break;
      }
      default:  // a good one at last
        reply.mutable_list_pool()->add_entries()->set_id(4);
        break;
    }
    return std::vector<std::string>{reply.SerializeAsString()};
  });
  ClientOptions options;
  options.endpoint = fake.endpoint();
  options.timeout_ms = 5000;
  ASSERT_OK_AND_ASSIGN(auto client, LeagueClient::Connect(context, options));
  const auto internal = StatusIs(absl::StatusCode::kInternal);
  EXPECT_THAT(client->ListPool(), internal);
  EXPECT_THAT(client->ListPool(), internal);
  EXPECT_THAT(client->ListPool(), internal);
  EXPECT_THAT(client->ListPool(), internal);
  EXPECT_THAT(client->ListPool(), internal);
  EXPECT_THAT(client->ListPool(),
              StatusIs(absl::StatusCode::kNotFound, "no such thing"));
  EXPECT_THAT(client->GetCheckpoint(0), StatusIs(absl::StatusCode::kDataLoss));
  ASSERT_OK_AND_ASSIGN(std::vector<proto::EntryMsg> pool, client->ListPool());
  ASSERT_THAT(pool, SizeIs(1));
  EXPECT_EQ(pool[0].id(), 4);
}

// client.h: a reply with another request_id is Internal "(the connection is
// then replaced ...)", so a late duplicate queued on the old connection must
// not be taken as the answer to the next call.
TEST(LeagueServerClientTest, AStaleReplyDoesNotAnswerTheNextCall) {
  zmq::context_t context;
  int call = 0;
  FakeServer fake(context, 2, [&](const proto::LeagueRequest& request) {
    proto::LeagueReply reply = ReplyTo(request);
    reply.mutable_list_pool()->add_entries()->set_id(call);
    if (call++ > 0) return std::vector<std::string>{reply.SerializeAsString()};
    proto::LeagueReply wrong = reply;
    wrong.set_request_id(request.request_id() + 100);
    // A reply for someone else, then the (now stale) real one.
    return std::vector<std::string>{wrong.SerializeAsString(),
                                    reply.SerializeAsString()};
  });
  ClientOptions options;
  options.endpoint = fake.endpoint();
  options.timeout_ms = 5000;
  ASSERT_OK_AND_ASSIGN(auto client, LeagueClient::Connect(context, options));
  EXPECT_THAT(client->ListPool(), StatusIs(absl::StatusCode::kInternal));
  absl::StatusOr<std::vector<proto::EntryMsg>> second = client->ListPool();
  ASSERT_OK(second.status());
  ASSERT_THAT(*second, SizeIs(1));
  EXPECT_EQ((*second)[0].id(), 1) << "got the stale reply to the first call";
}

// ---------------------------------------------------------------------------
// kill -9 of a server process under load.
// ---------------------------------------------------------------------------

constexpr int kKillEntries = 4;

// The i-th report of the kill test's load.
Report KillReport(int i) {
  const int64_t a = i % kKillEntries;
  const int64_t b =
      (a + 1 + (i / kKillEntries) % (kKillEntries - 1)) % kKillEntries;
  return Report{a, b, static_cast<Outcome>(i % 3)};
}

proto::LeagueRequest ReportRequestFor(int i) {
  proto::LeagueRequest request;
  request.set_version(kLeagueProtocolVersion);
  request.set_request_id(static_cast<uint64_t>(1000000 + i));
  const Report r = KillReport(i);
  proto::GameResultMsg* msg = request.mutable_report_result()->add_results();
  msg->set_a(r.a);
  msg->set_b(r.b);
  msg->set_outcome(OutcomeToProto(r.outcome));
  return request;
}

// In the forked child: serves the league in `folder` with `options` and
// writes the endpoint (u32 length, bytes) to `fd`. Never returns; runs no
// test code.
[[noreturn]] void RunServerChild(const std::string& folder,
                                 const ServerOptions& options, int fd) {
  absl::StatusOr<std::unique_ptr<League>> league =
      League::Open(folder, OpenOptions());
  if (!league.ok()) _exit(2);
  zmq::context_t context;
  absl::StatusOr<std::unique_ptr<LeagueServer>> server =
      LeagueServer::Create(league->get(), options, context);
  if (!server.ok()) _exit(3);
  const std::string& endpoint = (*server)->endpoint();
  const uint32_t size = static_cast<uint32_t>(endpoint.size());
  if (write(fd, &size, sizeof(size)) != sizeof(size)) _exit(4);
  if (write(fd, endpoint.data(), size) != static_cast<ssize_t>(size)) _exit(4);
  close(fd);
  (void)(*server)->Serve();
  _exit(5);
}

bool ReadFully(int fd, void* data, size_t size) {
  char* p = static_cast<char*>(data);
  while (size > 0) {
    const ssize_t n = read(fd, p, size);
    if (n <= 0) return false;
    p += n;
    size -= static_cast<size_t>(n);
  }
  return true;
}

// Kills and reaps the child when it goes out of scope.
struct ChildGuard {
  pid_t pid = -1;
  int wstatus = 0;
  void KillAndWait() {
    if (pid <= 0) return;
    kill(pid, SIGKILL);
    waitpid(pid, &wstatus, 0);
    pid = -1;
  }
  ~ChildGuard() { KillAndWait(); }
};

// Forks a child that serves the league in `folder` with `options` (see
// RunServerChild) and returns its endpoint, or "" if it did not start. Call
// it with no zmq context alive in this process.
std::string StartServerChild(const std::string& folder,
                             const ServerOptions& options, ChildGuard* child) {
  int fds[2];
  if (pipe(fds) != 0) return "";
  child->pid = fork();
  if (child->pid < 0) return "";
  if (child->pid == 0) {
    close(fds[0]);
    RunServerChild(folder, options, fds[1]);
  }
  close(fds[1]);
  uint32_t size = 0;
  std::string endpoint;
  const bool got_size = ReadFully(fds[0], &size, sizeof(size));
  if (got_size && size < 1000) {
    endpoint.resize(size);
    if (!ReadFully(fds[0], endpoint.data(), size)) endpoint.clear();
  }
  close(fds[0]);
  return endpoint;
}

// The league after each prefix of the load, replayed in-process:
// index(k) = SerializeIndex() after the registrations and reports 0..k-1.
class Replay {
 public:
  explicit Replay(const std::string& folder) {
    absl::StatusOr<std::unique_ptr<League>> league =
        League::Open(folder, OpenOptions());
    EXPECT_OK(league.status());
    if (!league.ok()) return;
    league_ = *std::move(league);
    for (int i = 0; i < kKillEntries; ++i) {
      EXPECT_OK(league_->Register(Info(i), BlobFor(i)).status());
    }
    indexes_.push_back(league_->SerializeIndex());
  }
  const std::string& index(int k) {
    while (league_ != nullptr && static_cast<int>(indexes_.size()) <= k) {
      EXPECT_OK(league_->ReportResult(
          KillReport(static_cast<int>(indexes_.size()) - 1)));
      indexes_.push_back(league_->SerializeIndex());
    }
    return indexes_.at(static_cast<size_t>(k));
  }

 private:
  std::unique_ptr<League> league_;
  std::vector<std::string> indexes_;
};

// One round: a child server on a fresh `folder`, `acks` acknowledged reports
// through a LeagueClient, then `in_flight` more sent at once on a raw DEALER;
// after the first `wait_replies` of those are acknowledged too, the child is
// killed while the rest are in flight. Sets `acked`. No zmq context outlives
// this function (the caller forks again).
void KillRound(const std::string& folder, int acks, int in_flight,
               int wait_replies, int* acked) {
  *acked = 0;
  ChildGuard child;
  const std::string endpoint =
      StartServerChild(folder, LoopbackOptions(), &child);
  ASSERT_FALSE(endpoint.empty()) << "the child did not start";

  // Created after the fork, gone before the next one.
  zmq::context_t context;
  ClientOptions options;
  options.endpoint = endpoint;
  options.timeout_ms = 10000;
  ASSERT_OK_AND_ASSIGN(auto client, LeagueClient::Connect(context, options));
  for (int i = 0; i < kKillEntries; ++i) {
    ASSERT_OK(client->Register(Info(i), BlobFor(i)).status());
  }
  for (int i = 0; i < acks; ++i) {
    ASSERT_OK_AND_ASSIGN(std::vector<absl::Status> statuses,
                         client->Report({KillReport(i)}));
    ASSERT_THAT(statuses, SizeIs(1));
    ASSERT_OK(statuses[0]);
    ++*acked;
  }
  ASSERT_OK_AND_ASSIGN(net::Socket dealer,
                       net::Socket::Create(context, zmq::socket_type::dealer));
  ASSERT_OK(dealer.Connect(endpoint));
  for (int i = acks; i < acks + in_flight; ++i) {
    ASSERT_OK(dealer.SendStrings({"", ReportRequestFor(i).SerializeAsString()},
                                 5000));
  }
  for (int i = acks; i < acks + wait_replies; ++i) {
    ASSERT_OK_AND_ASSIGN(net::Frames frames, dealer.Receive(10000));
    ASSERT_THAT(frames, SizeIs(2));
    proto::LeagueReply reply;
    ASSERT_TRUE(reply.ParseFromArray(frames[1].data(),
                                     static_cast<int>(frames[1].size())));
    EXPECT_EQ(reply.request_id(), ReportRequestFor(i).request_id());
    ASSERT_EQ(reply.report_result().accepted(), 1);
    ++*acked;
  }
  child.KillAndWait();
  EXPECT_TRUE(WIFSIGNALED(child.wstatus) && WTERMSIG(child.wstatus) == SIGKILL)
      << "child exit status " << child.wstatus;
}

TEST(LeagueServerKillTest, KillMidLoadLosesNoAcknowledgedReport) {
  Replay replay(NewFolder("_replay"));
  constexpr int kInFlight = 4;
  std::mt19937_64 rng(20240611);
  int in_flight_persisted = 0;
  std::string last_folder;
  for (int round = 0; round < 4; ++round) {
    const int acks = 5 + static_cast<int>(rng() % 40);
    const int wait_replies = static_cast<int>(rng() % kInFlight);
    SCOPED_TRACE(absl::StrCat("round ", round, ", kill after ", acks, " + ",
                              wait_replies, " acks"));
    const std::string folder = NewFolder(absl::StrCat("_", round));
    int acked = 0;
    KillRound(folder, acks, kInFlight, wait_replies, &acked);
    ASSERT_FALSE(HasFatalFailure());
    ASSERT_EQ(acked, acks + wait_replies);

    OpenOptions reopen;
    reopen.create_if_missing = false;
    ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, reopen));
    EXPECT_OK(league->VerifyBlobs());
    const int64_t games = league->counters().games_reported;
    EXPECT_GE(games, acked);
    EXPECT_LE(games, acks + kInFlight);
    // Exactly the first `games` reports, bit for bit.
    if (games >= acked && games <= acks + kInFlight) {
      EXPECT_EQ(league->SerializeIndex(),
                replay.index(static_cast<int>(games)));
    }
    // Unacknowledged reports that made it anyway (varies; recorded only).
    in_flight_persisted += static_cast<int>(games - acked);
    last_folder = folder;
  }
  RecordProperty("in_flight_persisted", in_flight_persisted);

  // A restarted server (in this process, no more forks) serves the same pool
  // and ratings.
  OpenOptions reopen;
  reopen.create_if_missing = false;
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(last_folder, reopen));
  const std::vector<std::string> want = Serialized(*league);
  const int64_t games = league->counters().games_reported;
  zmq::context_t context;
  ServerThread server;
  ASSERT_OK(server.Start(league.get(), LoopbackOptions(), context));
  ClientOptions options;
  options.endpoint = server.endpoint();
  ASSERT_OK_AND_ASSIGN(auto client, LeagueClient::Connect(context, options));
  ASSERT_OK_AND_ASSIGN(std::vector<proto::EntryMsg> pool, client->ListPool());
  EXPECT_EQ(Serialized(pool), want);
  ASSERT_OK_AND_ASSIGN(proto::StatsReply stats, client->Stats());
  EXPECT_EQ(stats.pool_size(), kKillEntries);
  ASSERT_OK_AND_ASSIGN(std::vector<absl::Status> statuses,
                       client->Report({KillReport(static_cast<int>(games))}));
  EXPECT_OK(statuses.at(0));
  ASSERT_OK(server.Stop());
  EXPECT_EQ(league->counters().games_reported, games + 1);
  EXPECT_EQ(league->SerializeIndex(),
            replay.index(static_cast<int>(games) + 1));
}

// ---------------------------------------------------------------------------
// Memory bounds (hardening item 2).
// ---------------------------------------------------------------------------

// A field of /proc/<pid>/status in kB ("VmRSS", "VmHWM"); -1 if unreadable.
int64_t ProcStatusKb(pid_t pid, const std::string& field) {
  std::ifstream in(absl::StrCat("/proc/", pid, "/status"));
  std::string line;
  while (std::getline(in, line)) {
    if (line.rfind(field + ":", 0) == 0) {
      int64_t kb = -1;
      std::istringstream(line.substr(field.size() + 1)) >> kb;
      return kb;
    }
  }
  return -1;
}

// A frame of the first `size` bytes of `buffer`, without a copy (so that
// the hostile client stays small; `buffer` must outlive the socket).
zmq::message_t SharedFrame(const std::string& buffer, size_t size) {
  return zmq::message_t(
      const_cast<char*>(buffer.data()), size, [](void*, void*) {}, nullptr);
}

// Receives `count` replies on `dealer` and expects each to be an error with
// `code`.
void ExpectErrorReplies(net::Socket& dealer, int count, absl::StatusCode code) {
  for (int i = 0; i < count; ++i) {
    SCOPED_TRACE(absl::StrCat("reply ", i));
    ASSERT_OK_AND_ASSIGN(net::Frames frames, dealer.Receive(60000));
    ASSERT_THAT(frames, SizeIs(2));
    proto::LeagueReply reply;
    ASSERT_TRUE(reply.ParseFromArray(frames[1].data(),
                                     static_cast<int>(frames[1].size())));
    EXPECT_EQ(reply.error().code(), static_cast<int>(code));
  }
}

int64_t StatsCounter(const proto::StatsReply& stats, const std::string& name) {
  for (const proto::CounterMsg& c : stats.counters()) {
    if (c.name() == name) return c.value();
  }
  return 0;
}

// A server process (forked, so its memory is its own) with the default
// memory bounds, against three hostile clients that send or ask for more
// than 1 GiB in all: messages of many frames, many requests of the largest
// frame ZeroMQ lets through, and requests for 4 MiB chunks of a blob whose
// replies are never read. The server's peak RSS stays within 200 MiB of
// what it used before, and it still serves.
TEST(LeagueServerMemoryTest, HostileClientsDoNotGrowTheServer) {
  const std::string folder = NewFolder();
  {
    ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, OpenOptions()));
    ASSERT_OK(league->Register(Info(0), BlobFor(0, 8 << 20)).status());
  }
  ServerOptions options = LoopbackOptions();
  options.service.max_request_bytes = 1 << 20;  // frames up to 2 MiB + 4 KiB
  options.service.max_chunk_bytes = 4 << 20;    // replies of 4 MiB
  ChildGuard child;
  const std::string endpoint = StartServerChild(folder, options, &child);
  ASSERT_FALSE(endpoint.empty()) << "the child did not start";

  zmq::context_t context;
  ClientOptions client_options;
  client_options.endpoint = endpoint;
  client_options.timeout_ms = 60000;
  ASSERT_OK_AND_ASSIGN(auto client,
                       LeagueClient::Connect(context, client_options));
  // Warm up (the server's blob cache, its allocator) before the baseline.
  ASSERT_OK(client->GetCheckpoint(0).status());
  ASSERT_OK(client->Stats().status());
  const int64_t baseline_kb = ProcStatusKb(child.pid, "VmRSS");
  ASSERT_GT(baseline_kb, 0);
  const std::string buffer(2 << 20, 'x');
  int64_t hostile_bytes = 0;  // sent, or asked for

  // 1. Messages of many frames: 32 of 8 x 1 MiB, 32 of 20,000 x 16 bytes.
  {
    ASSERT_OK_AND_ASSIGN(
        net::Socket dealer,
        net::Socket::Create(context, zmq::socket_type::dealer));
    ASSERT_OK(dealer.Connect(endpoint));
    for (int i = 0; i < 64; ++i) {
      const bool big = i % 2 == 0;
      net::Frames frames;
      frames.emplace_back();  // the delimiter
      for (int k = 0; k < (big ? 8 : 20000); ++k) {
        frames.push_back(SharedFrame(buffer, big ? 1 << 20 : 16));
        hostile_bytes += static_cast<int64_t>(frames.back().size());
      }
      ASSERT_OK(dealer.Send(frames, 60000));
    }
    ASSERT_NO_FATAL_FAILURE(
        ExpectErrorReplies(dealer, 64, absl::StatusCode::kInvalidArgument));
  }
  // 2. 256 requests of 2 MiB: over the service's limit, under ZeroMQ's.
  {
    ASSERT_OK_AND_ASSIGN(
        net::Socket dealer,
        net::Socket::Create(context, zmq::socket_type::dealer));
    ASSERT_OK(dealer.Connect(endpoint));
    for (int i = 0; i < 256; ++i) {
      net::Frames frames;
      frames.emplace_back();
      frames.push_back(SharedFrame(buffer, 2 << 20));
      hostile_bytes += 2 << 20;
      ASSERT_OK(dealer.Send(frames, 60000));
    }
    ASSERT_NO_FATAL_FAILURE(
        ExpectErrorReplies(dealer, 256, absl::StatusCode::kResourceExhausted));
  }
  // 3. 128 requests for 4 MiB of the blob; the replies are never read.
  net::SocketOptions unread;
  unread.receive_high_water_mark = 1;
  ASSERT_OK_AND_ASSIGN(
      net::Socket hoarder,
      net::Socket::Create(context, zmq::socket_type::dealer, unread));
  ASSERT_OK(hoarder.Connect(endpoint));
  for (int i = 0; i < 128; ++i) {
    proto::LeagueRequest request;
    request.set_version(kLeagueProtocolVersion);
    request.set_request_id(static_cast<uint64_t>(i));
    request.mutable_get_checkpoint()->set_id(0);
    request.mutable_get_checkpoint()->set_offset((i % 2) << 22);
    ASSERT_OK(hoarder.SendStrings({"", request.SerializeAsString()}, 60000));
    hostile_bytes += 4 << 20;
  }
  // Until the server has handled them all (asked on another connection).
  proto::StatsReply stats;
  const absl::Time deadline = absl::Now() + absl::Seconds(120);
  do {
    ASSERT_OK_AND_ASSIGN(stats, client->Stats());
  } while (StatsCounter(stats, "requests.get_checkpoint") < 2 + 128 &&
           absl::Now() < deadline);
  ASSERT_EQ(StatsCounter(stats, "requests.get_checkpoint"), 2 + 128);

  const int64_t peak_kb = ProcStatusKb(child.pid, "VmHWM");
  RecordProperty("baseline_kb", static_cast<int>(baseline_kb));
  RecordProperty("peak_kb", static_cast<int>(peak_kb));
  EXPECT_GT(hostile_bytes, int64_t{1} << 30);
  // AddressSanitizer keeps freed memory in quarantine (256 MB by default),
  // so under it the peak says nothing about what the server holds.
#if defined(__SANITIZE_ADDRESS__)
  constexpr int64_t kBoundKb = int64_t{1} << 20;
#else
  constexpr int64_t kBoundKb = 200 << 10;
#endif
  EXPECT_LT(peak_kb - baseline_kb, kBoundKb)
      << "baseline " << baseline_kb << " kB, peak " << peak_kb << " kB";
  EXPECT_EQ(StatsCounter(stats, "rejected.framing"), 64);
  EXPECT_EQ(StatsCounter(stats, "rejected.oversized"), 256);
  // Most of the unread replies were dropped, not queued.
  EXPECT_GE(StatsCounter(stats, "dropped.reply_queue_full"), 64);
  // And the server still serves, also the hoarder once it reads.
  ASSERT_OK_AND_ASSIGN(std::string blob, client->GetCheckpoint(0));
  EXPECT_EQ(blob.size(), size_t{8} << 20);
  ASSERT_OK_AND_ASSIGN(net::Frames first, hoarder.Receive(60000));
  EXPECT_THAT(first, SizeIs(2));
}

}  // namespace
}  // namespace luxrl::league
