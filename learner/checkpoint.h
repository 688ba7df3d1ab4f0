// Training checkpoints: model weights (Python-readable, see
// common/nn/policy_net.h), optimizer state and the trainer's counters, kept
// under <dir>/ckpt-<update>/ and published atomically: the folder is written
// as ckpt-<update>.tmp (every file fsync'ed), renamed, and only then the
// pointer file <dir>/LATEST is replaced (temp + fsync + rename). A crash at
// any point leaves LATEST naming a complete checkpoint (or none yet).
//
// Thread-safety: none (the trainer's thread).
#ifndef LUXRL_LEARNER_CHECKPOINT_H_
#define LUXRL_LEARNER_CHECKPOINT_H_

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "common/nn/policy_net.h"
#include "common/util/file_system.h"
#include "learner/ppo.h"
#include "torch/torch.h"

namespace luxrl::learner {

// What a resumed run needs besides weights and optimizer.
struct TrainerState {
  int64_t update = 0;               // updates done
  int64_t env_steps = 0;            // game-steps played by the learner side
  int64_t episodes = 0;             // finished games
  int64_t latest_snapshot_id = -1;  // league id of the newest snapshot
  int64_t snapshots = 0;            // snapshots registered
  std::string model_fingerprint;    // config::ModelFingerprint
  std::string config_hash;          // config::ConfigHash (informational)
  // Value normalisation statistics (zeros when ppo.value_norm is off).
  ValueNormalizer::Moments value_norm;

  bool operator==(const TrainerState& other) const;
};

// Writes a checkpoint for state.update and points LATEST at it; keeps the
// newest `keep` (>= 1) checkpoint folders and deletes older ones. IO errors
// name the path; on error LATEST still names the previous checkpoint.
// `file_system` (not owned; nullptr: util::PosixFileSystem()) does all IO.
absl::Status WriteCheckpoint(const std::string& dir, nn::PolicyNet& net,
                             torch::optim::Optimizer& optimizer,
                             const TrainerState& state, int keep = 3,
                             util::FileSystem* file_system = nullptr);

// Loads the checkpoint LATEST names into `net` and `optimizer` and returns
// its state. NotFound when there is none; FailedPrecondition when its model
// fingerprint differs from `expected_fingerprint` (naming both); DataLoss
// for unreadable files. `file_system` as for WriteCheckpoint.
absl::StatusOr<TrainerState> ReadLatestCheckpoint(
    const std::string& dir, nn::PolicyNet& net,
    torch::optim::Optimizer& optimizer, const std::string& expected_fingerprint,
    util::FileSystem* file_system = nullptr);

}  // namespace luxrl::learner

#endif  // LUXRL_LEARNER_CHECKPOINT_H_
