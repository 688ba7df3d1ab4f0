#include "learner/bc.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <memory>
#include <numeric>
#include <random>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "common/agents/match.h"
#include "common/agents/policy_agent.h"
#include "common/agents/scripted_agent.h"
#include "common/config/run_config.h"
#include "common/config/text_config.h"
#include "common/lux/mapgen.h"
#include "common/metrics/metrics_log.h"
#include "common/nn/distributions.h"
#include "common/util/clock.h"
#include "common/util/file_system.h"
#include "common/util/status_macros.h"
#include "learner/checkpoint.h"
#include "learner/trainer.h"

namespace luxrl::learner {

absl::StatusOr<std::vector<BcExample>> RecordScriptedGames(
    const rl::BatchedEnvConfig& env, const BcRecordOptions& options,
    BcReport* report) {
  if (options.games < 1 || options.max_turns < 0 ||
      !(options.turn_fraction > 0 && options.turn_fraction <= 1)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "behaviour cloning: games ", options.games, " (at least 1), max_turns ",
        options.max_turns, " (0 or more), turn_fraction ",
        options.turn_fraction, " (in (0, 1])"));
  }
  ASSIGN_OR_RETURN(rl::Spec spec, rl::Spec::Create(env.env.map_size,
                                                   env.features, env.actions));
  BcReport local;
  BcReport& r = report != nullptr ? *report : local;
  std::vector<BcExample> examples;
  const int cells = spec.num_cells();
  std::vector<rl::EncodingLoss> loss(cells);
  rl::ActionMasks masks;
  for (int g = 0; g < options.games; ++g) {
    const int64_t seed = options.first_seed + g;
    const int teacher_side = g % 2;
    ASSIGN_OR_RETURN(std::unique_ptr<agents::Agent> teacher,
                     agents::MakeScriptedAgent(options.teacher, seed));
    ASSIGN_OR_RETURN(std::unique_ptr<agents::Agent> opponent,
                     agents::MakeScriptedAgent(options.opponent, seed + 1));
    ASSIGN_OR_RETURN(lux::Game game, lux::ResetGame(env.env, seed));
    int turns = 0;
    lux::StepResult last;
    std::mt19937_64 keep_rng(static_cast<uint64_t>(seed));
    std::bernoulli_distribution keep(options.turn_fraction);
    while (!game.done() &&
           (options.max_turns == 0 || turns < options.max_turns)) {
      lux::JointAction joint;
      // The teacher acts every turn, also when it only labels: the scripted
      // agents may keep state across the turns of a game.
      const lux::PlayerAction label = teacher->Act(game, teacher_side);
      joint[teacher_side] = options.driver == nullptr
                                ? label
                                : options.driver->Act(game, teacher_side);
      joint[1 - teacher_side] = opponent->Act(game, 1 - teacher_side);
      const bool main_phase = game.phase() == lux::Phase::kMain;
      if (main_phase) ++turns;
      if (main_phase && keep(keep_rng)) {
        BcExample e;
        e.planes = rl::EncodePlanes(spec, game, teacher_side);
        rl::ComputeMasks(spec, game, teacher_side, masks, env.masks);
        e.robot_mask = masks.robot;
        e.factory_mask = masks.factory;
        e.robot.assign(cells, rl::RobotChoice{});
        e.factory.assign(cells, rl::kFactoryNoop);
        rl::EncodeActions(spec, game, teacher_side, label, e.robot.data(),
                          e.factory.data());
        rl::CheckEncoding(spec, game, teacher_side, label, e.robot.data(),
                          loss.data());
        for (int c = 0; c < cells; ++c) {
          if (e.robot_mask[c] != 0) {
            if (loss[c] == rl::EncodingLoss::kPickup &&
                options.approximate_pickups &&
                e.robot[c].type == rl::kRobotPickup &&
                rl::RobotChoiceAllowed(e.robot[c], e.robot_mask[c])) {
              ++r.approximate_pickups;
              ++r.robot_cells;
            } else if (loss[c] != rl::EncodingLoss::kNone) {
              ++r.lost[static_cast<int>(loss[c])];
              e.robot_mask[c] = 0;
            } else if (!rl::RobotChoiceAllowed(e.robot[c], e.robot_mask[c])) {
              ++r.masked;
              e.robot_mask[c] = 0;
            } else {
              ++r.robot_cells;
            }
          }
          if (e.factory_mask[c] != 0) {
            if ((e.factory_mask[c] & (1u << e.factory[c])) == 0) {
              ++r.masked;
              e.factory_mask[c] = 0;
            } else {
              ++r.factory_cells;
            }
          }
        }
        examples.push_back(std::move(e));
      }
      last = game.Step(joint);
    }
    ++r.games;
    r.turns += turns;
    if (!game.state().factories[teacher_side].empty()) ++r.survived;
    if (last.done &&
        last.rewards[teacher_side] > last.rewards[1 - teacher_side]) {
      ++r.teacher_wins;
    }
  }
  return examples;
}

absl::StatusOr<BcStats> BcStep(nn::PolicyNet& net,
                               torch::optim::Optimizer* optimizer,
                               const rl::Spec& spec,
                               const std::vector<BcExample>& examples,
                               const std::vector<int64_t>& indices) {
  if (indices.empty()) return absl::InvalidArgumentError("no examples");
  const int64_t b = static_cast<int64_t>(indices.size());
  const int64_t n = spec.num_cells();
  torch::Tensor obs =
      torch::empty({b, spec.num_planes(), spec.height(), spec.width()});
  torch::Tensor robot_mask = torch::empty({b, n}, torch::kLong);
  torch::Tensor factory_mask = torch::empty({b, n}, torch::kLong);
  torch::Tensor robot = torch::empty({b, n, 5}, torch::kLong);
  torch::Tensor factory = torch::empty({b, n}, torch::kLong);
  auto rm = robot_mask.accessor<int64_t, 2>();
  auto fm = factory_mask.accessor<int64_t, 2>();
  auto ra = robot.accessor<int64_t, 3>();
  auto fa = factory.accessor<int64_t, 2>();
  for (int64_t i = 0; i < b; ++i) {
    const int64_t index = indices[static_cast<size_t>(i)];
    if (index < 0 || index >= static_cast<int64_t>(examples.size())) {
      return absl::InvalidArgumentError(
          absl::StrCat("example ", index, " of ", examples.size()));
    }
    const BcExample& e = examples[static_cast<size_t>(index)];
    RETURN_IF_ERROR(rl::DecodePlanes(spec, e.planes, obs[i].data_ptr<float>()));
    for (int64_t c = 0; c < n; ++c) {
      rm[i][c] = e.robot_mask[c];
      fm[i][c] = e.factory_mask[c];
      const rl::RobotChoice& r = e.robot[c];
      ra[i][c][0] = r.type;
      ra[i][c][1] = r.move_direction;
      ra[i][c][2] = r.transfer_direction;
      ra[i][c][3] = r.amount;
      ra[i][c][4] = r.resource;
      fa[i][c] = e.factory[c];
    }
  }
  const torch::Device device = net->parameters().front().device();
  const bool train = optimizer != nullptr;
  torch::AutoGradMode grad(train);
  const nn::PolicyOutput out = net->forward(obs.to(device));
  nn::SampledActions actions{robot, factory};
  const nn::ActionEvaluation evaluation = nn::EvaluateActions(
      out.robot_logits, out.factory_logits, robot_mask, factory_mask, actions);
  const int64_t cells = (robot_mask != 0).sum().item<int64_t>() +
                        (factory_mask != 0).sum().item<int64_t>();
  const torch::Tensor loss = -evaluation.log_prob.sum() /
                             static_cast<double>(std::max<int64_t>(1, cells));
  if (train) {
    optimizer->zero_grad();
    loss.backward();
    optimizer->step();
  }
  BcStats stats;
  stats.loss = loss.item<double>();
  stats.cells = cells;
  {
    torch::NoGradGuard no_grad;
    const nn::SampledActions best = nn::SampleActions(
        out.robot_logits.detach(), out.factory_logits.detach(), robot_mask,
        factory_mask, /*deterministic=*/true);
    const torch::Tensor used = (robot_mask != 0).to(device);
    const int64_t robots = used.sum().item<int64_t>();
    const torch::Tensor same =
        best.robot.select(2, 0).eq(robot.select(2, 0).to(device)) & used;
    stats.type_accuracy =
        robots == 0 ? 0.0
                    : static_cast<double>(same.sum().item<int64_t>()) /
                          static_cast<double>(robots);
  }
  return stats;
}

namespace {

// A net of its own with `net`'s weights (a PolicyNet is a handle).
absl::StatusOr<nn::PolicyNet> CopyOfNet(nn::PolicyNet& net) {
  nn::PolicyNet copy(net->shape());
  RETURN_IF_ERROR(nn::DeserializeWeights(copy, nn::SerializeWeights(net)));
  return copy;
}

}  // namespace

absl::StatusOr<std::unique_ptr<agents::Agent>> MakeDaggerStudent(
    const proto::RunConfig& config, nn::PolicyNet net, int round) {
  ASSIGN_OR_RETURN(nn::PolicyNet copy, CopyOfNet(net));
  agents::PolicyAgentOptions options;
  options.config = config;
  options.seed = static_cast<uint64_t>(config.env().seed() + round);
  options.deterministic = config.bc().dagger_deterministic();
  options.name = "student";
  return agents::MakePolicyAgentOfNet(copy, options);
}

double BcValidation::WinRate() const {
  return games == 0 ? std::nan("")
                    : (wins + 0.5 * draws) / static_cast<double>(games);
}

bool BetterValidation(const BcValidation& a, const BcValidation& b) {
  const double a_rate = a.WinRate(), b_rate = b.WinRate();
  if (a_rate != b_rate) return a_rate > b_rate;
  return a.survived > b.survived;
}

absl::StatusOr<BcValidation> ValidatePolicy(const proto::RunConfig& config,
                                            nn::PolicyNet net) {
  const proto::BehaviourCloningConfig& bc = config.bc();
  ASSIGN_OR_RETURN(rl::BatchedEnvConfig env,
                   config::BatchedEnvConfigOf(config));
  ASSIGN_OR_RETURN(nn::PolicyNet copy, CopyOfNet(net));
  agents::PolicyAgentOptions options;
  options.config = config;
  options.deterministic = true;
  options.name = "validated";
  ASSIGN_OR_RETURN(std::unique_ptr<agents::Agent> policy,
                   agents::MakePolicyAgentOfNet(copy, options));
  BcValidation v;
  for (int g = 0; g < bc.validation_games(); ++g) {
    const int64_t seed = bc.validation_first_seed() + g / 2;
    const int side = g % 2;
    ASSIGN_OR_RETURN(std::unique_ptr<agents::Agent> opponent,
                     agents::MakeScriptedAgent(bc.opponent(), seed + 1));
    ASSIGN_OR_RETURN(agents::GameOutcome outcome,
                     side == 0
                         ? agents::PlayGame(env.env, seed, *policy, *opponent)
                         : agents::PlayGame(env.env, seed, *opponent, *policy));
    ++v.games;
    if (outcome.winner == side) ++v.wins;
    if (outcome.winner == -1) ++v.draws;
    if (outcome.factories[side] > 0) ++v.survived;
    v.turns += outcome.turns;
  }
  return v;
}

namespace {

// The update-0 checkpoint of `net` in run_dir/checkpoints, then its entry in
// the run's league (after the checkpoint, as Trainer::Update orders them);
// returns the entry's id.
absl::StatusOr<int64_t> WriteUpdateZeroPolicy(const proto::RunConfig& config,
                                              nn::PolicyNet& net,
                                              torch::optim::Optimizer& adam,
                                              const TrainerState& state,
                                              int keep,
                                              util::FileSystem* files) {
  RETURN_IF_ERROR(WriteCheckpoint(config.logging().run_dir() + "/checkpoints",
                                  net, adam, state, keep, files));
  ASSIGN_OR_RETURN(std::unique_ptr<league::League> league,
                   OpenRunLeague(config, files));
  return RegisterLearnerSnapshot(*league, state, net);
}

}  // namespace

absl::StatusOr<nn::PolicyNet> AverageNets(
    const std::vector<nn::PolicyNet>& members) {
  if (members.empty()) {
    return absl::InvalidArgumentError("averaging weights: no members");
  }
  nn::PolicyNet first = members[0];
  ASSIGN_OR_RETURN(nn::PolicyNet mean, CopyOfNet(first));
  torch::NoGradGuard no_grad;
  // Parameters and buffers by name, so that members of another shape are
  // refused rather than averaged position by position.
  auto tensors_of = [](const nn::PolicyNet& net) {
    torch::OrderedDict<std::string, torch::Tensor> all =
        net->named_parameters();
    for (const auto& item : net->named_buffers()) {
      all.insert(item.key(), item.value());
    }
    return all;
  };
  torch::OrderedDict<std::string, torch::Tensor> out = tensors_of(mean);
  std::vector<torch::OrderedDict<std::string, torch::Tensor>> in;
  for (const nn::PolicyNet& member : members) in.push_back(tensors_of(member));
  for (size_t m = 1; m < in.size(); ++m) {
    if (in[m].size() != out.size()) {
      return absl::InvalidArgumentError(absl::StrCat(
          "averaging weights: member ", m + 1, " has ", in[m].size(),
          " tensors, member 1 has ", out.size(), " (another model)"));
    }
  }
  for (auto& item : out) {
    torch::Tensor& target = item.value();
    for (size_t m = 1; m < in.size(); ++m) {
      const torch::Tensor* other = in[m].find(item.key());
      if (other == nullptr || !other->sizes().equals(target.sizes())) {
        return absl::InvalidArgumentError(
            absl::StrCat("averaging weights: member ", m + 1, " has no tensor ",
                         item.key(), " of member 1's size (another model)"));
      }
    }
    if (!target.is_floating_point()) continue;
    for (size_t m = 1; m < in.size(); ++m) target.add_(in[m][item.key()]);
    target.div_(static_cast<double>(in.size()));
  }
  return mean;
}

absl::Status WriteAveragedRun(const std::vector<std::string>& members,
                              const std::string& config_path,
                              const std::string& run_dir,
                              std::ostream* console) {
  if (members.empty()) {
    return absl::InvalidArgumentError("averaging weights: no checkpoints");
  }
  if (run_dir.empty()) {
    return absl::InvalidArgumentError("averaging weights: no output run dir");
  }
  agents::PolicyAgentOptions resolved;
  RETURN_IF_ERROR(agents::ResolvePolicySpec(
      absl::StrCat("ensemble:", absl::StrJoin(members, ",")), config_path,
      &resolved));
  proto::RunConfig config = resolved.config;
  config.mutable_logging()->set_run_dir(run_dir);
  ASSIGN_OR_RETURN(nn::ModelShape shape, config::ModelShapeOf(config));
  std::vector<nn::PolicyNet> nets;
  for (const std::string& member : members) {
    std::error_code ignored;
    const std::string file = std::filesystem::is_directory(member, ignored)
                                 ? member + "/model.pt"
                                 : member;
    nn::PolicyNet net(shape);
    if (absl::Status s = nn::LoadWeights(net, file); !s.ok()) {
      return absl::Status(s.code(), absl::StrCat(file, ": ", s.message()));
    }
    nets.push_back(std::move(net));
  }
  ASSIGN_OR_RETURN(nn::PolicyNet mean, AverageNets(nets));

  util::FileSystem* files = util::PosixFileSystem();
  const std::string checkpoints = run_dir + "/checkpoints";
  if (HasCheckpoint(checkpoints, files)) {
    return absl::FailedPreconditionError(absl::StrCat(
        run_dir, " already holds a checkpoint (name a new folder)"));
  }
  RETURN_IF_ERROR(files->CreateDir(run_dir));
  RETURN_IF_ERROR(files->WriteFileAtomic(run_dir + "/config.textproto",
                                         config::ToTextConfig(config)));
  TrainerState state;
  state.model_fingerprint = config::ModelFingerprint(config);
  state.config_hash = config::ConfigHash(config);
  torch::optim::Adam adam(mean->parameters(), torch::optim::AdamOptions(
                                                  config.bc().learning_rate()));
  ASSIGN_OR_RETURN(const int64_t entry,
                   WriteUpdateZeroPolicy(config, mean, adam, state,
                                         /*keep=*/1, files));
  if (console != nullptr) {
    *console << "average_weights: the mean of " << members.size()
             << " checkpoints in " << checkpoints
             << "/ckpt-00000000, registered in " << run_dir
             << "/league as entry " << entry << "\n";
  }
  return absl::OkStatus();
}

std::string EpochCheckpointDir(const std::string& run_dir, int epoch) {
  return absl::StrFormat("%s/epochs/epoch-%02d", run_dir, epoch);
}

absl::Status RunBehaviourCloning(const proto::RunConfig& config,
                                 std::ostream* console) {
  RETURN_IF_ERROR(config::ValidateRunConfig(config));
  const proto::BehaviourCloningConfig& bc = config.bc();
  const std::string run_dir = config.logging().run_dir();
  util::FileSystem* files = util::PosixFileSystem();
  RETURN_IF_ERROR(files->CreateDir(run_dir));
  const std::string checkpoints = run_dir + "/checkpoints";
  if (HasCheckpoint(checkpoints, files)) {
    return absl::FailedPreconditionError(
        absl::StrCat(run_dir,
                     " already holds a checkpoint: behaviour cloning starts a "
                     "run (use a new logging.run_dir)"));
  }
  // First, so that the epochs' checkpoints can be evaluated while the run
  // goes on (a policy's config is found beside or above its checkpoint).
  RETURN_IF_ERROR(files->WriteFileAtomic(run_dir + "/config.textproto",
                                         config::ToTextConfig(config)));
  TrainerState state;
  state.model_fingerprint = config::ModelFingerprint(config);
  state.config_hash = config::ConfigHash(config);
  if (config.torch_threads() > 0) at::set_num_threads(config.torch_threads());
  auto say = [console](const std::string& line) {
    if (console != nullptr) *console << "bc: " << line << "\n" << std::flush;
  };
  ASSIGN_OR_RETURN(rl::BatchedEnvConfig env,
                   config::BatchedEnvConfigOf(config));
  ASSIGN_OR_RETURN(rl::Spec spec, rl::Spec::Create(env.env.map_size,
                                                   env.features, env.actions));
  BcRecordOptions record;
  record.teacher = bc.teacher();
  record.opponent = bc.opponent();
  record.first_seed = bc.first_seed();
  record.games = bc.games();
  record.max_turns = bc.max_turns();
  record.turn_fraction = bc.turn_fraction();
  const double t0 = util::MonotonicSeconds();
  BcReport report;
  ASSIGN_OR_RETURN(std::vector<BcExample> train,
                   RecordScriptedGames(env, record, &report));
  std::vector<BcExample> held_out;
  BcReport held_out_report;
  if (bc.held_out_games() > 0) {
    record.first_seed = bc.first_seed() + bc.games();
    record.games = bc.held_out_games();
    ASSIGN_OR_RETURN(held_out,
                     RecordScriptedGames(env, record, &held_out_report));
  }
  std::string lost;
  for (int l = 1; l < rl::kNumEncodingLosses; ++l) {
    if (report.lost[l] == 0) continue;
    absl::StrAppend(&lost, lost.empty() ? "" : ", ",
                    rl::EncodingLossName(static_cast<rl::EncodingLoss>(l)), " ",
                    report.lost[l]);
  }
  say(absl::StrFormat(
      "%s (teacher) vs %s: %d games, %d turns (teacher won %d) in %.1f s; in "
      "the loss %d robot (%d approximate pickups) and %d factory turns; left "
      "out: %s%s%d masked; held out: %d games, %d turns",
      bc.teacher(), bc.opponent(), report.games, report.turns,
      report.teacher_wins, util::MonotonicSeconds() - t0, report.robot_cells,
      report.approximate_pickups, report.factory_cells, lost,
      lost.empty() ? "" : ", ", report.masked, held_out_report.games,
      held_out_report.turns));

  ASSIGN_OR_RETURN(nn::ModelShape shape, config::ModelShapeOf(config));
  torch::manual_seed(static_cast<uint64_t>(config.env().seed()));
  nn::PolicyNet net(shape);
  torch::optim::Adam adam(net->parameters(),
                          torch::optim::AdamOptions(bc.learning_rate()));
  if (!bc.init_from().empty()) {
    ASSIGN_OR_RETURN(
        LoadedCheckpoint loaded,
        ReadLatestCheckpoint(bc.init_from(), net, adam,
                             config::ModelFingerprint(config), files));
    // The loaded state carries the earlier run's learning rate; each epoch
    // sets this run's (run_epoch), as a clone is refined gently.
    say(absl::StrCat("starting from the policy and optimizer of ",
                     loaded.path, " (learning rate ", bc.learning_rate(),
                     ")"));
  }
  // The moving average of the weights (bc.ema_decay), updated after every
  // step; it starts as the starting weights.
  const bool averaging = bc.ema_decay() > 0;
  ASSIGN_OR_RETURN(nn::PolicyNet average, CopyOfNet(net));
  auto update_average = [&]() {
    torch::NoGradGuard no_grad;
    const std::vector<torch::Tensor> from = net->parameters();
    std::vector<torch::Tensor> to = average->parameters();
    for (size_t i = 0; i < from.size(); ++i) {
      to[i].mul_(bc.ema_decay()).add_(from[i], 1 - bc.ema_decay());
    }
  };
  // The best validated candidate so far (bc.validation_games): its weights
  // and the optimizer state of its epoch, which the checkpoint then holds.
  struct Candidate {
    BcValidation validation;
    int epoch = -1;
    bool average = false;
    std::string weights, optimizer;
  };
  Candidate best;
  const bool validating = bc.validation_games() > 0;

  metrics::MetricsLogOptions log_options;
  log_options.csv_path = run_dir + "/metrics_bc.csv";
  log_options.columns = {"epoch",
                         "bc_train_loss",
                         "bc_heldout_loss",
                         "bc_heldout_type_accuracy",
                         "bc_seconds",
                         "bc_train_turns",
                         "bc_student_turns",
                         "bc_student_survival",
                         "bc_validation_win_rate",
                         "bc_validation_survival",
                         "bc_average_validation_win_rate",
                         "bc_average_validation_survival",
                         "bc_learning_rate"};
  log_options.step_column = "epoch";
  if (config.logging().tensorboard()) {
    log_options.tensorboard_dir = run_dir + "/tb_bc";
  }
  log_options.files = files;
  ASSIGN_OR_RETURN(std::unique_ptr<metrics::MetricsLog> log,
                   metrics::MetricsLog::Open(log_options, nullptr));

  auto evaluate = [&]() -> absl::StatusOr<BcStats> {
    BcStats total;
    double loss_sum = 0, accuracy_sum = 0;
    for (size_t i = 0; i < held_out.size();
         i += static_cast<size_t>(bc.minibatch_size())) {
      std::vector<int64_t> chunk;
      for (size_t j = i;
           j < std::min(held_out.size(),
                        i + static_cast<size_t>(bc.minibatch_size()));
           ++j) {
        chunk.push_back(static_cast<int64_t>(j));
      }
      ASSIGN_OR_RETURN(BcStats s, BcStep(net, nullptr, spec, held_out, chunk));
      loss_sum += s.loss * static_cast<double>(s.cells);
      accuracy_sum += s.type_accuracy * static_cast<double>(s.cells);
      total.cells += s.cells;
    }
    const double cells = static_cast<double>(std::max<int64_t>(1, total.cells));
    total.loss = held_out.empty() ? std::nan("") : loss_sum / cells;
    total.type_accuracy =
        held_out.empty() ? std::nan("") : accuracy_sum / cells;
    return total;
  };

  // Plays the epoch's candidates (the iterate, and the average) when
  // validating and keeps the best; the four validation columns of its row.
  auto validate = [&](int at_epoch) -> absl::StatusOr<std::array<double, 4>> {
    const double nan = std::nan("");
    std::array<double, 4> columns = {nan, nan, nan, nan};
    if (!validating) return columns;
    for (const bool of_average : {false, true}) {
      if (of_average && !averaging) continue;
      nn::PolicyNet& candidate = of_average ? average : net;
      ASSIGN_OR_RETURN(BcValidation v, ValidatePolicy(config, candidate));
      const size_t column = of_average ? 2 : 0;
      columns[column] = v.WinRate();
      columns[column + 1] =
          static_cast<double>(v.survived) / static_cast<double>(v.games);
      say(absl::StrFormat(
          "epoch %d%s: validation vs %s %d-%d-%d (win rate %.3f), survived %d "
          "of %d, %.0f turns per game | %.0f s",
          at_epoch, of_average ? " (average)" : "", bc.opponent(), v.wins,
          v.draws, v.games - v.wins - v.draws, v.WinRate(), v.survived, v.games,
          static_cast<double>(v.turns) / v.games,
          util::MonotonicSeconds() - t0));
      // A tie goes to the later candidate (trained on more states).
      if (best.epoch >= 0 && BetterValidation(best.validation, v)) continue;
      best.validation = v;
      best.epoch = at_epoch;
      best.average = of_average;
      best.weights = nn::SerializeWeights(candidate);
      torch::serialize::OutputArchive archive;
      adam.save(archive);
      std::ostringstream bytes;
      archive.save_to(bytes);
      best.optimizer = bytes.str();
    }
    return columns;
  };

  std::mt19937_64 rng(config.env().seed());
  std::vector<int64_t> order;
  int epoch = 0;
  // One shuffled pass over `train`, its held-out evaluation and its row;
  // `student` holds the DAgger round's games (null before the rounds).
  const int total_epochs =
      bc.epochs() + bc.dagger_rounds() * bc.dagger_epochs();
  // The last bc.average_last_epochs iterates' weights, oldest first.
  std::deque<std::string> recent;
  auto run_epoch = [&](const BcReport* student) -> absl::Status {
    ++epoch;
    double learning_rate = bc.learning_rate();
    if (bc.has_last_learning_rate() && total_epochs > 1) {
      learning_rate *=
          std::pow(bc.last_learning_rate() / bc.learning_rate(),
                   static_cast<double>(epoch - 1) / (total_epochs - 1));
    }
    // Also replaces the rate a bc.init_from optimizer state carries.
    for (torch::optim::OptimizerParamGroup& group : adam.param_groups()) {
      static_cast<torch::optim::AdamOptions&>(group.options())
          .lr(learning_rate);
    }
    order.resize(train.size());
    std::iota(order.begin(), order.end(), 0);
    std::shuffle(order.begin(), order.end(), rng);
    double loss_sum = 0;
    int64_t cells = 0;
    for (size_t i = 0; i < order.size();
         i += static_cast<size_t>(bc.minibatch_size())) {
      const std::vector<int64_t> batch(
          order.begin() + static_cast<std::ptrdiff_t>(i),
          order.begin() +
              static_cast<std::ptrdiff_t>(std::min(
                  order.size(), i + static_cast<size_t>(bc.minibatch_size()))));
      ASSIGN_OR_RETURN(BcStats s, BcStep(net, &adam, spec, train, batch));
      if (averaging) update_average();
      loss_sum += s.loss * static_cast<double>(s.cells);
      cells += s.cells;
    }
    const double train_loss =
        loss_sum / static_cast<double>(std::max<int64_t>(1, cells));
    ASSIGN_OR_RETURN(BcStats held, evaluate());
    const double nan = std::nan("");
    const double student_turns = student == nullptr
                                     ? nan
                                     : static_cast<double>(student->turns) /
                                           static_cast<double>(student->games);
    const double student_survival =
        student == nullptr ? nan
                           : static_cast<double>(student->survived) /
                                 static_cast<double>(student->games);
    say(absl::StrFormat(
        "epoch %d: train loss %.4f on %d turns | held-out loss %.4f, type "
        "accuracy %.3f | %.0f s",
        epoch, train_loss, train.size(), held.loss, held.type_accuracy,
        util::MonotonicSeconds() - t0));
    ASSIGN_OR_RETURN(const auto validation, validate(epoch));
    RETURN_IF_ERROR(log->Append(
        {static_cast<double>(epoch), train_loss, held.loss, held.type_accuracy,
         util::MonotonicSeconds() - t0, static_cast<double>(train.size()),
         student_turns, student_survival, validation[0], validation[1],
         validation[2], validation[3], learning_rate}));
    if (bc.average_last_epochs() > 1) {
      recent.push_back(nn::SerializeWeights(net));
      if (recent.size() > static_cast<size_t>(bc.average_last_epochs())) {
        recent.pop_front();
      }
    }
    // Every epoch's iterate as a checkpoint of its own, so that iterates can
    // be compared by evaluation after the run (the argmax policy's win rate
    // swings from epoch to epoch) or continued with bc.init_from.
    return WriteCheckpoint(EpochCheckpointDir(run_dir, epoch), net, adam, state,
                           /*keep=*/1, files);
  };
  ASSIGN_OR_RETURN(BcStats start, evaluate());
  say(absl::StrFormat("epoch 0: held-out loss %.4f, type accuracy %.3f",
                      start.loss, start.type_accuracy));
  // A loaded policy is a candidate as it is; fresh weights are not.
  std::array<double, 4> start_validation;
  start_validation.fill(std::nan(""));
  if (!bc.init_from().empty()) {
    ASSIGN_OR_RETURN(start_validation, validate(0));
  }
  RETURN_IF_ERROR(log->Append(
      {0, std::nan(""), start.loss, start.type_accuracy,
       util::MonotonicSeconds() - t0, static_cast<double>(train.size()),
       std::nan(""), std::nan(""), start_validation[0], start_validation[1],
       start_validation[2], start_validation[3], std::nan("")}));
  for (int e = 0; e < bc.epochs(); ++e) RETURN_IF_ERROR(run_epoch(nullptr));

  // DAgger rounds: the student plays, the teacher labels.
  int64_t next_seed = bc.first_seed() + bc.games() + bc.held_out_games();
  if (bc.has_dagger_turn_fraction()) {
    record.turn_fraction = bc.dagger_turn_fraction();
  }
  for (int round = 1; round <= bc.dagger_rounds(); ++round) {
    ASSIGN_OR_RETURN(std::unique_ptr<agents::Agent> student,
                     MakeDaggerStudent(config, net, round));
    record.first_seed = next_seed;
    record.games = bc.dagger_games();
    record.driver = student.get();
    next_seed += bc.dagger_games();
    BcReport round_report;
    ASSIGN_OR_RETURN(std::vector<BcExample> more,
                     RecordScriptedGames(env, record, &round_report));
    say(absl::StrFormat(
        "dagger round %d: the student played %d games (seeds %d..%d), "
        "survived %d, %.0f main-phase turns per game; %d robot turns "
        "labelled",
        round, round_report.games, record.first_seed, next_seed - 1,
        round_report.survived,
        static_cast<double>(round_report.turns) /
            static_cast<double>(round_report.games),
        round_report.robot_cells));
    train.insert(train.end(), std::make_move_iterator(more.begin()),
                 std::make_move_iterator(more.end()));
    for (int e = 0; e < bc.dagger_epochs(); ++e) {
      RETURN_IF_ERROR(run_epoch(&round_report));
    }
  }

  if (validating && best.epoch >= 0) {
    RETURN_IF_ERROR(nn::DeserializeWeights(net, best.weights));
    torch::serialize::InputArchive archive;
    std::istringstream bytes(best.optimizer);
    archive.load_from(bytes);
    adam.load(archive);
    say(absl::StrFormat(
        "kept epoch %d's %s: validation win rate %.3f, survived %d of %d",
        best.epoch, best.average ? "average" : "weights",
        best.validation.WinRate(), best.validation.survived,
        best.validation.games));
  } else if (averaging) {
    RETURN_IF_ERROR(nn::DeserializeWeights(net, nn::SerializeWeights(average)));
    say("kept the average of the weights");
  } else if (recent.size() > 1) {
    std::vector<nn::PolicyNet> iterates;
    for (const std::string& weights : recent) {
      nn::PolicyNet iterate(net->shape());
      RETURN_IF_ERROR(nn::DeserializeWeights(iterate, weights));
      iterates.push_back(std::move(iterate));
    }
    ASSIGN_OR_RETURN(nn::PolicyNet mean, AverageNets(iterates));
    RETURN_IF_ERROR(nn::DeserializeWeights(net, nn::SerializeWeights(mean)));
    say(absl::StrFormat("kept the mean of epochs %d-%d's weights",
                        epoch - static_cast<int>(recent.size()) + 1, epoch));
  }

  // The cloned policy goes into the run's league as the learner's update-0
  // snapshot, where the resumed PPO run adopts it, plays it as an opponent,
  // and lux_match --league can name it.
  ASSIGN_OR_RETURN(const int64_t entry,
                   WriteUpdateZeroPolicy(config, net, adam, state,
                                         /*keep=*/3, files));
  say(absl::StrCat("registered the policy in ", run_dir, "/league as entry ",
                   entry));
  say(absl::StrCat(
      "wrote ", checkpoints,
      "/ckpt-00000000; continue with PPO: train_local (or "
      "deploy/launch.sh local) with the same config and --resume"));
  return absl::OkStatus();
}

}  // namespace luxrl::learner
