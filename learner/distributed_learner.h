// The distributed learner (binary `learner`): takes trajectory segments from
// actor processes over ZeroMQ, replays them (lockstep replay, common/
// trajectory/segment.h) into batches (learner/segment_batch.h), and runs the
// same learning step as train_local (LearnFromStorage, learner/ppo.h).
//
//   segments   PULL, bound at cluster.segment_endpoint; one proto::Segment
//              per message
//   parameters PUB, bound at cluster.parameter_endpoint; every new policy
//              version as one multipart message of proto::Parameters chunks
//   requests   ROUTER, bound at cluster.parameter_request_endpoint; a
//              proto::ParametersRequest is answered with the current
//              version's chunks (an empty reply before the first)
//
// A background thread owns the PULL and ROUTER sockets: it parses segments,
// drops (and counts by reason) those of another protocol, run or model and
// those too old (learner.max_policy_lag), and queues at most
// learner.queue_segments; with the queue full it stops reading, so ZeroMQ's
// high-water marks make the actors wait. The update thread (Run) replays
// queued segments (dropping those that do not replay to their end hash),
// and once it holds ppo.num_steps x env.num_envs learner steps updates the
// network, publishes the new version, registers a snapshot with the league
// service every self_play.snapshot_every_updates (after writing the
// checkpoint of that update) and checkpoints every
// logging.checkpoint_every_updates. Outputs under logging.run_dir:
// learner.endpoints (the bound endpoints, key=value lines), metrics.csv,
// config.textproto, checkpoints/ (with the run id, kept across --resume).
//
// Data-parallel ranks (options.rendezvous.world_size W > 1): every rank binds
// its own segment endpoint (a non-zero port P becomes P + local_rank), takes
// its own actors' segments and runs the same update, with gradients and
// value statistics averaged over the ranks each minibatch
// (learner/collectives.h), so the replicas stay identical (checked by a
// weight checksum every learner.weight_check_every_updates). Rank 0 serves
// the rendezvous store (master_port 0: a free port, written to
// <run_dir>/learner.rendezvous), sends its start-up state (fresh or resumed
// from its checkpoint) to the others, binds the parameter endpoints,
// registers snapshots, writes checkpoints and learner.endpoints (with every
// rank's segment endpoint); ranks r > 0 keep their files in
// <run_dir>/rank<r>/. A stop (signal, time limit) on any rank stops all at
// the same update; a rank that dies or hangs makes the others fail within
// learner.peer_timeout_seconds (twice that when a collective is stuck with
// a hung rank: then the process exits with code 1, see
// Collectives::StartWatchdog) with an error naming it.
//
// Thread-safety: Run on one thread; Stop() from any thread or a signal
// handler (it sets an atomic flag).
#ifndef LUXRL_LEARNER_DISTRIBUTED_LEARNER_H_
#define LUXRL_LEARNER_DISTRIBUTED_LEARNER_H_

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <ostream>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/config/rendezvous.h"
#include "common/nn/policy_net.h"
#include "common/util/file_system.h"
#include "learner/checkpoint.h"
#include "proto/config.pb.h"

namespace luxrl::learner {

struct LearnerEndpoints {
  // This rank's segment endpoint; rank 0 binds the other two.
  std::string segments, parameters, parameter_requests;
  // Every rank's segment endpoint by rank (rank 0 only; {segments} for one
  // rank).
  std::vector<std::string> all_segments;
};

struct DistributedLearnerOptions {
  proto::RunConfig config;
  bool resume = false;
  // This process as rank r of W data-parallel ranks (see below).
  config::Rendezvous rendezvous;
  std::ostream* console = nullptr;  // progress lines; nullptr = none
  util::FileSystem* file_system = nullptr;  // nullptr: util::PosixFileSystem()
};

// Cumulative counts of the learner's intake.
struct IntakeCounters {
  int64_t received = 0;  // messages read from the segment socket
  int64_t accepted = 0;  // segments that went into a batch
  int64_t queued = 0;    // segments waiting for the update thread now
  std::map<std::string, int64_t> dropped;  // by reason
  int64_t parameter_requests = 0;
  int64_t bad_requests = 0;
  int64_t evaluation_games = 0;  // evaluation results taken (rank 0)
};

class DistributedLearner {
 public:
  // Validates the config, binds the sockets (errors name the endpoint),
  // restores the newest checkpoint with `resume`, connects to the league
  // (league.endpoint; it need not be up yet) and starts the intake thread.
  static absl::StatusOr<std::unique_ptr<DistributedLearner>> Create(
      const DistributedLearnerOptions& options);
  ~DistributedLearner();

  // Updates until a limit of the config (max_updates, total_env_steps,
  // max_minutes) or Stop(), then writes a final checkpoint.
  absl::Status Run();
  // Exactly n more updates (waits for data; returns Cancelled on Stop).
  absl::Status RunUpdates(int n);
  void Stop() { stop_.store(true); }

  const LearnerEndpoints& endpoints() const;
  uint64_t run_id() const;
  // This start's random id (Parameters.learner_start; rank 0's on every
  // rank).
  uint64_t learner_start() const;
  const TrainerState& state() const;
  IntakeCounters counters() const;
  nn::PolicyNet& net();

 private:
  struct Impl;
  explicit DistributedLearner(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
  std::atomic<bool> stop_{false};
};

}  // namespace luxrl::learner

#endif  // LUXRL_LEARNER_DISTRIBUTED_LEARNER_H_
