// Records the learner side of every game of a rollout as trajectory segments
// (common/trajectory/segment.h) for lockstep replay on the learner: a
// segment starts at a game's state before a step and ends after
// segment_steps steps, at the game's end (carrying the outcome), or at
// Flush (the actor is about to change policy version or stop). Finished
// segments go to the emit callback, in the order they end.
//
// Ownership: the env passed to BeforeStep must stay alive and unchanged
// until the matching Record. Thread-safety: one thread (the rollout's).
#ifndef LUXRL_COMMON_ROLLOUT_SEGMENT_SINK_H_
#define LUXRL_COMMON_ROLLOUT_SEGMENT_SINK_H_

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "common/rl/spec.h"
#include "common/rollout/rollout_worker.h"
#include "common/trajectory/segment.h"
#include "proto/trajectory.pb.h"

namespace luxrl::rollout {

class SegmentSink final : public StepSink {
 public:
  struct Options {
    int segment_steps = 32;  // > 0
    uint64_t run_id = 0;
    uint64_t actor_id = 0;
    int64_t policy_version = 0;
    uint64_t learner_start = 0;
    std::string model_fingerprint;
    // Games are numbered from here (an actor process starts at a random
    // base so that a restarted actor does not reuse its predecessor's ids).
    uint64_t first_game_id = 0;
  };
  using EmitFn = std::function<void(proto::Segment&& segment)>;

  SegmentSink(const rl::Spec& spec, int num_envs, Options options, EmitFn emit);

  void BeforeStep(int64_t t, const PreStepRecord& pre) override;
  void Record(int64_t t, const StepRecord& step) override;

  // Ends every open segment at its game's current state (`env`: the env the
  // steps came from).
  void Flush(const rl::BatchedEnv& env);
  // Drops open segments without emitting them (their run is gone).
  void Discard();

  // Apply to segments started from now on (Flush first to cut the open
  // ones).
  void set_policy_version(int64_t version) { options_.policy_version = version; }
  void set_run_id(uint64_t run_id) { options_.run_id = run_id; }
  void set_learner_start(uint64_t start) { options_.learner_start = start; }

  uint64_t segments() const { return sequence_; }
  int open_segments() const;

 private:
  struct Open {
    std::optional<trajectory::SegmentRecorder> recorder;
    uint64_t game_id = 0;
    uint32_t segment_index = 0;
    double game_return = 0;  // the learner side's, since the game began
  };
  void EmitSegment(int env, const lux::Game& end_state, const proto::GameEnd* end);

  const rl::Spec* spec_;
  Options options_;
  EmitFn emit_;
  std::vector<Open> open_;
  const rl::BatchedEnv* env_ = nullptr;  // of the last BeforeStep
  uint64_t sequence_ = 0;
  uint64_t next_game_id_ = 0;
};

}  // namespace luxrl::rollout

#endif  // LUXRL_COMMON_ROLLOUT_SEGMENT_SINK_H_
