// Trajectory segments for lockstep replay (proto/trajectory.proto): an actor
// records up to T steps of one game as a snapshot of the game plus both
// players' packed choices and the learner sides' log-probabilities and
// values; the learner replays them through the same engine and rl code and
// gets, bit for bit, the planes, masks, rewards and dones the actor saw.
//
// Torch-free (actors and learner both use it). Thread-safety: a recorder is
// one game, one thread; ReplaySegment is a function of its arguments.
#ifndef LUXRL_COMMON_TRAJECTORY_SEGMENT_H_
#define LUXRL_COMMON_TRAJECTORY_SEGMENT_H_

#include <array>
#include <optional>
#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/statusor.h"
#include "common/lux/game.h"
#include "common/rl/choice_codec.h"
#include "common/rl/game_step.h"
#include "common/rl/spec.h"
#include "proto/trajectory.pb.h"

namespace luxrl::trajectory {

inline constexpr uint32_t kTrajectoryProtocolVersion = 1;

// What identifies a segment (the proto's header fields).
struct SegmentHeader {
  uint64_t run_id = 0;
  uint64_t actor_id = 0;
  uint64_t sequence = 0;
  uint64_t game_id = 0;
  int64_t map_seed = -1;
  uint32_t segment_index = 0;
  uint32_t learner_sides = 0;  // bit p: the learner played player p
  int64_t opponent_id = -1;
  int64_t policy_version = 0;
  std::string model_fingerprint;
  uint64_t learner_start = 0;  // Parameters.learner_start of the weights
};

// Number of learner sides in a learner_sides mask (0 when invalid).
int LearnerSideCount(uint32_t learner_sides);

class SegmentRecorder {
 public:
  // Starts a segment at `game`'s current state (a main-phase state).
  SegmentRecorder(const rl::Spec& spec, const SegmentHeader& header,
                  const lux::Game& game);

  // One step, before it is applied to the game: both players' per-cell
  // choices (as given to BatchedEnv::Step), the phase it is stepped in, and
  // per learner side (player 0 first) the behaviour log-prob and value.
  // Steps of one segment go dense then sparse, never back.
  void AddStep(const lux::Game& game,
               const std::array<const rl::RobotChoice*, 2>& robot,
               const std::array<const int8_t*, 2>& factory, bool sparse,
               const std::vector<float>& log_probs,
               const std::vector<float>& values);

  int steps() const { return steps_; }

  // The segment, ending at `game` (the state after the last step); `end`
  // when the game is over.
  proto::Segment Finish(const lux::Game& game, const proto::GameEnd* end);

 private:
  const rl::Spec* spec_;
  proto::Segment segment_;
  rl::ChoiceWriter choices_;
  int steps_ = 0;
  int dense_steps_ = 0;
  bool saw_sparse_ = false;
};

// Why a segment was refused (one counter each on the learner).
enum class RejectReason {
  kNone,
  kProtocolVersion,
  kRunId,
  kFingerprint,
  kMalformed,   // sizes, sides, counts, choice stream
  kBadState,    // the snapshot
  kEndHash,     // the replay ended elsewhere than the actor's game
};
std::string_view RejectReasonName(RejectReason reason);

// One replayed step for one learner side.
struct ReplayedStep {
  int player = 0;
  std::vector<float> obs;            // spec.obs_floats()
  std::vector<uint32_t> robot_mask;  // num_cells
  std::vector<uint8_t> factory_mask;
  std::vector<rl::RobotChoice> robot;  // num_cells; NOOP off the player's cells
  std::vector<int8_t> factory;
  float log_prob = 0, value = 0;  // the actor's
  float reward = 0;               // after the step
  bool done = false;              // the game ended with this step
  bool sparse = false;
};

struct ReplayedSegment {
  // Step-major: steps[t * sides + k] is learner side k (player order) of
  // step t.
  std::vector<ReplayedStep> steps;
  int num_steps = 0;
  int sides = 0;
  std::optional<lux::Game> end_game;  // the state after the last step
  // When the game goes on after the segment: each learner side's planes of
  // that state (for bootstrapping), in player order; empty when it ended.
  std::vector<std::vector<float>> end_obs;
};

struct ReplayExpectations {
  uint64_t run_id = 0;
  std::string model_fingerprint;
  // Longest segment accepted: the replay holds every step's planes (about
  // 180 KB per learner side-step on 48x48), so this bounds its memory.
  int max_steps = 256;
};

// Validates and replays `segment`. On refusal `reason` (when not null) says
// why and the status explains it.
absl::StatusOr<ReplayedSegment> ReplaySegment(
    const proto::Segment& segment, const rl::Spec& spec,
    const rl::GameStepOptions& options, const lux::EnvConfig& config,
    const ReplayExpectations& expect, RejectReason* reason = nullptr);

}  // namespace luxrl::trajectory

#endif  // LUXRL_COMMON_TRAJECTORY_SEGMENT_H_
