// An actor process (binary `actor`): plays env.num_envs games in a
// BatchedEnv with the learner's newest parameters on one side (batched CPU
// inference over all games) and league opponents on the other (batched per
// opponent checkpoint, actor/league_opponents.h), records the learner side
// as trajectory segments (common/rollout/segment_sink.h) and pushes them to
// the learner.
//
//   segments   PUSH, connected to cluster.segment_endpoint, at most
//              actor.send_high_water_mark queued: a slow learner makes the
//              actor wait (the time is counted as "blocked")
//   parameters SUB to cluster.parameter_endpoint, plus a DEALER to
//              cluster.parameter_request_endpoint for the current version
//              when the actor starts and whenever it has heard nothing for
//              a while; it never plays before it has the learner's weights
//
// A new version cuts the open segments (each segment has one policy
// version); a new run id drops the open segments and the old weights. The
// learner or league not being there yet (or gone) is waited out with
// backoff and said in the log; bad parameter messages are counted and
// logged. Stop() (SIGINT/SIGTERM) ends after the current step: the open
// segments are flushed and sent (for up to a few seconds), buffered results
// reported, and Run returns OK.
//
// Thread-safety: Run on one thread; Stop() from any thread or a signal
// handler.
#ifndef LUXRL_ACTOR_ACTOR_H_
#define LUXRL_ACTOR_ACTOR_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <ostream>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "proto/config.pb.h"

namespace luxrl::actor {

struct ActorOptions {
  proto::RunConfig config;
  uint64_t actor_id = 0;  // unique within the run: seeds and segment ids
  std::ostream* console = nullptr;  // status lines; nullptr = none
};

// What an actor did, cumulative.
struct ActorCounters {
  int64_t steps = 0;          // BatchedEnv steps (E game-steps each)
  int64_t games = 0;          // finished
  int64_t segments_sent = 0;
  int64_t bytes_sent = 0;
  int64_t versions = 0;       // parameter versions loaded
  int64_t bad_parameters = 0;  // parameter messages refused
  int64_t run_changes = 0;
  // The learner restarted (Parameters.learner_start changed) with an older
  // version than this actor held: its unsent segments were dropped.
  int64_t learner_rollbacks = 0;
  double blocked_seconds = 0;  // waiting for the learner to take segments
  int64_t evaluation_games = 0;  // results sent to the learner
  int64_t evaluation_rated = 0;  // of those, rated in the league
  int64_t policy_version = -1;
};

class Actor {
 public:
  // Validates the config and endpoints and connects (nothing needs to be
  // up yet).
  static absl::StatusOr<std::unique_ptr<Actor>> Create(
      const ActorOptions& options);
  ~Actor();

  // Plays until Stop() (or, with max_steps > 0, that many env steps).
  absl::Status Run(int64_t max_steps = 0);
  void Stop() { stop_.store(true); }

  ActorCounters counters() const;

 private:
  struct Impl;
  explicit Actor(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  std::atomic<bool> stop_{false};
};

}  // namespace luxrl::actor

#endif  // LUXRL_ACTOR_ACTOR_H_
