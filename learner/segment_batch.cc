#include "learner/segment_batch.h"

#include <cstring>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/util/check.h"

namespace luxrl::learner {
namespace {

// Evaluates planes in chunks so that the batch's forward pass stays small.
torch::Tensor ValuesInChunks(const SegmentBatcher::ValueFn& value_of,
                             const torch::Tensor& obs, int64_t chunk) {
  std::vector<torch::Tensor> parts;
  for (int64_t i = 0; i < obs.size(0); i += chunk) {
    parts.push_back(
        value_of(obs.slice(0, i, std::min(obs.size(0), i + chunk)))
            .to(torch::kFloat)
            .reshape({-1}));
  }
  return torch::cat(parts);
}

}  // namespace

SegmentBatcher::SegmentBatcher(const rl::Spec& spec, Options options)
    : spec_(&spec), options_(options) {}

void SegmentBatcher::Add(trajectory::ReplayedSegment&& segment) {
  LUXRL_CHECK(segment.sides > 0 &&
              static_cast<int64_t>(segment.steps.size()) ==
                  int64_t{segment.num_steps} * segment.sides);
  const bool ended = segment.end_obs.empty();
  LUXRL_CHECK(ended ||
              static_cast<int>(segment.end_obs.size()) == segment.sides);
  for (int k = 0; k < segment.sides; ++k) {
    Run run;
    run.steps.reserve(static_cast<size_t>(segment.num_steps));
    for (int t = 0; t < segment.num_steps; ++t) {
      run.steps.push_back(std::move(
          segment.steps[static_cast<size_t>(t * segment.sides + k)]));
    }
    if (!ended) run.end_obs = std::move(segment.end_obs[static_cast<size_t>(k)]);
    pending_ += static_cast<int64_t>(run.steps.size());
    runs_.push_back(std::move(run));
  }
}

absl::StatusOr<torch::Tensor> SegmentBatcher::Fill(RolloutStorage& storage,
                                                   const ValueFn& value_of) {
  const int64_t T = storage.num_steps();
  const int64_t N = storage.num_envs();
  if (pending_ < T * N) {
    return absl::FailedPreconditionError(
        absl::StrCat("a batch needs ", T * N, " steps, ", pending_, " queued"));
  }
  const int64_t cells = spec_->num_cells();
  const int64_t planes = spec_->obs_floats();
  LUXRL_CHECK(storage.obs.size(2) * storage.obs.size(3) * storage.obs.size(4) ==
              planes);
  float* obs = storage.obs.data_ptr<float>();
  int32_t* robot_mask = storage.robot_mask.data_ptr<int32_t>();
  uint8_t* factory_mask = storage.factory_mask.data_ptr<uint8_t>();
  int8_t* robot_actions = storage.robot_actions.data_ptr<int8_t>();
  int8_t* factory_actions = storage.factory_actions.data_ptr<int8_t>();
  float* log_probs = storage.log_probs.data_ptr<float>();
  float* values = storage.values.data_ptr<float>();
  float* rewards = storage.rewards.data_ptr<float>();
  float* dones = storage.dones.data_ptr<float>();
  float* truncated = storage.truncated.data_ptr<float>();
  float* truncation_values = storage.truncation_values.data_ptr<float>();
  storage.gammas.assign(static_cast<size_t>(T * N), 0.0);
  storage.lambdas.assign(static_cast<size_t>(T * N), 0.0);

  // Bootstraps: (cell, planes) evaluated together; links: a cell whose
  // bootstrap is the stored step of another cell.
  std::vector<int64_t> bootstrap_cells;
  std::vector<const float*> bootstrap_obs;
  std::vector<std::vector<float>> carried_obs;  // copies of steps left queued
  std::vector<float> carried_actor_values;
  std::vector<int64_t> carried_cells;
  std::vector<std::pair<int64_t, int64_t>> links;  // (cell, source cell)

  size_t cursor = 0;  // runs before it are used up (popped at the end)
  for (int64_t n = 0; n < N; ++n) {
    for (int64_t t = 0; t < T; ++t) {
      LUXRL_CHECK(cursor < runs_.size());
      Run& run = runs_[cursor];
      const trajectory::ReplayedStep& step = run.steps[run.next];
      const int64_t i = t * N + n;
      std::memcpy(obs + i * planes, step.obs.data(), planes * sizeof(float));
      for (int64_t c = 0; c < cells; ++c) {
        robot_mask[i * cells + c] = static_cast<int32_t>(step.robot_mask[c]);
        const rl::RobotChoice& r = step.robot[c];
        int8_t* a = robot_actions + (i * cells + c) * 5;
        a[0] = r.type;
        a[1] = r.move_direction;
        a[2] = r.transfer_direction;
        a[3] = r.amount;
        a[4] = r.resource;
      }
      std::memcpy(factory_mask + i * cells, step.factory_mask.data(), cells);
      std::memcpy(factory_actions + i * cells, step.factory.data(), cells);
      log_probs[i] = step.log_prob;
      values[i] = step.value;
      rewards[i] = step.reward;
      dones[i] = step.done ? 1.0f : 0.0f;
      truncated[i] = 0.0f;
      truncation_values[i] = 0.0f;
      storage.gammas[i] = step.sparse ? 1.0 : options_.dense_gamma;
      storage.lambdas[i] = step.sparse ? 1.0 : options_.dense_lambda;
      ++run.next;
      --pending_;
      if (run.next == run.steps.size()) {
        if (!step.done) {
          LUXRL_CHECK(!run.end_obs.empty());
          truncated[i] = 1.0f;
          bootstrap_cells.push_back(i);
          bootstrap_obs.push_back(run.end_obs.data());
        }
        // The run's planes stay alive until the bootstraps are evaluated.
        ++cursor;
        continue;
      }
      if (t == T - 1 && !step.done) {
        truncated[i] = 1.0f;
        if (n + 1 < N) {
          links.push_back({i, n + 1});  // row 0 of the next column
        } else {
          const trajectory::ReplayedStep& next = run.steps[run.next];
          carried_cells.push_back(i);
          carried_obs.push_back(next.obs);
          carried_actor_values.push_back(next.value);
        }
      }
    }
  }

  const int64_t C = storage.obs.size(2), H = storage.obs.size(3),
                W = storage.obs.size(4);
  constexpr int64_t kChunk = 256;
  if (options_.recompute_values) {
    const torch::Tensor v =
        ValuesInChunks(value_of, storage.obs.view({T * N, C, H, W}), kChunk)
            .contiguous();
    std::memcpy(values, v.data_ptr<float>(), T * N * sizeof(float));
  }
  for (const auto& [cell, source] : links) {
    truncation_values[cell] = values[source];
  }
  if (!bootstrap_cells.empty() || !carried_cells.empty()) {
    const int64_t k = static_cast<int64_t>(bootstrap_cells.size());
    const int64_t carried =
        options_.recompute_values ? static_cast<int64_t>(carried_cells.size())
                                  : 0;
    torch::Tensor stacked = torch::empty({k + carried, C, H, W});
    float* dst = stacked.data_ptr<float>();
    for (int64_t j = 0; j < k; ++j) {
      std::memcpy(dst + j * planes, bootstrap_obs[j], planes * sizeof(float));
    }
    for (int64_t j = 0; j < carried; ++j) {
      std::memcpy(dst + (k + j) * planes, carried_obs[j].data(),
                  planes * sizeof(float));
    }
    if (k + carried > 0) {
      const torch::Tensor v =
          ValuesInChunks(value_of, stacked, kChunk).contiguous();
      const float* vp = v.data_ptr<float>();
      for (int64_t j = 0; j < k; ++j) truncation_values[bootstrap_cells[j]] = vp[j];
      for (int64_t j = 0; j < carried; ++j) {
        truncation_values[carried_cells[j]] = vp[k + j];
      }
    }
    if (!options_.recompute_values) {
      for (size_t j = 0; j < carried_cells.size(); ++j) {
        truncation_values[carried_cells[j]] = carried_actor_values[j];
      }
    }
  }
  while (!runs_.empty() && runs_.front().next == runs_.front().steps.size()) {
    runs_.pop_front();
  }
  return torch::zeros({N});
}

}  // namespace luxrl::learner
