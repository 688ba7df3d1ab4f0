// Training checkpoints: model weights (Python-readable, see
// common/nn/policy_net.h), optimizer state and the trainer's counters, kept
// under <dir>/ckpt-<update>/ and published atomically: the folder is written
// as ckpt-<update>.tmp (every file fsync'ed), renamed, and only then the
// pointer file <dir>/LATEST is replaced (temp + fsync + rename). A crash at
// any point leaves LATEST naming a complete checkpoint (or none yet).
//
// Integrity: each checkpoint folder has a MANIFEST (JSON: every file's size
// and CRC-32), written last; a checkpoint is used only when every file
// matches it. Reading takes the one LATEST names; when LATEST is missing,
// unreadable, dangling or names a damaged checkpoint, the newest intact
// ckpt-* folder is used instead and the reason is reported.
//
// Thread-safety: none (the trainer's thread).
#ifndef LUXRL_LEARNER_CHECKPOINT_H_
#define LUXRL_LEARNER_CHECKPOINT_H_

#include <cstdint>
#include <string>
#include <vector>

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
  // The distributed run's id (learner picks it at the start, keeps it on
  // --resume; 0 for train_local).
  uint64_t run_id = 0;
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

// Whether `dir` holds anything ReadLatestCheckpoint would try: a LATEST file
// or a ckpt-* folder (intact or not).
bool HasCheckpoint(const std::string& dir,
                   util::FileSystem* file_system = nullptr);

// What ReadLatestCheckpoint loaded.
struct LoadedCheckpoint {
  TrainerState state;
  std::string path;  // the checkpoint folder used
  // Why the checkpoint LATEST names (and any newer one) was not used, one
  // line each; empty when LATEST named an intact checkpoint.
  std::vector<std::string> skipped;
};

// Loads the newest intact checkpoint (see above) into `net` and `optimizer`.
// NotFound when there is no checkpoint at all; DataLoss, listing each
// checkpoint and what is wrong with it, when none is intact;
// FailedPrecondition when the chosen checkpoint's model fingerprint differs
// from `expected_fingerprint` (naming both; no fallback: that is a config
// mismatch, not damage). `file_system` as for WriteCheckpoint.
absl::StatusOr<LoadedCheckpoint> ReadLatestCheckpoint(
    const std::string& dir, nn::PolicyNet& net,
    torch::optim::Optimizer& optimizer, const std::string& expected_fingerprint,
    util::FileSystem* file_system = nullptr);

// A checkpoint as one byte string (what a learner rank sends the others at
// start-up: its fresh or resumed weights, optimizer state and counters), with
// each part's size and CRC-32 inside. DecodeCheckpointBytes loads it into
// `net` and `optimizer`: DataLoss for damaged or truncated bytes,
// FailedPrecondition for another model's fingerprint (as above).
absl::StatusOr<std::string> EncodeCheckpointBytes(
    nn::PolicyNet& net, torch::optim::Optimizer& optimizer,
    const TrainerState& state);
absl::StatusOr<TrainerState> DecodeCheckpointBytes(
    const std::string& bytes, nn::PolicyNet& net,
    torch::optim::Optimizer& optimizer,
    const std::string& expected_fingerprint);

}  // namespace luxrl::learner

#endif  // LUXRL_LEARNER_CHECKPOINT_H_
