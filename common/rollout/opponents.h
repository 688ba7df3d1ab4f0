// Where a rollout's opponents come from: an OpponentSource picks the opponent
// of each new game, hands out its acting policy, and takes the results of
// finished games. Implementations: FixedOpponent (one policy for every game:
// baselines, tests), learner/pool_opponents.h (train_local's in-process
// league pool); a league-client source for actor processes follows the same
// interface.
//
// Thread-safety: used by one thread (the rollout's).
#ifndef LUXRL_COMMON_ROLLOUT_OPPONENTS_H_
#define LUXRL_COMMON_ROLLOUT_OPPONENTS_H_

#include <cstdint>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/rollout/policy.h"

namespace luxrl::rollout {

// A finished game's result from the learner side's point of view.
enum class GameOutcome { kWin, kDraw, kLoss };

struct GameResult {
  int64_t opponent = -1;  // the id Sample returned for that game
  GameOutcome outcome = GameOutcome::kDraw;
};

class OpponentSource {
 public:
  virtual ~OpponentSource() = default;
  // The opponent of a new game, as an id of this source.
  virtual absl::StatusOr<int64_t> Sample() = 0;
  // The policy of an id that Sample returned. The pointer stays valid at
  // least until Retain is called without that id.
  virtual absl::StatusOr<Policy*> PolicyOf(int64_t id) = 0;
  // Results of the games finished in one step (may be empty).
  virtual absl::Status Report(const std::vector<GameResult>& results) = 0;
  // The ids still playing; a source may drop cached policies of others.
  virtual void Retain(const std::vector<int64_t>& in_use) { (void)in_use; }
};

// Every game against one policy (id -1); results are counted, not kept.
class FixedOpponent final : public OpponentSource {
 public:
  explicit FixedOpponent(Policy* policy) : policy_(policy) {}
  absl::StatusOr<int64_t> Sample() override { return -1; }
  absl::StatusOr<Policy*> PolicyOf(int64_t id) override {
    if (id != -1) {
      return absl::NotFoundError("a fixed opponent has only id -1");
    }
    return policy_;
  }
  absl::Status Report(const std::vector<GameResult>& results) override {
    reported_ += static_cast<int64_t>(results.size());
    return absl::OkStatus();
  }
  int64_t reported() const { return reported_; }

 private:
  Policy* policy_;
  int64_t reported_ = 0;
};

}  // namespace luxrl::rollout

#endif  // LUXRL_COMMON_ROLLOUT_OPPONENTS_H_
