// An actor's opponents from a league_server (league/client.h), the
// networked twin of learner/pool_opponents.h: each new game draws one
// opponent for the learner's entry with the run's mixture; a drawn
// checkpoint is fetched once (size and SHA-256 checked) and kept as a
// NetPolicy; finished games are reported in batches as "learner's entry vs
// opponent".
//
// The league never fails the game loop: Sample returns -1 (`self_policy`,
// the learner's current net) when there is nothing to draw, the league does
// not answer, or the checkpoint does not fetch or load. After a transport
// error the source makes no call of its own for retry_after_seconds (Sample
// plays self at once; explicit Flush() and PolicyOf() still call). Unsent
// results wait in a bounded buffer (oldest dropped) for the next flush.
// Delivery is at least once: a report that timed out may still be applied
// (a slow league, ZeroMQ delivering late) and its retry counts it again;
// the protocol has no id to deduplicate. Failures are counted (Counters,
// last_error()); only a draw the league refuses as malformed
// (InvalidArgument) is returned as an error.
//
// PolicyOf(id) of an id Sample returned succeeds and stays valid until
// Retain without it; beyond max_cached, nets not in use are evicted least
// recently used first.
//
// Ownership: client and self_policy must outlive the source. Thread-safety:
// one thread (the rollout's).
#ifndef LUXRL_ACTOR_LEAGUE_OPPONENTS_H_
#define LUXRL_ACTOR_LEAGUE_OPPONENTS_H_

#include <cstdint>
#include <deque>
#include <functional>
#include <limits>
#include <map>
#include <memory>
#include <set>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/nn/model_shape.h"
#include "common/nn/policy_net.h"
#include "common/rollout/opponents.h"
#include "common/rollout/policy.h"
#include "league/client.h"
#include "league/records.h"

namespace luxrl::actor {

struct LeagueOpponentOptions {
  league::LeagueClient* client = nullptr;  // required; not owned
  // The run's self_play.mixture (league/sampling.h text form), sent with
  // every draw; empty = the server's default.
  std::string mixture;
  // Anchors may be scripted bots with no network; off by default.
  bool include_anchors = false;
  nn::ModelShape shape;  // of every opponent network
  bool sum_all_components = false;
  int report_batch = 64;               // 1..65536 results per request
  double report_every_seconds = 10.0;  // >= 0; see MaybeFlush
  int max_buffered = 10000;            // >= report_batch
  int max_cached = 16;                 // >= 1 opponent nets
  double retry_after_seconds = 5.0;    // >= 0; 0 = retry at once
  // After this long without a call MaybeFlush sends a heartbeat (a stats
  // request), so that the league knows the actor is there (league_ctl
  // stats) while its games are long. 0 = none.
  double heartbeat_seconds = 10.0;  // >= 0
  // Seconds on a monotonic clock; empty = util::MonotonicSeconds (tests
  // inject their own).
  std::function<double()> clock;
};

class LeagueOpponentSource final : public rollout::OpponentSource {
 public:
  struct Counters {
    int64_t samples = 0;           // Sample calls
    int64_t self_fallbacks = 0;    // of those, returned -1
    int64_t fetches = 0;           // checkpoints fetched (tried)
    int64_t fetch_errors = 0;      // fetches or weight loads that failed
    int64_t reported = 0;          // results the league accepted
    int64_t rejected = 0;          // results the league refused
    int64_t dropped = 0;           // results dropped from a full buffer
    int64_t unrated = 0;           // results vs -1 or the learner's entry
    int64_t transport_errors = 0;  // league calls with no usable answer
  };

  // InvalidArgument for a missing client or self_policy, a mixture that
  // does not parse, or a limit out of range.
  static absl::StatusOr<std::unique_ptr<LeagueOpponentSource>> Create(
      LeagueOpponentOptions options, rollout::Policy* self_policy);

  // The league entry that stands for the learner (its newest snapshot; -1 =
  // none yet): the requester of draws and side a of reports.
  void set_learner_entry(int64_t id) { learner_entry_ = id; }
  int64_t learner_entry() const { return learner_entry_; }

  // One draw for the learner entry, or -1 (see the top of this file).
  absl::StatusOr<int64_t> Sample() override;
  // -1 = self_policy; another id is fetched if not cached (its errors are
  // returned, counted).
  absl::StatusOr<rollout::Policy*> PolicyOf(int64_t id) override;
  // Buffers the rated results (a = the learner entry now) and flushes once
  // report_batch are buffered. Never fails: flush errors are counted.
  absl::Status Report(const std::vector<rollout::GameResult>& results) override;
  void Retain(const std::vector<int64_t>& in_use) override;

  // Sends every buffered result, report_batch per request. OK when all were
  // sent (refusals are counted, not errors); else the transport error, with
  // the unsent results kept.
  absl::Status Flush();
  // Flush() when the oldest buffered result waited report_every_seconds,
  // unless waiting out a transport error.
  void MaybeFlush();

  const Counters& counters() const { return counters_; }
  // The latest failure ("" when none), for logs.
  const std::string& last_error() const { return last_error_; }
  size_t buffered() const { return buffer_.size(); }
  size_t cached() const { return cache_.size(); }

 private:
  struct Cached {
    nn::PolicyNet net{nullptr};
    std::unique_ptr<rollout::NetPolicy> policy;
    uint64_t last_used = 0;
  };
  struct Pending {
    league::Report report;
    double since = 0;  // clock() when buffered
  };

  LeagueOpponentSource(LeagueOpponentOptions options,
                       rollout::Policy* self_policy);

  int64_t Self();
  bool WaitingToRetry() const;
  // Records a failed league call in last_error_ (and the retry wait for a
  // transport error).
  void NoteError(const std::string& what, const absl::Status& status);
  // The cached policy of `id`, fetched and loaded if needed; marks it in
  // use until the next Retain.
  absl::StatusOr<rollout::Policy*> Load(int64_t id);
  void EvictBeyondLimit();

  LeagueOpponentOptions options_;
  rollout::Policy* self_policy_;
  int64_t learner_entry_ = -1;
  std::map<int64_t, Cached> cache_;
  std::set<int64_t> in_use_;      // last Retain's ids + those handed out since
  std::set<int64_t> unloadable_;  // ids whose blob is no network of shape
  uint64_t use_tick_ = 0;
  std::deque<Pending> buffer_;
  // No league call on our own before this time.
  double retry_at_ = -std::numeric_limits<double>::infinity();
  double last_call_ = -std::numeric_limits<double>::infinity();
  Counters counters_;
  std::string last_error_;
};

}  // namespace luxrl::actor

#endif  // LUXRL_ACTOR_LEAGUE_OPPONENTS_H_
