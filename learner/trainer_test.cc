#include "learner/trainer.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>
#include <string>

#include "common/config/run_config.h"
#include "common/metrics/testing/event_file_reader.h"
#include "common/util/status_matchers.h"
#include "common/util/testing/file_systems.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::learner {
namespace {

namespace fs = std::filesystem;
using ::luxrl::StatusIs;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::Pair;

std::string NewRunDir(const std::string& name) {
  const ::testing::TestInfo* info =
      ::testing::UnitTest::GetInstance()->current_test_info();
  const fs::path dir = fs::path(::testing::TempDir()) /
                       ("trainer_" + std::string(info->name()) + "_" + name);
  fs::remove_all(dir);
  return dir.string();
}

// A run small enough for a test: 2 games, 4 steps per update, a 4-channel
// one-block net.
proto::RunConfig TinyConfig(const std::string& run_dir) {
  absl::StatusOr<proto::RunConfig> config = config::LoadRunConfig(
      "", {"env.num_envs=2", "ppo.num_steps=4", "ppo.minibatch_size=4",
           "ppo.update_epochs=2", "model.stage_channels=4",
           "model.blocks_per_stage=1", "model.head_hidden=8",
           "model.critic_hidden=8", "self_play.snapshot_every_updates=1",
           "logging.checkpoint_every_updates=1", "torch_threads=1",
           "logging.run_dir=" + run_dir});
  EXPECT_OK(config.status());
  return config.value_or(proto::RunConfig());
}

std::vector<torch::Tensor> Weights(Trainer& trainer) {
  std::vector<torch::Tensor> weights;
  for (const torch::Tensor& p : trainer.net()->parameters()) {
    weights.push_back(p.detach().clone());
  }
  return weights;
}

void ExpectSameWeights(const std::vector<torch::Tensor>& a,
                       const std::vector<torch::Tensor>& b) {
  ASSERT_EQ(a.size(), b.size());
  for (size_t i = 0; i < a.size(); ++i) {
    EXPECT_TRUE(torch::equal(a[i], b[i])) << "parameter " << i;
  }
}

int CountLines(const std::string& path) {
  std::ifstream in(path);
  int lines = 0;
  for (std::string line; std::getline(in, line);) ++lines;
  return lines;
}

TEST(TrainerTest, UpdatesLogSnapshotAndCheckpoint) {
  const std::string run_dir = NewRunDir("run");
  TrainerOptions options;
  options.config = TinyConfig(run_dir);
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                       Trainer::Create(options));
  const std::vector<torch::Tensor> before = Weights(*trainer);
  ASSERT_OK(trainer->RunUpdates(2));
  EXPECT_EQ(trainer->state().update, 2);
  EXPECT_EQ(trainer->state().env_steps, 2 * 4 * 2);
  EXPECT_EQ(trainer->state().snapshots, 3);  // initial + one per update
  EXPECT_EQ(trainer->league().size(), 3u);
  ASSERT_EQ(trainer->logs().size(), 2u);
  EXPECT_GT(trainer->logs()[1].ppo.minibatches, 0);
  EXPECT_TRUE(std::isfinite(trainer->logs()[1].ppo.value_loss));
  EXPECT_EQ(CountLines(run_dir + "/metrics.csv"), 3);  // header + 2 rows
  // The same rows as TensorBoard scalars, stepped by the update.
  const auto scalars = metrics::testing::ScalarsInFolder(run_dir + "/tb");
  ASSERT_TRUE(scalars.count("progress/update")) << scalars.size();
  EXPECT_THAT(scalars.at("progress/update"),
              ElementsAre(Pair(1, 1.0f), Pair(2, 2.0f)));
  for (const char* tag : {"ppo/value_loss", "ppo/entropy", "throughput/sps",
                          "league/pool_size", "league/top_expose"}) {
    EXPECT_EQ(scalars.count(tag), 1u) << tag;
  }
  EXPECT_TRUE(std::isfinite(trainer->logs()[1].league_top_expose));
  EXPECT_TRUE(fs::exists(run_dir + "/checkpoints/LATEST"));
  EXPECT_TRUE(fs::exists(run_dir + "/checkpoints/ckpt-00000002/model.pt"));
  EXPECT_TRUE(fs::exists(run_dir + "/config.textproto"));
  // The update changed the weights.
  const std::vector<torch::Tensor> after = Weights(*trainer);
  bool changed = false;
  for (size_t i = 0; i < before.size(); ++i) {
    changed = changed || !torch::equal(before[i], after[i]);
  }
  EXPECT_TRUE(changed);
}

TEST(TrainerTest, GamesKeepAnOpponentThatWasEvicted) {
  // Pool of one: every snapshot evicts the previous one while games that
  // drew it are still being played (games last longer than an update).
  TrainerOptions options;
  options.config = TinyConfig(NewRunDir("run"));
  options.config.mutable_self_play()->set_pool_size(1);
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                       Trainer::Create(options));
  ASSERT_OK(trainer->RunUpdates(3));
  EXPECT_EQ(trainer->league().size(), 1u);
  EXPECT_EQ(trainer->league().counters().evicted, 3);
}

TEST(TrainerTest, ResumeContinuesWithIdenticalCountersAndWeights) {
  const std::string run_dir = NewRunDir("run");
  TrainerOptions options;
  options.config = TinyConfig(run_dir);
  TrainerState stopped;
  std::vector<torch::Tensor> stopped_weights;
  {
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                         Trainer::Create(options));
    ASSERT_OK(trainer->RunUpdates(2));
    stopped = trainer->state();
    stopped_weights = Weights(*trainer);
  }
  // Two copies of the stopped run, each resumed.
  std::vector<std::vector<torch::Tensor>> continued;
  for (const std::string copy : {"b", "c"}) {
    const std::string copy_dir = NewRunDir(copy);
    fs::copy(run_dir, copy_dir, fs::copy_options::recursive);
    TrainerOptions resume;
    resume.config = TinyConfig(copy_dir);
    resume.resume = true;
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                         Trainer::Create(resume));
    EXPECT_EQ(trainer->state().update, stopped.update);
    EXPECT_EQ(trainer->state().env_steps, stopped.env_steps);
    EXPECT_EQ(trainer->state().episodes, stopped.episodes);
    EXPECT_EQ(trainer->state().latest_snapshot_id, stopped.latest_snapshot_id);
    EXPECT_EQ(trainer->state().snapshots, stopped.snapshots);
    EXPECT_EQ(trainer->league().size(), 3u);
    ExpectSameWeights(Weights(*trainer), stopped_weights);
    ASSERT_OK(trainer->RunUpdates(1));
    EXPECT_EQ(trainer->state().update, 3);
    continued.push_back(Weights(*trainer));
  }
  // A resumed run is a function of the checkpoint and the config.
  ExpectSameWeights(continued[0], continued[1]);
}

// The learner's snapshots in the league: version -> id.
std::map<int64_t, int64_t> LearnerSnapshots(Trainer& trainer) {
  std::map<int64_t, int64_t> versions;
  for (const league::Entry& e : trainer.league().List()) {
    if (e.player_id != kLearnerPlayerId) continue;
    EXPECT_TRUE(versions.emplace(e.policy_version, e.id).second)
        << "two snapshots of update " << e.policy_version;
  }
  return versions;
}

// Hardening item 1: the old order (snapshot durable in the league, then the
// checkpoint) left, after a crash between the two, a league that the resumed
// run's replay of that update contradicted (ALREADY_EXISTS on every retry).
// Here the process "dies" at each mutating file operation of an update that
// registers a snapshot (update 2; checkpoints every update) and resumes.
TEST(TrainerTest, ACrashAtAnyWriteOfASnapshotUpdateResumes) {
  auto config_for = [](const std::string& dir) {
    proto::RunConfig c = TinyConfig(dir);
    c.mutable_self_play()->set_snapshot_every_updates(2);
    return c;
  };
  // Where update 2's operations begin and end.
  int64_t update2_begin = 0, update2_end = 0;
  {
    util::testing::CrashingFileSystem counting(-1);
    TrainerOptions options;
    options.config = config_for(NewRunDir("count"));
    options.file_system = &counting;
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                         Trainer::Create(options));
    ASSERT_OK(trainer->RunUpdates(1));
    update2_begin = counting.operations();
    ASSERT_OK(trainer->RunUpdates(1));
    update2_end = counting.operations();
  }
  ASSERT_GT(update2_end - update2_begin, 5);
  for (int64_t crash_at = update2_begin; crash_at < update2_end; ++crash_at) {
    SCOPED_TRACE(absl::StrCat("crash before operation ", crash_at));
    const std::string run_dir = NewRunDir(absl::StrCat("crash", crash_at));
    {
      util::testing::CrashingFileSystem crashing(crash_at);
      TrainerOptions options;
      options.config = config_for(run_dir);
      options.file_system = &crashing;
      ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                           Trainer::Create(options));
      ASSERT_OK(trainer->RunUpdates(1));
      // Usually an error; OK when the operation that "crashed" was a
      // best-effort cleanup. Either way nothing after it reached the disk.
      trainer->RunUpdates(1).IgnoreError();
      ASSERT_TRUE(crashing.crashed());
    }
    TrainerOptions resume;
    resume.config = config_for(run_dir);
    resume.resume = true;
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                         Trainer::Create(resume));
    const int64_t resumed_at = trainer->state().update;
    EXPECT_TRUE(resumed_at == 1 || resumed_at == 2) << resumed_at;
    ASSERT_OK(trainer->RunUpdates(static_cast<int>(4 - resumed_at)));
    // As an uninterrupted run: snapshots of updates 0, 2, 4, one each, the
    // newest the learner's.
    const std::map<int64_t, int64_t> snapshots = LearnerSnapshots(*trainer);
    EXPECT_EQ(snapshots.size(), 3u);
    for (int64_t version : {0, 2, 4}) EXPECT_EQ(snapshots.count(version), 1u);
    EXPECT_EQ(trainer->state().update, 4);
    EXPECT_EQ(trainer->state().snapshots, 3);
    ASSERT_EQ(snapshots.count(4), 1u);
    EXPECT_EQ(trainer->state().latest_snapshot_id, snapshots.at(4));
  }
}

// A league left by a build that registered before checkpointing: snapshots
// of updates past the checkpoint are removed, with a message.
TEST(TrainerTest, ResumeRemovesSnapshotsNewerThanTheCheckpoint) {
  const std::string run_dir = NewRunDir("run");
  TrainerOptions options;
  options.config = TinyConfig(run_dir);
  {
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                         Trainer::Create(options));
    ASSERT_OK(trainer->RunUpdates(2));
    league::CheckpointInfo info;
    info.player_id = std::string(kLearnerPlayerId);
    info.policy_version = 3;  // an update the checkpoint never reached
    info.config_hash = "x";
    ASSERT_OK(trainer->league().Register(info, "weights of update 3").status());
  }
  std::ostringstream console;
  options.resume = true;
  options.console = &console;
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                       Trainer::Create(options));
  EXPECT_THAT(console.str(),
              HasSubstr("(snapshot of update 3): it is newer than the "
                        "checkpoint of update 2"));
  EXPECT_EQ(LearnerSnapshots(*trainer).count(3), 0u);
  ASSERT_OK(trainer->RunUpdates(1));
  EXPECT_EQ(LearnerSnapshots(*trainer).count(3), 1u);
}

// Hardening item 5: a run that died before its first checkpoint.
TEST(TrainerTest, ARunWithALeagueButNoCheckpointCanStartAgain) {
  const std::string run_dir = NewRunDir("run");
  TrainerOptions options;
  options.config = TinyConfig(run_dir);
  options.config.mutable_logging()->set_checkpoint_every_updates(100);
  options.config.mutable_self_play()->set_snapshot_every_updates(100);
  {
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                         Trainer::Create(options));
    ASSERT_OK(trainer->RunUpdates(1));  // no checkpoint: "killed" here
  }
  ASSERT_FALSE(fs::exists(run_dir + "/checkpoints/LATEST"));
  EXPECT_THAT(Trainer::Create(options).status(),
              StatusIs(absl::StatusCode::kFailedPrecondition,
                       HasSubstr("holds a league but no checkpoint")));
  std::ostringstream console;
  options.resume = true;
  options.console = &console;
  ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                       Trainer::Create(options));
  EXPECT_THAT(console.str(), HasSubstr("starting from update 0"));
  EXPECT_EQ(trainer->state().update, 0);
  EXPECT_EQ(LearnerSnapshots(*trainer).size(), 1u);  // update 0's, adopted
  ASSERT_OK(trainer->RunUpdates(1));
}

TEST(TrainerTest, AnUnwritableCheckpointFolderIsFoundAtStart) {
  // A file system that refuses every write under checkpoints/.
  class ReadOnlyCheckpoints : public util::testing::ForwardingFileSystem {
   public:
    absl::Status WriteFileAtomic(const std::string& path,
                                 std::string_view data) override {
      if (path.find("/checkpoints/") != std::string::npos) {
        return absl::PermissionDeniedError("open " + path + ": read-only");
      }
      return real_->WriteFileAtomic(path, data);
    }
  } read_only;
  TrainerOptions options;
  options.config = TinyConfig(NewRunDir("run"));
  options.file_system = &read_only;
  EXPECT_THAT(Trainer::Create(options).status(),
              StatusIs(absl::StatusCode::kPermissionDenied,
                       HasSubstr("is not writable")));
}

TEST(TrainerTest, AFreshRunIsAFunctionOfTheConfig) {
  std::vector<std::vector<torch::Tensor>> weights;
  for (const std::string name : {"a", "b"}) {
    TrainerOptions options;
    options.config = TinyConfig(NewRunDir(name));
    // Another draw from torch's default generator between the runs.
    torch::rand({7});
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                         Trainer::Create(options));
    ASSERT_OK(trainer->RunUpdates(1));
    weights.push_back(Weights(*trainer));
  }
  ExpectSameWeights(weights[0], weights[1]);
}

TEST(TrainerTest, RefusesACheckpointOfAnotherModel) {
  const std::string run_dir = NewRunDir("run");
  {
    TrainerOptions options;
    options.config = TinyConfig(run_dir);
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                         Trainer::Create(options));
    ASSERT_OK(trainer->RunUpdates(1));
  }
  TrainerOptions other;
  other.config = TinyConfig(run_dir);
  other.config.mutable_model()->set_head_hidden(16);
  other.resume = true;
  EXPECT_THAT(Trainer::Create(other),
              StatusIs(absl::StatusCode::kFailedPrecondition,
                       HasSubstr("another model")));
  // Starting afresh over an existing run is refused too.
  TrainerOptions fresh;
  fresh.config = TinyConfig(run_dir);
  EXPECT_THAT(
      Trainer::Create(fresh),
      StatusIs(absl::StatusCode::kFailedPrecondition, HasSubstr("--resume")));
  // Resuming where there is nothing.
  TrainerOptions nothing;
  nothing.config = TinyConfig(NewRunDir("empty"));
  nothing.resume = true;
  EXPECT_THAT(Trainer::Create(nothing), StatusIs(absl::StatusCode::kNotFound));
}

TEST(TrainerTest, BaselinesNeverUpdate) {
  for (const Baseline baseline : {Baseline::kUniform, Baseline::kUntrained}) {
    const std::string run_dir = NewRunDir(std::string(BaselineName(baseline)));
    TrainerOptions options;
    options.config = TinyConfig(run_dir);
    options.baseline = baseline;
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                         Trainer::Create(options));
    const std::vector<torch::Tensor> before = Weights(*trainer);
    ASSERT_OK(trainer->RunUpdates(2));
    ExpectSameWeights(Weights(*trainer), before);
    EXPECT_EQ(trainer->state().env_steps, 16);
    EXPECT_TRUE(std::isnan(trainer->logs().back().ppo.explained_variance));
    EXPECT_EQ(CountLines(run_dir + "/metrics_" +
                         std::string(BaselineName(baseline)) + ".csv"),
              3);
    EXPECT_FALSE(fs::exists(run_dir + "/league"));
  }
  EXPECT_THAT(ParseBaseline("random"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("uniform, untrained")));
}

// 2 games x 4 steps = 8 env steps per update; the curriculum switches to
// sparse at env step 20 (step 2 of update 3) and the learning rate anneals
// to 0 over 64 env steps.
proto::RunConfig CurriculumConfig(const std::string& run_dir) {
  proto::RunConfig c = TinyConfig(run_dir);
  c.mutable_reward()->set_dense_until_env_steps(20);
  c.mutable_ppo()->set_anneal_env_steps(64);
  c.mutable_ppo()->set_value_norm(true);
  return c;
}

struct UpdateFacts {
  int64_t update, env_steps;
  double learning_rate;
  bool sparse;
  std::vector<double> gammas;
};

TEST(TrainerTest, AResumedRunMatchesAnUninterruptedOne) {
  // Uninterrupted: 4 updates.
  std::vector<UpdateFacts> straight;
  TrainerState straight_state;
  {
    TrainerOptions options;
    options.config = CurriculumConfig(NewRunDir("straight"));
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                         Trainer::Create(options));
    for (int i = 0; i < 4; ++i) {
      ASSERT_OK(trainer->RunUpdates(1));
      const UpdateLog& log = trainer->logs().back();
      straight.push_back({log.update, log.env_steps, log.learning_rate,
                          log.sparse, trainer->storage().gammas});
    }
    straight_state = trainer->state();
  }
  // Interrupted after update 2 (just before the switch), then resumed.
  const std::string run_dir = NewRunDir("resumed");
  std::vector<UpdateFacts> resumed;
  TrainerState stopped;
  {
    TrainerOptions options;
    options.config = CurriculumConfig(run_dir);
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                         Trainer::Create(options));
    ASSERT_OK(trainer->RunUpdates(2));
    stopped = trainer->state();
    for (const UpdateLog& log : trainer->logs()) {
      resumed.push_back(
          {log.update, log.env_steps, log.learning_rate, log.sparse, {}});
    }
    resumed[1].gammas = trainer->storage().gammas;
  }
  {
    TrainerOptions options;
    options.config = CurriculumConfig(run_dir);
    options.resume = true;
    ASSERT_OK_AND_ASSIGN(std::unique_ptr<Trainer> trainer,
                         Trainer::Create(options));
    EXPECT_EQ(trainer->state(), stopped);  // value-norm moments included
    for (int i = 0; i < 2; ++i) {
      ASSERT_OK(trainer->RunUpdates(1));
      const UpdateLog& log = trainer->logs().back();
      resumed.push_back({log.update, log.env_steps, log.learning_rate,
                         log.sparse, trainer->storage().gammas});
    }
    EXPECT_EQ(trainer->state().update, straight_state.update);
    EXPECT_EQ(trainer->state().env_steps, straight_state.env_steps);
    EXPECT_EQ(trainer->state().snapshots, straight_state.snapshots);
    EXPECT_EQ(trainer->state().latest_snapshot_id,
              straight_state.latest_snapshot_id);
  }
  ASSERT_EQ(resumed.size(), straight.size());
  const double g = TinyConfig("x").ppo().gamma();
  for (size_t i = 0; i < straight.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_EQ(resumed[i].update, straight[i].update);
    EXPECT_EQ(resumed[i].env_steps, straight[i].env_steps);
    EXPECT_DOUBLE_EQ(resumed[i].learning_rate, straight[i].learning_rate);
    EXPECT_EQ(resumed[i].sparse, straight[i].sparse);
    if (!resumed[i].gammas.empty()) {
      EXPECT_EQ(resumed[i].gammas, straight[i].gammas);
    }
  }
  // The switch at exactly env step 20: update 3 plays env steps 16..23, its
  // steps 0 and 1 (env steps 16, 18) dense, 2 and 3 (20, 22) sparse, each
  // discounted with its own phase's gamma.
  EXPECT_FALSE(straight[1].sparse);
  EXPECT_EQ(straight[1].gammas, std::vector<double>(4, g));
  EXPECT_TRUE(straight[2].sparse);
  EXPECT_EQ(straight[2].gammas, (std::vector<double>{g, g, 1.0, 1.0}));
  EXPECT_EQ(straight[3].gammas, std::vector<double>(4, 1.0));
  EXPECT_DOUBLE_EQ(straight[3].learning_rate,
                   TinyConfig("x").ppo().learning_rate() * (1 - 32.0 / 64));
}

}  // namespace
}  // namespace luxrl::learner
