// An actor's evaluation games (RunConfig.evaluation): the learner's policy at
// one version against each scripted anchor, games_per_actor games per anchor
// (the learner's side alternating, maps seeded by version, actor and game),
// played to the end on a thread of its own so that the rollout goes on. Each
// finished game becomes a Segment without steps, flagged `evaluation`, for
// the learner (never trained on).
//
// Ownership: the evaluator owns its thread and the networks it is given.
// Thread-safety: all methods from one thread (the actor's); the games run
// on the evaluator's thread.
#ifndef LUXRL_ACTOR_EVALUATOR_H_
#define LUXRL_ACTOR_EVALUATOR_H_

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "absl/status/statusor.h"
#include "common/nn/policy_net.h"
#include "proto/config.pb.h"
#include "proto/trajectory.pb.h"

namespace luxrl::actor {

struct EvaluatorOptions {
  proto::RunConfig config;  // validated; evaluation.* and the model's config
  uint64_t actor_id = 0;
  uint64_t seed = 0;  // with the version and game: the maps and sampling
};

struct EvaluationJob {
  uint64_t run_id = 0;
  int64_t policy_version = 0;
  int64_t learner_entry_id = -1;  // the league entry standing for it
  nn::PolicyNet net{nullptr};  // a copy of the weights, owned from now on
};

class Evaluator {
 public:
  // InvalidArgument when the config's anchors or model do not resolve.
  static absl::StatusOr<std::unique_ptr<Evaluator>> Create(
      EvaluatorOptions options);
  // Stops after the game in progress (which is then played out without
  // policy calls and dropped).
  ~Evaluator();
  Evaluator(const Evaluator&) = delete;
  Evaluator& operator=(const Evaluator&) = delete;

  // Evaluates `job` after the job in progress; a job still waiting is
  // replaced (only the newest version matters).
  void Schedule(EvaluationJob job);
  // The games finished since the last call, as evaluation segments.
  std::vector<proto::Segment> TakeResults();
  // Stops (as the destructor does) and returns the games not yet taken.
  // Nothing is played afterwards.
  std::vector<proto::Segment> Finish();

  int64_t games_played() const { return games_played_.load(); }
  // Whether a job runs or waits.
  bool busy() const;
  // Blocks until no job runs or waits, or `timeout_seconds` passed; whether
  // it is idle.
  bool WaitIdle(double timeout_seconds);

 private:
  explicit Evaluator(EvaluatorOptions options, std::vector<std::string> anchors);
  void Loop();
  void Play(const EvaluationJob& job);

  EvaluatorOptions options_;
  std::vector<std::string> anchors_;
  std::string fingerprint_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::optional<EvaluationJob> waiting_;
  bool running_job_ = false;
  std::vector<proto::Segment> results_;
  std::atomic<bool> stop_{false};
  std::atomic<int64_t> games_played_{0};
  uint64_t game_counter_ = 0;
  std::thread thread_;
};

}  // namespace luxrl::actor

#endif  // LUXRL_ACTOR_EVALUATOR_H_
