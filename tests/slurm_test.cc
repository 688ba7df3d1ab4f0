// deploy/slurm/luxrl.sbatch on a Slurm cluster of the test's own: munged with
// its own key and socket, slurmctld and two slurmd on this machine (node
// "localhost" for the learner component, node "cpu1" for the actors; a
// heterogeneous job's components cannot share a node, the backfill scheduler
// that starts them plans whole nodes), all state in a temporary folder. The
// job runs two learner ranks (on CPU) and two actors until the learner made
// a few updates; then the time-limit warning (SIGUSR1 to the batch script)
// stops it gracefully and requeues it, the requeued job resumes from the
// checkpoint; kill -9 of learner rank 1 fails the ranks, the script requeues
// the job and it resumes again; scancel ends it. Both ranks must end each
// start that stopped with the same weights.
//
// The daemons need root and slurmctld, slurmd, slurm-client and munge; without
// them the test skips, or fails when LUXRL_REQUIRE_SHARED=1 (CI).
#include <signal.h>
#include <sys/stat.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/lux/testing/gzip_files.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/testing/launch_testing.h"
#include "tests/testing/subprocess.h"

namespace luxrl {
namespace {

using ::luxrl::lux::testing::ScopedTestFolder;
using ::luxrl::testing::CsvRows;
using ::luxrl::testing::FinalWeights;
using ::luxrl::testing::FinalWeightsIn;
using ::luxrl::testing::FinalWeightsOf;
using ::luxrl::testing::FreePort;
using ::luxrl::testing::MissingRootOrPrograms;
using ::luxrl::testing::PollUntil;
using ::luxrl::testing::ProcessResult;
using ::luxrl::testing::ReadText;
using ::luxrl::testing::RunProcess;
using ::luxrl::testing::RunWithin;
using ::luxrl::testing::SignalRunProcesses;
using ::luxrl::testing::SmallFastRun;
using ::luxrl::testing::Subprocess;
using ::luxrl::testing::TailOf;
using ::luxrl::testing::WriteText;
using ::testing::HasSubstr;
using ::testing::MatchesRegex;

constexpr int64_t kUpdates = 6;
constexpr double kDaemonSeconds = 60;  // munged, slurmctld, slurmd are up
constexpr double kTrainSeconds = 150;  // the job starts and makes kUpdates
constexpr double kEndSeconds = 90;     // the job ends after scancel
constexpr double kToolSeconds = 30;    // sbatch, squeue, sinfo, scancel

// A daemon in the foreground, its output in `log`; killed with its process
// group when this goes away.
std::unique_ptr<Subprocess> StartDaemon(const std::vector<std::string>& argv,
                                        const std::string& log,
                                        const std::vector<std::string>& env) {
  std::string command = "exec";
  for (const std::string& a : argv) absl::StrAppend(&command, " '", a, "'");
  absl::StrAppend(&command, " >'", log, "' 2>&1");
  return Subprocess::Start({"bash", "-c", command}, env);
}

// munged, slurmctld and the slurmd of the nodes "localhost" and "cpu1", with
// their config, state, spool, logs and munge key under `dir`.
class TestCluster {
 public:
  // nullptr (with a failure) when it does not come up.
  static std::unique_ptr<TestCluster> Start(const std::string& dir) {
    std::unique_ptr<TestCluster> c(new TestCluster(dir));
    // slurmctld and slurmd bind the numbers they are given: ports free a
    // moment ago, again if another process took one meanwhile.
    for (int attempt = 0; attempt < 3; ++attempt) {
      if (c->Up(attempt)) return c;
      if (::testing::Test::HasFatalFailure()) return nullptr;
      c->Down();
    }
    ADD_FAILURE() << "the Slurm cluster did not come up 3 times\n"
                  << TailOf(dir + "/log/slurmctld.log")
                  << TailOf(dir + "/log/slurmd-localhost.log")
                  << TailOf(dir + "/log/slurmd-cpu1.log");
    return nullptr;
  }

  ~TestCluster() {
    if (job_ != 0) {
      RunWithin({"scancel", absl::StrCat(job_)}, kToolSeconds, Env());
      PollUntil([&] { return JobEnded(); }, 30);
    }
    Down();
  }

  // The client commands' environment (SLURM_CONF).
  std::vector<std::string> Env() const { return {"SLURM_CONF=" + conf_}; }

  // Submits deploy/slurm/luxrl.sbatch with `args` (sbatch options and the
  // script's arguments); the job id, 0 with a failure.
  int64_t Submit(const std::vector<std::string>& args,
                 const std::vector<std::string>& env) {
    std::vector<std::string> argv = {"sbatch", "--parsable"};
    argv.insert(argv.end(), args.begin(), args.end());
    std::vector<std::string> all_env = Env();
    all_env.insert(all_env.end(), env.begin(), env.end());
    const ProcessResult r = RunWithin(argv, kToolSeconds, all_env);
    EXPECT_EQ(r.exit_code, 0) << r;
    int64_t id = 0;
    const std::string first(absl::StripAsciiWhitespace(
        std::vector<std::string>(absl::StrSplit(r.out, ';')).front()));
    EXPECT_TRUE(absl::SimpleAtoi(first, &id)) << r;
    job_ = id;
    return id;
  }

  // The states of the job's components ("RUNNING RUNNING"), "" once Slurm
  // no longer lists it as pending, running or completing.
  std::string JobStates() const {
    const ProcessResult r =
        RunWithin({"squeue", "-h", "-j", absl::StrCat(job_), "-o", "%T"},
                  kToolSeconds, Env());
    if (r.exit_code != 0) return "";  // "Invalid job id": purged
    return std::string(absl::StripAsciiWhitespace(absl::StrJoin(
        absl::StrSplit(r.out, '\n', absl::SkipWhitespace()), " ")));
  }
  bool JobEnded() const { return JobStates().empty(); }

  void Cancel() {
    const ProcessResult r =
        RunWithin({"scancel", absl::StrCat(job_)}, kToolSeconds, Env());
    EXPECT_EQ(r.exit_code, 0) << r;
  }

 private:
  explicit TestCluster(std::string dir) : dir_(std::move(dir)) {}

  bool Up(int attempt) {
    for (const char* sub : {"munge", "state", "sp", "log"}) {
      mkdir(absl::StrCat(dir_, "/", sub).c_str(), 0755);
    }
    // Any 1 KB of random bytes is a munge key; munged wants it private.
    const std::string key = dir_ + "/munge/munge.key";
    if (attempt == 0) {
      const ProcessResult r = RunWithin(
          {"dd", "if=/dev/urandom", "of=" + key, "bs=1024", "count=1"},
          kToolSeconds);
      if (r.exit_code != 0) {
        ADD_FAILURE() << r;
        return false;
      }
      chmod(key.c_str(), 0600);
    }
    const std::string socket = dir_ + "/munge/socket";
    munged_ = StartDaemon(
        {"munged", "-F", "--force", "--key-file=" + key, "--socket=" + socket,
         "--pid-file=" + dir_ + "/munge/munged.pid",
         "--log-file=" + dir_ + "/munge/munged.log",
         "--seed-file=" + dir_ + "/munge/munged.seed"},
        dir_ + "/log/munged.out", {});
    if (munged_ == nullptr ||
        !PollUntil([&] { return access(socket.c_str(), F_OK) == 0; },
                   kDaemonSeconds)) {
      ADD_FAILURE() << "munged did not start\n"
                    << TailOf(dir_ + "/log/munged.out")
                    << TailOf(dir_ + "/munge/munged.log");
      return false;
    }

    int ports[3] = {0, 0, 0};
    for (int i = 0; i < 3; ++i) {
      do {
        ports[i] = FreePort();
      } while (ports[i] != 0 && ((i > 0 && ports[i] == ports[0]) ||
                                 (i > 1 && ports[i] == ports[1])));
      if (ports[i] == 0) {
        ADD_FAILURE() << "no free port";
        return false;
      }
    }
    conf_ = dir_ + "/slurm.conf";
    WriteText(
        conf_,
        absl::StrCat(
            "ClusterName=luxrltest\nSlurmctldHost=localhost\n",
            "SlurmctldPort=", ports[0], "\nSlurmdPort=", ports[1],
            "\nSlurmUser=root\nSlurmdUser=root\n"
            "AuthType=auth/munge\nCredType=cred/munge\n",
            // A requeued job waits for the credential lifetime (120 s).
            "AuthInfo=socket=", socket,
            ",cred_expire=10\nStateSaveLocation=", dir_,
            "/state\nSlurmdSpoolDir=", dir_, "/sp/%n\nSlurmctldPidFile=", dir_,
            "/slurmctld.pid\nSlurmdPidFile=", dir_,
            "/slurmd-%n.pid\nSlurmctldLogFile=", dir_,
            "/log/slurmctld.log\nSlurmdLogFile=", dir_,
            "/log/slurmd-%n.log\n"
            // No cgroups here: processes are tracked through /proc.
            "ProctrackType=proctrack/linuxproc\nTaskPlugin=task/none\n"
            "JobAcctGatherType=jobacct_gather/none\n"
            "AccountingStorageType=accounting_storage/none\n"
            "JobCompType=jobcomp/none\nMpiDefault=none\nMailProg=/bin/true\n"
            // Heterogeneous jobs start only through the backfill scheduler:
            // every second instead of every 30.
            "SchedulerType=sched/backfill\nSchedulerParameters=bf_interval=1\n"
            "SelectType=select/cons_tres\nSelectTypeParameters=CR_Core\n"
            // Nodes with more CPUs than the machine has.
            "SlurmdParameters=config_overrides\nReturnToService=2\n"
            "KillWait=30\n",
            // "localhost" (the learner ranks' rendezvous host: the first
            // node of their component, resolved by name) comes second: a
            // first node of that name stands for every name while it is
            // the only one, so the next would be a "duplicate".
            "NodeName=cpu1 NodeAddr=127.0.0.1 Port=", ports[2],
            " CPUs=4 RealMemory=1000 State=UNKNOWN\n",
            "NodeName=localhost NodeAddr=127.0.0.1 Port=", ports[1],
            " CPUs=4 RealMemory=1000 State=UNKNOWN\n",
            "PartitionName=test Nodes=localhost,cpu1 Default=YES "
            "MaxTime=INFINITE State=UP\n"));
    const std::vector<std::string> env = Env();
    slurmctld_ = StartDaemon({"slurmctld", "-D", "-f", conf_},
                             dir_ + "/log/slurmctld.out", env);
    for (const char* node : {"localhost", "cpu1"}) {
      slurmd_.push_back(
          StartDaemon({"slurmd", "-D", "-f", conf_, "-N", node},
                      absl::StrCat(dir_, "/log/slurmd-", node, ".out"), env));
    }
    if (slurmctld_ == nullptr || slurmd_[0] == nullptr ||
        slurmd_[1] == nullptr) {
      return false;
    }
    // Both nodes idle, or a daemon gone (a port taken: try again).
    bool gone = false;
    const bool idle = PollUntil(
        [&] {
          gone = !slurmctld_->Running() || !slurmd_[0]->Running() ||
                 !slurmd_[1]->Running();
          if (gone) return true;
          const ProcessResult r = RunProcess(
              {"timeout", "10", "sinfo", "-h", "-N", "-o", "%N %t"}, env);
          return absl::StrContains(r.out, "localhost idle") &&
                 absl::StrContains(r.out, "cpu1 idle");
        },
        kDaemonSeconds, 0.5);
    if (idle && !gone) return true;
    if (!gone) {
      ADD_FAILURE() << "the nodes did not become idle within " << kDaemonSeconds
                    << " s\n"
                    << TailOf(dir_ + "/log/slurmctld.log")
                    << TailOf(dir_ + "/log/slurmd-localhost.log");
    }
    return false;
  }

  void Down() {
    slurmd_.clear();
    slurmctld_.reset();
    munged_.reset();
  }

  const std::string dir_;
  std::string conf_;
  int64_t job_ = 0;
  std::unique_ptr<Subprocess> munged_;
  std::unique_ptr<Subprocess> slurmctld_;
  std::vector<std::unique_ptr<Subprocess>> slurmd_;
};

TEST(SlurmTest, HetJob) {
  if (std::optional<std::string> missing = MissingRootOrPrograms(
          {"munged", "slurmctld", "slurmd", "sbatch", "squeue", "sinfo",
           "scancel", "scontrol", "srun", "timeout", "dd"})) {
    LUXRL_SKIP_UNLESS_REQUIRED("no Slurm for the test: " + *missing);
  }
  // A short folder name: Slurm's unix sockets live under it.
  ScopedTestFolder scoped;
  const std::string dir = scoped.path();
  std::unique_ptr<TestCluster> cluster = TestCluster::Start(dir);
  ASSERT_NE(cluster, nullptr);
  const std::string run_dir = dir + "/run";
  // Destroyed before the cluster: what the job left running.
  struct Leftovers {
    std::string pids;
    ~Leftovers() { SignalRunProcesses(pids, SIGKILL); }
  } leftovers{run_dir + "/pids"};

  // Component 0 (learners): 2 ranks on node localhost, no GPU; component 1
  // (actors): 2 tasks on node cpu1.
  std::vector<std::string> args = {"--chdir=" + dir,
                                   "--output=" + dir + "/job-%j.out",
                                   "--time=10",
                                   "--nodes=1",
                                   "--ntasks-per-node=2",
                                   "--cpus-per-task=1",
                                   "--gpus-per-task=0",
                                   "--nodelist=localhost",
                                   ":",
                                   "--time=10",
                                   "--nodes=1",
                                   "--ntasks-per-node=2",
                                   "--cpus-per-task=1",
                                   "--nodelist=cpu1",
                                   LUXRL_REPO_DIR "/deploy/slurm/luxrl.sbatch",
                                   run_dir};
  for (const std::string& a : SmallFastRun(LUXRL_REPO_DIR)) args.push_back(a);
  // A lost rank is noticed within seconds (see the kill below).
  args.push_back("--set");
  args.push_back("learner.peer_timeout_seconds=5");
  // CURVE as off loopback (LUXRL_CURVE=1): the keys made once in RUN_DIR
  // serve the requeued job too.
  const int64_t job = cluster->Submit(
      args, {"LUXRL_BUILD_DIR=" LUXRL_BUILD_DIR, "LUXRL_CURVE=1"});
  ASSERT_GT(job, 0);
  const std::string job_out = absl::StrCat(dir, "/job-", job, ".out");

  const std::string metrics = run_dir + "/learner/metrics.csv";
  std::string states;
  ASSERT_TRUE(PollUntil(
      [&] {
        states = cluster->JobStates();
        return CsvRows(metrics) >= kUpdates || states.empty();
      },
      kTrainSeconds, 1))
      << "no " << kUpdates << " updates within " << kTrainSeconds
      << " s (job: " << states << ")\n"
      << TailOf(job_out) << TailOf(run_dir + "/logs/learner.log")
      << TailOf(run_dir + "/logs/learner-1.log");
  ASSERT_GE(CsvRows(metrics), kUpdates)
      << "the job ended early\n"
      << TailOf(job_out) << TailOf(run_dir + "/logs/learner.log");
  EXPECT_EQ(states, "RUNNING RUNNING");
  EXPECT_THAT(ReadText(job_out), HasSubstr("CURVE on: keys " + run_dir + "/keys"));
  EXPECT_THAT(ReadText(run_dir + "/learner/learner.endpoints"),
              MatchesRegex("(.|\n)*segments=tcp://127\\.0\\.0\\.1:[1-9][0-9]*,"
                           "tcp://127\\.0\\.0\\.1:[1-9][0-9]*\n(.|\n)*"));

  // The warning before the time limit (--signal=B:USR1@...): the script
  // stops the run gracefully and requeues the job, which resumes.
  const ProcessResult warn =
      RunWithin({"scancel", "--batch", "--signal=USR1", absl::StrCat(job)},
                kToolSeconds, cluster->Env());
  ASSERT_EQ(warn.exit_code, 0) << warn;
  // Polled once a second while a requeued job waits: it may start
  // AuthInfo's cred_expire (10 s) later, but the backfill scheduler runs
  // only after a change of state, and on this idle cluster none comes for
  // minutes: an update of the job every 5 s is one.
  int polls = 0;
  const auto nudge_pending = [&] {
    if (++polls % 5 == 0 && cluster->JobStates() == "PENDING PENDING") {
      RunWithin({"scontrol", "update", absl::StrCat("JobId=", job),
                 absl::StrCat("Comment=poll", polls)},
                kToolSeconds, cluster->Env());
    }
  };
  ASSERT_TRUE(PollUntil(
      [&] {
        nudge_pending();
        return absl::StrContains(ReadText(job_out), "resuming from ");
      },
      kTrainSeconds, 1))
      << "the job did not start again (job: " << cluster->JobStates() << ")\n"
      << TailOf(job_out);
  // The first start had stopped before the requeue.
  const int64_t rows_before = CsvRows(metrics);
  ASSERT_TRUE(PollUntil([&] { return CsvRows(metrics) >= rows_before + 3; },
                        kTrainSeconds, 1))
      << "the requeued job did not train (" << rows_before << " -> "
      << CsvRows(metrics) << " updates; job: " << cluster->JobStates() << ")\n"
      << TailOf(job_out) << TailOf(run_dir + "/logs/learner.log");
  const std::string out = ReadText(job_out);
  for (const char* line :
       {"the time limit is near", "actors stopped (exit 0)",
        "learner ranks stopped (exit 0)", "league_server stopped (exit 0)",
        "requeueing job"}) {
    EXPECT_THAT(out, HasSubstr(line)) << out;
  }
  EXPECT_THAT(ReadText(run_dir + "/logs/learner.log"),
              HasSubstr("learner: resuming from "));

  // A lost rank: kill -9 of rank 1 fails the ranks (srun ends the step);
  // the script requeues the job after the failure and it resumes from the
  // last checkpoint.
  const std::string rank1_pid = ReadText(run_dir + "/pids/learner-1.pid");
  ASSERT_FALSE(rank1_pid.empty());
  ASSERT_EQ(kill(std::stoi(rank1_pid), SIGKILL), 0) << rank1_pid;
  const auto resumes = [&] {
    const std::string log = ReadText(run_dir + "/logs/learner.log");
    int n = 0;
    for (size_t at = log.find("learner: resuming from "); at != std::string::npos;
         at = log.find("learner: resuming from ", at + 1)) {
      ++n;
    }
    return n;
  };
  polls = 0;
  ASSERT_TRUE(PollUntil(
      [&] {
        nudge_pending();
        return resumes() >= 2;
      },
      kTrainSeconds, 1))
      << "the job did not start again after rank 1 was killed (job: "
      << cluster->JobStates() << ")\n"
      << TailOf(job_out) << TailOf(run_dir + "/logs/learner.log");
  const int64_t rows_after_kill = CsvRows(metrics);
  // The resumed run adopts its own snapshot (its config hash ignores the
  // new ports).
  EXPECT_THAT(ReadText(run_dir + "/logs/learner.log"),
              ::testing::Not(HasSubstr("already holds player")));
  ASSERT_TRUE(PollUntil(
      [&] { return CsvRows(metrics) >= rows_after_kill + 2; }, kTrainSeconds, 1))
      << "the job requeued after the failure did not train\n"
      << TailOf(job_out) << TailOf(run_dir + "/logs/learner.log");
  EXPECT_THAT(ReadText(job_out), HasSubstr("after the failure (restart "))
      << TailOf(job_out);

  // scancel: SIGTERM to every task.
  cluster->Cancel();
  ASSERT_TRUE(PollUntil([&] { return cluster->JobEnded(); }, kEndSeconds, 0.5))
      << "job " << job << " still listed " << kEndSeconds
      << " s after scancel: " << cluster->JobStates();
  EXPECT_TRUE(PollUntil(
      [&] { return SignalRunProcesses(run_dir + "/pids", 0) == 0; }, 30))
      << "processes of the job still run after it ended";

  // The starts that stopped (the first, and the last after the kill of the
  // second): the ranks stopped at the same update with the same weights.
  // Rank 0 also ends the killed start with a final line when the kill came
  // between updates (its weights whole), and without one when it came
  // part-way through an update: 2 or 3 lines, the first and last compared.
  std::vector<FinalWeights> rank0 =
      FinalWeightsIn(ReadText(run_dir + "/logs/learner.log"));
  ASSERT_GE(rank0.size(), 2u) << TailOf(run_dir + "/logs/learner.log");
  ASSERT_LE(rank0.size(), 3u) << TailOf(run_dir + "/logs/learner.log");
  if (rank0.size() == 3) {
    EXPECT_EQ(rank0[1].rank, 0);
    EXPECT_GE(rank0[1].update, rank0[0].update);
    rank0.erase(rank0.begin() + 1);
  }
  const std::vector<FinalWeights> rank1 =
      FinalWeightsOf(run_dir + "/logs/learner-1.log", 2);
  for (size_t start = 0; start < 2; ++start) {
    SCOPED_TRACE(absl::StrCat("start ", start));
    EXPECT_EQ(rank0[start].rank, 0);
    EXPECT_EQ(rank1[start].rank, 1);
    EXPECT_EQ(rank0[start].update, rank1[start].update);
    EXPECT_EQ(rank0[start].checksum, rank1[start].checksum);
  }
  EXPECT_GE(rank0[0].update, kUpdates);
  EXPECT_GT(rank0[1].update, rank0[0].update);
  EXPECT_THAT(out, HasSubstr("learner ranks joined")) << out;
  for (const char* actor : {"actor-0", "actor-1"}) {
    EXPECT_THAT(ReadText(absl::StrCat(run_dir, "/logs/", actor, ".log")),
                HasSubstr("playing with version"))
        << actor;
  }
}

}  // namespace
}  // namespace luxrl
