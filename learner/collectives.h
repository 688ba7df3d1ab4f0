// Data-parallel learner ranks' collectives: a thin adapter over LibTorch's
// c10d (TCPStore rendezvous + ProcessGroupGloo on CPU). c10 exceptions are
// caught here and returned as absl::Status, so callers never see one.
//
// Thread-safety: one thread per Collectives (the rank's update thread).
#ifndef LUXRL_LEARNER_COLLECTIVES_H_
#define LUXRL_LEARNER_COLLECTIVES_H_

#include <functional>
#include <memory>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/config/rendezvous.h"
#include "torch/torch.h"

namespace luxrl::learner {

class Collectives {
 public:
  // Rank 0 serves the TCPStore at (master_addr, master_port); port 0 there
  // picks a free one, which `on_store_bound` (rank 0 only, may be empty)
  // receives before Connect waits for the other ranks. Every collective times out after `timeout_ms`
  // (DeadlineExceeded / Unavailable naming the operation), so a dead peer
  // stops the others instead of hanging them.
  static absl::StatusOr<std::unique_ptr<Collectives>> Connect(
      const config::Rendezvous& rendezvous, int timeout_ms,
      const std::function<void(int port)>& on_store_bound = {});
  ~Collectives();

  int rank() const;
  int world_size() const;
  int store_port() const;

  // In place: every tensor becomes the mean over ranks (CPU float tensors).
  absl::Status AllReduceMean(std::vector<torch::Tensor>& tensors);
  // In place: rank 0's values everywhere.
  absl::Status Broadcast(std::vector<torch::Tensor>& tensors);

 private:
  struct Impl;
  explicit Collectives(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

}  // namespace luxrl::learner

#endif  // LUXRL_LEARNER_COLLECTIVES_H_
