#include "learner/trainer.h"

#include <ATen/CPUGeneratorImpl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <limits>
#include <system_error>
#include <utility>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "common/nn/distributions.h"
#include "common/rl/spec.h"
#include "common/util/status_macros.h"
#include "learner/proto_config.h"
#include "learner/run_config.h"

namespace luxrl::learner {
namespace {

double NowSeconds() {
  return std::chrono::duration<double>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// splitmix64 of a combination: independent-looking seeds for (seed, update,
// purpose) so that a resumed run draws what a fresh one would at that update.
uint64_t Mix(uint64_t a, uint64_t b, uint64_t c = 0) {
  uint64_t x = a + 0x9e3779b97f4a7c15ULL * (b + 1) + 0xbf58476d1ce4e5b9ULL * c;
  x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ULL;
  x = (x ^ (x >> 27)) * 0x94d049bb133111ebULL;
  return x ^ (x >> 31);
}

double Mean(double sum, int64_t n) {
  return n == 0 ? std::numeric_limits<double>::quiet_NaN() : sum / n;
}

int64_t IceDug(const lux::Stats& s) {
  return s.generation.ice.light + s.generation.ice.heavy;
}

constexpr const char* kCsvHeader =
    "update,env_steps,sps,episodes,episode_return,episode_length,win_rate,"
    "ice_dug,water_made,learning_rate,policy_loss,value_loss,entropy,"
    "approx_kl,clip_fraction,grad_norm,explained_variance,pool_size,"
    "rollout_seconds,update_seconds\n";

}  // namespace

Trainer::Trainer(const TrainerOptions& options) : options_(options) {}
Trainer::~Trainer() = default;

absl::StatusOr<std::unique_ptr<Trainer>> Trainer::Create(
    const TrainerOptions& options) {
  RETURN_IF_ERROR(ValidateRunConfig(options.config));
  std::unique_ptr<Trainer> trainer(new Trainer(options));
  RETURN_IF_ERROR(trainer->Init());
  return trainer;
}

absl::Status Trainer::Init() {
  const proto::RunConfig& c = options_.config;
  if (c.torch_threads() > 0) at::set_num_threads(c.torch_threads());
  const std::string run_dir = c.logging().run_dir();
  std::error_code error;
  std::filesystem::create_directories(run_dir + "/checkpoints", error);
  if (error) {
    return absl::PermissionDeniedError(absl::StrCat(
        "cannot create run folder ", run_dir, ": ", error.message()));
  }
  const bool has_run =
      std::filesystem::exists(run_dir + "/checkpoints/LATEST") ||
      std::filesystem::exists(run_dir + "/league/index.json");
  if (has_run && !options_.resume && !options_.random_policy) {
    return absl::FailedPreconditionError(absl::StrCat(
        "run folder ", run_dir,
        " already holds a run; pass --resume to continue it or choose another "
        "logging.run_dir"));
  }

  ASSIGN_OR_RETURN(nn::ModelShape shape, ModelShapeOf(c));
  // LibTorch seeds its default generator nondeterministically; the initial
  // weights must come from the config's seed for runs to be repeatable.
  torch::manual_seed(Mix(c.env().seed(), 0, 3));
  net_ = nn::PolicyNet(shape);
  optimizer_ = std::make_unique<torch::optim::Adam>(
      net_->parameters(), torch::optim::AdamOptions(c.ppo().learning_rate())
                              .eps(c.ppo().adam_eps()));
  state_.model_fingerprint = ModelFingerprint(c);
  state_.config_hash = ConfigHash(c);

  if (!options_.random_policy) {
    ASSIGN_OR_RETURN(league::LeagueConfig league_config, LeagueConfigOf(c));
    league::OpenOptions open;
    open.config = league_config;
    ASSIGN_OR_RETURN(league_, league::League::Open(run_dir + "/league", open));
  }
  ASSIGN_OR_RETURN(sampler_, SamplerConfigOf(c));
  // The learner is not a pool entry; its newest snapshot is the paper's
  // "latest self" and must stay eligible.
  sampler_.exclude_requester = false;

  if (options_.resume) {
    ASSIGN_OR_RETURN(
        state_, ReadLatestCheckpoint(run_dir + "/checkpoints", net_,
                                     *optimizer_, state_.model_fingerprint));
  }

  ASSIGN_OR_RETURN(rl::BatchedEnvConfig env_config, BatchedEnvConfigOf(c));
  env_config.seed = Mix(c.env().seed(), static_cast<uint64_t>(state_.update));
  ASSIGN_OR_RETURN(env_, rl::BatchedEnv::Create(env_config));
  const rl::Spec& spec = env_->spec();
  channels_ = spec.num_planes();
  height_ = spec.height();
  width_ = spec.width();
  storage_ = std::make_unique<RolloutStorage>(
      c.ppo().num_steps(), env_->num_envs(), channels_, height_, width_);

  if (!options_.random_policy) {
    RETURN_IF_ERROR(util::PosixFileSystem()->WriteFileAtomic(
        run_dir + "/config.textproto", config::ToTextConfig(c)));
  }
  csv_path_ = run_dir +
              (options_.random_policy ? "/metrics_random.csv" : "/metrics.csv");
  if (!std::filesystem::exists(csv_path_) || !options_.resume) {
    std::FILE* f = std::fopen(csv_path_.c_str(), "w");
    if (f == nullptr) {
      return absl::PermissionDeniedError(
          absl::StrCat("cannot write ", csv_path_));
    }
    std::fputs(kCsvHeader, f);
    std::fclose(f);
  }
  if (!options_.random_policy && state_.latest_snapshot_id < 0) {
    RETURN_IF_ERROR(RegisterSnapshot());
  }
  return ResetGames();
}

absl::Status Trainer::ResetGames() {
  const int num_envs = env_->num_envs();
  RETURN_IF_ERROR(env_->Reset({}, step_));
  learner_side_.assign(num_envs, 0);
  opponent_of_env_.assign(num_envs, -1);
  episode_return_.assign(num_envs, 0.0);
  sample_rng_.seed(Mix(options_.config.env().seed(),
                       static_cast<uint64_t>(state_.update), 2));
  for (int e = 0; e < num_envs; ++e) {
    learner_side_[e] = e % 2;
    ASSIGN_OR_RETURN(opponent_of_env_[e], SampleOpponent());
  }
  return absl::OkStatus();
}

absl::Status Trainer::RegisterSnapshot() {
  league::CheckpointInfo info;
  info.player_id = "main";
  info.policy_version = state_.update;
  info.env_steps = state_.env_steps;
  info.config_hash = state_.config_hash;
  ASSIGN_OR_RETURN(int64_t id,
                   league_->Register(info, nn::SerializeWeights(net_)));
  state_.latest_snapshot_id = id;
  ++state_.snapshots;
  // Forget loaded opponents that left the pool, unless a game in progress
  // still plays one (its blob may be gone now).
  for (auto it = opponents_.begin(); it != opponents_.end();) {
    const bool in_use =
        std::find(opponent_of_env_.begin(), opponent_of_env_.end(),
                  it->first) != opponent_of_env_.end();
    it = in_use || league_->Get(it->first).ok() ? std::next(it)
                                                : opponents_.erase(it);
  }
  return absl::OkStatus();
}

absl::StatusOr<int64_t> Trainer::SampleOpponent() {
  if (options_.random_policy) return -1;  // random vs random
  ASSIGN_OR_RETURN(league::SampledOpponent sampled,
                   league_->SampleOpponentFor(
                       sampler_, state_.latest_snapshot_id, sample_rng_));
  // Load it now: the entry may be evicted before the game ends.
  RETURN_IF_ERROR(OpponentNet(sampled.entry.id).status());
  return sampled.entry.id;
}

absl::StatusOr<nn::PolicyNet*> Trainer::OpponentNet(int64_t id) {
  auto it = opponents_.find(id);
  if (it != opponents_.end()) return &it->second;
  ASSIGN_OR_RETURN(std::string blob, league_->ReadBlob(id));
  nn::PolicyNet opponent(net_->shape());
  RETURN_IF_ERROR(nn::DeserializeWeights(opponent, blob));
  opponent->eval();
  return &opponents_.emplace(id, std::move(opponent)).first->second;
}

absl::Status Trainer::Update() {
  const proto::RunConfig& c = options_.config;
  const int64_t num_steps = c.ppo().num_steps();
  const int64_t num_envs = env_->num_envs();
  const int64_t cells = height_ * width_;
  const double start = NowSeconds();
  at::Generator generator = at::make_generator<at::CPUGeneratorImpl>(
      Mix(c.env().seed(), static_cast<uint64_t>(state_.update), 1));

  std::vector<rl::RobotChoice> robot(static_cast<size_t>(num_envs) * 2 * cells);
  std::vector<int8_t> factory(robot.size());
  UpdateLog log;
  double return_sum = 0, length_sum = 0, wins = 0, ice_sum = 0, water_sum = 0;
  int64_t finished = 0;
  const torch::Tensor env_index = torch::arange(num_envs);

  // The step buffers of players[k] in games envs[k] (copies).
  struct PlayerViews {
    torch::Tensor obs, robot_mask, factory_mask;
  };
  auto gather = [&](const torch::Tensor& envs, const torch::Tensor& players) {
    PlayerViews views;
    views.obs = torch::from_blob(step_.obs.data(),
                                 {num_envs, 2, channels_, height_, width_})
                    .index({envs, players});
    views.robot_mask = torch::from_blob(step_.robot_mask.data(),
                                        {num_envs, 2, cells}, torch::kInt32)
                           .index({envs, players})
                           .to(torch::kInt64);
    views.factory_mask = torch::from_blob(step_.factory_mask.data(),
                                          {num_envs, 2, cells}, torch::kUInt8)
                             .index({envs, players})
                             .to(torch::kInt64);
    return views;
  };
  auto learner_sides = [&] {
    return torch::tensor(
        std::vector<int64_t>(learner_side_.begin(), learner_side_.end()));
  };
  // The random policy: uniform over the allowed actions of each component.
  auto uniform_logits = [&](int64_t n) {
    return nn::PolicyOutput{
        torch::zeros({n, rl::kRobotLogits, height_, width_}),
        torch::zeros({n, rl::kFactoryLogits, height_, width_}),
        torch::zeros({n})};
  };
  auto write_choices = [&](const nn::SampledActions& actions,
                           const std::vector<int64_t>& envs,
                           const std::vector<int>& players) {
    const torch::Tensor r = actions.robot.to(torch::kInt8).contiguous();
    const torch::Tensor f = actions.factory.to(torch::kInt8).contiguous();
    const int8_t* rp = r.data_ptr<int8_t>();
    const int8_t* fp = f.data_ptr<int8_t>();
    for (size_t k = 0; k < envs.size(); ++k) {
      const size_t base =
          (static_cast<size_t>(envs[k]) * 2 + players[k]) * cells;
      for (int64_t cell = 0; cell < cells; ++cell) {
        const int8_t* a = rp + (k * cells + cell) * 5;
        robot[base + cell] = rl::RobotChoice{a[0], a[1], a[2], a[3], a[4]};
        factory[base + cell] = fp[k * cells + cell];
      }
    }
  };

  {
    torch::NoGradGuard no_grad;
    net_->eval();
    for (int64_t t = 0; t < num_steps; ++t) {
      const torch::Tensor side = learner_sides();
      const PlayerViews learner = gather(env_index, side);
      const torch::Tensor& obs = learner.obs;
      const torch::Tensor& robot_mask = learner.robot_mask;
      const torch::Tensor& factory_mask = learner.factory_mask;
      const nn::PolicyOutput out = options_.random_policy
                                       ? uniform_logits(num_envs)
                                       : net_->forward(obs);
      const torch::Tensor& robot_logits = out.robot_logits;
      const torch::Tensor& factory_logits = out.factory_logits;
      const torch::Tensor& value = out.value;
      const nn::SampledActions actions =
          nn::SampleActions(robot_logits, factory_logits, robot_mask,
                            factory_mask, false, generator);
      const nn::ActionEvaluation evaluation = nn::EvaluateActions(
          robot_logits, factory_logits, robot_mask, factory_mask, actions,
          c.ppo().sum_all_components());
      {
        std::vector<int64_t> envs(num_envs);
        std::vector<int> players(num_envs);
        for (int64_t e = 0; e < num_envs; ++e) {
          envs[e] = e;
          players[e] = learner_side_[e];
        }
        write_choices(actions, envs, players);
      }

      // Opponents, one batch per opponent checkpoint.
      std::map<int64_t, std::vector<int64_t>> groups;
      for (int64_t e = 0; e < num_envs; ++e) {
        groups[opponent_of_env_[e]].push_back(e);
      }
      for (const auto& [id, envs] : groups) {
        const torch::Tensor index = torch::tensor(envs);
        const PlayerViews o = gather(index, 1 - side.index({index}));
        nn::PolicyOutput o_out;
        if (id < 0) {
          o_out = uniform_logits(static_cast<int64_t>(envs.size()));
        } else {
          ASSIGN_OR_RETURN(nn::PolicyNet * opponent, OpponentNet(id));
          o_out = (*opponent)->forward(o.obs);
        }
        const nn::SampledActions o_actions =
            nn::SampleActions(o_out.robot_logits, o_out.factory_logits,
                              o.robot_mask, o.factory_mask, false, generator);
        std::vector<int> players(envs.size());
        for (size_t k = 0; k < envs.size(); ++k) {
          players[k] = 1 - learner_side_[envs[k]];
        }
        write_choices(o_actions, envs, players);
      }

      RETURN_IF_ERROR(env_->Step(robot, factory, step_));

      std::vector<float> reward(num_envs), done(num_envs);
      for (int64_t e = 0; e < num_envs; ++e) {
        reward[e] = step_.rewards[e * 2 + learner_side_[e]];
        done[e] = step_.dones[e] ? 1.0f : 0.0f;
        episode_return_[e] += reward[e];
      }
      const torch::Tensor zeros = torch::zeros({num_envs});
      storage_->Insert(t, obs, robot_mask, factory_mask, actions,
                       evaluation.log_prob, value, torch::tensor(reward),
                       torch::tensor(done), zeros, zeros);

      std::vector<league::Report> reports;
      for (const rl::FinishedGame& game : step_.finished) {
        const int e = game.env;
        const int side_e = learner_side_[e];
        ++finished;
        return_sum += episode_return_[e];
        length_sum += game.length;
        ice_sum += static_cast<double>(IceDug(game.stats[side_e]));
        water_sum += static_cast<double>(game.stats[side_e].generation.water);
        const league::Outcome outcome = game.winner < 0 ? league::Outcome::kDraw
                                        : game.winner == side_e
                                            ? league::Outcome::kWin
                                            : league::Outcome::kLoss;
        wins += outcome == league::Outcome::kWin    ? 1.0
                : outcome == league::Outcome::kDraw ? 0.5
                                                    : 0.0;
        const int64_t opponent = opponent_of_env_[e];
        if (league_ != nullptr && opponent >= 0 &&
            opponent != state_.latest_snapshot_id) {
          reports.push_back({state_.latest_snapshot_id, opponent, outcome});
        }
        episode_return_[e] = 0;
        ASSIGN_OR_RETURN(opponent_of_env_[e], SampleOpponent());
      }
      if (!reports.empty()) {
        // Rejections (e.g. a rating gap the library refuses) are counted by
        // the league; only an IO error stops training.
        RETURN_IF_ERROR(league_->ReportResults(reports).status());
      }
    }
  }
  state_.env_steps += num_steps * num_envs;
  state_.episodes += finished;
  const double rollout_end = NowSeconds();
  log.rollout_seconds = rollout_end - start;

  log.learning_rate = AnnealedLearningRate(c.ppo(), state_.env_steps);
  if (!options_.random_policy) {
    torch::Tensor next_value;
    {
      torch::NoGradGuard no_grad;
      next_value = net_->forward(gather(env_index, learner_sides()).obs).value;
    }
    const double gamma = step_.phase.gamma;
    const double lambda = step_.phase.lambda;
    const GaeResult gae =
        ComputeGae(storage_->rewards, storage_->values, storage_->dones,
                   storage_->truncated, storage_->truncation_values, next_value,
                   gamma, lambda);
    const PpoBatch batch = MakeBatch(*storage_, gae);
    for (auto& group : optimizer_->param_groups()) {
      static_cast<torch::optim::AdamOptions&>(group.options())
          .lr(log.learning_rate);
    }
    net_->train();
    log.ppo = PpoUpdate(net_, *optimizer_, batch, c.ppo(), generator);
  }
  log.update_seconds = NowSeconds() - rollout_end;
  ++state_.update;
  if (!options_.random_policy &&
      state_.update % c.self_play().snapshot_every_updates() == 0) {
    RETURN_IF_ERROR(RegisterSnapshot());
  }

  log.update = state_.update;
  log.env_steps = state_.env_steps;
  log.sps = static_cast<double>(num_steps * num_envs) /
            std::max(1e-9, NowSeconds() - start);
  log.episodes = finished;
  log.episode_return = Mean(return_sum, finished);
  log.episode_length = Mean(length_sum, finished);
  log.win_rate = Mean(wins, finished);
  log.ice_dug = Mean(ice_sum, finished);
  log.water_made = Mean(water_sum, finished);
  log.pool_size =
      league_ == nullptr ? 0 : static_cast<int64_t>(league_->size());
  logs_.push_back(log);
  WriteLog(log);
  if (!options_.random_policy &&
      state_.update % c.logging().checkpoint_every_updates() == 0) {
    RETURN_IF_ERROR(SaveCheckpoint());
  }
  return absl::OkStatus();
}

void Trainer::WriteLog(const UpdateLog& log) {
  if (std::FILE* f = std::fopen(csv_path_.c_str(), "a")) {
    std::fprintf(f,
                 "%lld,%lld,%.1f,%lld,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,%.6g,"
                 "%.6g,%.6g,%.6g,%.6g,%.6g,%lld,%.3f,%.3f\n",
                 static_cast<long long>(log.update),
                 static_cast<long long>(log.env_steps), log.sps,
                 static_cast<long long>(log.episodes), log.episode_return,
                 log.episode_length, log.win_rate, log.ice_dug, log.water_made,
                 log.learning_rate, log.ppo.policy_loss, log.ppo.value_loss,
                 log.ppo.entropy, log.ppo.approx_kl, log.ppo.clip_fraction,
                 log.ppo.grad_norm, log.ppo.explained_variance,
                 static_cast<long long>(log.pool_size), log.rollout_seconds,
                 log.update_seconds);
    std::fclose(f);
  }
  if (options_.console == nullptr ||
      log.update % options_.config.logging().log_every_updates() != 0) {
    return;
  }
  *options_.console << absl::StrFormat(
      "update %4d | steps %9d | %6.0f sps | episodes %3d ret %7.2f len %5.1f "
      "win %.2f ice %6.0f water %5.0f | pi %+.4f v %.4f ent %6.2f kl %.4f "
      "clip %.3f | lr %.2e | pool %d | %.1fs+%.1fs\n",
      log.update, log.env_steps, log.sps, log.episodes, log.episode_return,
      log.episode_length, log.win_rate, log.ice_dug, log.water_made,
      log.ppo.policy_loss, log.ppo.value_loss, log.ppo.entropy,
      log.ppo.approx_kl, log.ppo.clip_fraction, log.learning_rate,
      log.pool_size, log.rollout_seconds, log.update_seconds);
  options_.console->flush();
}

absl::Status Trainer::SaveCheckpoint() {
  return WriteCheckpoint(options_.config.logging().run_dir() + "/checkpoints",
                         net_, *optimizer_, state_);
}

absl::Status Trainer::RunUpdates(int n) {
  for (int i = 0; i < n; ++i) RETURN_IF_ERROR(Update());
  return absl::OkStatus();
}

absl::Status Trainer::Run() {
  const proto::RunConfig& c = options_.config;
  const double start = NowSeconds();
  while (!stop_.load()) {
    if (c.max_updates() > 0 && state_.update >= c.max_updates()) break;
    if (c.total_env_steps() > 0 && state_.env_steps >= c.total_env_steps()) {
      break;
    }
    if (c.max_minutes() > 0 && NowSeconds() - start >= 60 * c.max_minutes()) {
      break;
    }
    RETURN_IF_ERROR(Update());
  }
  if (options_.random_policy) return absl::OkStatus();
  return SaveCheckpoint();
}

}  // namespace luxrl::learner
