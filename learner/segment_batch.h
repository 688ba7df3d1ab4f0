// The distributed learner's batches: replayed trajectory segments
// (common/trajectory/segment.h) packed into the RolloutStorage that
// LearnFromStorage (learner/ppo.h) takes, so that both trainers share one
// learning step.
//
// Layout: every learner side of a segment is a run of consecutive steps of
// one game. Runs fill the [T, N] storage column by column (column n holds
// rows 0..T-1 of the stream's steps n*T .. n*T+T-1), in the order they were
// added. A run that ends with its game is `done` at its last step; one that
// was cut (segment length, a new policy version) is `truncated` there and
// bootstrapped with V of the state after it; a run split by a column's end
// is truncated at row T-1 and bootstrapped with V of its next step (row 0 of
// the next column, or, at the batch's end, its first step left for the next
// batch). Fed segments of E games x T steps in game order, the storage is
// train_local's rollout of those games (the test checks the update).
//
// Thread-safety: one thread.
#ifndef LUXRL_LEARNER_SEGMENT_BATCH_H_
#define LUXRL_LEARNER_SEGMENT_BATCH_H_

#include <cstdint>
#include <deque>
#include <functional>
#include <vector>

#include "absl/status/status.h"
#include "common/rl/spec.h"
#include "common/trajectory/segment.h"
#include "learner/ppo.h"
#include "torch/torch.h"

namespace luxrl::learner {

class SegmentBatcher {
 public:
  struct Options {
    // The curriculum's dense-phase discounts; sparse steps use 1 and 1.
    double dense_gamma = 0.99;
    double dense_lambda = 0.95;
    // Every stored step's value recomputed with value_of (true) or the
    // actor's (false).
    bool recompute_values = true;
  };
  // V(s) [K] in the reward's scale for planes [K, C, H, W] (CPU float).
  using ValueFn = std::function<torch::Tensor(const torch::Tensor& obs)>;

  SegmentBatcher(const rl::Spec& spec, Options options);

  // Queues the learner-side runs of a replayed segment (player order).
  void Add(trajectory::ReplayedSegment&& segment);
  // Steps queued and not yet in a batch.
  int64_t pending_steps() const { return pending_; }

  // Fills all T x N steps of `storage` (T * N <= pending_steps(), else
  // FailedPrecondition) and its per-step discounts; the steps left over
  // stay queued. Returns next_value for LearnFromStorage (zeros: every
  // column's last step is done or truncated).
  absl::StatusOr<torch::Tensor> Fill(RolloutStorage& storage,
                                     const ValueFn& value_of);

 private:
  struct Run {
    std::vector<trajectory::ReplayedStep> steps;
    size_t next = 0;             // first step not yet in a batch
    std::vector<float> end_obs;  // the state after the run, when cut
  };

  const rl::Spec* spec_;
  Options options_;
  std::deque<Run> runs_;
  int64_t pending_ = 0;
};

}  // namespace luxrl::learner

#endif  // LUXRL_LEARNER_SEGMENT_BATCH_H_
