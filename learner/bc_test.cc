#include "learner/bc.h"

#include <unistd.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <numeric>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "common/agents/scripted_agent.h"
#include "common/config/run_config.h"
#include "common/config/text_config.h"
#include "common/metrics/testing/event_file_reader.h"
#include "common/rl/actions.h"
#include "common/util/status_macros.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "learner/checkpoint.h"
#include "learner/trainer.h"
#include "torch/torch.h"

namespace luxrl::learner {
namespace {

using ::testing::HasSubstr;

// The tiny model's config, with `more` overrides.
proto::RunConfig TinyBcConfig(const std::vector<std::string>& more = {}) {
  std::vector<std::string> overrides = {
      "env.whole_cargo_transfers=true", "model.stage_channels=4",
      "model.blocks_per_stage=1",       "model.head_hidden=8",
      "model.critic_hidden=8",          "torch_threads=1"};
  overrides.insert(overrides.end(), more.begin(), more.end());
  absl::StatusOr<proto::RunConfig> config =
      config::LoadRunConfig("", overrides);
  EXPECT_OK(config.status());
  return config.value_or(proto::RunConfig());
}

// The examples hold the teacher's choices where they are exact and allowed,
// and leave out (mask 0) and count the rest.
TEST(BcTest, RecordedTurnsKeepExactChoicesAndCountTheRest) {
  ASSERT_OK_AND_ASSIGN(rl::BatchedEnvConfig env,
                       config::BatchedEnvConfigOf(TinyBcConfig()));
  BcRecordOptions options;
  options.teacher = "ice_miner";
  options.opponent = "lichen_grower";
  options.games = 2;
  options.max_turns = 120;
  BcReport exact;
  options.approximate_pickups = false;
  ASSERT_OK(RecordScriptedGames(env, options, &exact).status());
  options.approximate_pickups = true;
  BcReport report;
  ASSERT_OK_AND_ASSIGN(std::vector<BcExample> examples,
                       RecordScriptedGames(env, options, &report));
  // Power pickups of part of a battery: left out, or kept as the pickup
  // choice and counted.
  const int kPickup = static_cast<int>(rl::EncodingLoss::kPickup);
  EXPECT_GT(exact.lost[kPickup], 0);
  EXPECT_EQ(exact.approximate_pickups, 0);
  EXPECT_GT(report.approximate_pickups, 0);
  EXPECT_EQ(report.approximate_pickups + report.lost[kPickup],
            exact.lost[kPickup]);
  EXPECT_EQ(report.robot_cells, exact.robot_cells + report.approximate_pickups);
  EXPECT_EQ(report.games, 2);
  EXPECT_EQ(report.turns, 240);
  ASSERT_EQ(examples.size(), 240u);
  EXPECT_GT(report.robot_cells, 240);  // robots are built early
  EXPECT_GT(report.factory_cells, 240);
  ASSERT_OK_AND_ASSIGN(
      rl::Spec spec,
      rl::Spec::Create(env.env.map_size, env.features, env.actions));
  int64_t robot_cells = 0, factory_cells = 0, non_noop = 0;
  for (const BcExample& e : examples) {
    for (int c = 0; c < spec.num_cells(); ++c) {
      if (e.robot_mask[c] != 0) {
        ++robot_cells;
        const uint32_t type_bit = 1u << e.robot[c].type;
        EXPECT_NE(e.robot_mask[c] & type_bit, 0u);
        non_noop += e.robot[c].type != rl::kRobotNoop;
      }
      if (e.factory_mask[c] != 0) {
        ++factory_cells;
        EXPECT_NE(e.factory_mask[c] & (1u << e.factory[c]), 0u);
      }
    }
  }
  std::printf(
      "recorded %lld turns: %lld robot (%lld approximate pickups) and %lld "
      "factory cells in the loss, %lld pickups and %lld masked choices left "
      "out\n",
      static_cast<long long>(report.turns),
      static_cast<long long>(report.robot_cells),
      static_cast<long long>(report.approximate_pickups),
      static_cast<long long>(report.factory_cells),
      static_cast<long long>(report.lost[kPickup]),
      static_cast<long long>(report.masked));
  EXPECT_EQ(robot_cells, report.robot_cells);
  EXPECT_EQ(factory_cells, report.factory_cells);
  EXPECT_GT(non_noop, robot_cells / 4);  // the teacher acts, not just waits
  // With whole-cargo transfers the losses are pickups only (the engine-level
  // check is EncodedAgentTest.ChoicesWithoutLossDoWhatTheScriptedActionsDo).
  for (int l = 1; l < rl::kNumEncodingLosses; ++l) {
    if (static_cast<rl::EncodingLoss>(l) == rl::EncodingLoss::kPickup) continue;
    EXPECT_EQ(report.lost[l], 0)
        << rl::EncodingLossName(static_cast<rl::EncodingLoss>(l));
  }

  // A quarter of the turns, drawn per turn: the same games, fewer examples,
  // the same draw each time.
  options.turn_fraction = 0.25;
  BcReport sampled;
  ASSERT_OK_AND_ASSIGN(std::vector<BcExample> some,
                       RecordScriptedGames(env, options, &sampled));
  EXPECT_EQ(sampled.turns, 240);
  EXPECT_GT(some.size(), 30u);
  EXPECT_LT(some.size(), 90u);
  ASSERT_OK_AND_ASSIGN(std::vector<BcExample> again,
                       RecordScriptedGames(env, options, nullptr));
  EXPECT_EQ(again.size(), some.size());
  options.turn_fraction = 0;
  EXPECT_FALSE(RecordScriptedGames(env, options, nullptr).ok());
  options.turn_fraction = 1;

  options.games = 0;
  EXPECT_FALSE(RecordScriptedGames(env, options, nullptr).ok());
  options.games = 1;
  options.teacher = "nobody";
  EXPECT_FALSE(RecordScriptedGames(env, options, nullptr).ok());
}

// DAgger: a driver plays the teacher's side and the teacher only labels.
// Driven by "idle", no robot is ever built, yet the labels hold the
// teacher's heavy builds on the states idle leaves it.
TEST(BcTest, ADriverPlaysAndTheTeacherLabels) {
  ASSERT_OK_AND_ASSIGN(rl::BatchedEnvConfig env,
                       config::BatchedEnvConfigOf(TinyBcConfig()));
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<agents::Agent> idle,
                       agents::MakeScriptedAgent("idle", 3));
  BcRecordOptions options;
  options.teacher = "ice_miner";
  options.opponent = "idle";
  options.games = 2;
  options.max_turns = 30;
  options.driver = idle.get();
  BcReport report;
  ASSERT_OK_AND_ASSIGN(std::vector<BcExample> examples,
                       RecordScriptedGames(env, options, &report));
  ASSERT_EQ(examples.size(), 60u);
  EXPECT_EQ(report.robot_cells, 0);  // idle builds nothing
  EXPECT_EQ(report.survived, 2);     // 30 turns: the factories live
  int64_t heavy_labels = 0;
  for (const BcExample& e : examples) {
    for (size_t c = 0; c < e.factory.size(); ++c) {
      heavy_labels +=
          e.factory_mask[c] != 0 && e.factory[c] == rl::kFactoryBuildHeavy;
    }
  }
  // ice_miner builds one heavy per factory as soon as it can; with nothing
  // built it asks again on every turn.
  EXPECT_GT(heavy_labels, 30);
}

// The planes of every recorded turn, in order: what the driver's play
// made of the games.
std::vector<std::vector<int16_t>> PlanesOf(
    const std::vector<BcExample>& examples) {
  std::vector<std::vector<int16_t>> planes;
  for (const BcExample& e : examples) planes.push_back(e.planes.values);
  return planes;
}

// DAgger students of two rounds (two seeds) play the same games when they
// play their argmax (bc.dagger_deterministic), other games when they
// sample; and a student keeps the weights it was made with.
TEST(BcTest, DeterministicStudentsPlayTheSameGames) {
  proto::RunConfig config = TinyBcConfig();
  ASSERT_OK_AND_ASSIGN(nn::ModelShape shape, config::ModelShapeOf(config));
  ASSERT_OK_AND_ASSIGN(rl::BatchedEnvConfig env,
                       config::BatchedEnvConfigOf(config));
  torch::manual_seed(5);
  nn::PolicyNet net(shape);
  BcRecordOptions options;
  options.opponent = "idle";
  options.games = 2;
  options.max_turns = 25;
  const auto games_of_round =
      [&](int round) -> absl::StatusOr<std::vector<std::vector<int16_t>>> {
    ASSIGN_OR_RETURN(std::unique_ptr<agents::Agent> student,
                     MakeDaggerStudent(config, net, round));
    options.driver = student.get();
    BcReport report;
    ASSIGN_OR_RETURN(std::vector<BcExample> examples,
                     RecordScriptedGames(env, options, &report));
    return PlanesOf(examples);
  };
  ASSERT_OK_AND_ASSIGN(auto sampled_1, games_of_round(1));
  ASSERT_OK_AND_ASSIGN(auto sampled_2, games_of_round(2));
  EXPECT_EQ(sampled_1.size(), 50u);
  EXPECT_NE(sampled_1, sampled_2);

  config.mutable_bc()->set_dagger_deterministic(true);
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<agents::Agent> kept,
                       MakeDaggerStudent(config, net, 1));
  ASSERT_OK_AND_ASSIGN(auto argmax_1, games_of_round(1));
  ASSERT_OK_AND_ASSIGN(auto argmax_2, games_of_round(2));
  EXPECT_EQ(argmax_1, argmax_2);
  EXPECT_NE(argmax_1, sampled_1);

  {
    torch::NoGradGuard no_grad;
    for (torch::Tensor& p : net->parameters()) p.add_(0.5);
  }
  options.driver = kept.get();
  BcReport report;
  ASSERT_OK_AND_ASSIGN(std::vector<BcExample> examples,
                       RecordScriptedGames(env, options, &report));
  EXPECT_EQ(PlanesOf(examples), argmax_1);
}

// Cross-entropy steps on a fixed set lower its loss and raise the share of
// robot cells whose most likely type is the teacher's.
TEST(BcTest, LossDecreasesOnAFixedSet) {
  torch::manual_seed(7);
  at::set_num_threads(1);
  const proto::RunConfig config = TinyBcConfig();
  ASSERT_OK_AND_ASSIGN(rl::BatchedEnvConfig env,
                       config::BatchedEnvConfigOf(config));
  BcRecordOptions options;
  options.games = 1;
  options.max_turns = 60;
  ASSERT_OK_AND_ASSIGN(std::vector<BcExample> examples,
                       RecordScriptedGames(env, options, nullptr));
  ASSERT_OK_AND_ASSIGN(
      rl::Spec spec,
      rl::Spec::Create(env.env.map_size, env.features, env.actions));
  ASSERT_OK_AND_ASSIGN(nn::ModelShape shape, config::ModelShapeOf(config));
  nn::PolicyNet net(shape);
  torch::optim::Adam adam(net->parameters(), torch::optim::AdamOptions(3e-3));
  // Every 4th turn from the 20th: robots exist and act.
  std::vector<int64_t> batch;
  for (int64_t i = 20; i < 60; i += 4) batch.push_back(i);
  ASSERT_OK_AND_ASSIGN(BcStats before,
                       BcStep(net, nullptr, spec, examples, batch));
  ASSERT_GT(before.cells, 0);
  for (int step = 0; step < 40; ++step) {
    ASSERT_OK(BcStep(net, &adam, spec, examples, batch).status());
  }
  ASSERT_OK_AND_ASSIGN(BcStats after,
                       BcStep(net, nullptr, spec, examples, batch));
  std::printf("bc loss %.3f -> %.3f, type accuracy %.2f -> %.2f (%lld cells)\n",
              before.loss, after.loss, before.type_accuracy,
              after.type_accuracy, static_cast<long long>(before.cells));
  EXPECT_EQ(after.cells, before.cells);
  EXPECT_LT(after.loss, 0.6 * before.loss)
      << before.loss << " -> " << after.loss;
  EXPECT_GT(after.type_accuracy, before.type_accuracy);
  EXPECT_GT(after.type_accuracy, 0.6);

  EXPECT_FALSE(BcStep(net, nullptr, spec, examples, {}).ok());
  EXPECT_FALSE(BcStep(net, nullptr, spec, examples, {1000}).ok());
}

// train_local --bc's run: epochs logged (csv and TensorBoard), an update-0
// checkpoint that PPO resumes, and a second --bc into the same folder is
// refused.
// The weights of the newest checkpoint in `dir` (default: run_dir's).
absl::StatusOr<nn::PolicyNet> CheckpointNet(const proto::RunConfig& config,
                                            std::string dir = "") {
  if (dir.empty()) dir = config.logging().run_dir() + "/checkpoints";
  ASSIGN_OR_RETURN(nn::ModelShape shape, config::ModelShapeOf(config));
  nn::PolicyNet net(shape);
  torch::optim::Adam adam(net->parameters());
  RETURN_IF_ERROR(
      ReadLatestCheckpoint(dir, net, adam, config::ModelFingerprint(config))
          .status());
  return net;
}

bool SameWeights(nn::PolicyNet a, nn::PolicyNet b) {
  const std::vector<torch::Tensor> x = a->parameters(), y = b->parameters();
  if (x.size() != y.size()) return false;
  for (size_t i = 0; i < x.size(); ++i) {
    if (!torch::equal(x[i], y[i])) return false;
  }
  return true;
}

TEST(BcTest, RunWritesACheckpointThatPpoResumes) {
  const std::string run_dir =
      absl::StrCat(::testing::TempDir(), "/bc_run_", getpid());
  std::filesystem::remove_all(run_dir);
  absl::StatusOr<proto::RunConfig> config = config::LoadRunConfig(
      "", {"env.whole_cargo_transfers=true", "env.num_envs=2",
           "ppo.num_steps=4", "ppo.minibatch_size=4", "ppo.update_epochs=1",
           "model.stage_channels=4", "model.blocks_per_stage=1",
           "model.head_hidden=8", "model.critic_hidden=8", "torch_threads=1",
           "bc.games=1", "bc.held_out_games=1", "bc.max_turns=20",
           "bc.epochs=2", "bc.minibatch_size=8", "bc.dagger_rounds=1",
           "bc.dagger_games=1", "bc.turn_fraction=0.5",
           "bc.dagger_turn_fraction=1", "logging.run_dir=" + run_dir});
  ASSERT_OK(config.status());
  std::ostringstream console;
  ASSERT_OK(RunBehaviourCloning(*config, &console));
  EXPECT_THAT(console.str(), HasSubstr("bc: ice_miner (teacher) vs ice_miner"));
  EXPECT_THAT(console.str(), HasSubstr("epoch 2: train loss"));
  EXPECT_THAT(console.str(),
              HasSubstr("dagger round 1: the student played 1 games"));
  EXPECT_THAT(console.str(), HasSubstr("epoch 3: train loss"));
  std::ifstream csv(run_dir + "/metrics_bc.csv");
  std::vector<std::string> lines;
  for (std::string line; std::getline(csv, line);) lines.push_back(line);
  ASSERT_EQ(lines.size(), 5u);  // header, epochs 0..2, the DAgger epoch 3
  EXPECT_EQ(lines[0],
            "epoch,bc_train_loss,bc_heldout_loss,bc_heldout_type_accuracy,"
            "bc_seconds,bc_train_turns,bc_student_turns,bc_student_survival,"
            "bc_validation_win_rate,bc_validation_survival,"
            "bc_average_validation_win_rate,bc_average_validation_survival,"
            "bc_learning_rate");
  // The student's game (20 turns at most) joins the training set, all of
  // its turns (dagger_turn_fraction 1), where the teacher's game kept about
  // half (turn_fraction 0.5).
  const std::vector<std::string> before = absl::StrSplit(lines[3], ',');
  const std::vector<std::string> after = absl::StrSplit(lines[4], ',');
  ASSERT_EQ(after.size(), 13u);
  EXPECT_DOUBLE_EQ(std::stod(after[12]), 1e-3);  // constant: the default
  EXPECT_EQ(after[8], "nan");  // no validation games
  EXPECT_EQ(before[6], "nan");
  EXPECT_GT(std::stod(before[5]), 0);
  EXPECT_LT(std::stod(before[5]), 20);
  EXPECT_EQ(std::stod(after[5]), std::stod(before[5]) + 20);
  EXPECT_EQ(std::stod(after[6]), 20);
  const auto scalars = metrics::testing::ScalarsInFolder(run_dir + "/tb_bc");
  ASSERT_EQ(scalars.count("bc/heldout_loss"), 1u);
  EXPECT_EQ(scalars.at("bc/heldout_loss").size(), 4u);
  EXPECT_EQ(scalars.count("bc/train_loss"), 1u);
  EXPECT_TRUE(
      std::filesystem::exists(run_dir + "/checkpoints/ckpt-00000000/model.pt"));
  // Each epoch's iterate has a checkpoint of its own; the last epoch's is
  // the run's (no validation, no average), and the first differs from it.
  ASSERT_OK_AND_ASSIGN(nn::PolicyNet final_net, CheckpointNet(*config));
  for (int epoch = 1; epoch <= 3; ++epoch) {
    ASSERT_OK_AND_ASSIGN(
        nn::PolicyNet iterate,
        CheckpointNet(*config, EpochCheckpointDir(run_dir, epoch)));
    EXPECT_EQ(SameWeights(iterate, final_net), epoch == 3) << epoch;
  }
  EXPECT_TRUE(std::filesystem::exists(
      run_dir + "/epochs/epoch-03/ckpt-00000000/model.pt"));
  EXPECT_FALSE(std::filesystem::exists(EpochCheckpointDir(run_dir, 4)));

  // bc.init_from: a new run starts from the clone's checkpoint, so its
  // epoch 0 evaluates as the clone's last epoch did, and trains with its own
  // learning rate, not the checkpoint's (at 1e-12 an epoch changes nothing
  // the held-out figures show); another model's checkpoints are refused.
  const std::string init_dir = run_dir + "_init";
  std::filesystem::remove_all(init_dir);
  proto::RunConfig more = *config;
  more.mutable_logging()->set_run_dir(init_dir);
  more.mutable_bc()->set_init_from(run_dir + "/checkpoints");
  more.mutable_bc()->set_epochs(1);
  more.mutable_bc()->set_learning_rate(1e-12);
  more.mutable_bc()->set_dagger_rounds(0);
  std::ostringstream init_console;
  ASSERT_OK(RunBehaviourCloning(more, &init_console));
  EXPECT_THAT(init_console.str(),
              HasSubstr("starting from the policy and optimizer of " + run_dir +
                        "/checkpoints/ckpt-00000000 (learning rate 1e-12)"));
  std::ifstream init_csv(init_dir + "/metrics_bc.csv");
  std::vector<std::string> init_lines;
  for (std::string line; std::getline(init_csv, line);) {
    init_lines.push_back(line);
  }
  ASSERT_EQ(init_lines.size(), 3u);  // header, epochs 0 and 1
  EXPECT_EQ(
      std::stod(
          std::vector<std::string>(absl::StrSplit(init_lines[2], ',')).back()),
      1e-12);
  for (int epoch : {1, 2}) {
    const std::vector<std::string> row =
        absl::StrSplit(init_lines[epoch], ',');
    ASSERT_EQ(row.size(), 13u);
    EXPECT_EQ(row[2], after[2]) << "held-out loss, epoch " << epoch - 1;
    EXPECT_EQ(row[3], after[3]) << "type accuracy, epoch " << epoch - 1;
  }
  std::filesystem::remove_all(init_dir);
  more.mutable_model()->set_head_hidden(16);
  const absl::Status other = RunBehaviourCloning(more, nullptr);
  EXPECT_TRUE(absl::IsFailedPrecondition(other)) << other;
  std::filesystem::remove_all(init_dir);

  TrainerOptions options;
  options.config = *config;
  options.resume = true;
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                       Trainer::Create(options));
  EXPECT_EQ(trainer->state().update, 0);
  // The cloned policy is the run's update-0 league snapshot, adopted.
  EXPECT_THAT(console.str(), HasSubstr("registered the policy in " + run_dir +
                                       "/league as entry "));
  EXPECT_EQ(trainer->state().snapshots, 1);
  EXPECT_GE(trainer->state().latest_snapshot_id, 0);
  ASSERT_OK(trainer->RunUpdates(1));
  EXPECT_EQ(trainer->state().update, 1);

  const absl::Status again = RunBehaviourCloning(*config, nullptr);
  EXPECT_TRUE(absl::IsFailedPrecondition(again)) << again;

  std::filesystem::remove_all(run_dir);
}

// A run of its own holding the mean of two checkpoints: every parameter is
// the members' mean, the checkpoint is the run's update-0 league entry that
// PPO resumes, and bad members or a used folder are refused.
TEST(BcTest, AveragedRunHoldsTheMeanOfItsMembers) {
  const std::string root =
      absl::StrCat(::testing::TempDir(), "/bc_average_", getpid());
  std::filesystem::remove_all(root);
  // Two iterates of one run (a BC run's epoch layout) and one of another
  // model, each with its run's config.
  auto write_member = [&](const std::string& run, int epoch, uint64_t seed,
                          const std::vector<std::string>& more) {
    proto::RunConfig config = TinyBcConfig(more);
    config.mutable_logging()->set_run_dir(run);
    std::filesystem::create_directories(run);
    std::ofstream(run + "/config.textproto") << config::ToTextConfig(config);
    torch::manual_seed(seed);
    nn::PolicyNet net(config::ModelShapeOf(config).value());
    torch::optim::Adam adam(net->parameters());
    TrainerState state;
    state.model_fingerprint = config::ModelFingerprint(config);
    EXPECT_OK(
        WriteCheckpoint(EpochCheckpointDir(run, epoch), net, adam, state, 1));
    return net;
  };
  const std::string run = root + "/run";
  nn::PolicyNet a = write_member(run, 1, 1, {});
  nn::PolicyNet b = write_member(run, 2, 2, {});
  nn::PolicyNet other =
      write_member(root + "/other", 1, 3, {"model.head_hidden=16"});
  const std::string member_a = EpochCheckpointDir(run, 1) + "/ckpt-00000000";
  const std::string member_b = EpochCheckpointDir(run, 2) + "/ckpt-00000000";

  const std::string out = root + "/average";
  std::ostringstream console;
  ASSERT_OK(
      WriteAveragedRun({member_a, member_b + "/model.pt"}, "", out, &console));
  EXPECT_THAT(console.str(),
              HasSubstr("the mean of 2 checkpoints in " + out +
                        "/checkpoints/ckpt-00000000, registered in " + out +
                        "/league as entry 0"));
  ASSERT_OK_AND_ASSIGN(proto::RunConfig written,
                       config::LoadRunConfig(out + "/config.textproto", {}));
  EXPECT_EQ(written.logging().run_dir(), out);
  ASSERT_OK_AND_ASSIGN(nn::PolicyNet mean, CheckpointNet(written));
  const auto x = a->named_parameters(), y = b->named_parameters();
  // (Biases start at zero in both members, so only some tensors differ.)
  int checked = 0, unlike_a = 0;
  for (const auto& item : mean->named_parameters()) {
    const torch::Tensor expected = (x[item.key()] + y[item.key()]) / 2;
    EXPECT_TRUE(torch::allclose(item.value(), expected)) << item.key();
    unlike_a += !torch::equal(item.value(), x[item.key()]);
    ++checked;
  }
  EXPECT_GT(checked, 10);
  EXPECT_GT(unlike_a, checked / 3);
  TrainerOptions options;
  options.config = written;
  options.resume = true;
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                       Trainer::Create(options));
  EXPECT_EQ(trainer->state().update, 0);
  EXPECT_EQ(trainer->state().snapshots, 1);

  const absl::Status again =
      WriteAveragedRun({member_a, member_b}, "", out, nullptr);
  EXPECT_TRUE(absl::IsFailedPrecondition(again)) << again;
  const absl::Status mixed = WriteAveragedRun(
      {member_a, EpochCheckpointDir(root + "/other", 1) + "/ckpt-00000000"}, "",
      root + "/mixed", nullptr);
  EXPECT_TRUE(absl::IsInvalidArgument(mixed)) << mixed;
  const absl::Status missing =
      WriteAveragedRun({member_a, run + "/epochs/epoch-09/ckpt-00000000"}, "",
                       root + "/missing", nullptr);
  EXPECT_FALSE(missing.ok());
  EXPECT_THAT(missing.message(), HasSubstr("epoch-09"));
  EXPECT_FALSE(std::filesystem::exists(root + "/missing"));
  EXPECT_FALSE(std::filesystem::exists(root + "/mixed"));

  EXPECT_TRUE(absl::IsInvalidArgument(AverageNets({}).status()));
  EXPECT_TRUE(absl::IsInvalidArgument(AverageNets({a, other}).status()));
  std::filesystem::remove_all(root);
}

// bc.average_last_epochs: the run's checkpoint is the mean of its last
// epochs' iterates (each also a checkpoint of its own).
TEST(BcTest, RunKeepsTheMeanOfItsLastEpochs) {
  const std::string run_dir =
      absl::StrCat(::testing::TempDir(), "/bc_mean_", getpid());
  std::filesystem::remove_all(run_dir);
  const proto::RunConfig config = TinyBcConfig(
      {"bc.games=1", "bc.held_out_games=1", "bc.max_turns=20", "bc.epochs=3",
       "bc.minibatch_size=8", "bc.turn_fraction=0.5",
       "bc.average_last_epochs=2", "logging.run_dir=" + run_dir});
  std::ostringstream console;
  ASSERT_OK(RunBehaviourCloning(config, &console));
  EXPECT_THAT(console.str(),
              HasSubstr("kept the mean of epochs 2-3's weights"));
  ASSERT_OK_AND_ASSIGN(nn::PolicyNet kept, CheckpointNet(config));
  std::vector<nn::PolicyNet> iterates;
  for (int epoch = 1; epoch <= 3; ++epoch) {
    ASSERT_OK_AND_ASSIGN(
        nn::PolicyNet iterate,
        CheckpointNet(config, EpochCheckpointDir(run_dir, epoch)));
    EXPECT_FALSE(SameWeights(iterate, kept)) << epoch;
    iterates.push_back(iterate);
  }
  ASSERT_OK_AND_ASSIGN(nn::PolicyNet mean,
                       AverageNets({iterates[1], iterates[2]}));
  EXPECT_TRUE(SameWeights(mean, kept));
  std::filesystem::remove_all(run_dir);
}

// bc.last_learning_rate: the rate falls geometrically from the first epoch's
// to the last's, across the DAgger epochs too (the csv's bc_learning_rate).
TEST(BcTest, LearningRateFallsToTheLastEpochs) {
  const std::string run_dir =
      absl::StrCat(::testing::TempDir(), "/bc_decay_", getpid());
  std::filesystem::remove_all(run_dir);
  const proto::RunConfig config = TinyBcConfig(
      {"bc.games=1", "bc.held_out_games=0", "bc.max_turns=10", "bc.epochs=2",
       "bc.dagger_rounds=1", "bc.dagger_games=1", "bc.learning_rate=1e-3",
       "bc.last_learning_rate=1e-5", "logging.run_dir=" + run_dir});
  ASSERT_OK(RunBehaviourCloning(config, nullptr));
  std::ifstream csv(run_dir + "/metrics_bc.csv");
  std::vector<double> rates;
  for (std::string line; std::getline(csv, line);) {
    rates.push_back(std::strtod(
        std::vector<std::string>(absl::StrSplit(line, ',')).back().c_str(),
        nullptr));
  }
  ASSERT_EQ(rates.size(), 5u);  // header, epochs 0..3
  EXPECT_TRUE(std::isnan(rates[1]));
  EXPECT_NEAR(rates[2], 1e-3, 1e-12);
  EXPECT_NEAR(rates[3], 1e-4, 1e-12);
  EXPECT_NEAR(rates[4], 1e-5, 1e-12);
  std::filesystem::remove_all(run_dir);
}

// The order of validated candidates: win rate (draws half), then survival.
TEST(BcTest, ValidationRanksWinRateThenSurvival) {
  BcValidation a{.games = 4, .wins = 2, .draws = 0, .survived = 1};
  BcValidation b{.games = 4, .wins = 1, .draws = 2, .survived = 4};
  EXPECT_DOUBLE_EQ(a.WinRate(), 0.5);
  EXPECT_DOUBLE_EQ(b.WinRate(), 0.5);
  EXPECT_TRUE(BetterValidation(b, a));
  EXPECT_FALSE(BetterValidation(a, b));
  EXPECT_FALSE(BetterValidation(a, a));
  a.wins = 3;
  EXPECT_TRUE(BetterValidation(a, b));
  EXPECT_TRUE(std::isnan(BcValidation{}.WinRate()));
}

// bc.validation_games: every epoch's iterate and average play validation
// games, their figures go to the csv, and the checkpoint holds the best of
// them (a tie goes to the later candidate, the average after the iterate).
// Validation only reads the weights: the run trains as one without it, so
// the kept candidate is bit for bit what that run's checkpoint holds.
TEST(BcTest, ValidationKeepsTheBestCandidate) {
  const std::string base =
      absl::StrCat(::testing::TempDir(), "/bc_validation_", getpid());
  const proto::RunConfig loaded = TinyBcConfig(
      {"bc.games=2", "bc.held_out_games=1", "bc.max_turns=30", "bc.epochs=2",
       "bc.minibatch_size=4", "bc.learning_rate=3e-3"});
  const auto run =
      [&](const std::string& name, int validation_games, double ema_decay,
          std::string* console_text) -> absl::StatusOr<proto::RunConfig> {
    proto::RunConfig config = loaded;
    config.mutable_logging()->set_run_dir(base + "_" + name);
    config.mutable_bc()->set_validation_games(validation_games);
    config.mutable_bc()->set_ema_decay(ema_decay);
    std::filesystem::remove_all(config.logging().run_dir());
    std::ostringstream console;
    RETURN_IF_ERROR(RunBehaviourCloning(config, &console));
    if (console_text != nullptr) *console_text = console.str();
    return config;
  };
  std::string console;
  ASSERT_OK_AND_ASSIGN(proto::RunConfig validated,
                       run("validated", 2, 0.5, &console));
  ASSERT_OK_AND_ASSIGN(proto::RunConfig averaged,
                       run("averaged", 0, 0.5, nullptr));
  EXPECT_THAT(console, HasSubstr("epoch 1: validation vs ice_miner"));
  EXPECT_THAT(console, HasSubstr("epoch 2 (average): validation vs ice_miner"));

  // The csv's candidates, ranked as the run ranks them.
  std::ifstream csv(validated.logging().run_dir() + "/metrics_bc.csv");
  std::vector<std::vector<std::string>> rows;
  for (std::string line; std::getline(csv, line);) {
    rows.push_back(absl::StrSplit(line, ','));
  }
  ASSERT_EQ(rows.size(), 4u);    // header, epochs 0..2
  EXPECT_EQ(rows[1][8], "nan");  // fresh weights are no candidate
  int best_epoch = -1;
  bool best_average = false;
  double best_rate = -1, best_survival = -1;
  for (int epoch = 1; epoch <= 2; ++epoch) {
    for (const bool average : {false, true}) {
      const size_t column = average ? 10 : 8;
      const double rate = std::stod(rows[epoch + 1][column]);
      const double survival = std::stod(rows[epoch + 1][column + 1]);
      ASSERT_GE(rate, 0);
      ASSERT_LE(rate, 1);
      if (rate > best_rate ||
          (rate == best_rate && survival >= best_survival)) {
        best_epoch = epoch;
        best_average = average;
        best_rate = rate;
        best_survival = survival;
      }
    }
  }
  EXPECT_THAT(console,
              HasSubstr(absl::StrCat("kept epoch ", best_epoch, "'s ",
                                     best_average ? "average" : "weights")));
  ASSERT_OK_AND_ASSIGN(nn::PolicyNet kept, CheckpointNet(validated));
  validated.mutable_bc()->set_validation_games(2);
  ASSERT_OK_AND_ASSIGN(BcValidation again, ValidatePolicy(validated, kept));
  EXPECT_EQ(again.games, 2);
  EXPECT_DOUBLE_EQ(again.WinRate(), best_rate);
  EXPECT_DOUBLE_EQ(again.survived / 2.0, best_survival);
  // This configuration's candidates tie, so the last average is kept: what
  // the run without validation (the average at the end) writes.
  EXPECT_EQ(best_epoch, 2);
  EXPECT_TRUE(best_average);
  ASSERT_OK_AND_ASSIGN(nn::PolicyNet average, CheckpointNet(averaged));
  EXPECT_TRUE(SameWeights(kept, average));

  // The average is not the last iterate (decay 0.5 mixes in earlier steps).
  ASSERT_OK_AND_ASSIGN(proto::RunConfig plain, run("plain", 0, 0, nullptr));
  ASSERT_OK_AND_ASSIGN(nn::PolicyNet last, CheckpointNet(plain));
  EXPECT_FALSE(SameWeights(last, average));
  for (const std::string name : {"validated", "averaged", "plain"}) {
    std::filesystem::remove_all(base + "_" + name);
  }
}

}  // namespace
}  // namespace luxrl::learner
