#include "actor/evaluator.h"

#include <chrono>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/agents/match.h"
#include "common/agents/policy_agent.h"
#include "common/agents/scripted_agent.h"
#include "common/config/run_config.h"
#include "common/lux/config.h"
#include "common/trajectory/segment.h"
#include "common/util/seed.h"

namespace luxrl::actor {
namespace {

enum SeedPurpose : uint64_t { kSeedMaps = 30, kSeedPolicy = 31, kSeedAnchor = 32 };

// The learner's agent, until the evaluator stops: then it passes (every queue
// goes on), so the game in progress ends at engine speed.
class StoppableAgent final : public agents::Agent {
 public:
  StoppableAgent(std::unique_ptr<agents::Agent> inner,
                 const std::atomic<bool>* stop)
      : inner_(std::move(inner)), stop_(stop) {}
  const std::string& name() const override { return inner_->name(); }
  lux::PlayerAction Act(const lux::Game& game, int player) override {
    if (stop_->load() && game.phase() == lux::Phase::kMain) return {};
    return inner_->Act(game, player);
  }

 private:
  std::unique_ptr<agents::Agent> inner_;
  const std::atomic<bool>* stop_;
};

}  // namespace

absl::StatusOr<std::unique_ptr<Evaluator>> Evaluator::Create(
    EvaluatorOptions options) {
  if (absl::Status s = config::ValidateRunConfig(options.config); !s.ok()) {
    return s;
  }
  std::vector<std::string> anchors = config::EvaluationAnchors(options.config);
  if (anchors.empty()) {
    return absl::InvalidArgumentError(
        "evaluation is off (evaluation.every_updates = 0)");
  }
  return std::unique_ptr<Evaluator>(
      new Evaluator(std::move(options), std::move(anchors)));
}

Evaluator::Evaluator(EvaluatorOptions options, std::vector<std::string> anchors)
    : options_(std::move(options)),
      anchors_(std::move(anchors)),
      fingerprint_(config::ModelFingerprint(options_.config)) {
  thread_ = std::thread([this] { Loop(); });
}

Evaluator::~Evaluator() { Finish(); }

std::vector<proto::Segment> Evaluator::Finish() {
  {
    std::lock_guard<std::mutex> lock(mu_);
    stop_.store(true);
  }
  cv_.notify_all();
  if (thread_.joinable()) thread_.join();
  return TakeResults();
}

void Evaluator::Schedule(EvaluationJob job) {
  {
    std::lock_guard<std::mutex> lock(mu_);
    waiting_ = std::move(job);
  }
  cv_.notify_all();
}

std::vector<proto::Segment> Evaluator::TakeResults() {
  std::lock_guard<std::mutex> lock(mu_);
  return std::exchange(results_, {});
}

bool Evaluator::busy() const {
  std::lock_guard<std::mutex> lock(mu_);
  return running_job_ || waiting_.has_value();
}

bool Evaluator::WaitIdle(double timeout_seconds) {
  std::unique_lock<std::mutex> lock(mu_);
  return cv_.wait_for(
      lock, std::chrono::duration<double>(timeout_seconds),
      [&] { return !running_job_ && !waiting_.has_value(); });
}

void Evaluator::Loop() {
  while (true) {
    EvaluationJob job;
    {
      std::unique_lock<std::mutex> lock(mu_);
      running_job_ = false;
      cv_.notify_all();  // WaitIdle
      cv_.wait(lock, [&] { return stop_.load() || waiting_.has_value(); });
      if (stop_.load()) return;
      job = *std::move(waiting_);
      waiting_.reset();
      running_job_ = true;
    }
    Play(job);
  }
}

void Evaluator::Play(const EvaluationJob& job) {
  const proto::EvaluationConfig& e = options_.config.evaluation();
  const uint64_t base = util::MixSeed(
      util::MixSeed(options_.seed, options_.actor_id, kSeedMaps),
      static_cast<uint64_t>(job.policy_version), kSeedMaps);
  for (size_t a = 0; a < anchors_.size(); ++a) {
    for (int g = 0; g < e.games_per_actor(); ++g) {
      if (stop_.load()) return;
      const uint64_t game_seed = util::MixSeed(base, a, g);
      // Map seeds as the generator takes them; 0 makes no map.
      const int64_t map_seed =
          static_cast<int64_t>(game_seed % 0xfffffffeULL) + 1;
      // The learner plays player_0 on even games of this actor, player_1 on
      // odd ones (the actor id shifts it, so that one game per actor also
      // covers both sides across actors).
      const int learner_player =
          static_cast<int>((static_cast<uint64_t>(g) + options_.actor_id) % 2);
      // The job's net serves every game (they run one after another).
      agents::PolicyAgentOptions o;
      o.config = options_.config;
      o.deterministic = e.deterministic();
      o.seed = util::MixSeed(game_seed, kSeedPolicy);
      o.name = absl::StrCat("learner-v", job.policy_version);
      absl::StatusOr<std::unique_ptr<agents::Agent>> policy =
          agents::MakePolicyAgentOfNet(job.net, o);
      absl::StatusOr<std::unique_ptr<agents::Agent>> anchor =
          agents::MakeScriptedAgent(anchors_[a],
                                    util::MixSeed(game_seed, kSeedAnchor));
      if (!policy.ok() || !anchor.ok()) return;  // validated in Create
      StoppableAgent learner(*std::move(policy), &stop_);
      absl::StatusOr<agents::GameOutcome> outcome =
          learner_player == 0
              ? agents::PlayGame(lux::EnvConfig(), map_seed, learner, **anchor)
              : agents::PlayGame(lux::EnvConfig(), map_seed, **anchor, learner);
      if (!outcome.ok() || stop_.load()) continue;
      proto::Segment s;
      s.set_protocol_version(trajectory::kTrajectoryProtocolVersion);
      s.set_run_id(job.run_id);
      s.set_actor_id(options_.actor_id);
      s.set_game_id(game_counter_++);
      s.set_map_seed(map_seed);
      s.set_learner_sides(1u << learner_player);
      s.set_opponent_id(-1);
      s.set_policy_version(job.policy_version);
      s.set_model_fingerprint(fingerprint_);
      proto::EvaluationGame* eval = s.mutable_evaluation();
      eval->set_anchor(anchors_[a]);
      eval->set_winner(outcome->winner);
      for (int p = 0; p < 2; ++p) {
        eval->add_final_rewards(outcome->rewards[p]);
        eval->add_lichen(outcome->lichen[p]);
      }
      eval->set_turns(outcome->turns);
      eval->set_learner_entry_id(job.learner_entry_id);
      ++games_played_;
      std::lock_guard<std::mutex> lock(mu_);
      results_.push_back(std::move(s));
    }
  }
}

}  // namespace luxrl::actor
