// Data-parallel learner ranks' collectives: a thin adapter over LibTorch's
// c10d (TCPStore rendezvous + ProcessGroupGloo). c10 exceptions are caught
// here and returned as absl::Status, so callers never see one. CUDA tensors
// are staged through host memory (Gloo reduces on the CPU).
//
// Besides the collectives, the TCPStore carries small shared values (rank 0's
// start-up state, the ranks' endpoints) and a watchdog: every rank bumps a
// heartbeat counter in the store, and a rank whose counter stops moving, or
// a store that cannot be reached (rank 0 serves it), is reported by name; a
// rank that wants to stop posts a stop request the others' watchdogs see.
//
// Thread-safety: the collectives and shared values from one thread (the
// rank's update thread); RequestStop from any thread; the watchdog runs on
// its own thread with its own store connection and calls its callback there.
#ifndef LUXRL_LEARNER_COLLECTIVES_H_
#define LUXRL_LEARNER_COLLECTIVES_H_

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/config/rendezvous.h"
#include "learner/ppo.h"
#include "torch/torch.h"

namespace luxrl::learner {

class Collectives : public DataParallel {
 public:
  // Rank 0 serves the TCPStore at (master_addr, master_port); port 0 there
  // picks a free one, which `on_store_bound` (rank 0 only, may be empty)
  // receives before Connect waits for the other ranks. Connecting and every
  // collective time out after `timeout_ms` (Unavailable naming the
  // operation), so a peer that never comes or hangs stops the others instead
  // of hanging them; a peer that dies usually fails the next collective at
  // once (its connections close).
  static absl::StatusOr<std::unique_ptr<Collectives>> Connect(
      const config::Rendezvous& rendezvous, int timeout_ms,
      const std::function<void(int port)>& on_store_bound = {});
  ~Collectives() override;

  int rank() const;
  int world_size() const override;
  int store_port() const;

  // In place: every tensor becomes the mean over ranks (float or double
  // tensors of one dtype; one flat buffer, one collective).
  absl::Status AllReduceMean(std::vector<torch::Tensor>& tensors);
  // In place: rank 0's values everywhere.
  absl::Status Broadcast(std::vector<torch::Tensor>& tensors);
  // Every rank's `value`, indexed by rank.
  absl::StatusOr<std::vector<int64_t>> AllGather(int64_t value);

  // DataParallel.
  absl::Status AverageTensors(std::vector<torch::Tensor>& tensors) override {
    return AllReduceMean(tensors);
  }
  absl::StatusOr<int64_t> AgreeOnCount(int64_t count) override;

  // A value in the store under `key` (namespaced); Get waits for it up to
  // the timeout.
  absl::Status SetShared(const std::string& key, const std::string& value);
  absl::StatusOr<std::string> GetShared(const std::string& key);

  enum class WatchdogEvent { kStopRequested, kPeerLost };
  // Starts the watchdog (once): heartbeats every `interval_seconds`; calls
  // `on_event` once with kStopRequested when some rank called RequestStop,
  // and once with kPeerLost and a message naming the rank when a peer's
  // heartbeat has not moved for `peer_timeout_seconds` or the store is
  // unreachable. From then on the collectives fail at once with that
  // message. A collective still running `peer_timeout_seconds` after the
  // verdict is stuck (a hung peer keeps its connections open, and Gloo
  // cannot cancel a collective): `on_stuck` gets the message; empty, it
  // writes it to stderr and ends the process with exit code 1 (what a
  // launcher restarts from the last checkpoint). StopWatchdog (or the
  // destructor) joins it.
  void StartWatchdog(
      double interval_seconds, double peer_timeout_seconds,
      std::function<void(WatchdogEvent, const std::string&)> on_event,
      std::function<void(const std::string&)> on_stuck = {});
  void StopWatchdog();
  // Asks every rank to stop: the watchdog posts the request within one
  // interval (idempotent; needs StartWatchdog).
  void RequestStop();

 private:
  struct Impl;
  explicit Collectives(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace luxrl::learner

#endif  // LUXRL_LEARNER_COLLECTIVES_H_
