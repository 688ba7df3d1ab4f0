#include "league/service.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <utility>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "common/util/check.h"
#include "common/util/clock.h"
#include "common/util/status_macros.h"
#include "league/trueskill.h"
#include "league/validation.h"

namespace luxrl::league {
namespace {

// A rating a client hands in, within the bounds of league/validation.h.
absl::StatusOr<Rating> RatingFromProto(const proto::RatingMsg& msg,
                                       const TrueSkillEnv& env,
                                       const char* what) {
  const Rating rating{msg.mu(), msg.sigma()};
  RETURN_IF_ERROR(ValidateNewRating(env, rating, what));
  return rating;
}

std::string ReasonName(absl::StatusCode code) {
  return absl::AsciiStrToLower(absl::StatusCodeToString(code));
}

const char* BodyName(proto::LeagueRequest::BodyCase body) {
  switch (body) {
    case proto::LeagueRequest::kRegisterCheckpoint:
      return "register_checkpoint";
    case proto::LeagueRequest::kSampleOpponent:
      return "sample_opponent";
    case proto::LeagueRequest::kReportResult:
      return "report_result";
    case proto::LeagueRequest::kGetCheckpoint:
      return "get_checkpoint";
    case proto::LeagueRequest::kListPool:
      return "list_pool";
    case proto::LeagueRequest::kLeaderboard:
      return "leaderboard";
    case proto::LeagueRequest::kStats:
      return "stats";
    case proto::LeagueRequest::BODY_NOT_SET:
      break;
  }
  return "none";
}

proto::LeagueReply ErrorReplyProto(uint64_t request_id,
                                   const absl::Status& status) {
  proto::LeagueReply reply;
  reply.set_version(kLeagueProtocolVersion);
  reply.set_request_id(request_id);
  *reply.mutable_error() = StatusToProto(status);
  return reply;
}

}  // namespace

absl::Status ServiceOptions::Validate() const {
  if (max_request_bytes <= 0 || max_chunk_bytes <= 0 || max_sample_count <= 0 ||
      max_reports_per_request <= 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("service limits must be > 0: max_request_bytes ",
                     max_request_bytes, ", max_chunk_bytes ", max_chunk_bytes,
                     ", max_sample_count ", max_sample_count,
                     ", max_reports_per_request ", max_reports_per_request));
  }
  return ValidateSamplerConfig(default_sampler);
}

struct LeagueService::Parsed {
  bool ok = false;
  proto::LeagueRequest request;
  proto::LeagueReply rejection;  // when !ok
  // For report requests: the reports, validated (outcomes known, count in
  // range). Per-report errors (unknown ids, a == b) come from the league.
  std::vector<Report> reports;
};

LeagueService::LeagueService(League* league, const ServiceOptions& options)
    : league_(league), options_(options), rng_(options.seed) {
  LUXRL_CHECK(league_ != nullptr);
  const absl::Status valid = options_.Validate();
  if (!valid.ok()) {
    std::fprintf(stderr, "LeagueService: %s\n", valid.ToString().c_str());
  }
  LUXRL_CHECK(valid.ok());
  start_micros_ = util::MonotonicMicros();
}

void LeagueService::Count(const std::string& name, int64_t delta) {
  counters_[name] += delta;
}

void LeagueService::Reject(const absl::Status& status) {
  Count(absl::StrCat("rejected.", ReasonName(status.code())));
  league_->CountRejectedRequest();
}

std::string LeagueService::ErrorReply(uint64_t request_id,
                                      const absl::Status& status) {
  return ErrorReplyProto(request_id, status).SerializeAsString();
}

LeagueService::Parsed LeagueService::Parse(std::string_view bytes) {
  Parsed parsed;
  auto reject = [&](const std::string& reason, uint64_t request_id,
                    const absl::Status& status) {
    Count(absl::StrCat("rejected.", reason));
    league_->CountRejectedRequest();
    parsed.rejection = ErrorReplyProto(request_id, status);
    return std::move(parsed);
  };
  if (static_cast<int64_t>(bytes.size()) > options_.max_request_bytes) {
    return reject("oversized", 0,
                  absl::ResourceExhaustedError(absl::StrCat(
                      "request of ", bytes.size(), " bytes exceeds the limit ",
                      options_.max_request_bytes)));
  }
  if (!parsed.request.ParseFromArray(bytes.data(),
                                     static_cast<int>(bytes.size()))) {
    return reject("malformed", 0,
                  absl::InvalidArgumentError(absl::StrCat(
                      "request of ", bytes.size(),
                      " bytes is not a luxrl.proto.LeagueRequest")));
  }
  const proto::LeagueRequest& request = parsed.request;
  if (request.version() != kLeagueProtocolVersion) {
    return reject("bad_version", request.request_id(),
                  absl::FailedPreconditionError(absl::StrCat(
                      "protocol version ", request.version(),
                      " is not supported; this server speaks version ",
                      kLeagueProtocolVersion)));
  }
  if (request.body_case() == proto::LeagueRequest::BODY_NOT_SET) {
    return reject("no_body", request.request_id(),
                  absl::InvalidArgumentError("request has no body"));
  }
  if (request.has_report_result()) {
    const auto& results = request.report_result().results();
    if (results.empty() || results.size() > options_.max_reports_per_request) {
      return reject(
          "invalid_argument", request.request_id(),
          absl::InvalidArgumentError(absl::StrCat(
              "a ReportResult holds 1..", options_.max_reports_per_request,
              " results, got ", results.size())));
    }
    parsed.reports.reserve(results.size());
    for (int i = 0; i < results.size(); ++i) {
      absl::StatusOr<Outcome> outcome = OutcomeFromProto(results[i].outcome());
      if (!outcome.ok()) {
        return reject("invalid_argument", request.request_id(),
                      absl::InvalidArgumentError(absl::StrCat(
                          "results[", i, "]: ", outcome.status().message())));
      }
      parsed.reports.push_back(
          Report{results[i].a(), results[i].b(), *outcome});
    }
  }
  parsed.ok = true;
  return parsed;
}

void LeagueService::HandleBatch(const std::vector<std::string_view>& requests,
                                const ReplySink& sink) {
  Count("batches");
  Count("batched_requests", static_cast<int64_t>(requests.size()));
  std::vector<Parsed> parsed;
  parsed.reserve(requests.size());
  for (std::string_view bytes : requests) parsed.push_back(Parse(bytes));

  std::vector<proto::LeagueReply> replies(requests.size());
  // Replies go to `sink` in order, each as soon as it and all before it are
  // final (a report's after its run's commit), and are freed right away.
  std::vector<bool> final(requests.size(), false);
  size_t next_out = 0;
  auto finish = [&](size_t i) {
    final[i] = true;
    for (; next_out < replies.size() && final[next_out]; ++next_out) {
      std::string bytes = replies[next_out].SerializeAsString();
      replies[next_out] = proto::LeagueReply();
      parsed[next_out] = Parsed();
      sink(next_out, std::move(bytes));
    }
  };
  // Indices of the pending run of report requests.
  std::vector<size_t> run;
  auto flush = [&] {
    if (run.empty()) return;
    std::vector<Report> all;
    for (size_t i : run) {
      all.insert(all.end(), parsed[i].reports.begin(), parsed[i].reports.end());
    }
    Count("commits");
    absl::StatusOr<std::vector<absl::Status>> statuses =
        league_->ReportResults(all);
    size_t next = 0;
    for (size_t i : run) {
      const proto::LeagueRequest& request = parsed[i].request;
      if (!statuses.ok()) {
        replies[i] = ErrorReplyProto(request.request_id(), statuses.status());
        Count(absl::StrCat("errors.", ReasonName(statuses.status().code())));
        continue;
      }
      proto::LeagueReply& reply = replies[i];
      reply.set_version(kLeagueProtocolVersion);
      reply.set_request_id(request.request_id());
      proto::ReportResultReply* body = reply.mutable_report_result();
      int32_t accepted = 0;
      for (size_t k = 0; k < parsed[i].reports.size(); ++k, ++next) {
        const absl::Status& status = (*statuses)[next];
        *body->add_results() = StatusToProto(status);
        if (status.ok()) ++accepted;
      }
      body->set_accepted(accepted);
      Count("reports.accepted", accepted);
      Count("reports.rejected",
            static_cast<int64_t>(parsed[i].reports.size()) - accepted);
    }
    const std::vector<size_t> done = std::move(run);
    run.clear();
    for (size_t i : done) finish(i);
  };

  for (size_t i = 0; i < parsed.size(); ++i) {
    if (!parsed[i].ok) {
      replies[i] = std::move(parsed[i].rejection);
      finish(i);
      continue;
    }
    Count(absl::StrCat("requests.", BodyName(parsed[i].request.body_case())));
    SeeClient(parsed[i].request.client());
    if (parsed[i].request.has_report_result()) {
      run.push_back(i);
      continue;
    }
    flush();
    replies[i] = HandleOne(parsed[i].request);
    finish(i);
  }
  flush();
}

std::vector<std::string> LeagueService::HandleBatch(
    const std::vector<std::string_view>& requests) {
  std::vector<std::string> out(requests.size());
  HandleBatch(requests, [&out](size_t i, std::string reply) {
    out[i] = std::move(reply);
  });
  return out;
}

std::string LeagueService::Handle(std::string_view request) {
  return std::move(HandleBatch({request}).front());
}

proto::LeagueReply LeagueService::HandleOne(
    const proto::LeagueRequest& request) {
  proto::LeagueReply reply;
  switch (request.body_case()) {
    case proto::LeagueRequest::kRegisterCheckpoint:
      reply = Register(request.register_checkpoint());
      break;
    case proto::LeagueRequest::kSampleOpponent:
      reply = Sample(request.sample_opponent());
      break;
    case proto::LeagueRequest::kGetCheckpoint:
      reply = GetCheckpoint(request.get_checkpoint());
      break;
    case proto::LeagueRequest::kListPool:
      reply = ListPool();
      break;
    case proto::LeagueRequest::kLeaderboard:
      reply = Leaderboard(request.leaderboard());
      break;
    case proto::LeagueRequest::kStats:
      reply = Stats(request.stats().brief());
      break;
    case proto::LeagueRequest::kReportResult:  // batched by HandleBatch
    case proto::LeagueRequest::BODY_NOT_SET:   // rejected by Parse
      LUXRL_CHECK(false);                      // unreachable: see the cases
  }
  reply.set_version(kLeagueProtocolVersion);
  reply.set_request_id(request.request_id());
  if (reply.has_error()) Reject(StatusFromProto(reply.error()));
  return reply;
}

proto::LeagueReply LeagueService::Register(
    const proto::RegisterCheckpointRequest& request) {
  auto fail = [](const absl::Status& status) {
    return ErrorReplyProto(0, status);
  };
  CheckpointInfo info;
  info.player_id = request.player_id();
  info.policy_version = request.policy_version();
  info.env_steps = request.env_steps();
  info.config_hash = request.config_hash();
  absl::StatusOr<int64_t> id;
  if (request.anchor()) {
    if (!request.has_anchor_rating()) {
      return fail(absl::InvalidArgumentError(
          "an anchor needs anchor_rating (its fixed rating)"));
    }
    if (request.has_initial_rating()) {
      return fail(absl::InvalidArgumentError(
          "an anchor takes anchor_rating, not initial_rating"));
    }
    absl::StatusOr<Rating> rating = RatingFromProto(
        request.anchor_rating(), league_->config().trueskill, "anchor_rating");
    if (!rating.ok()) return fail(rating.status());
    id = league_->AddAnchor(info, request.blob(), *rating);
  } else {
    if (request.has_anchor_rating()) {
      return fail(absl::InvalidArgumentError(
          "anchor_rating is only for anchors (set anchor)"));
    }
    std::optional<Rating> initial;
    if (request.has_initial_rating()) {
      absl::StatusOr<Rating> rating =
          RatingFromProto(request.initial_rating(), league_->config().trueskill,
                          "initial_rating");
      if (!rating.ok()) return fail(rating.status());
      initial = *rating;
    }
    id = league_->Register(info, request.blob(), initial);
  }
  if (!id.ok()) return fail(id.status());
  absl::StatusOr<Entry> entry = league_->Get(*id);
  LUXRL_CHECK(entry.ok());  // the id was just returned by the league
  proto::LeagueReply reply;
  reply.mutable_register_checkpoint()->set_id(*id);
  *reply.mutable_register_checkpoint()->mutable_entry() =
      EntryToProto(*entry, league_->config().trueskill);
  return reply;
}

proto::LeagueReply LeagueService::Sample(
    const proto::SampleOpponentRequest& request) {
  auto fail = [](const absl::Status& status) {
    return ErrorReplyProto(0, status);
  };
  if (request.count() < 1 || request.count() > options_.max_sample_count) {
    return fail(absl::InvalidArgumentError(
        absl::StrCat("count must be in 1..", options_.max_sample_count,
                     ", got ", request.count())));
  }
  SamplerConfig config = options_.default_sampler;
  if (!request.mixture().empty()) {
    absl::StatusOr<std::vector<MixtureComponent>> mixture =
        ParseMixture(request.mixture());
    if (!mixture.ok()) return fail(mixture.status());
    config.mixture = *std::move(mixture);
  }
  config.exclude_requester = !request.keep_requester();
  if (absl::Status valid = ValidateSamplerConfig(config); !valid.ok()) {
    return fail(valid);
  }
  if (league_->Candidates(request.include_anchors()).empty()) {
    return fail(absl::FailedPreconditionError(
        request.include_anchors()
            ? "the pool is empty: nothing to sample"
            : "the pool has no entries besides anchors: nothing to sample "
              "(set include_anchors to sample anchors)"));
  }
  Requester requester{-1, league_->config().trueskill.NewRating()};
  if (!request.has_requester_id() && request.has_requester_rating()) {
    absl::StatusOr<Rating> rating =
        RatingFromProto(request.requester_rating(), league_->config().trueskill,
                        "requester_rating");
    if (!rating.ok()) return fail(rating.status());
    requester.rating = *rating;
  }
  if (request.has_requester_id()) {
    if (absl::StatusOr<Entry> entry = league_->Get(request.requester_id());
        !entry.ok()) {
      return fail(entry.status());
    }
  }
  proto::LeagueReply reply;
  proto::SampleOpponentReply* body = reply.mutable_sample_opponent();
  for (int32_t k = 0; k < request.count(); ++k) {
    absl::StatusOr<SampledOpponent> sampled =
        request.has_requester_id()
            ? league_->SampleOpponentFor(config, request.requester_id(), rng_,
                                         request.include_anchors())
            : league_->SampleOpponent(config, requester, rng_,
                                      request.include_anchors());
    if (!sampled.ok()) return fail(sampled.status());
    proto::SampledEntryMsg* out = body->add_opponents();
    *out->mutable_entry() =
        EntryToProto(sampled->entry, league_->config().trueskill);
    out->set_component(static_cast<int32_t>(sampled->component));
  }
  return reply;
}

proto::LeagueReply LeagueService::GetCheckpoint(
    const proto::GetCheckpointRequest& request) {
  auto fail = [](const absl::Status& status) {
    return ErrorReplyProto(0, status);
  };
  absl::StatusOr<Entry> entry = league_->Get(request.id());
  if (!entry.ok()) return fail(entry.status());
  if (request.offset() < 0 || request.offset() > entry->blob_size) {
    return fail(absl::OutOfRangeError(
        absl::StrCat("offset ", request.offset(), " is outside the blob of ",
                     entry->blob_size, " bytes")));
  }
  if (request.max_bytes() < 0) {
    return fail(absl::InvalidArgumentError(
        absl::StrCat("max_bytes must be >= 0, got ", request.max_bytes())));
  }
  const int64_t limit =
      request.max_bytes() == 0
          ? options_.max_chunk_bytes
          : std::min<int64_t>(request.max_bytes(), options_.max_chunk_bytes);
  // Blobs are immutable per id (ids are never reused), so the last blob read
  // can serve the following chunks without reading and hashing it again.
  if (cached_blob_id_ != entry->id) {
    absl::StatusOr<std::string> blob = league_->ReadBlob(entry->id);
    if (!blob.ok()) return fail(blob.status());
    cached_blob_ = *std::move(blob);
    cached_blob_id_ = entry->id;
  }
  const int64_t length =
      std::min<int64_t>(limit, entry->blob_size - request.offset());
  proto::LeagueReply reply;
  proto::GetCheckpointReply* body = reply.mutable_get_checkpoint();
  *body->mutable_entry() = EntryToProto(*entry, league_->config().trueskill);
  body->set_offset(request.offset());
  body->set_total_size(entry->blob_size);
  body->set_data(cached_blob_.substr(request.offset(), length));
  return reply;
}

proto::LeagueReply LeagueService::ListPool() {
  proto::LeagueReply reply;
  reply.mutable_list_pool();  // an empty pool still has the body
  for (const Entry& entry : league_->List()) {
    *reply.mutable_list_pool()->add_entries() =
        EntryToProto(entry, league_->config().trueskill);
  }
  return reply;
}

proto::LeagueReply LeagueService::Leaderboard(
    const proto::LeaderboardRequest& request) {
  if (request.limit() < 0) {
    return ErrorReplyProto(
        0, absl::InvalidArgumentError(
               absl::StrCat("limit must be >= 0, got ", request.limit())));
  }
  int64_t newest_id = -1;
  int64_t newest_order = 0;
  for (const Entry& entry : league_->List()) {
    if (entry.anchor) continue;
    if (newest_id < 0 || entry.created_order > newest_order ||
        (entry.created_order == newest_order && entry.id > newest_id)) {
      newest_id = entry.id;
      newest_order = entry.created_order;
    }
  }
  proto::LeagueReply reply;
  proto::LeaderboardReply* body = reply.mutable_leaderboard();
  for (const Entry& entry : league_->Leaderboard()) {
    if (request.limit() > 0 && body->rows_size() >= request.limit()) break;
    proto::LeaderboardRow* row = body->add_rows();
    *row->mutable_entry() = EntryToProto(entry, league_->config().trueskill);
    row->set_newest_id(newest_id);
    row->set_win_rate_vs_newest(
        newest_id < 0 ? 0.5 : league_->payoff().WinRate(entry.id, newest_id));
  }
  return reply;
}

void LeagueService::SeeClient(const std::string& client) {
  // Names are the sender's word: bounded in length and number.
  constexpr size_t kMaxClientName = 64;
  constexpr size_t kMaxClientsSeen = 4096;
  if (client.empty() || client.size() > kMaxClientName) return;
  for (char ch : client) {
    if (!absl::ascii_isalnum(static_cast<unsigned char>(ch)) && ch != '-' &&
        ch != '_' && ch != '.') {
      return;  // shown as a counter name: one word
    }
  }
  const int64_t now = util::MonotonicMicros();
  client_seen_[client] = now;
  if (client_seen_.size() > kMaxClientsSeen) {
    auto oldest = client_seen_.begin();
    for (auto it = client_seen_.begin(); it != client_seen_.end(); ++it) {
      if (it->second < oldest->second) oldest = it;
    }
    client_seen_.erase(oldest);
  }
}

proto::LeagueReply LeagueService::Stats(bool brief) {
  proto::LeagueReply reply;
  proto::StatsReply* body = reply.mutable_stats();
  body->set_pool_size(static_cast<int64_t>(league_->size()));
  body->set_anchors(static_cast<int64_t>(league_->num_anchors()));
  body->set_next_id(league_->next_id());
  body->set_uptime_seconds((util::MonotonicMicros() - start_micros_) * 1e-6);
  body->set_league_folder(league_->folder());
  const LeagueConfig& config = league_->config();
  body->set_config(absl::StrCat(
      "pool_limit=", config.pool_limit,
      " eviction=", std::string(EvictionName(config.eviction)),
      " payoff_decay=", config.payoff_decay,
      " trueskill(mu=", config.trueskill.mu, " sigma=", config.trueskill.sigma,
      " beta=", config.trueskill.beta, " tau=", config.trueskill.tau,
      " draw_probability=", config.trueskill.draw_probability, ")"));
  const LeagueCounters& c = league_->counters();
  const RecoveryCounters& r = league_->recovery();
  const std::pair<const char*, int64_t> league_counters[] = {
      {"league.registered", c.registered},
      {"league.anchors_added", c.anchors_added},
      {"league.removed", c.removed},
      {"league.evicted", c.evicted},
      {"league.games_reported", c.games_reported},
      {"league.reports_rejected", c.reports_rejected},
      {"league.requests_rejected", c.requests_rejected},
      // What League::Open() repaired (league/league.h, RecoveryCounters).
      {"league.recovery.torn_tails_dropped", r.torn_tails_dropped},
      {"league.recovery.torn_tail_bytes_dropped", r.torn_tail_bytes_dropped},
      {"league.recovery.stale_journals_deleted", r.stale_journals_deleted},
      {"league.recovery.empty_journals_deleted", r.empty_journals_deleted},
      {"league.recovery.journals_moved_aside", r.journals_moved_aside},
  };
  for (const auto& [name, value] : league_counters) {
    proto::CounterMsg* counter = body->add_counters();
    counter->set_name(name);
    counter->set_value(value);
  }
  // Liveness: the clients heard from in the last minute, and for every
  // client heard from in the last hour the seconds since.
  constexpr int64_t kLiveMicros = 60'000'000;
  constexpr int64_t kShownMicros = 3600'000'000;
  const int64_t now = util::MonotonicMicros();
  int64_t live = 0;
  for (const auto& [client, seen] : client_seen_) {
    if (now - seen <= kLiveMicros) ++live;
  }
  proto::CounterMsg* live_counter = body->add_counters();
  live_counter->set_name("league.clients_live_60s");
  live_counter->set_value(live);
  for (const auto& [client, seen] : client_seen_) {
    if (brief || now - seen > kShownMicros) continue;
    proto::CounterMsg* counter = body->add_counters();
    counter->set_name(absl::StrCat("league.seconds_since.", client));
    counter->set_value((now - seen) / 1'000'000);
  }
  for (const auto& [name, value] : counters_) {
    proto::CounterMsg* counter = body->add_counters();
    counter->set_name(name);
    counter->set_value(value);
  }
  return reply;
}

}  // namespace luxrl::league
