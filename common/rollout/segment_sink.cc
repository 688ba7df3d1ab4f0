#include "common/rollout/segment_sink.h"

#include <array>
#include <utility>

#include "common/util/check.h"

namespace luxrl::rollout {

SegmentSink::SegmentSink(const rl::Spec& spec, int num_envs, Options options,
                         EmitFn emit)
    : spec_(&spec),
      options_(std::move(options)),
      emit_(std::move(emit)),
      open_(static_cast<size_t>(num_envs)),
      next_game_id_(options_.first_game_id) {
  LUXRL_CHECK(options_.segment_steps > 0 && num_envs > 0 && emit_);
  for (Open& o : open_) o.game_id = next_game_id_++;
}

int SegmentSink::open_segments() const {
  int n = 0;
  for (const Open& o : open_) n += o.recorder.has_value() ? 1 : 0;
  return n;
}

void SegmentSink::BeforeStep(int64_t t, const PreStepRecord& pre) {
  (void)t;
  LUXRL_CHECK(pre.env != nullptr && pre.act != nullptr);
  LUXRL_CHECK(static_cast<int>(open_.size()) == pre.env->num_envs());
  env_ = pre.env;
  const size_t cells = static_cast<size_t>(spec_->num_cells());
  const torch::Tensor log_prob = pre.act->log_prob.to(torch::kFloat).contiguous();
  const torch::Tensor value = pre.act->value.to(torch::kFloat).contiguous();
  const float* lp = log_prob.data_ptr<float>();
  const float* v = value.data_ptr<float>();
  for (size_t e = 0; e < open_.size(); ++e) {
    Open& o = open_[e];
    const lux::Game& game = pre.env->game(static_cast<int>(e));
    const int side = (*pre.learner_sides)[e];
    if (!o.recorder.has_value()) {
      trajectory::SegmentHeader header;
      header.run_id = options_.run_id;
      header.actor_id = options_.actor_id;
      header.sequence = 0;  // set when emitted, so that it counts emitted ones
      header.game_id = o.game_id;
      header.map_seed = pre.env->map_seed(static_cast<int>(e));
      header.segment_index = o.segment_index;
      header.learner_sides = 1u << side;
      header.opponent_id = (*pre.opponents)[e];
      header.policy_version = options_.policy_version;
      header.model_fingerprint = options_.model_fingerprint;
      header.learner_start = options_.learner_start;
      o.recorder.emplace(*spec_, header, game);
    }
    const size_t base = e * 2 * cells;
    o.recorder->AddStep(
        game, {&(*pre.robot)[base], &(*pre.robot)[base + cells]},
        {&(*pre.factory)[base], &(*pre.factory)[base + cells]},
        pre.phase.sparse, {lp[e]}, {v[e]});
  }
}

void SegmentSink::EmitSegment(int env, const lux::Game& end_state,
                       const proto::GameEnd* end) {
  Open& o = open_[static_cast<size_t>(env)];
  proto::Segment segment = o.recorder->Finish(end_state, end);
  o.recorder.reset();
  segment.set_sequence(sequence_++);
  if (end != nullptr) {
    o.game_id = next_game_id_++;
    o.segment_index = 0;
  } else {
    ++o.segment_index;
  }
  emit_(std::move(segment));
}

void SegmentSink::Record(int64_t t, const StepRecord& step) {
  (void)t;
  LUXRL_CHECK(env_ != nullptr && step.step != nullptr);
  if (step.reward.defined()) {
    const torch::Tensor r =
        step.reward.detach().to(torch::kCPU).to(torch::kDouble).contiguous();
    LUXRL_CHECK(r.numel() == static_cast<int64_t>(open_.size()));
    const double* rewards = r.data_ptr<double>();
    for (size_t e = 0; e < open_.size(); ++e) open_[e].game_return += rewards[e];
  }
  for (const rl::FinishedGame& f : step.step->finished) {
    const double game_return = open_[f.env].game_return;
    open_[f.env].game_return = 0;  // the env's next game starts now
    if (!open_[f.env].recorder.has_value()) continue;
    LUXRL_CHECK(f.last_state.has_value());
    proto::GameEnd end;
    end.set_learner_return(game_return);
    end.set_winner(f.winner);
    for (int64_t r : f.final_rewards) end.add_final_rewards(r);
    end.set_length(f.length);
    for (const lux::Stats& s : f.stats) {
      end.add_ice_dug(s.generation.ice.light + s.generation.ice.heavy);
      end.add_water_made(s.generation.water);
    }
    EmitSegment(f.env, *f.last_state, &end);
  }
  for (size_t e = 0; e < open_.size(); ++e) {
    Open& o = open_[e];
    if (o.recorder.has_value() &&
        o.recorder->steps() >= options_.segment_steps) {
      EmitSegment(static_cast<int>(e), env_->game(static_cast<int>(e)), nullptr);
    }
  }
}

void SegmentSink::Flush(const rl::BatchedEnv& env) {
  LUXRL_CHECK(env.num_envs() == static_cast<int>(open_.size()));
  for (size_t e = 0; e < open_.size(); ++e) {
    if (open_[e].recorder.has_value()) {
      EmitSegment(static_cast<int>(e), env.game(static_cast<int>(e)), nullptr);
    }
  }
}

void SegmentSink::Discard() {
  for (Open& o : open_) {
    if (o.recorder.has_value()) {
      o.recorder.reset();
      ++o.segment_index;
    }
  }
}

}  // namespace luxrl::rollout
