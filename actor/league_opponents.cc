#include "actor/league_opponents.h"

#include <algorithm>
#include <cmath>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/util/clock.h"
#include "league/sampling.h"
#include "proto/league.pb.h"

namespace luxrl::actor {
namespace {

// The league's largest ReportResult (league/service.h's default
// max_reports_per_request).
constexpr int kMaxReportBatch = 65536;

league::Outcome ToLeague(rollout::GameOutcome outcome) {
  using rollout::GameOutcome;
  return outcome == GameOutcome::kWin    ? league::Outcome::kWin
         : outcome == GameOutcome::kLoss ? league::Outcome::kLoss
                                         : league::Outcome::kDraw;
}

// A call that got no usable answer (the league away or slow, a reply out of
// step, the server's own IO trouble): worth retrying later. Every other code
// is the league's considered answer to this request.
bool IsTransport(absl::StatusCode code) {
  switch (code) {
    case absl::StatusCode::kDeadlineExceeded:
    case absl::StatusCode::kUnavailable:
    case absl::StatusCode::kInternal:
    case absl::StatusCode::kCancelled:
    case absl::StatusCode::kAborted:
    case absl::StatusCode::kUnknown:
      return true;
    default:
      return false;
  }
}

bool NonNegative(double x) { return std::isfinite(x) && x >= 0; }

}  // namespace

absl::StatusOr<std::unique_ptr<LeagueOpponentSource>>
LeagueOpponentSource::Create(LeagueOpponentOptions options,
                             rollout::Policy* self_policy) {
  if (options.client == nullptr || self_policy == nullptr) {
    return absl::InvalidArgumentError(
        "a league opponent source needs a client and the learner's policy");
  }
  if (options.report_batch < 1 || options.report_batch > kMaxReportBatch) {
    return absl::InvalidArgumentError(
        absl::StrCat("report_batch must be in 1..", kMaxReportBatch, ", got ",
                     options.report_batch));
  }
  if (options.max_buffered < options.report_batch) {
    return absl::InvalidArgumentError(absl::StrCat(
        "max_buffered (", options.max_buffered,
        ") must be at least report_batch (", options.report_batch, ")"));
  }
  if (options.max_cached < 1) {
    return absl::InvalidArgumentError(
        absl::StrCat("max_cached must be >= 1, got ", options.max_cached));
  }
  if (!NonNegative(options.report_every_seconds) ||
      !NonNegative(options.retry_after_seconds) ||
      !NonNegative(options.heartbeat_seconds)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "report_every_seconds (", options.report_every_seconds,
        "), retry_after_seconds (", options.retry_after_seconds,
        ") and heartbeat_seconds (", options.heartbeat_seconds,
        ") must be finite and >= 0"));
  }
  if (!options.mixture.empty()) {
    if (absl::Status parsed = league::ParseMixture(options.mixture).status();
        !parsed.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("mixture: ", parsed.message()));
    }
  }
  if (!options.clock) options.clock = util::MonotonicSeconds;
  return std::unique_ptr<LeagueOpponentSource>(
      new LeagueOpponentSource(std::move(options), self_policy));
}

LeagueOpponentSource::LeagueOpponentSource(LeagueOpponentOptions options,
                                           rollout::Policy* self_policy)
    : options_(std::move(options)), self_policy_(self_policy) {}

int64_t LeagueOpponentSource::Self() {
  ++counters_.self_fallbacks;
  return -1;
}

bool LeagueOpponentSource::WaitingToRetry() const {
  return options_.clock() < retry_at_;
}

void LeagueOpponentSource::NoteError(const std::string& what,
                                     const absl::Status& status) {
  last_error_ = absl::StrCat(what, ": ", status.ToString());
  if (IsTransport(status.code())) {
    ++counters_.transport_errors;
    retry_at_ = options_.clock() + options_.retry_after_seconds;
  }
}

absl::StatusOr<int64_t> LeagueOpponentSource::Sample() {
  ++counters_.samples;
  if (learner_entry_ < 0 || WaitingToRetry()) return Self();
  proto::SampleOpponentRequest request;
  request.set_requester_id(learner_entry_);
  request.set_mixture(options_.mixture);
  request.set_count(1);
  request.set_include_anchors(options_.include_anchors);
  // The learner's newest snapshot is the paper's "latest self" and stays
  // eligible, as in learner/pool_opponents.h.
  request.set_keep_requester(true);
  absl::StatusOr<std::vector<proto::SampledEntryMsg>> sampled =
      options_.client->Sample(request);
  last_call_ = options_.clock();
  if (!sampled.ok()) {
    // Our request is malformed (e.g. a mixture the server refuses): playing
    // self forever would hide it.
    if (sampled.status().code() == absl::StatusCode::kInvalidArgument) {
      return absl::InvalidArgumentError(
          absl::StrCat("the league refuses the opponent draw: ",
                       sampled.status().message()));
    }
    // NotFound / FailedPrecondition: nothing to draw (unknown requester,
    // empty pool); the rest: the league is not there.
    NoteError("SampleOpponent", sampled.status());
    return Self();
  }
  if (sampled->size() != 1 || (*sampled)[0].entry().id() < 0) {
    NoteError("SampleOpponent",
              absl::InternalError(absl::StrCat(
                  "the league answered ", sampled->size(),
                  " opponents (or a negative id) for a draw of one")));
    return Self();
  }
  const int64_t id = (*sampled)[0].entry().id();
  if (!Load(id).ok()) return Self();
  return id;
}

absl::StatusOr<rollout::Policy*> LeagueOpponentSource::PolicyOf(int64_t id) {
  if (id == -1) return self_policy_;
  if (id < 0) {
    return absl::NotFoundError(absl::StrCat("no opponent with id ", id));
  }
  return Load(id);
}

absl::StatusOr<rollout::Policy*> LeagueOpponentSource::Load(int64_t id) {
  if (auto it = cache_.find(id); it != cache_.end()) {
    it->second.last_used = ++use_tick_;
    in_use_.insert(id);
    return it->second.policy.get();
  }
  if (unloadable_.count(id) != 0) {
    return absl::FailedPreconditionError(
        absl::StrCat("checkpoint ", id, " is not a network of ",
                     options_.shape.ToString(), " (see the earlier error)"));
  }
  ++counters_.fetches;
  const std::string what = absl::StrCat("GetCheckpoint ", id);
  absl::StatusOr<std::string> blob = options_.client->GetCheckpoint(id);
  last_call_ = options_.clock();
  if (!blob.ok()) {
    ++counters_.fetch_errors;
    NoteError(what, blob.status());
    return blob.status();
  }
  Cached cached;
  cached.net = nn::PolicyNet(options_.shape);
  if (absl::Status loaded = nn::DeserializeWeights(cached.net, *blob);
      !loaded.ok()) {
    // Ids are never reused: this blob will not load next time either.
    ++counters_.fetch_errors;
    unloadable_.insert(id);
    NoteError(what, loaded);
    return loaded;
  }
  cached.net->eval();
  cached.policy = std::make_unique<rollout::NetPolicy>(
      cached.net, options_.sum_all_components,
      rollout::NetPolicy::ValueTransform{}, absl::StrCat("league:", id));
  cached.last_used = ++use_tick_;
  rollout::Policy* policy = cached.policy.get();
  cache_.emplace(id, std::move(cached));
  in_use_.insert(id);
  EvictBeyondLimit();
  return policy;
}

void LeagueOpponentSource::Retain(const std::vector<int64_t>& in_use) {
  in_use_ = std::set<int64_t>(in_use.begin(), in_use.end());
  EvictBeyondLimit();
}

void LeagueOpponentSource::EvictBeyondLimit() {
  while (cache_.size() > static_cast<size_t>(options_.max_cached)) {
    auto oldest = cache_.end();
    for (auto it = cache_.begin(); it != cache_.end(); ++it) {
      if (in_use_.count(it->first) != 0) continue;
      if (oldest == cache_.end() ||
          it->second.last_used < oldest->second.last_used) {
        oldest = it;
      }
    }
    if (oldest == cache_.end()) return;  // all in use
    cache_.erase(oldest);
  }
}

absl::Status LeagueOpponentSource::Report(
    const std::vector<rollout::GameResult>& results) {
  for (const rollout::GameResult& r : results) {
    if (learner_entry_ < 0 || r.opponent < 0 || r.opponent == learner_entry_) {
      ++counters_.unrated;
      continue;
    }
    if (buffer_.size() >= static_cast<size_t>(options_.max_buffered)) {
      buffer_.pop_front();
      ++counters_.dropped;
    }
    buffer_.push_back(
        {{learner_entry_, r.opponent, ToLeague(r.outcome)}, options_.clock()});
  }
  if (buffer_.size() >= static_cast<size_t>(options_.report_batch) &&
      !WaitingToRetry()) {
    Flush().IgnoreError();  // counted; the results stay buffered
  }
  return absl::OkStatus();
}

void LeagueOpponentSource::MaybeFlush() {
  if (WaitingToRetry()) return;
  if (buffer_.empty()) {
    if (options_.heartbeat_seconds > 0 &&
        options_.clock() - last_call_ >= options_.heartbeat_seconds) {
      const absl::StatusOr<proto::StatsReply> stats =
          options_.client->Stats(/*brief=*/true);
      last_call_ = options_.clock();
      if (!stats.ok()) NoteError("heartbeat", stats.status());
    }
    return;
  }
  if (options_.clock() - buffer_.front().since <
      options_.report_every_seconds) {
    return;
  }
  Flush().IgnoreError();  // counted; the results stay buffered
}

absl::Status LeagueOpponentSource::Flush() {
  while (!buffer_.empty()) {
    const size_t n =
        std::min(buffer_.size(), static_cast<size_t>(options_.report_batch));
    std::vector<league::Report> chunk;
    chunk.reserve(n);
    for (size_t i = 0; i < n; ++i) chunk.push_back(buffer_[i].report);
    absl::StatusOr<std::vector<absl::Status>> statuses =
        options_.client->Report(chunk);
    last_call_ = options_.clock();
    if (!statuses.ok() && IsTransport(statuses.status().code())) {
      NoteError("ReportResult", statuses.status());
      return statuses.status();
    }
    if (!statuses.ok()) {
      // Refused as a whole (too many or too big, another protocol version):
      // it would be refused again.
      NoteError("ReportResult", statuses.status());
      counters_.rejected += static_cast<int64_t>(n);
    } else {
      for (const absl::Status& status : *statuses) {
        ++(status.ok() ? counters_.reported : counters_.rejected);
      }
    }
    buffer_.erase(buffer_.begin(), buffer_.begin() + static_cast<long>(n));
  }
  return absl::OkStatus();
}

}  // namespace luxrl::actor
