#include "learner/ppo.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "common/util/check.h"
#include "common/util/status_macros.h"

namespace luxrl::learner {
namespace {

// [T, N] double contiguous CPU copy of `t`.
torch::Tensor ToCpuDouble(const torch::Tensor& t) {
  return t.detach().to(torch::kCPU, torch::kDouble).contiguous();
}

bool SameSizes(const torch::Tensor& a, const torch::Tensor& b) {
  return a.defined() && b.defined() && a.sizes() == b.sizes();
}

// Minibatch rows `idx` of `t` (gathered where `t` lives), moved to `device`;
// RowsLong also widens integer storage to int64 for nn::EvaluateActions.
torch::Tensor Rows(const torch::Tensor& t, const torch::Tensor& idx,
                   const torch::Device& device) {
  return t.index_select(0, idx.to(t.device())).to(device);
}
torch::Tensor RowsLong(const torch::Tensor& t, const torch::Tensor& idx,
                       const torch::Device& device) {
  return t.index_select(0, idx.to(t.device())).to(device, torch::kLong);
}

}  // namespace

GaeResult ComputeGae(const torch::Tensor& rewards, const torch::Tensor& values,
                     const torch::Tensor& dones, const torch::Tensor& truncated,
                     const torch::Tensor& truncation_values,
                     const torch::Tensor& next_value, double gamma,
                     double lambda) {
  LUXRL_CHECK(rewards.defined() && rewards.dim() == 2);
  const size_t num_steps = static_cast<size_t>(rewards.size(0));
  return ComputeGae(rewards, values, dones, truncated, truncation_values,
                    next_value, std::vector<double>(num_steps, gamma),
                    std::vector<double>(num_steps, lambda));
}

GaeResult ComputeGae(const torch::Tensor& rewards, const torch::Tensor& values,
                     const torch::Tensor& dones, const torch::Tensor& truncated,
                     const torch::Tensor& truncation_values,
                     const torch::Tensor& next_value,
                     const std::vector<double>& gammas,
                     const std::vector<double>& lambdas) {
  LUXRL_CHECK(rewards.defined() && rewards.dim() == 2);
  LUXRL_CHECK(SameSizes(values, rewards));
  LUXRL_CHECK(SameSizes(dones, rewards));
  const bool has_truncation = truncated.defined();
  if (has_truncation) {
    LUXRL_CHECK(SameSizes(truncated, rewards));
    LUXRL_CHECK(SameSizes(truncation_values, rewards));
  }
  const int64_t num_steps = rewards.size(0);
  const int64_t num_envs = rewards.size(1);
  LUXRL_CHECK(next_value.defined() && next_value.dim() == 1 &&
              next_value.size(0) == num_envs);
  const int64_t cells = num_steps * num_envs;
  const bool per_step = static_cast<int64_t>(gammas.size()) == num_steps;
  LUXRL_CHECK(per_step || static_cast<int64_t>(gammas.size()) == cells);
  LUXRL_CHECK(lambdas.size() == gammas.size());

  const torch::Tensor r_t = ToCpuDouble(rewards);
  const torch::Tensor v_t = ToCpuDouble(values);
  const torch::Tensor d_t = ToCpuDouble(dones);
  const torch::Tensor nv_t = ToCpuDouble(next_value);
  torch::Tensor tr_t, tv_t;
  if (has_truncation) {
    tr_t = ToCpuDouble(truncated);
    tv_t = ToCpuDouble(truncation_values);
  }
  const double* r = r_t.data_ptr<double>();
  const double* v = v_t.data_ptr<double>();
  const double* d = d_t.data_ptr<double>();
  const double* nv = nv_t.data_ptr<double>();
  const double* tr = has_truncation ? tr_t.data_ptr<double>() : nullptr;
  const double* tv = has_truncation ? tv_t.data_ptr<double>() : nullptr;

  torch::Tensor adv_t =
      torch::zeros({num_steps, num_envs}, torch::TensorOptions(torch::kDouble));
  double* adv = adv_t.data_ptr<double>();
  for (int64_t n = 0; n < num_envs; ++n) {
    double last_gae = 0.0;
    for (int64_t t = num_steps - 1; t >= 0; --t) {
      const int64_t i = t * num_envs + n;
      const bool done = d[i] != 0.0;
      const bool cut = !done && tr != nullptr && tr[i] != 0.0;
      // Value of the next state, seen from the episode of step t.
      double next_v;
      if (done) {
        next_v = 0.0;  // terminal: nothing follows
      } else if (cut) {
        next_v = tv[i];  // the cut episode's last observation
      } else if (t == num_steps - 1) {
        next_v = nv[n];  // the step after the rollout
      } else {
        next_v = v[i + num_envs];
      }
      // No advantage flows from step t + 1 when it belongs to another episode.
      const double carry = (done || cut) ? 0.0 : last_gae;
      const size_t k = static_cast<size_t>(per_step ? t : i);
      const double gamma = gammas[k];
      const double delta = r[i] + gamma * next_v - v[i];
      last_gae = delta + gamma * lambdas[k] * carry;
      adv[i] = last_gae;
    }
  }
  GaeResult result;
  result.advantages = adv_t.to(torch::kFloat);
  result.returns = (adv_t + v_t).to(torch::kFloat);
  return result;
}

ValueNormalizer::ValueNormalizer(double beta) : beta_(beta) {
  LUXRL_CHECK(beta >= 0 && beta < 1);
}

absl::Status ValueNormalizer::Update(const torch::Tensor& returns) {
  const torch::Tensor r = ToCpuDouble(returns).reshape({-1});
  if (r.numel() == 0) {
    return absl::InvalidArgumentError("value normalisation: empty batch");
  }
  return UpdateFromBatchMoments(r.mean().item<double>(),
                                r.pow(2).mean().item<double>());
}

absl::Status ValueNormalizer::UpdateFromBatchMoments(double batch_mean,
                                                     double batch_sq) {
  if (!std::isfinite(batch_mean) || !std::isfinite(batch_sq)) {
    return absl::InvalidArgumentError(
        "value normalisation: non-finite returns (the critic diverged?)");
  }
  moments_.mean = beta_ * moments_.mean + (1 - beta_) * batch_mean;
  moments_.mean_sq = beta_ * moments_.mean_sq + (1 - beta_) * batch_sq;
  moments_.debias = beta_ * moments_.debias + (1 - beta_);
  return absl::OkStatus();
}

absl::Status ValueNormalizer::ValidateMoments(const Moments& m) {
  if (!std::isfinite(m.mean) || !std::isfinite(m.mean_sq) ||
      !(m.mean_sq >= 0) || !(m.debias >= 0 && m.debias <= 1)) {
    return absl::InvalidArgumentError(
        "value normalisation moments must be finite with mean_sq >= 0 and "
        "debias in [0, 1]");
  }
  return absl::OkStatus();
}

double ValueNormalizer::mean() const {
  return moments_.debias > 0 ? moments_.mean / moments_.debias : 0.0;
}

double ValueNormalizer::std() const {
  if (moments_.debias <= 0) return 1.0;
  const double m = mean();
  const double var = moments_.mean_sq / moments_.debias - m * m;
  return std::max(kMinStd, std::sqrt(std::max(0.0, var)));
}

torch::Tensor ValueNormalizer::Normalize(const torch::Tensor& x) const {
  return (x - mean()) / std();
}

torch::Tensor ValueNormalizer::Denormalize(const torch::Tensor& x) const {
  return x * std() + mean();
}

RolloutStorage::RolloutStorage(int64_t num_steps, int64_t num_envs,
                               int64_t channels, int64_t height, int64_t width,
                               double gamma, double lambda)
    : gammas(static_cast<size_t>(num_steps), gamma),
      lambdas(static_cast<size_t>(num_steps), lambda),
      num_steps_(num_steps),
      num_envs_(num_envs) {
  LUXRL_CHECK(num_steps > 0 && num_envs > 0);
  LUXRL_CHECK(channels > 0 && height > 0 && width > 0);
  const int64_t cells = height * width;
  const auto f32 = torch::TensorOptions(torch::kFloat);
  obs = torch::zeros({num_steps, num_envs, channels, height, width}, f32);
  robot_mask = torch::zeros({num_steps, num_envs, cells},
                            torch::TensorOptions(kRobotMaskDtype));
  factory_mask = torch::zeros({num_steps, num_envs, cells},
                              torch::TensorOptions(kFactoryMaskDtype));
  robot_actions = torch::zeros({num_steps, num_envs, cells, 5},
                               torch::TensorOptions(kActionDtype));
  factory_actions = torch::zeros({num_steps, num_envs, cells},
                                 torch::TensorOptions(kActionDtype));
  log_probs = torch::zeros({num_steps, num_envs}, f32);
  values = torch::zeros({num_steps, num_envs}, f32);
  rewards = torch::zeros({num_steps, num_envs}, f32);
  dones = torch::zeros({num_steps, num_envs}, f32);
  truncated = torch::zeros({num_steps, num_envs}, f32);
  truncation_values = torch::zeros({num_steps, num_envs}, f32);
}

void RolloutStorage::Insert(
    int64_t t, const torch::Tensor& obs_t, const torch::Tensor& robot_mask_t,
    const torch::Tensor& factory_mask_t, const nn::SampledActions& actions,
    const torch::Tensor& log_prob, const torch::Tensor& value,
    const torch::Tensor& reward, const torch::Tensor& done,
    const torch::Tensor& truncated_t, const torch::Tensor& truncation_value) {
  LUXRL_CHECK(t >= 0 && t < num_steps_);
  // copy_ converts dtype and device; the shapes must match exactly (no
  // broadcasting of a wrong shape).
  auto put = [t](torch::Tensor& dst, const torch::Tensor& src) {
    torch::Tensor row = dst.select(0, t);
    LUXRL_CHECK(SameSizes(src, row));
    row.copy_(src.detach());
  };
  put(obs, obs_t);
  put(robot_mask, robot_mask_t);
  put(factory_mask, factory_mask_t);
  put(robot_actions, actions.robot);
  put(factory_actions, actions.factory);
  put(log_probs, log_prob);
  put(values, value);
  put(rewards, reward);
  put(dones, done);
  put(truncated, truncated_t);
  put(truncation_values, truncation_value);
}

PpoBatch MakeBatch(const RolloutStorage& storage, const GaeResult& gae) {
  const int64_t b = storage.num_steps() * storage.num_envs();
  LUXRL_CHECK(SameSizes(gae.advantages, storage.values));
  LUXRL_CHECK(SameSizes(gae.returns, storage.values));
  // Views where possible (storage tensors are contiguous): [T, N, ...] ->
  // [T * N, ...] puts step t of game n at row t * N + n.
  auto flat = [b](const torch::Tensor& x) {
    std::vector<int64_t> sizes(x.sizes().begin() + 1, x.sizes().end());
    sizes[0] = b;
    return x.reshape(sizes);
  };
  PpoBatch batch;
  batch.obs = flat(storage.obs);
  batch.robot_mask = flat(storage.robot_mask);
  batch.factory_mask = flat(storage.factory_mask);
  batch.actions.robot = flat(storage.robot_actions);
  batch.actions.factory = flat(storage.factory_actions);
  batch.old_log_probs = storage.log_probs.reshape({b});
  batch.old_values = storage.values.reshape({b});
  batch.advantages = gae.advantages.reshape({b}).to(torch::kFloat);
  batch.returns = gae.returns.reshape({b}).to(torch::kFloat);
  return batch;
}

PpoLoss ComputePpoLoss(
    const torch::Tensor& new_log_probs, const torch::Tensor& entropy,
    const torch::Tensor& new_values, const torch::Tensor& old_log_probs,
    const torch::Tensor& old_values, const torch::Tensor& advantages,
    const torch::Tensor& returns, const proto::PpoConfig& config) {
  LUXRL_CHECK(new_log_probs.defined() && new_log_probs.dim() == 1);
  LUXRL_CHECK(SameSizes(entropy, new_log_probs));
  LUXRL_CHECK(SameSizes(new_values, new_log_probs));
  LUXRL_CHECK(SameSizes(old_log_probs, new_log_probs));
  LUXRL_CHECK(SameSizes(old_values, new_log_probs));
  LUXRL_CHECK(SameSizes(advantages, new_log_probs));
  LUXRL_CHECK(SameSizes(returns, new_log_probs));
  const double clip = config.clip_coef();

  const torch::Tensor old_lp = old_log_probs.detach();
  const torch::Tensor old_v = old_values.detach();
  const torch::Tensor ret = returns.detach();
  torch::Tensor adv = advantages.detach();
  if (config.norm_adv() && adv.numel() > 1) {
    // A single sample has no (unbiased) std; it is left as is.
    adv = (adv - adv.mean()) / (adv.std() + 1e-8);
  }

  const torch::Tensor log_ratio = new_log_probs - old_lp;
  const torch::Tensor ratio = log_ratio.exp();

  PpoLoss loss;
  const torch::Tensor pg1 = -adv * ratio;
  const torch::Tensor pg2 = -adv * torch::clamp(ratio, 1.0 - clip, 1.0 + clip);
  loss.policy_loss = torch::max(pg1, pg2).mean();

  const torch::Tensor v_unclipped = (new_values - ret).pow(2);
  if (config.clip_value_loss()) {
    const torch::Tensor v_clipped =
        old_v + torch::clamp(new_values - old_v, -clip, clip);
    const torch::Tensor v_clipped_loss = (v_clipped - ret).pow(2);
    loss.value_loss = 0.5 * torch::max(v_unclipped, v_clipped_loss).mean();
  } else {
    loss.value_loss = 0.5 * v_unclipped.mean();
  }

  loss.entropy = entropy.mean();
  loss.total = loss.policy_loss - config.ent_coef() * loss.entropy +
               config.vf_coef() * loss.value_loss;

  {
    torch::NoGradGuard no_grad;
    const torch::Tensor lr = log_ratio.detach();
    const torch::Tensor rt = ratio.detach();
    loss.approx_kl = ((rt - 1.0) - lr).mean();
    loss.clip_fraction = ((rt - 1.0).abs() > clip).to(torch::kFloat).mean();
  }
  return loss;
}

double AnnealedLearningRate(const proto::PpoConfig& config, int64_t env_steps) {
  const double lr = config.learning_rate();
  if (config.anneal_env_steps() <= 0) return lr;
  const double frac =
      1.0 - static_cast<double>(std::max<int64_t>(env_steps, 0)) /
                static_cast<double>(config.anneal_env_steps());
  return lr * std::max(0.0, frac);
}

absl::StatusOr<UpdateStats> PpoUpdate(nn::PolicyNet& net,
                                      torch::optim::Adam& optimizer,
                                      const PpoBatch& batch,
                                      const proto::PpoConfig& config,
                                      at::Generator& generator,
                                      const ValueNormalizer* value_norm,
                                      DataParallel* parallel) {
  LUXRL_CHECK(batch.obs.defined() && batch.obs.dim() == 4);
  const int64_t b = batch.obs.size(0);
  LUXRL_CHECK(b > 0);
  LUXRL_CHECK(batch.robot_mask.size(0) == b);
  LUXRL_CHECK(batch.factory_mask.size(0) == b);
  LUXRL_CHECK(batch.actions.robot.size(0) == b);
  LUXRL_CHECK(batch.actions.factory.size(0) == b);
  LUXRL_CHECK(batch.old_log_probs.numel() == b);
  LUXRL_CHECK(batch.old_values.numel() == b);
  LUXRL_CHECK(batch.advantages.numel() == b);
  LUXRL_CHECK(batch.returns.numel() == b);
  LUXRL_CHECK(config.minibatch_size() > 0);
  LUXRL_CHECK(config.update_epochs() >= 0);

  std::vector<torch::Tensor> params = net->parameters();
  LUXRL_CHECK(!params.empty());
  const torch::Device device = params.front().device();
  const int64_t mb_size = config.minibatch_size();
  net->train();

  // Ranks must take the same number of optimizer steps; with equal batch
  // sizes they do, but that is checked, not assumed.
  int64_t minibatches =
      int64_t{config.update_epochs()} * ((b + mb_size - 1) / mb_size);
  if (parallel != nullptr) {
    ASSIGN_OR_RETURN(minibatches, parallel->AgreeOnCount(minibatches));
  }
  UpdateStats stats;
  for (int epoch = 0; epoch < config.update_epochs(); ++epoch) {
    if (stats.minibatches >= minibatches) break;
    const torch::Tensor perm = torch::randperm(b, generator, torch::kLong);
    for (int64_t start = 0; start < b && stats.minibatches < minibatches;
         start += mb_size) {
      const torch::Tensor idx =
          perm.slice(0, start, std::min(start + mb_size, b));
      const torch::Tensor obs = Rows(batch.obs, idx, device).to(torch::kFloat);
      const torch::Tensor robot_mask = RowsLong(batch.robot_mask, idx, device);
      const torch::Tensor factory_mask =
          RowsLong(batch.factory_mask, idx, device);
      nn::SampledActions actions;
      actions.robot = RowsLong(batch.actions.robot, idx, device);
      actions.factory = RowsLong(batch.actions.factory, idx, device);

      const nn::PolicyOutput out = net->forward(obs);
      const nn::ActionEvaluation eval = nn::EvaluateActions(
          out.robot_logits, out.factory_logits, robot_mask, factory_mask,
          actions, config.sum_all_components());
      torch::Tensor old_values =
          Rows(batch.old_values.reshape({b}), idx, device);
      torch::Tensor returns = Rows(batch.returns.reshape({b}), idx, device);
      if (value_norm != nullptr) {
        old_values = value_norm->Normalize(old_values);
        returns = value_norm->Normalize(returns);
      }
      const PpoLoss loss = ComputePpoLoss(
          eval.log_prob, eval.entropy, out.value,
          Rows(batch.old_log_probs.reshape({b}), idx, device), old_values,
          Rows(batch.advantages.reshape({b}), idx, device), returns, config);

      optimizer.zero_grad();
      loss.total.backward();
      if (parallel != nullptr) {
        // Every parameter takes part, with a zero gradient if unused, so that
        // the ranks' flat buffers line up.
        std::vector<torch::Tensor> grads;
        grads.reserve(params.size());
        for (torch::Tensor& p : params) {
          if (!p.grad().defined()) p.mutable_grad() = torch::zeros_like(p);
          grads.push_back(p.grad());
        }
        RETURN_IF_ERROR(parallel->AverageTensors(grads));
      }
      const double grad_norm =
          torch::nn::utils::clip_grad_norm_(params, config.max_grad_norm());
      optimizer.step();

      stats.policy_loss += loss.policy_loss.item<double>();
      stats.value_loss += loss.value_loss.item<double>();
      stats.entropy += loss.entropy.item<double>();
      stats.approx_kl += loss.approx_kl.item<double>();
      stats.clip_fraction += loss.clip_fraction.item<double>();
      stats.total_loss += loss.total.item<double>();
      stats.grad_norm += grad_norm;
      ++stats.minibatches;
    }
  }
  if (stats.minibatches > 0) {
    const double m = static_cast<double>(stats.minibatches);
    stats.policy_loss /= m;
    stats.value_loss /= m;
    stats.entropy /= m;
    stats.approx_kl /= m;
    stats.clip_fraction /= m;
    stats.total_loss /= m;
    stats.grad_norm /= m;
  }
  if (parallel != nullptr) {
    std::vector<torch::Tensor> figures = {torch::tensor(
        {stats.policy_loss, stats.value_loss, stats.entropy, stats.approx_kl,
         stats.clip_fraction, stats.total_loss, stats.grad_norm},
        torch::TensorOptions(torch::kDouble))};
    RETURN_IF_ERROR(parallel->AverageTensors(figures));
    const torch::Tensor f = figures[0];
    stats.policy_loss = f[0].item<double>();
    stats.value_loss = f[1].item<double>();
    stats.entropy = f[2].item<double>();
    stats.approx_kl = f[3].item<double>();
    stats.clip_fraction = f[4].item<double>();
    stats.total_loss = f[5].item<double>();
    stats.grad_norm = f[6].item<double>();
  }

  // 1 - Var[R - V] / Var[R] over the batch with the collection values
  // (CleanRL); NaN when the returns have no variance.
  const torch::Tensor y = ToCpuDouble(batch.returns.reshape({b}));
  const torch::Tensor y_pred = ToCpuDouble(batch.old_values.reshape({b}));
  const double var_y = y.var(/*unbiased=*/false).item<double>();
  stats.explained_variance =
      var_y == 0.0
          ? std::numeric_limits<double>::quiet_NaN()
          : 1.0 - (y - y_pred).var(/*unbiased=*/false).item<double>() / var_y;
  return stats;
}

absl::StatusOr<UpdateStats> LearnFromStorage(
    nn::PolicyNet& net, torch::optim::Adam& optimizer,
    const RolloutStorage& storage, const torch::Tensor& next_value,
    const proto::PpoConfig& config, double learning_rate,
    at::Generator& generator, ValueNormalizer* value_norm,
    DataParallel* parallel) {
  const GaeResult gae =
      ComputeGae(storage.rewards, storage.values, storage.dones,
                 storage.truncated, storage.truncation_values, next_value,
                 storage.gammas, storage.lambdas);
  const PpoBatch batch = MakeBatch(storage, gae);
  if (value_norm != nullptr) {
    const double old_mean = value_norm->mean();
    const double old_std = value_norm->std();
    const torch::Tensor r = ToCpuDouble(gae.returns).reshape({-1});
    std::vector<torch::Tensor> moments = {
        torch::stack({r.mean(), r.pow(2).mean()})};
    if (parallel != nullptr) {
      RETURN_IF_ERROR(parallel->AverageTensors(moments));
    }
    RETURN_IF_ERROR(value_norm->UpdateFromBatchMoments(
        moments[0][0].item<double>(), moments[0][1].item<double>()));
    net->RescaleValueOutput(
        old_std / value_norm->std(),
        (old_mean - value_norm->mean()) / value_norm->std());
  }
  for (auto& group : optimizer.param_groups()) {
    static_cast<torch::optim::AdamOptions&>(group.options()).lr(learning_rate);
  }
  return PpoUpdate(net, optimizer, batch, config, generator, value_norm,
                   parallel);
}

}  // namespace luxrl::learner
