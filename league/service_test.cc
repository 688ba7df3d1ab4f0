#include "league/service.h"

#include <unistd.h>

#include <cstdint>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <random>
#include <set>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "league/league.h"
#include "league/payoff.h"
#include "league/sampling.h"
#include "league/sha256.h"
#include "league/testing/league_test_util.h"
#include "league/trueskill.h"
#include "proto/league.pb.h"

namespace luxrl::league {
namespace {

namespace fs = std::filesystem;
using ::testing::ElementsAre;
using ::testing::HasSubstr;

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// ---------------------------------------------------------------------------
// Helpers.
// ---------------------------------------------------------------------------

// A fresh, empty folder for this test (and `suffix`).
std::string NewFolder(const std::string& suffix = "") {
  return testing::NewTestFolder("league_service_test", suffix);
}

// The real file system, except that every write fails while `fail` is set.
class FlakyFs : public testing::ForwardingFs {
 public:
  bool fail = false;

  absl::Status WriteFileAtomic(const std::string& path,
                               std::string_view data) override {
    if (fail) return Injected(path);
    return real_->WriteFileAtomic(path, data);
  }
  absl::StatusOr<std::unique_ptr<util::AppendFile>> NewAppendFile(
      const std::string& path) override {
    if (fail) return Injected(path);
    return Wrap(real_->NewAppendFile(path), path);
  }
  absl::StatusOr<std::unique_ptr<util::AppendFile>> OpenAppendFile(
      const std::string& path) override {
    if (fail) return Injected(path);
    return Wrap(real_->OpenAppendFile(path), path);
  }
  absl::Status Truncate(const std::string& path, int64_t size) override {
    if (fail) return Injected(path);
    return real_->Truncate(path, size);
  }

 private:
  class File : public util::AppendFile {
   public:
    File(std::unique_ptr<util::AppendFile> real, const bool* fail,
         std::string path)
        : real_(std::move(real)), fail_(fail), path_(std::move(path)) {}
    absl::Status Append(std::string_view data) override {
      if (*fail_) return Injected(path_);
      return real_->Append(data);
    }
    absl::Status Sync() override {
      if (*fail_) return Injected(path_);
      return real_->Sync();
    }

   private:
    std::unique_ptr<util::AppendFile> real_;
    const bool* fail_;
    std::string path_;
  };

  static absl::Status Injected(const std::string& path) {
    return absl::UnavailableError(absl::StrCat("injected failure on ", path));
  }
  absl::StatusOr<std::unique_ptr<util::AppendFile>> Wrap(
      absl::StatusOr<std::unique_ptr<util::AppendFile>> file,
      const std::string& path) {
    if (!file.ok()) return file.status();
    return std::unique_ptr<util::AppendFile>(
        new File(*std::move(file), &fail, path));
  }
};

OpenOptions LeagueOptions() {
  OpenOptions options;
  return options;
}

std::string BlobFor(int64_t version, size_t size = 100) {
  std::string blob = absl::StrCat("weights of version ", version, ":");
  blob.resize(size, static_cast<char>('a' + version % 26));
  return blob;
}

proto::LeagueRequest NewRequest(uint64_t request_id = 7) {
  proto::LeagueRequest request;
  request.set_version(kLeagueProtocolVersion);
  request.set_request_id(request_id);
  return request;
}

proto::LeagueRequest RegisterRequest(int64_t version,
                                     const std::string& player = "main",
                                     size_t blob_size = 100) {
  proto::LeagueRequest request = NewRequest(100 + version);
  proto::RegisterCheckpointRequest* body =
      request.mutable_register_checkpoint();
  body->set_player_id(player);
  body->set_policy_version(version);
  body->set_env_steps(1000 * version);
  body->set_config_hash("cfg-abc");
  body->set_blob(BlobFor(version, blob_size));
  return request;
}

proto::LeagueRequest AnchorRequest(int64_t version, double mu, double sigma) {
  proto::LeagueRequest request = RegisterRequest(version, "bot");
  proto::RegisterCheckpointRequest* body =
      request.mutable_register_checkpoint();
  body->set_anchor(true);
  body->mutable_anchor_rating()->set_mu(mu);
  body->mutable_anchor_rating()->set_sigma(sigma);
  return request;
}

struct RawResult {
  int64_t a;
  int64_t b;
  int outcome;  // a proto::GameOutcome number (may be out of range)
};

proto::LeagueRequest ReportRequest(const std::vector<RawResult>& results,
                                   uint64_t request_id = 9) {
  proto::LeagueRequest request = NewRequest(request_id);
  proto::ReportResultRequest* body = request.mutable_report_result();
  for (const RawResult& r : results) {
    proto::GameResultMsg* msg = body->add_results();
    msg->set_a(r.a);
    msg->set_b(r.b);
    msg->set_outcome(static_cast<proto::GameOutcome>(r.outcome));
  }
  return request;
}

constexpr int kWin = proto::GAME_OUTCOME_WIN;
constexpr int kDraw = proto::GAME_OUTCOME_DRAW;
constexpr int kLoss = proto::GAME_OUTCOME_LOSS;

proto::LeagueRequest SampleRequest(int32_t count,
                                   const std::string& mixture = "") {
  proto::LeagueRequest request = NewRequest(11);
  request.mutable_sample_opponent()->set_count(count);
  request.mutable_sample_opponent()->set_mixture(mixture);
  return request;
}

proto::LeagueRequest GetRequest(int64_t id, int64_t offset = 0,
                                int64_t max_bytes = 0) {
  proto::LeagueRequest request = NewRequest(12);
  request.mutable_get_checkpoint()->set_id(id);
  request.mutable_get_checkpoint()->set_offset(offset);
  request.mutable_get_checkpoint()->set_max_bytes(max_bytes);
  return request;
}

proto::LeagueRequest ListRequest() {
  proto::LeagueRequest request = NewRequest(13);
  request.mutable_list_pool();
  return request;
}

proto::LeagueRequest LeaderboardRequest(int32_t limit = 0) {
  proto::LeagueRequest request = NewRequest(14);
  request.mutable_leaderboard()->set_limit(limit);
  return request;
}

proto::LeagueRequest StatsRequest() {
  proto::LeagueRequest request = NewRequest(15);
  request.mutable_stats();
  return request;
}

proto::LeagueReply ParseReply(const std::string& bytes) {
  proto::LeagueReply reply;
  EXPECT_TRUE(reply.ParseFromString(bytes)) << "reply does not parse";
  return reply;
}

absl::Status ReplyStatus(const proto::LeagueReply& reply) {
  if (!reply.has_error()) return absl::OkStatus();
  return absl::Status(static_cast<absl::StatusCode>(reply.error().code()),
                      reply.error().message());
}

int64_t Counter(const LeagueService& service, const std::string& name) {
  auto it = service.counters().find(name);
  return it == service.counters().end() ? 0 : it->second;
}

std::string ReasonOf(absl::StatusCode code) {
  return absl::AsciiStrToLower(absl::StatusCodeToString(code));
}

// Everything a request could change in a league, except the rejection
// counters (which a rejection is meant to move).
std::string Fingerprint(const League& league) {
  std::string out = absl::StrCat("next_id=", league.next_id(), ";");
  for (const Entry& e : league.List()) {
    absl::StrAppend(&out, e.id, ",", e.player_id, ",", e.policy_version, ",",
                    e.env_steps, ",", e.config_hash, ",", e.blob_sha256, ",",
                    e.blob_size, ",", e.created_order, ",", e.rating.mu, ",",
                    e.rating.sigma, ",", e.games, ",", e.anchor, ";");
  }
  for (const PayoffRow& row : league.payoff().Snapshot().rows) {
    absl::StrAppend(&out, row.a, "/", row.b, "/", row.wins, "/", row.draws, "/",
                    row.losses, ";");
  }
  const LeagueCounters& c = league.counters();
  absl::StrAppend(&out, c.registered, ",", c.anchors_added, ",", c.removed, ",",
                  c.evicted, ",", c.games_reported);
  return out;
}

std::vector<int64_t> SampledIds(const proto::LeagueReply& reply) {
  std::vector<int64_t> ids;
  for (const proto::SampledEntryMsg& s : reply.sample_opponent().opponents()) {
    ids.push_back(s.entry().id());
  }
  return ids;
}

// ---------------------------------------------------------------------------
// Fixture: one league in a temp folder and a service over it.
// ---------------------------------------------------------------------------

class LeagueServiceTest : public ::testing::Test {
 protected:
  void SetUp() override {
    folder_ = NewFolder();
    ASSERT_OK_AND_ASSIGN(league_, League::Open(folder_, LeagueOptions()));
    ResetService(ServiceOptions());
  }

  void ResetService(const ServiceOptions& options) {
    service_ = std::make_unique<LeagueService>(league_.get(), options);
  }

  proto::LeagueReply Call(const proto::LeagueRequest& request) {
    return ParseReply(service_->Handle(request.SerializeAsString()));
  }

  // Handles `request` and expects an OK reply with the request's id.
  proto::LeagueReply CallOk(const proto::LeagueRequest& request) {
    proto::LeagueReply reply = Call(request);
    EXPECT_OK(ReplyStatus(reply)) << request.ShortDebugString();
    EXPECT_EQ(reply.version(), kLeagueProtocolVersion);
    EXPECT_EQ(reply.request_id(), request.request_id());
    // The reply's body is the request's kind (the same field numbers).
    EXPECT_EQ(static_cast<int>(reply.body_case()),
              static_cast<int>(request.body_case()))
        << request.ShortDebugString();
    return reply;
  }

  // Registers `n` checkpoints 0..n-1 (ids 0..n-1).
  void RegisterN(int n) {
    for (int i = 0; i < n; ++i) {
      proto::LeagueReply reply = CallOk(RegisterRequest(i));
      ASSERT_EQ(reply.register_checkpoint().id(), i);
    }
  }

  // Handles the serialized `bytes` and expects a rejection with `code`, the
  // message containing `message_part`, counted as "rejected.<reason>" and in
  // the league's requests_rejected, and the league otherwise unchanged.
  // Returns the reply.
  proto::LeagueReply ExpectRejected(const std::string& bytes,
                                    absl::StatusCode code,
                                    const std::string& reason,
                                    const std::string& message_part = "") {
    const std::string before = Fingerprint(*league_);
    const int64_t league_rejected = league_->counters().requests_rejected;
    const int64_t reason_count = Counter(*service_, "rejected." + reason);
    const int64_t reports_accepted = Counter(*service_, "reports.accepted");
    const proto::LeagueReply reply = ParseReply(service_->Handle(bytes));
    EXPECT_TRUE(reply.has_error());
    EXPECT_EQ(reply.body_case(), proto::LeagueReply::BODY_NOT_SET);
    EXPECT_EQ(reply.version(), kLeagueProtocolVersion);
    EXPECT_THAT(ReplyStatus(reply), StatusIs(code, HasSubstr(message_part)));
    EXPECT_FALSE(reply.error().message().empty());
    EXPECT_EQ(Counter(*service_, "rejected." + reason), reason_count + 1)
        << "reason " << reason;
    EXPECT_EQ(league_->counters().requests_rejected, league_rejected + 1);
    EXPECT_EQ(Counter(*service_, "reports.accepted"), reports_accepted);
    EXPECT_EQ(Fingerprint(*league_), before);
    return reply;
  }
  proto::LeagueReply ExpectRejected(const proto::LeagueRequest& request,
                                    absl::StatusCode code,
                                    const std::string& message_part = "") {
    proto::LeagueReply reply = ExpectRejected(request.SerializeAsString(), code,
                                              ReasonOf(code), message_part);
    // The request parsed, so its id is echoed.
    EXPECT_EQ(reply.request_id(), request.request_id());
    return reply;
  }

  std::string folder_;
  std::unique_ptr<League> league_;
  std::unique_ptr<LeagueService> service_;
};

// ---------------------------------------------------------------------------
// Options and conversions.
// ---------------------------------------------------------------------------

TEST(LeagueServiceOptionsTest, Validate) {
  EXPECT_OK(ServiceOptions().Validate());
  const auto bad = [](auto edit) {
    ServiceOptions options;
    edit(options);
    return options.Validate();
  };
  const auto invalid = StatusIs(absl::StatusCode::kInvalidArgument);
  EXPECT_THAT(bad([](ServiceOptions& o) { o.max_request_bytes = 0; }), invalid);
  EXPECT_THAT(bad([](ServiceOptions& o) { o.max_chunk_bytes = -1; }), invalid);
  EXPECT_THAT(bad([](ServiceOptions& o) { o.max_sample_count = 0; }), invalid);
  EXPECT_THAT(bad([](ServiceOptions& o) { o.max_reports_per_request = 0; }),
              invalid);
  EXPECT_THAT(bad([](ServiceOptions& o) { o.default_sampler.mixture.clear(); }),
              invalid);
  EXPECT_THAT(
      bad([](ServiceOptions& o) { o.default_sampler.mixture[0].weight = -1; }),
      invalid);
}

TEST(LeagueServiceConversionTest, StatusRoundTrip) {
  const absl::Status status = absl::NotFoundError("no entry 5");
  const proto::ErrorMsg msg = StatusToProto(status);
  EXPECT_EQ(msg.code(), static_cast<int>(absl::StatusCode::kNotFound));
  EXPECT_EQ(msg.message(), "no entry 5");
  EXPECT_EQ(StatusFromProto(msg), status);
  EXPECT_EQ(StatusToProto(absl::OkStatus()).code(), 0);
}

TEST(LeagueServiceConversionTest, Outcomes) {
  EXPECT_THAT(OutcomeFromProto(proto::GAME_OUTCOME_WIN),
              IsOkAndHolds(Outcome::kWin));
  EXPECT_THAT(OutcomeFromProto(proto::GAME_OUTCOME_DRAW),
              IsOkAndHolds(Outcome::kDraw));
  EXPECT_THAT(OutcomeFromProto(proto::GAME_OUTCOME_LOSS),
              IsOkAndHolds(Outcome::kLoss));
  for (int bad : {0, 4, -1, 1000}) {
    EXPECT_THAT(OutcomeFromProto(bad),
                StatusIs(absl::StatusCode::kInvalidArgument))
        << bad;
  }
  for (Outcome o : {Outcome::kWin, Outcome::kDraw, Outcome::kLoss}) {
    EXPECT_THAT(OutcomeFromProto(OutcomeToProto(o)), IsOkAndHolds(o));
  }
}

TEST(LeagueServiceConversionTest, EntryToProto) {
  const TrueSkillEnv env;
  Entry entry;
  entry.id = 3;
  entry.player_id = "main";
  entry.policy_version = 4;
  entry.env_steps = 5000;
  entry.config_hash = "cfg";
  entry.blob_sha256 = Sha256Hex("x");
  entry.blob_size = 1;
  entry.created_order = 3;
  entry.rating = Rating{30, 2};
  entry.games = 17;
  entry.anchor = true;
  const proto::EntryMsg msg = EntryToProto(entry, env);
  EXPECT_EQ(msg.id(), 3);
  EXPECT_EQ(msg.player_id(), "main");
  EXPECT_EQ(msg.policy_version(), 4);
  EXPECT_EQ(msg.env_steps(), 5000);
  EXPECT_EQ(msg.config_hash(), "cfg");
  EXPECT_EQ(msg.blob_sha256(), entry.blob_sha256);
  EXPECT_EQ(msg.blob_size(), 1);
  EXPECT_EQ(msg.created_order(), 3);
  EXPECT_EQ(msg.rating().mu(), 30);
  EXPECT_EQ(msg.rating().sigma(), 2);
  EXPECT_EQ(msg.games(), 17);
  EXPECT_TRUE(msg.anchor());
  EXPECT_EQ(msg.expose(), Expose(env, entry.rating));
}

// ---------------------------------------------------------------------------
// Happy paths of every request kind.
// ---------------------------------------------------------------------------

TEST_F(LeagueServiceTest, RegisterReturnsTheNewEntry) {
  const proto::LeagueRequest request = RegisterRequest(4);
  const proto::LeagueReply reply = CallOk(request);
  ASSERT_TRUE(reply.has_register_checkpoint());
  const proto::RegisterCheckpointReply& r = reply.register_checkpoint();
  EXPECT_EQ(r.id(), 0);
  const proto::EntryMsg& e = r.entry();
  EXPECT_EQ(e.id(), 0);
  EXPECT_EQ(e.player_id(), "main");
  EXPECT_EQ(e.policy_version(), 4);
  EXPECT_EQ(e.env_steps(), 4000);
  EXPECT_EQ(e.config_hash(), "cfg-abc");
  EXPECT_EQ(e.blob_sha256(), Sha256Hex(BlobFor(4)));
  EXPECT_EQ(e.blob_size(), 100);
  EXPECT_FALSE(e.anchor());
  EXPECT_EQ(e.games(), 0);
  const TrueSkillEnv env;
  EXPECT_EQ(e.rating().mu(), env.NewRating().mu);
  EXPECT_EQ(e.rating().sigma(), env.NewRating().sigma);
  EXPECT_EQ(e.expose(), Expose(env, env.NewRating()));
  // The league has it, with the blob.
  ASSERT_OK_AND_ASSIGN(Entry entry, league_->Get(0));
  EXPECT_EQ(EntryToProto(entry, env).SerializeAsString(),
            e.SerializeAsString());
  EXPECT_THAT(league_->ReadBlob(0), IsOkAndHolds(BlobFor(4)));
  EXPECT_EQ(league_->counters().registered, 1);
  EXPECT_EQ(Counter(*service_, "requests.register_checkpoint"), 1);

  // An exact retry is idempotent; a different one is AlreadyExists.
  EXPECT_EQ(CallOk(request).register_checkpoint().id(), 0);
  EXPECT_EQ(league_->size(), 1u);
  proto::LeagueRequest changed = request;
  changed.mutable_register_checkpoint()->set_blob("other bytes");
  ExpectRejected(changed, absl::StatusCode::kAlreadyExists);
}

TEST_F(LeagueServiceTest, RegisterWithAnInitialRating) {
  proto::LeagueRequest request = RegisterRequest(1);
  request.mutable_register_checkpoint()->mutable_initial_rating()->set_mu(31);
  request.mutable_register_checkpoint()->mutable_initial_rating()->set_sigma(
      2.5);
  const proto::LeagueReply reply = CallOk(request);
  EXPECT_EQ(reply.register_checkpoint().entry().rating().mu(), 31);
  EXPECT_EQ(reply.register_checkpoint().entry().rating().sigma(), 2.5);
  ASSERT_OK_AND_ASSIGN(Entry entry, league_->Get(0));
  EXPECT_EQ(entry.rating.mu, 31);
  EXPECT_EQ(entry.rating.sigma, 2.5);
}

TEST_F(LeagueServiceTest, RegisterAnAnchor) {
  RegisterN(1);
  const proto::LeagueReply reply = CallOk(AnchorRequest(0, 20, 1));
  const proto::EntryMsg& e = reply.register_checkpoint().entry();
  EXPECT_EQ(e.id(), 1);
  EXPECT_TRUE(e.anchor());
  EXPECT_EQ(e.player_id(), "bot");
  EXPECT_EQ(e.rating().mu(), 20);
  EXPECT_EQ(e.rating().sigma(), 1);
  EXPECT_EQ(league_->num_anchors(), 1u);
  EXPECT_EQ(league_->counters().anchors_added, 1);
  // An anchor with an empty blob (a scripted bot).
  proto::LeagueRequest empty = AnchorRequest(1, 15, 1);
  empty.mutable_register_checkpoint()->clear_blob();
  EXPECT_EQ(CallOk(empty).register_checkpoint().entry().blob_size(), 0);
  // Anchors are never re-rated.
  CallOk(ReportRequest({{0, 1, kWin}}));
  ASSERT_OK_AND_ASSIGN(Entry anchor, league_->Get(1));
  EXPECT_EQ(anchor.rating.mu, 20);
  EXPECT_EQ(anchor.games, 1);
}

TEST_F(LeagueServiceTest, SampleCountMixtureAndComponents) {
  RegisterN(4);
  const proto::LeagueReply reply =
      CallOk(SampleRequest(50, "0.5:uniform, 0.5:pfsp_hard:latest"));
  ASSERT_EQ(reply.sample_opponent().opponents_size(), 50);
  std::set<int> components;
  for (const proto::SampledEntryMsg& s : reply.sample_opponent().opponents()) {
    EXPECT_GE(s.entry().id(), 0);
    EXPECT_LT(s.entry().id(), 4);
    ASSERT_OK_AND_ASSIGN(Entry entry, league_->Get(s.entry().id()));
    EXPECT_EQ(
        s.entry().SerializeAsString(),
        EntryToProto(entry, league_->config().trueskill).SerializeAsString());
    components.insert(s.component());
    // The second component only ever picks the newest entry.
    if (s.component() == 1) {
      EXPECT_EQ(s.entry().id(), 3);
    }
  }
  EXPECT_THAT(components, ElementsAre(0, 1));
  // The default mixture (paper) has one component.
  const proto::LeagueReply paper = CallOk(SampleRequest(20));
  EXPECT_EQ(paper.sample_opponent().opponents_size(), 20);
  for (const auto& s : paper.sample_opponent().opponents()) {
    EXPECT_EQ(s.component(), 0);
  }
  EXPECT_EQ(Counter(*service_, "requests.sample_opponent"), 2);
}

TEST_F(LeagueServiceTest, SampleExcludesTheRequesterUnlessAsked) {
  RegisterN(3);
  proto::LeagueRequest request = SampleRequest(200, "1:uniform");
  request.mutable_sample_opponent()->set_requester_id(1);
  std::set<int64_t> seen;
  for (int64_t id : SampledIds(CallOk(request))) seen.insert(id);
  EXPECT_THAT(seen, ElementsAre(0, 2));
  request.mutable_sample_opponent()->set_keep_requester(true);
  seen.clear();
  for (int64_t id : SampledIds(CallOk(request))) seen.insert(id);
  EXPECT_THAT(seen, ElementsAre(0, 1, 2));
  // A requester given by rating only (no id): every entry is eligible.
  proto::LeagueRequest by_rating = SampleRequest(200, "1:trueskill_quality");
  by_rating.mutable_sample_opponent()->mutable_requester_rating()->set_mu(25);
  by_rating.mutable_sample_opponent()->mutable_requester_rating()->set_sigma(8);
  seen.clear();
  for (int64_t id : SampledIds(CallOk(by_rating))) seen.insert(id);
  EXPECT_THAT(seen, ElementsAre(0, 1, 2));
}

TEST_F(LeagueServiceTest, SampleIncludesAnchorsOnlyWhenAsked) {
  RegisterN(3);
  CallOk(AnchorRequest(0, 20, 1));  // id 3
  proto::LeagueRequest request = SampleRequest(200, "1:uniform");
  std::set<int64_t> seen;
  for (int64_t id : SampledIds(CallOk(request))) seen.insert(id);
  EXPECT_THAT(seen, ElementsAre(0, 1, 2));
  request.mutable_sample_opponent()->set_include_anchors(true);
  seen.clear();
  for (int64_t id : SampledIds(CallOk(request))) seen.insert(id);
  EXPECT_THAT(seen, ElementsAre(0, 1, 2, 3));
}

TEST_F(LeagueServiceTest, SampleIsDeterministicForASeed) {
  const auto draws = [](const std::string& folder, uint64_t seed) {
    std::vector<int64_t> ids;
    absl::StatusOr<std::unique_ptr<League>> league =
        League::Open(folder, LeagueOptions());
    EXPECT_OK(league.status());
    if (!league.ok()) return ids;
    ServiceOptions options;
    options.seed = seed;
    LeagueService service(league->get(), options);
    for (int i = 0; i < 5; ++i) {
      service.Handle(RegisterRequest(i).SerializeAsString());
    }
    service.Handle(ReportRequest({{0, 1, kWin}, {2, 3, kLoss}, {4, 0, kDraw}})
                       .SerializeAsString());
    for (int i = 0; i < 20; ++i) {
      proto::LeagueRequest request = SampleRequest(
          5, "0.3:uniform,0.3:pfsp_hard,0.2:paper,0.2:trueskill_quality");
      request.mutable_sample_opponent()->set_requester_id(i % 5);
      const proto::LeagueReply reply =
          ParseReply(service.Handle(request.SerializeAsString()));
      EXPECT_OK(ReplyStatus(reply));
      for (const auto& s : reply.sample_opponent().opponents()) {
        ids.push_back(s.entry().id() * 10 + s.component());
      }
    }
    return ids;
  };
  const std::vector<int64_t> a = draws(NewFolder("_a"), 42);
  const std::vector<int64_t> b = draws(NewFolder("_b"), 42);
  const std::vector<int64_t> c = draws(NewFolder("_c"), 43);
  EXPECT_EQ(a.size(), 100u);
  EXPECT_EQ(a, b);
  EXPECT_NE(a, c);
}

TEST_F(LeagueServiceTest, ReportSingleRatesLikeTheLeague) {
  RegisterN(2);
  const proto::LeagueReply reply = CallOk(ReportRequest({{0, 1, kWin}}));
  ASSERT_TRUE(reply.has_report_result());
  EXPECT_EQ(reply.report_result().accepted(), 1);
  ASSERT_EQ(reply.report_result().results_size(), 1);
  EXPECT_EQ(reply.report_result().results(0).code(), 0);
  EXPECT_EQ(league_->counters().games_reported, 1);
  EXPECT_EQ(Counter(*service_, "reports.accepted"), 1);
  EXPECT_EQ(Counter(*service_, "commits"), 1);

  // The same on a league driven directly.
  ASSERT_OK_AND_ASSIGN(auto direct,
                       League::Open(NewFolder("_direct"), LeagueOptions()));
  for (int i = 0; i < 2; ++i) {
    ASSERT_OK(direct
                  ->Register(CheckpointInfo{"main", i, 1000 * i, "cfg-abc"},
                             BlobFor(i))
                  .status());
  }
  ASSERT_OK(direct->ReportResult(0, 1, Outcome::kWin));
  EXPECT_EQ(direct->SerializeIndex(), league_->SerializeIndex());
}

TEST_F(LeagueServiceTest, ReportBatchedGivesPerResultStatuses) {
  RegisterN(3);
  const proto::LeagueReply reply = CallOk(ReportRequest({{0, 1, kWin},
                                                         {1, 2, kDraw},
                                                         {0, 99, kLoss},
                                                         {2, 0, kLoss},
                                                         {2, 1, kWin}}));
  const proto::ReportResultReply& r = reply.report_result();
  EXPECT_EQ(r.accepted(), 4);
  ASSERT_EQ(r.results_size(), 5);
  EXPECT_EQ(r.results(0).code(), 0);
  EXPECT_EQ(r.results(1).code(), 0);
  EXPECT_EQ(r.results(2).code(), static_cast<int>(absl::StatusCode::kNotFound));
  EXPECT_THAT(r.results(2).message(), HasSubstr("99"));
  EXPECT_EQ(r.results(3).code(), 0);
  EXPECT_EQ(r.results(4).code(), 0);
  EXPECT_EQ(league_->counters().games_reported, 4);
  EXPECT_EQ(league_->counters().reports_rejected, 1);
  EXPECT_EQ(Counter(*service_, "reports.accepted"), 4);
  EXPECT_EQ(Counter(*service_, "reports.rejected"), 1);
  EXPECT_EQ(Counter(*service_, "commits"), 1);
  ASSERT_OK_AND_ASSIGN(Entry e0, league_->Get(0));
  ASSERT_OK_AND_ASSIGN(Entry e1, league_->Get(1));
  ASSERT_OK_AND_ASSIGN(Entry e2, league_->Get(2));
  EXPECT_EQ(e0.games, 2);
  EXPECT_EQ(e1.games, 3);
  EXPECT_EQ(e2.games, 3);
  // A request whose results all fail per result is still an OK reply.
  const proto::LeagueReply none = CallOk(ReportRequest({{0, 98, kWin}}));
  EXPECT_EQ(none.report_result().accepted(), 0);
  EXPECT_EQ(none.report_result().results(0).code(),
            static_cast<int>(absl::StatusCode::kNotFound));
  EXPECT_EQ(league_->counters().games_reported, 4);
}

TEST_F(LeagueServiceTest, GetCheckpointWhole) {
  RegisterN(2);
  const proto::LeagueReply reply = CallOk(GetRequest(1));
  const proto::GetCheckpointReply& r = reply.get_checkpoint();
  EXPECT_EQ(r.data(), BlobFor(1));
  EXPECT_EQ(r.offset(), 0);
  EXPECT_EQ(r.total_size(), 100);
  EXPECT_EQ(r.entry().id(), 1);
  EXPECT_EQ(r.entry().blob_sha256(), Sha256Hex(BlobFor(1)));
  // max_bytes bigger than the blob.
  EXPECT_EQ(CallOk(GetRequest(1, 0, 1 << 20)).get_checkpoint().data(),
            BlobFor(1));
}

TEST_F(LeagueServiceTest, GetCheckpointChunked) {
  ServiceOptions options;
  options.max_chunk_bytes = 256;
  ResetService(options);
  ASSERT_EQ(CallOk(RegisterRequest(0, "main", 1000)).register_checkpoint().id(),
            0);
  const std::string blob = BlobFor(0, 1000);
  // Explicit chunks of 150: 150 x 6, then 100.
  std::string got;
  for (int64_t offset = 0; offset < 1000; offset += 150) {
    const proto::LeagueReply reply = CallOk(GetRequest(0, offset, 150));
    const proto::GetCheckpointReply& r = reply.get_checkpoint();
    EXPECT_EQ(r.offset(), offset);
    EXPECT_EQ(r.total_size(), 1000);
    EXPECT_EQ(r.data().size(), offset == 900 ? 100u : 150u) << offset;
    EXPECT_EQ(r.entry().blob_size(), 1000);
    got += r.data();
  }
  EXPECT_EQ(got, blob);
  // max_bytes 0 and max_bytes over the limit: the server's chunk limit.
  EXPECT_EQ(CallOk(GetRequest(0, 0, 0)).get_checkpoint().data(),
            blob.substr(0, 256));
  EXPECT_EQ(CallOk(GetRequest(0, 10, 5000)).get_checkpoint().data(),
            blob.substr(10, 256));
  // The last chunk and the very end.
  EXPECT_EQ(CallOk(GetRequest(0, 999, 10)).get_checkpoint().data(), "a");
  EXPECT_EQ(CallOk(GetRequest(0, 1000, 10)).get_checkpoint().data(), "");
  // Past the end.
  ExpectRejected(GetRequest(0, 1001, 10), absl::StatusCode::kOutOfRange);
  ExpectRejected(GetRequest(0, int64_t{1} << 62, 10),
                 absl::StatusCode::kOutOfRange);
  ExpectRejected(GetRequest(0, -1, 10), absl::StatusCode::kOutOfRange);
}

TEST_F(LeagueServiceTest, GetCheckpointOfAnEmptyBlob) {
  proto::LeagueRequest anchor = AnchorRequest(0, 20, 1);
  anchor.mutable_register_checkpoint()->clear_blob();
  CallOk(anchor);
  const proto::LeagueReply reply = CallOk(GetRequest(0));
  EXPECT_EQ(reply.get_checkpoint().data(), "");
  EXPECT_EQ(reply.get_checkpoint().total_size(), 0);
}

TEST_F(LeagueServiceTest, ListPool) {
  EXPECT_EQ(CallOk(ListRequest()).list_pool().entries_size(), 0);
  RegisterN(3);
  CallOk(AnchorRequest(0, 20, 1));
  CallOk(ReportRequest({{0, 1, kWin}, {3, 2, kDraw}}));
  const proto::LeagueReply reply = CallOk(ListRequest());
  const std::vector<Entry> entries = league_->List();
  ASSERT_EQ(reply.list_pool().entries_size(), 4);
  for (size_t i = 0; i < entries.size(); ++i) {
    EXPECT_EQ(
        reply.list_pool().entries(static_cast<int>(i)).SerializeAsString(),
        EntryToProto(entries[i], league_->config().trueskill)
            .SerializeAsString())
        << i;
  }
}

TEST_F(LeagueServiceTest, LeaderboardByExposeWithWinRateVsNewest) {
  RegisterN(4);
  CallOk(AnchorRequest(0, 40, 1));  // id 4: the best, but not "newest"
  CallOk(ReportRequest({{0, 1, kWin},
                        {0, 2, kWin},
                        {3, 0, kLoss},
                        {3, 1, kDraw},
                        {2, 3, kWin},
                        {4, 3, kWin}}));
  const proto::LeagueReply reply = CallOk(LeaderboardRequest());
  const std::vector<Entry> board = league_->Leaderboard();
  ASSERT_EQ(reply.leaderboard().rows_size(), 5);
  const TrueSkillEnv& env = league_->config().trueskill;
  double last_expose = kInf;
  for (int i = 0; i < 5; ++i) {
    const proto::LeaderboardRow& row = reply.leaderboard().rows(i);
    EXPECT_EQ(row.entry().id(), board[static_cast<size_t>(i)].id) << i;
    EXPECT_EQ(row.entry().expose(), Expose(env, board[i].rating));
    EXPECT_LE(row.entry().expose(), last_expose);
    last_expose = row.entry().expose();
    EXPECT_EQ(row.newest_id(), 3);  // the newest non-anchor
    EXPECT_DOUBLE_EQ(row.win_rate_vs_newest(),
                     league_->payoff().WinRate(row.entry().id(), 3))
        << "entry " << row.entry().id();
  }
  EXPECT_EQ(reply.leaderboard().rows(0).entry().id(), 4);
  // Concrete win rates: 0, 2 and the anchor beat 3; 1 drew.
  for (const proto::LeaderboardRow& row : reply.leaderboard().rows()) {
    const std::map<int64_t, double> want = {
        {0, 1.0}, {1, 0.5}, {2, 1.0}, {3, 0.5}, {4, 1.0}};
    EXPECT_EQ(row.win_rate_vs_newest(), want.at(row.entry().id()))
        << "entry " << row.entry().id();
  }
  // A limit.
  const proto::LeagueReply top2 = CallOk(LeaderboardRequest(2));
  ASSERT_EQ(top2.leaderboard().rows_size(), 2);
  EXPECT_EQ(top2.leaderboard().rows(0).entry().id(), board[0].id);
  EXPECT_EQ(top2.leaderboard().rows(1).entry().id(), board[1].id);
  EXPECT_EQ(CallOk(LeaderboardRequest(100)).leaderboard().rows_size(), 5);
}

TEST_F(LeagueServiceTest, EmptyPoolRepliesHaveTheirBodies) {
  const proto::LeagueReply list = CallOk(ListRequest());
  EXPECT_TRUE(list.has_list_pool());
  const proto::LeagueReply board = CallOk(LeaderboardRequest());
  EXPECT_TRUE(board.has_leaderboard());
  EXPECT_TRUE(CallOk(StatsRequest()).has_stats());
}

TEST_F(LeagueServiceTest, LeaderboardOfAnchorsOnly) {
  CallOk(AnchorRequest(0, 20, 1));
  CallOk(AnchorRequest(1, 30, 1));
  const proto::LeagueReply reply = CallOk(LeaderboardRequest());
  ASSERT_EQ(reply.leaderboard().rows_size(), 2);
  EXPECT_EQ(reply.leaderboard().rows(0).entry().id(), 1);
  for (const proto::LeaderboardRow& row : reply.leaderboard().rows()) {
    EXPECT_EQ(row.win_rate_vs_newest(), 0.5);  // no newest non-anchor
  }
}

TEST_F(LeagueServiceTest, Stats) {
  RegisterN(2);
  CallOk(AnchorRequest(0, 20, 1));
  CallOk(ReportRequest({{0, 1, kWin}}));
  service_->Handle("\xff\xff\xff\xff");  // one rejection
  service_->Count("custom.thing", 5);
  const proto::LeagueReply reply = CallOk(StatsRequest());
  ASSERT_TRUE(reply.has_stats());
  const proto::StatsReply& s = reply.stats();
  EXPECT_EQ(s.pool_size(), 3);
  EXPECT_EQ(s.anchors(), 1);
  EXPECT_EQ(s.next_id(), 3);
  EXPECT_GE(s.uptime_seconds(), 0);
  EXPECT_EQ(s.league_folder(), folder_);
  EXPECT_FALSE(s.config().empty());
  std::map<std::string, int64_t> counters;
  for (const proto::CounterMsg& c : s.counters())
    counters[c.name()] = c.value();
  const auto has = [&](const std::string& name) {
    return counters.count(name) > 0 ? counters[name] : int64_t{-1};
  };
  EXPECT_EQ(has("league.registered"), 2);
  EXPECT_EQ(has("league.anchors_added"), 1);
  EXPECT_EQ(has("league.games_reported"), 1);
  EXPECT_EQ(has("league.requests_rejected"), 1);
  EXPECT_EQ(has("league.evicted"), 0);
  EXPECT_EQ(has("requests.register_checkpoint"), 3);
  EXPECT_EQ(has("requests.report_result"), 1);
  EXPECT_EQ(has("rejected.malformed"), 1);
  EXPECT_EQ(has("commits"), 1);
  EXPECT_EQ(has("reports.accepted"), 1);
  EXPECT_EQ(has("custom.thing"), 5);
  EXPECT_GE(has("requests.stats"), 0);
}

// Hardening item 3: what League::Open() repaired shows in the stats.
TEST(LeagueServiceRecoveryTest, StatsCountADroppedJournalTail) {
  const std::string folder = NewFolder();
  std::string journal;
  {
    ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, LeagueOptions()));
    for (int i = 0; i < 2; ++i) {
      ASSERT_OK(league->Register({"main", i, 0, ""}, BlobFor(i)).status());
    }
    ASSERT_OK(league->ReportResult(0, 1, Outcome::kWin));
    journal = league->JournalPath();
  }
  std::ofstream(journal, std::ios::app) << "torn";
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, LeagueOptions()));
  LeagueService service(league.get(), ServiceOptions());
  const proto::LeagueReply reply =
      ParseReply(service.Handle(StatsRequest().SerializeAsString()));
  std::map<std::string, int64_t> counters;
  for (const proto::CounterMsg& c : reply.stats().counters()) {
    counters[c.name()] = c.value();
  }
  EXPECT_EQ(counters["league.games_reported"], 1);
  EXPECT_EQ(counters["league.recovery.torn_tails_dropped"], 1);
  EXPECT_EQ(counters["league.recovery.torn_tail_bytes_dropped"], 4);
  EXPECT_EQ(counters.count("league.recovery.journals_moved_aside"), 1u);
}

// ---------------------------------------------------------------------------
// Validation.
// ---------------------------------------------------------------------------

TEST_F(LeagueServiceTest, RejectsBytesThatAreNotAProtobuf) {
  RegisterN(2);
  const proto::LeagueReply reply =
      ExpectRejected(std::string("\xff\xff\xff\xff", 4),
                     absl::StatusCode::kInvalidArgument, "malformed");
  EXPECT_EQ(reply.request_id(), 0u);
  // A truncated valid request.
  const std::string bytes = RegisterRequest(5).SerializeAsString();
  ExpectRejected(bytes.substr(0, bytes.size() - 3),
                 absl::StatusCode::kInvalidArgument, "malformed");
  // Random bytes (fixed seed): whatever parses by chance is rejected for
  // another reason, never accepted.
  std::mt19937_64 rng(7);
  for (int i = 0; i < 50; ++i) {
    std::string junk(1 + rng() % 64, '\0');
    for (char& c : junk) c = static_cast<char>(rng());
    const proto::LeagueReply r = ParseReply(service_->Handle(junk));
    EXPECT_TRUE(r.has_error());
  }
  EXPECT_EQ(league_->size(), 2u);
}

TEST_F(LeagueServiceTest, RejectsOversizedRequestsUnparsed) {
  const std::string bytes =
      RegisterRequest(0, "main", 2000).SerializeAsString();
  ServiceOptions options;
  options.max_request_bytes = static_cast<int64_t>(bytes.size()) - 1;
  ResetService(options);
  const proto::LeagueReply reply =
      ExpectRejected(bytes, absl::StatusCode::kResourceExhausted, "oversized");
  EXPECT_EQ(reply.request_id(), 0u);
  EXPECT_THAT(reply.error().message(),
              HasSubstr(absl::StrCat(options.max_request_bytes)));
  // Exactly at the limit is fine.
  options.max_request_bytes = static_cast<int64_t>(bytes.size());
  ResetService(options);
  proto::LeagueReply ok = ParseReply(service_->Handle(bytes));
  EXPECT_OK(ReplyStatus(ok));
  EXPECT_EQ(league_->size(), 1u);
}

TEST_F(LeagueServiceTest, RejectsOtherProtocolVersions) {
  RegisterN(1);
  for (uint32_t version : {0u, 2u, 1000u}) {
    proto::LeagueRequest request = ListRequest();
    request.set_version(version);
    const proto::LeagueReply reply =
        ExpectRejected(request.SerializeAsString(),
                       absl::StatusCode::kFailedPrecondition, "bad_version");
    EXPECT_THAT(reply.error().message(),
                HasSubstr(absl::StrCat(kLeagueProtocolVersion)));
    EXPECT_EQ(reply.request_id(), request.request_id());
  }
  // Also a mutation.
  proto::LeagueRequest report = ReportRequest({{0, 0, kWin}});
  report.set_version(2);
  ExpectRejected(report.SerializeAsString(),
                 absl::StatusCode::kFailedPrecondition, "bad_version");
}

TEST_F(LeagueServiceTest, RejectsARequestWithoutABody) {
  const proto::LeagueRequest request = NewRequest(33);
  const proto::LeagueReply reply =
      ExpectRejected(request.SerializeAsString(),
                     absl::StatusCode::kInvalidArgument, "no_body");
  EXPECT_EQ(reply.request_id(), 33u);
  // The empty message too (version 0 or no body, either way rejected).
  EXPECT_TRUE(ParseReply(service_->Handle("")).has_error());
}

TEST_F(LeagueServiceTest, RejectsBadIds) {
  RegisterN(2);
  const auto kNotFound = absl::StatusCode::kNotFound;
  ExpectRejected(GetRequest(-1), kNotFound, "-1");
  ExpectRejected(GetRequest(7), kNotFound, "7");
  proto::LeagueRequest sample = SampleRequest(1);
  sample.mutable_sample_opponent()->set_requester_id(-3);
  ExpectRejected(sample, kNotFound, "-3");
  sample.mutable_sample_opponent()->set_requester_id(9);
  ExpectRejected(sample, kNotFound, "9");
}

// Ids in reports are checked by the league, per result: the request is
// answered (not rejected) and only the bad results fail.
TEST_F(LeagueServiceTest, BadIdsInReportsFailPerResult) {
  RegisterN(2);
  const std::string before = Fingerprint(*league_);
  const proto::LeagueReply reply = CallOk(ReportRequest(
      {{-1, 0, kWin}, {1, -5, kWin}, {1, 1, kDraw}, {0, 9, kLoss}}));
  const proto::ReportResultReply& r = reply.report_result();
  EXPECT_EQ(r.accepted(), 0);
  ASSERT_EQ(r.results_size(), 4);
  EXPECT_EQ(r.results(0).code(), static_cast<int>(absl::StatusCode::kNotFound));
  EXPECT_EQ(r.results(1).code(), static_cast<int>(absl::StatusCode::kNotFound));
  EXPECT_EQ(r.results(2).code(),
            static_cast<int>(absl::StatusCode::kInvalidArgument));
  EXPECT_EQ(r.results(3).code(), static_cast<int>(absl::StatusCode::kNotFound));
  for (const proto::ErrorMsg& e : r.results()) {
    EXPECT_FALSE(e.message().empty());
  }
  EXPECT_EQ(Fingerprint(*league_), before);
  EXPECT_EQ(league_->counters().reports_rejected, 4);
  EXPECT_EQ(league_->counters().requests_rejected, 0);
  EXPECT_EQ(Counter(*service_, "reports.rejected"), 4);
  EXPECT_EQ(Counter(*service_, "reports.accepted"), 0);
}

TEST_F(LeagueServiceTest, RejectsBadCountsAndMixtures) {
  RegisterN(2);
  const auto kInvalid = absl::StatusCode::kInvalidArgument;
  ExpectRejected(SampleRequest(0), kInvalid);
  ExpectRejected(SampleRequest(-1), kInvalid);
  ExpectRejected(SampleRequest(ServiceOptions().max_sample_count + 1),
                 kInvalid);
  CallOk(SampleRequest(ServiceOptions().max_sample_count));
  ExpectRejected(SampleRequest(1, "0.5:nonsense"), kInvalid, "nonsense");
  ExpectRejected(SampleRequest(1, "garbage"), kInvalid);
  ExpectRejected(SampleRequest(1, "-1:uniform"), kInvalid);
  ExpectRejected(SampleRequest(1, "0:uniform"), kInvalid);
  ExpectRejected(SampleRequest(1, "1:uniform:oldest_fraction=2"), kInvalid);
  proto::LeagueRequest bad_rating = SampleRequest(1, "1:trueskill_quality");
  bad_rating.mutable_sample_opponent()->mutable_requester_rating()->set_mu(
      kNaN);
  bad_rating.mutable_sample_opponent()->mutable_requester_rating()->set_sigma(
      1);
  ExpectRejected(bad_rating, kInvalid);
  ExpectRejected(LeaderboardRequest(-1), kInvalid);
  ExpectRejected(GetRequest(0, 0, -1), kInvalid);
}

TEST_F(LeagueServiceTest, SampleFromAnEmptyPoolIsAnError) {
  const proto::LeagueReply reply = Call(SampleRequest(1));
  EXPECT_TRUE(reply.has_error());
  EXPECT_EQ(league_->counters().requests_rejected, 1);
  // Only anchors, not included: nothing to sample either.
  CallOk(AnchorRequest(0, 20, 1));
  EXPECT_TRUE(Call(SampleRequest(1)).has_error());
}

TEST_F(LeagueServiceTest, RejectsBadOutcomes) {
  RegisterN(2);
  const auto kInvalid = absl::StatusCode::kInvalidArgument;
  ExpectRejected(ReportRequest({{0, 1, proto::GAME_OUTCOME_UNSPECIFIED}}),
                 kInvalid);
  ExpectRejected(ReportRequest({{0, 1, kWin}, {0, 1, 4}}), kInvalid);
  ExpectRejected(ReportRequest({{0, 1, -2}}), kInvalid);
  ExpectRejected(ReportRequest({{0, 1, 1000}}), kInvalid);
}

TEST_F(LeagueServiceTest, RejectsBadReportCounts) {
  RegisterN(2);
  ServiceOptions options;
  options.max_reports_per_request = 4;
  ResetService(options);
  ExpectRejected(ReportRequest({}), absl::StatusCode::kInvalidArgument);
  std::vector<RawResult> five(5, RawResult{0, 1, kWin});
  ExpectRejected(ReportRequest(five), absl::StatusCode::kInvalidArgument, "5");
  EXPECT_EQ(league_->counters().requests_rejected, 2);
  five.pop_back();
  EXPECT_EQ(CallOk(ReportRequest(five)).report_result().accepted(), 4);
}

TEST_F(LeagueServiceTest, RejectsBadRatings) {
  RegisterN(1);
  const auto kInvalid = absl::StatusCode::kInvalidArgument;
  const std::vector<std::pair<double, double>> bad = {
      {kNaN, 1},
      {kInf, 1},
      {-kInf, 1},
      {25, kNaN},
      {25, kInf},
      {25, -1},
      {25, 0},
      // Finite ratings that no report could ever update (hardening item 8):
      // bounded relative to the league's env (league/validation.h).
      {1e308, 1e-308},
      {25 + 1e4, 1},
      {25, 1e4},
      {25, 1e-6}};
  for (const auto& [mu, sigma] : bad) {
    SCOPED_TRACE(absl::StrCat("mu ", mu, " sigma ", sigma));
    proto::LeagueRequest initial = RegisterRequest(5);
    initial.mutable_register_checkpoint()->mutable_initial_rating()->set_mu(mu);
    initial.mutable_register_checkpoint()->mutable_initial_rating()->set_sigma(
        sigma);
    ExpectRejected(initial, kInvalid, "initial_rating");
    ExpectRejected(AnchorRequest(6, mu, sigma), kInvalid, "anchor_rating");
    proto::LeagueRequest sample = SampleRequest(1, "1:trueskill_quality");
    sample.mutable_sample_opponent()->mutable_requester_rating()->set_mu(mu);
    sample.mutable_sample_opponent()->mutable_requester_rating()->set_sigma(
        sigma);
    ExpectRejected(sample, kInvalid, "requester_rating");
  }
  // An anchor needs its rating.
  proto::LeagueRequest no_rating = AnchorRequest(6, 20, 1);
  no_rating.mutable_register_checkpoint()->clear_anchor_rating();
  ExpectRejected(no_rating, kInvalid);
}

TEST_F(LeagueServiceTest, RejectsBadRegistrationStrings) {
  const auto kInvalid = absl::StatusCode::kInvalidArgument;
  ExpectRejected(RegisterRequest(0, ""), kInvalid);
  ExpectRejected(RegisterRequest(0, std::string(257, 'p')), kInvalid);
  ExpectRejected(RegisterRequest(0, "tab\there"), kInvalid);
  ExpectRejected(RegisterRequest(0, std::string("nul\0x", 5)), kInvalid);
  proto::LeagueRequest hash = RegisterRequest(0);
  hash.mutable_register_checkpoint()->set_config_hash(std::string(257, 'h'));
  ExpectRejected(hash, kInvalid);
  proto::LeagueRequest negative = RegisterRequest(0);
  negative.mutable_register_checkpoint()->set_policy_version(-1);
  ExpectRejected(negative, kInvalid);
  negative = RegisterRequest(0);
  negative.mutable_register_checkpoint()->set_env_steps(-1);
  ExpectRejected(negative, kInvalid);
  EXPECT_EQ(league_->size(), 0u);
}

// ---------------------------------------------------------------------------
// Group commit.
// ---------------------------------------------------------------------------

// The mixed batch of the group-commit tests; request ids 1000 + i.
std::vector<std::string> MixedBatch() {
  std::vector<proto::LeagueRequest> requests = {
      ReportRequest({{0, 1, kWin}}),
      ReportRequest({{1, 2, kDraw}, {2, 0, kLoss}}),
      ListRequest(),
      ReportRequest({{2, 0, kLoss}}),
      RegisterRequest(3),
      ReportRequest({{3, 0, kWin}, {3, 99, kWin}}),  // sees the new entry
  };
  std::vector<std::string> out;
  for (size_t i = 0; i < requests.size(); ++i) {
    requests[i].set_request_id(1000 + i);
    out.push_back(requests[i].SerializeAsString());
  }
  return out;
}

std::vector<std::string_view> Views(const std::vector<std::string>& bytes) {
  return std::vector<std::string_view>(bytes.begin(), bytes.end());
}

TEST_F(LeagueServiceTest, BatchEqualsOneByOne) {
  ServiceOptions options;
  options.seed = 5;
  ResetService(options);
  RegisterN(3);
  ASSERT_OK_AND_ASSIGN(auto other,
                       League::Open(NewFolder("_other"), LeagueOptions()));
  LeagueService single(other.get(), options);
  for (int i = 0; i < 3; ++i) {
    single.Handle(RegisterRequest(i).SerializeAsString());
  }
  const std::vector<std::string> batch = MixedBatch();
  const int64_t commits = Counter(*service_, "commits");
  const int64_t batches = Counter(*service_, "batches");
  const int64_t batched_requests = Counter(*service_, "batched_requests");
  const std::vector<std::string> batched = service_->HandleBatch(Views(batch));
  std::vector<std::string> one_by_one;
  for (const std::string& request : batch) {
    one_by_one.push_back(single.Handle(request));
  }
  ASSERT_EQ(batched.size(), batch.size());
  for (size_t i = 0; i < batch.size(); ++i) {
    const proto::LeagueReply reply = ParseReply(batched[i]);
    EXPECT_OK(ReplyStatus(reply)) << i;
    EXPECT_EQ(reply.request_id(), 1000 + i);
    EXPECT_EQ(batched[i], one_by_one[i]) << "reply " << i;
  }
  EXPECT_EQ(league_->SerializeIndex(), other->SerializeIndex());
  // Runs [0, 1], [3], [5]: three commits instead of four.
  EXPECT_EQ(Counter(*service_, "commits"), commits + 3);
  EXPECT_EQ(Counter(single, "commits"), 4);
  EXPECT_EQ(Counter(*service_, "batches"), batches + 1);
  EXPECT_EQ(Counter(*service_, "batched_requests"), batched_requests + 6);
  // The list in the middle saw the reports before it ...
  const proto::LeagueReply list = ParseReply(batched[2]);
  ASSERT_EQ(list.list_pool().entries_size(), 3);
  EXPECT_EQ(list.list_pool().entries(1).games(), 2);
  // ... and the last report saw the registration.
  const proto::LeagueReply last = ParseReply(batched[5]);
  EXPECT_EQ(last.report_result().accepted(), 1);
  EXPECT_EQ(last.report_result().results(1).code(),
            static_cast<int>(absl::StatusCode::kNotFound));
  EXPECT_EQ(league_->counters().games_reported, 5);

  // It is all on disk.
  const std::string index = league_->SerializeIndex();
  service_.reset();
  league_.reset();
  OpenOptions reopen = LeagueOptions();
  reopen.create_if_missing = false;
  ASSERT_OK_AND_ASSIGN(league_, League::Open(folder_, reopen));
  EXPECT_EQ(league_->SerializeIndex(), index);
}

TEST_F(LeagueServiceTest, ARunOfReportsIsOneCommit) {
  RegisterN(4);
  std::vector<std::string> batch;
  for (int i = 0; i < 20; ++i) {
    batch.push_back(
        ReportRequest({{i % 4, (i + 1) % 4, kWin}}, 1 + i).SerializeAsString());
  }
  batch.push_back(SampleRequest(3).SerializeAsString());
  const int64_t commits = Counter(*service_, "commits");
  const std::vector<std::string> replies = service_->HandleBatch(Views(batch));
  ASSERT_EQ(replies.size(), 21u);
  for (size_t i = 0; i < replies.size(); ++i) {
    EXPECT_OK(ReplyStatus(ParseReply(replies[i]))) << i;
  }
  EXPECT_EQ(Counter(*service_, "commits"), commits + 1);
  EXPECT_EQ(league_->counters().games_reported, 20);
  EXPECT_EQ(Counter(*service_, "reports.accepted"), 20);
  // An empty batch is fine.
  EXPECT_TRUE(service_->HandleBatch({}).empty());
}

// Hardening item 2: HandleBatch hands each reply on as soon as it is final
// (a report's after its run's commit), in order, so that a server holds one
// big reply at a time.
TEST_F(LeagueServiceTest, BatchRepliesGoOutAsSoonAsTheyAreFinal) {
  RegisterN(2);
  const std::vector<std::string> batch = {
      GetRequest(0).SerializeAsString(),
      ReportRequest({{0, 1, kWin}}, 1).SerializeAsString(),
      "\xff\xff",  // rejected inside the run: waits for it
      ReportRequest({{1, 0, kWin}}, 2).SerializeAsString(),
      GetRequest(1).SerializeAsString(),
      ListRequest().SerializeAsString(),
  };
  std::vector<size_t> order;
  std::vector<int64_t> games_then;  // games_reported when each went out
  std::vector<std::string> replies(batch.size());
  service_->HandleBatch(Views(batch), [&](size_t i, std::string reply) {
    order.push_back(i);
    games_then.push_back(league_->counters().games_reported);
    replies[i] = std::move(reply);
  });
  EXPECT_THAT(order, ElementsAre(0, 1, 2, 3, 4, 5));
  // The first reply left before the reports were committed.
  EXPECT_THAT(games_then, ElementsAre(0, 2, 2, 2, 2, 2));
  EXPECT_EQ(ParseReply(replies[0]).get_checkpoint().entry().id(), 0);
  EXPECT_THAT(ReplyStatus(ParseReply(replies[2])),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_EQ(ParseReply(replies[3]).report_result().accepted(), 1);
  EXPECT_EQ(Counter(*service_, "commits"), 1);
}

TEST_F(LeagueServiceTest, BatchWithRejectsInsideARunEqualsOneByOne) {
  RegisterN(3);
  ASSERT_OK_AND_ASSIGN(auto other,
                       League::Open(NewFolder("_other"), LeagueOptions()));
  LeagueService single(other.get(), ServiceOptions());
  for (int i = 0; i < 3; ++i) {
    single.Handle(RegisterRequest(i).SerializeAsString());
  }
  proto::LeagueRequest old_version = ReportRequest({{0, 1, kWin}}, 4);
  old_version.set_version(0);
  const std::vector<std::string> batch = {
      ReportRequest({{0, 1, kWin}}, 1).SerializeAsString(),
      std::string("\xff\xff\xff", 3),
      ReportRequest({{1, 2, kLoss}}, 2).SerializeAsString(),
      ReportRequest({{1, 2, 0}}, 3).SerializeAsString(),
      old_version.SerializeAsString(),
      ReportRequest({{2, 2, kWin}}, 5).SerializeAsString(),
      ReportRequest({{2, 0, kDraw}, {7, 0, kDraw}}, 6).SerializeAsString(),
      GetRequest(42).SerializeAsString(),
      ReportRequest({{0, 2, kDraw}}, 7).SerializeAsString(),
  };
  const std::vector<std::string> batched = service_->HandleBatch(Views(batch));
  ASSERT_EQ(batched.size(), batch.size());
  for (size_t i = 0; i < batch.size(); ++i) {
    EXPECT_EQ(batched[i], single.Handle(batch[i])) << "reply " << i;
  }
  EXPECT_EQ(league_->SerializeIndex(), other->SerializeIndex());
  EXPECT_EQ(league_->counters().games_reported, 4);
  EXPECT_EQ(league_->counters().reports_rejected, 2);
  EXPECT_EQ(league_->counters().requests_rejected, 4);
}

// A failed group commit fails every report request of the run (none is
// applied) and leaves the other requests alone.
TEST(LeagueServiceGroupCommitTest, FailedWriteFailsTheWholeRun) {
  FlakyFs fs;
  OpenOptions open = LeagueOptions();
  open.fs = &fs;
  const std::string folder = NewFolder();
  ASSERT_OK_AND_ASSIGN(auto league, League::Open(folder, open));
  LeagueService service(league.get(), ServiceOptions());
  for (int i = 0; i < 3; ++i) {
    ASSERT_OK(ReplyStatus(
        ParseReply(service.Handle(RegisterRequest(i).SerializeAsString()))));
  }
  ASSERT_OK(ReplyStatus(ParseReply(
      service.Handle(ReportRequest({{0, 1, kWin}}).SerializeAsString()))));
  const std::string before = Fingerprint(*league);

  fs.fail = true;
  const std::vector<std::string> batch = {
      ReportRequest({{0, 1, kWin}}, 1).SerializeAsString(),
      ReportRequest({{1, 2, kDraw}, {2, 0, kLoss}}, 2).SerializeAsString(),
      ListRequest().SerializeAsString(),
      ReportRequest({{2, 1, kWin}}, 3).SerializeAsString(),
  };
  const std::vector<std::string> replies = service.HandleBatch(Views(batch));
  ASSERT_EQ(replies.size(), 4u);
  for (size_t i : {0, 1, 3}) {
    const proto::LeagueReply reply = ParseReply(replies[i]);
    EXPECT_THAT(ReplyStatus(reply),
                StatusIs(absl::StatusCode::kUnavailable, HasSubstr("injected")))
        << i;
    EXPECT_FALSE(reply.has_report_result()) << i;
    EXPECT_EQ(reply.request_id(), i == 3 ? 3u : i + 1) << i;
  }
  const proto::LeagueReply list = ParseReply(replies[2]);
  EXPECT_OK(ReplyStatus(list));
  EXPECT_EQ(list.list_pool().entries_size(), 3);
  EXPECT_EQ(Fingerprint(*league), before);
  EXPECT_EQ(league->counters().games_reported, 1);

  // The disk works again: the next reports go through, and a reopened league
  // has exactly the acknowledged ones.
  fs.fail = false;
  const proto::LeagueReply ok = ParseReply(
      service.Handle(ReportRequest({{2, 1, kWin}}, 4).SerializeAsString()));
  EXPECT_OK(ReplyStatus(ok));
  EXPECT_EQ(ok.report_result().accepted(), 1);
  EXPECT_EQ(league->counters().games_reported, 2);
  const std::vector<Entry> entries = league->List();
  league.reset();
  open.create_if_missing = false;
  ASSERT_OK_AND_ASSIGN(league, League::Open(folder, open));
  EXPECT_EQ(league->List(), entries);
  EXPECT_EQ(league->counters().games_reported, 2);
}

// ---------------------------------------------------------------------------
// Robustness.
// ---------------------------------------------------------------------------

// Flips, truncations, insertions and appends of valid requests: every reply
// parses and is either an error or has a body, and the league stays
// consistent on disk.
TEST_F(LeagueServiceTest, MutatedRequestsNeverCrash) {
  ServiceOptions options;
  options.max_request_bytes = 1 << 16;
  options.max_sample_count = 64;
  options.max_chunk_bytes = 64;
  ResetService(options);
  RegisterN(4);
  CallOk(AnchorRequest(0, 20, 1));
  proto::LeagueRequest sample = SampleRequest(3, "0.5:pfsp_hard,0.5:paper");
  sample.mutable_sample_opponent()->set_requester_id(1);
  sample.mutable_sample_opponent()->set_include_anchors(true);
  proto::LeagueRequest rated = RegisterRequest(9);
  rated.mutable_register_checkpoint()->mutable_initial_rating()->set_mu(20);
  rated.mutable_register_checkpoint()->mutable_initial_rating()->set_sigma(3);
  const std::vector<std::string> seeds = {
      RegisterRequest(7, "main", 40).SerializeAsString(),
      rated.SerializeAsString(),
      AnchorRequest(8, 10, 2).SerializeAsString(),
      sample.SerializeAsString(),
      ReportRequest({{0, 1, kWin}, {2, 4, kDraw}, {3, 1, kLoss}})
          .SerializeAsString(),
      GetRequest(1, 10, 20).SerializeAsString(),
      ListRequest().SerializeAsString(),
      LeaderboardRequest(3).SerializeAsString(),
      StatsRequest().SerializeAsString(),
  };
  std::mt19937_64 rng(20240601);
  const auto mutate = [&](std::string bytes) {
    const int edits = 1 + static_cast<int>(rng() % 3);
    for (int e = 0; e < edits; ++e) {
      switch (rng() % 5) {
        case 0:  // flip a byte
          if (!bytes.empty()) {
            bytes[rng() % bytes.size()] ^= static_cast<char>(1 + rng() % 255);
          }
          break;
        case 1:  // truncate
          bytes.resize(bytes.empty() ? 0 : rng() % bytes.size());
          break;
        case 2: {  // append
          const size_t n = 1 + rng() % 16;
          for (size_t i = 0; i < n; ++i) bytes += static_cast<char>(rng());
          break;
        }
        case 3:  // insert a byte
          bytes.insert(bytes.begin() + static_cast<std::ptrdiff_t>(
                                           rng() % (bytes.size() + 1)),
                       static_cast<char>(rng()));
          break;
        default:  // set a byte to an extreme value
          if (!bytes.empty()) {
            bytes[rng() % bytes.size()] =
                static_cast<char>((rng() % 2) ? 0xff : 0x00);
          }
          break;
      }
    }
    return bytes;
  };
  const auto check = [](const std::string& reply_bytes) {
    proto::LeagueReply reply;
    ASSERT_TRUE(reply.ParseFromString(reply_bytes));
    EXPECT_EQ(reply.version(), kLeagueProtocolVersion);
    if (reply.has_error()) {
      EXPECT_NE(reply.error().code(), 0);
      EXPECT_EQ(reply.body_case(), proto::LeagueReply::BODY_NOT_SET);
    } else {
      EXPECT_NE(reply.body_case(), proto::LeagueReply::BODY_NOT_SET);
    }
  };
  int handled = 0;
  while (handled < 2000) {
    if (rng() % 4 == 0) {
      // A batch of up to 8 (group commit with junk inside the runs).
      std::vector<std::string> batch(1 + rng() % 8);
      for (std::string& b : batch) b = mutate(seeds[rng() % seeds.size()]);
      const std::vector<std::string> replies =
          service_->HandleBatch(Views(batch));
      ASSERT_EQ(replies.size(), batch.size());
      for (const std::string& r : replies) check(r);
      handled += static_cast<int>(batch.size());
    } else {
      check(service_->Handle(mutate(seeds[rng() % seeds.size()])));
      ++handled;
    }
    ASSERT_FALSE(HasFatalFailure()) << "after " << handled << " requests";
  }
  EXPECT_GT(league_->counters().requests_rejected, 0);
  // The league is still sound: what is on disk is what is in memory.
  const std::vector<Entry> entries = league_->List();
  const int64_t next_id = league_->next_id();
  ASSERT_OK(league_->VerifyBlobs());
  service_.reset();
  league_.reset();
  OpenOptions reopen = LeagueOptions();
  reopen.create_if_missing = false;
  ASSERT_OK_AND_ASSIGN(league_, League::Open(folder_, reopen));
  EXPECT_EQ(league_->List(), entries);
  EXPECT_EQ(league_->next_id(), next_id);
}

}  // namespace
}  // namespace luxrl::league
