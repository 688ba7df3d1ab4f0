#include "common/rollout/rollout_worker.h"

#include <chrono>
#include <limits>
#include <map>
#include <utility>

#include "common/util/check.h"
#include "common/util/clock.h"
#include "common/util/status_macros.h"

namespace luxrl::rollout {
namespace {

template <typename Field>
double MeanOf(const std::vector<EpisodeSummary>& episodes, Field field) {
  if (episodes.empty()) return std::numeric_limits<double>::quiet_NaN();
  double sum = 0;
  for (const EpisodeSummary& e : episodes) sum += field(e);
  return sum / static_cast<double>(episodes.size());
}

GameOutcome OutcomeFor(int winner, int side) {
  if (winner < 0) return GameOutcome::kDraw;
  return winner == side ? GameOutcome::kWin : GameOutcome::kLoss;
}

}  // namespace

double RolloutStats::MeanReturn() const {
  return MeanOf(episodes,
                [](const EpisodeSummary& e) { return e.learner_return; });
}
double RolloutStats::MeanLength() const {
  return MeanOf(episodes, [](const EpisodeSummary& e) {
    return static_cast<double>(e.length);
  });
}
double RolloutStats::WinRate() const {
  return MeanOf(episodes, [](const EpisodeSummary& e) {
    return e.outcome == GameOutcome::kWin    ? 1.0
           : e.outcome == GameOutcome::kDraw ? 0.5
                                             : 0.0;
  });
}
double RolloutStats::MeanIceDug() const {
  return MeanOf(episodes, [](const EpisodeSummary& e) {
    return static_cast<double>(e.ice_dug);
  });
}
double RolloutStats::MeanWaterMade() const {
  return MeanOf(episodes, [](const EpisodeSummary& e) {
    return static_cast<double>(e.water_made);
  });
}

std::vector<std::pair<std::string, double>> RolloutMetrics(
    const RolloutStats& stats) {
  return {{"episodes", static_cast<double>(stats.episodes.size())},
          {"episode_return", stats.MeanReturn()},
          {"episode_length", stats.MeanLength()},
          {"win_rate", stats.WinRate()},
          {"ice_dug", stats.MeanIceDug()},
          {"water_made", stats.MeanWaterMade()},
          {"rollout_seconds", stats.seconds}};
}

PlayerBatch GatherPlayers(const rl::BatchedStep& step, const rl::Spec& spec,
                          const std::vector<int64_t>& envs,
                          const std::vector<int>& players) {
  LUXRL_CHECK(envs.size() == players.size());
  const int64_t cells = spec.num_cells();
  const int64_t rows_in_step =
      static_cast<int64_t>(step.dones.size()) * 2;  // E games x 2 players
  std::vector<int64_t> rows(envs.size());
  for (size_t k = 0; k < envs.size(); ++k) rows[k] = envs[k] * 2 + players[k];
  const torch::Tensor index = torch::tensor(rows);
  // index_select copies: the step's buffers change with the next step.
  PlayerBatch batch;
  batch.obs = torch::from_blob(const_cast<float*>(step.obs.data()),
                               {rows_in_step, spec.num_planes(), spec.height(),
                                spec.width()})
                  .index_select(0, index);
  batch.robot_mask =
      torch::from_blob(const_cast<uint32_t*>(step.robot_mask.data()),
                       {rows_in_step, cells}, torch::kInt32)
          .index_select(0, index)
          .to(torch::kInt64);
  batch.factory_mask =
      torch::from_blob(const_cast<uint8_t*>(step.factory_mask.data()),
                       {rows_in_step, cells}, torch::kUInt8)
          .index_select(0, index)
          .to(torch::kInt64);
  return batch;
}

void WriteChoices(const nn::SampledActions& actions, const rl::Spec& spec,
                  const std::vector<int64_t>& envs,
                  const std::vector<int>& players,
                  std::vector<rl::RobotChoice>& robot,
                  std::vector<int8_t>& factory) {
  const int64_t cells = spec.num_cells();
  const torch::Tensor r = actions.robot.to(torch::kInt8).contiguous();
  const torch::Tensor f = actions.factory.to(torch::kInt8).contiguous();
  const int8_t* rp = r.data_ptr<int8_t>();
  const int8_t* fp = f.data_ptr<int8_t>();
  for (size_t k = 0; k < envs.size(); ++k) {
    const size_t base = (static_cast<size_t>(envs[k]) * 2 + players[k]) * cells;
    LUXRL_CHECK(base + cells <= robot.size() && base + cells <= factory.size());
    for (int64_t cell = 0; cell < cells; ++cell) {
      const int8_t* a = rp + (k * cells + cell) * 5;
      robot[base + cell] = rl::RobotChoice{a[0], a[1], a[2], a[3], a[4]};
      factory[base + cell] = fp[k * cells + cell];
    }
  }
}

RolloutWorker::RolloutWorker(std::unique_ptr<rl::BatchedEnv> env,
                             Policy* learner, OpponentSource* opponents)
    : env_(std::move(env)), learner_(learner), opponents_(opponents) {
  LUXRL_CHECK(env_ != nullptr && learner_ != nullptr && opponents_ != nullptr);
  const rl::Spec& spec = env_->spec();
  const size_t choices =
      static_cast<size_t>(env_->num_envs()) * 2 * spec.num_cells();
  robot_.resize(choices);
  factory_.resize(choices);
}

absl::Status RolloutWorker::Reset(int stagger_turns) {
  ready_ = false;
  const int num_envs = env_->num_envs();
  RETURN_IF_ERROR(env_->Reset({}, step_));
  if (stagger_turns > 0) {
    std::vector<int> idle(num_envs);
    for (int e = 0; e < num_envs; ++e) {
      idle[e] =
          static_cast<int>(static_cast<int64_t>(e) * stagger_turns / num_envs);
    }
    RETURN_IF_ERROR(env_->IdleTurns(idle, step_));
  }
  learner_side_.assign(num_envs, 0);
  opponent_of_env_.assign(num_envs, -1);
  episode_return_.assign(num_envs, 0.0);
  for (int e = 0; e < num_envs; ++e) {
    learner_side_[e] = e % 2;
    ASSIGN_OR_RETURN(opponent_of_env_[e], opponents_->Sample());
    // Resolve it now: a pool entry may be evicted before the game ends.
    RETURN_IF_ERROR(opponents_->PolicyOf(opponent_of_env_[e]).status());
  }
  ready_ = true;
  return absl::OkStatus();
}

PlayerBatch RolloutWorker::LearnerView() const {
  std::vector<int64_t> envs(env_->num_envs());
  for (size_t e = 0; e < envs.size(); ++e) envs[e] = static_cast<int64_t>(e);
  return GatherPlayers(step_, env_->spec(), envs, learner_side_);
}

absl::StatusOr<RolloutStats> RolloutWorker::Collect(int64_t num_steps,
                                                    at::Generator& generator,
                                                    StepSink* sink) {
  if (!ready_) {
    return absl::FailedPreconditionError(
        "RolloutWorker::Collect before a successful Reset");
  }
  const double start = util::MonotonicSeconds();
  const int num_envs = env_->num_envs();
  std::vector<int64_t> all_envs(num_envs);
  for (int e = 0; e < num_envs; ++e) all_envs[e] = e;
  RolloutStats stats;
  for (int64_t t = 0; t < num_steps; ++t) {
    const PlayerBatch learner = LearnerView();
    const PolicyStep act = learner_->Act(learner, generator);
    WriteChoices(act.actions, env_->spec(), all_envs, learner_side_, robot_,
                 factory_);

    std::map<int64_t, std::vector<int64_t>> groups;
    for (int e = 0; e < num_envs; ++e) groups[opponent_of_env_[e]].push_back(e);
    for (const auto& [id, envs] : groups) {
      std::vector<int> players(envs.size());
      for (size_t k = 0; k < envs.size(); ++k) {
        players[k] = 1 - learner_side_[envs[k]];
      }
      ASSIGN_OR_RETURN(Policy * opponent, opponents_->PolicyOf(id));
      const PolicyStep o = opponent->Act(
          GatherPlayers(step_, env_->spec(), envs, players), generator);
      WriteChoices(o.actions, env_->spec(), envs, players, robot_, factory_);
    }

    if (sink != nullptr) {
      PreStepRecord pre;
      pre.env = env_.get();
      pre.robot = &robot_;
      pre.factory = &factory_;
      pre.act = &act;
      pre.learner_sides = &learner_side_;
      pre.opponents = &opponent_of_env_;
      pre.phase = env_->NextPhase();
      sink->BeforeStep(t, pre);
    }
    ready_ = false;  // a failed step leaves the env without games
    RETURN_IF_ERROR(env_->Step(robot_, factory_, step_));
    ready_ = true;

    StepRecord record;
    record.learner = &learner;
    record.act = &act;
    record.reward = torch::empty({num_envs});
    record.done = torch::empty({num_envs});
    record.phase = step_.phase;  // the phase this step's rewards were made in
    record.step = &step_;
    float* reward = record.reward.data_ptr<float>();
    float* done = record.done.data_ptr<float>();
    for (int e = 0; e < num_envs; ++e) {
      reward[e] = step_.rewards[e * 2 + learner_side_[e]];
      done[e] = step_.dones[e] ? 1.0f : 0.0f;
      episode_return_[e] += reward[e];
    }
    if (sink != nullptr) sink->Record(t, record);

    std::vector<GameResult> results;
    for (const rl::FinishedGame& game : step_.finished) {
      const int e = game.env;
      EpisodeSummary summary;
      summary.env = e;
      summary.learner_side = learner_side_[e];
      summary.opponent = opponent_of_env_[e];
      summary.outcome = OutcomeFor(game.winner, learner_side_[e]);
      summary.learner_return = episode_return_[e];
      summary.length = game.length;
      const lux::Stats& s = game.stats[learner_side_[e]];
      summary.ice_dug = s.generation.ice.light + s.generation.ice.heavy;
      summary.water_made = s.generation.water;
      stats.episodes.push_back(summary);
      results.push_back({summary.opponent, summary.outcome});
      episode_return_[e] = 0;
      ASSIGN_OR_RETURN(opponent_of_env_[e], opponents_->Sample());
      RETURN_IF_ERROR(opponents_->PolicyOf(opponent_of_env_[e]).status());
    }
    if (!results.empty()) RETURN_IF_ERROR(opponents_->Report(results));
  }
  opponents_->Retain(opponent_of_env_);
  stats.steps = num_steps * num_envs;
  stats.seconds = util::MonotonicSeconds() - start;
  return stats;
}

}  // namespace luxrl::rollout
