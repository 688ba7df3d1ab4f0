// deploy/launch.sh across machines: `launch.sh hosts` starts the league, two
// learner ranks and two actors on the "hosts" 127.0.0.1 and 127.0.0.2 (this
// machine twice, through an sshd of the test's own with its own keys), the
// run trains, `status` and `stop` reach every host, and both ranks end with
// the same weights. Also the hosts file's checks, and `launch.sh local
// --learners 2` on this machine.
//
// The sshd needs root (its privilege separation) and openssh-server; without
// them the ssh test skips, or fails when LUXRL_REQUIRE_SHARED=1 (CI).
#include <signal.h>
#include <sys/stat.h>

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "absl/strings/match.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "common/lux/testing/gzip_files.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/testing/launch_testing.h"
#include "tests/testing/subprocess.h"

namespace luxrl {
namespace {

using ::luxrl::lux::testing::ScopedTestFolder;
using ::luxrl::testing::CsvRows;
using ::luxrl::testing::EventsOf;
using ::luxrl::testing::FinalWeights;
using ::luxrl::testing::FinalWeightsIn;
using ::luxrl::testing::FinalWeightsOf;
using ::luxrl::testing::FreePort;
using ::luxrl::testing::MissingRootOrPrograms;
using ::luxrl::testing::PollUntil;
using ::luxrl::testing::ProcessResult;
using ::luxrl::testing::ReadText;
using ::luxrl::testing::RunWithin;
using ::luxrl::testing::SignalRunProcesses;
using ::luxrl::testing::SmallFastRun;
using ::luxrl::testing::Subprocess;
using ::luxrl::testing::TailOf;
using ::luxrl::testing::WriteText;
using ::testing::HasSubstr;
using ::testing::MatchesRegex;

constexpr char kScript[] = LUXRL_REPO_DIR "/deploy/launch.sh";
constexpr char kSshd[] = "/usr/sbin/sshd";
// Updates the learner makes before the test looks at the run.
constexpr int64_t kUpdates = 6;
// Bounds for a loaded 2-core machine; a healthy run takes a small part.
constexpr double kStartSeconds = 120;  // launch.sh hosts / local returns
constexpr double kTrainSeconds = 120;  // kUpdates updates
constexpr double kToolSeconds = 60;    // launch.sh status
constexpr double kStopSeconds = 150;   // launch.sh stop

std::vector<std::string> Concat(std::vector<std::string> a,
                                const std::vector<std::string>& b) {
  a.insert(a.end(), b.begin(), b.end());
  return a;
}

// Kills what the run left in the pid folders under `run_dir` when the test
// ends (a failed test included): pids/ of a local run, hosts/HOST/pids/ of a
// hosts run.
class RunCleanup {
 public:
  explicit RunCleanup(std::string run_dir) : run_dir_(std::move(run_dir)) {}
  ~RunCleanup() {
    int killed = SignalRunProcesses(run_dir_ + "/pids", SIGKILL);
    for (const char* host : {"127.0.0.1", "127.0.0.2"}) {
      killed += SignalRunProcesses(
          absl::StrCat(run_dir_, "/hosts/", host, "/pids"), SIGKILL);
    }
    if (killed > 0) {
      ADD_FAILURE() << killed << " process(es) of the run still ran at the "
                    << "end of the test (killed)";
    }
  }

 private:
  const std::string run_dir_;
};

// An sshd of the test's own on 127.0.0.1 and 127.0.0.2 (a free port, its own
// host key, root logs in with a user key made here), and the ssh options
// that reach it.
class TestSshd {
 public:
  // nullptr (with a failure) when it does not start.
  static std::unique_ptr<TestSshd> Start(const std::string& dir) {
    std::unique_ptr<TestSshd> s(new TestSshd(dir));
    if (!s->Setup()) return nullptr;
    return s;
  }

  // LUXRL_SSH_OPTS for deploy/launch.sh.
  std::string SshOptions() const {
    return absl::StrCat("-F /dev/null -p ", port_, " -i ", dir_,
                        "/user_key -o StrictHostKeyChecking=no",
                        " -o UserKnownHostsFile=/dev/null -o LogLevel=ERROR");
  }

 private:
  explicit TestSshd(std::string dir) : dir_(std::move(dir)) {}

  bool Setup() {
    for (const char* key : {"host_key", "user_key"}) {
      const ProcessResult r =
          RunWithin({"ssh-keygen", "-q", "-t", "ed25519", "-N", "", "-f",
                     absl::StrCat(dir_, "/", key)},
                    30);
      if (r.exit_code != 0) {
        ADD_FAILURE() << "ssh-keygen: " << r;
        return false;
      }
    }
    WriteText(dir_ + "/authorized_keys", ReadText(dir_ + "/user_key.pub"));
    // sshd insists on its privilege separation folder.
    mkdir("/run/sshd", 0755);
    // sshd cannot bind port 0: a port free a moment ago, again if another
    // process took it meanwhile.
    for (int attempt = 0; attempt < 5; ++attempt) {
      port_ = FreePort({"127.0.0.1", "127.0.0.2"});
      if (port_ == 0) {
        ADD_FAILURE() << "no free port on 127.0.0.1 and 127.0.0.2";
        return false;
      }
      const std::string config = dir_ + "/sshd_config";
      const std::string log = absl::StrCat(dir_, "/sshd-", attempt, ".log");
      WriteText(config,
                absl::StrCat("Port ", port_,
                             "\nListenAddress 127.0.0.1\nListenAddress "
                             "127.0.0.2\nHostKey ",
                             dir_, "/host_key\nAuthorizedKeysFile ", dir_,
                             "/authorized_keys\nPidFile ", dir_,
                             "/sshd.pid\nStrictModes no\nPermitRootLogin "
                             "yes\nUsePAM no\nPasswordAuthentication no\n"
                             "KbdInteractiveAuthentication no\n"
                             "PubkeyAuthentication yes\nPrintMotd no\n"
                             "MaxStartups 100\n"));
      process_ = Subprocess::Start({"bash", "-c",
                                    absl::StrCat("exec ", kSshd, " -D -e -f ",
                                                 config, " >", log, " 2>&1")});
      if (process_ == nullptr) return false;
      bool failed = false;
      const bool listening = PollUntil(
          [&] {
            const std::string text = ReadText(log);
            failed =
                !process_->Running() || absl::StrContains(text, "Bind to port");
            return failed ||
                   (absl::StrContains(text, absl::StrCat("Server listening on "
                                                         "127.0.0.1 port ",
                                                         port_)) &&
                    absl::StrContains(text, absl::StrCat("Server listening on "
                                                         "127.0.0.2 port ",
                                                         port_)));
          },
          30);
      if (listening && !failed) return true;
      const std::string text = ReadText(log);
      process_.reset();
      if (!absl::StrContains(text, "Address already in use")) {
        ADD_FAILURE() << "sshd did not start:\n" << text;
        return false;
      }
    }
    ADD_FAILURE() << "sshd lost its port to other processes 5 times";
    return false;
  }

  const std::string dir_;
  int port_ = 0;
  std::unique_ptr<Subprocess> process_;
};

// Two hosts over ssh: rank 0, the league and actor 0 on 127.0.0.1; rank 1
// and actor 1 on 127.0.0.2.
TEST(SshLaunchTest, TwoHostsTrainShowStatusAndStop) {
  if (std::optional<std::string> missing =
          MissingRootOrPrograms({kSshd, "ssh", "ssh-keygen", "timeout"})) {
    LUXRL_SKIP_UNLESS_REQUIRED("no sshd for the test: " + *missing);
  }
  ScopedTestFolder scoped;
  const std::string dir = scoped.path();
  std::unique_ptr<TestSshd> sshd = TestSshd::Start(dir);
  ASSERT_NE(sshd, nullptr);
  const std::string run_dir = dir + "/run";
  RunCleanup cleanup(run_dir);
  const std::string hosts = dir + "/hosts";
  WriteText(hosts,
            "# host     roles\n"
            "127.0.0.1  league learner actors=1 bind=127.0.0.1\n"
            "127.0.0.2  learner actors=1 bind=127.0.0.2  # rank 1\n");
  // CURVE as off loopback: the keys go to every host over ssh.
  const std::vector<std::string> env = {"LUXRL_BUILD_DIR=" LUXRL_BUILD_DIR,
                                        "LUXRL_SSH_OPTS=" + sshd->SshOptions(),
                                        "LUXRL_CURVE=1"};

  const ProcessResult start =
      RunWithin(Concat({"bash", kScript, "hosts", hosts, run_dir},
                       SmallFastRun(LUXRL_REPO_DIR)),
                kStartSeconds, env);
  ASSERT_EQ(start.exit_code, 0) << start;
  EXPECT_THAT(start.out, HasSubstr("CURVE on: keys " + run_dir + "/keys"));
  EXPECT_THAT(start.out, HasSubstr("league_server, 2 learner rank(s) and 2 "
                                   "actor(s) started on 2 host(s)"));
  // Each rank's segment endpoint on its host's address, port 0 read back.
  const std::string endpoints = ReadText(run_dir + "/endpoints");
  EXPECT_THAT(endpoints,
              HasSubstr("segments=tcp://127.0.0.1:"))  // rank 0 first
      << endpoints;
  EXPECT_THAT(endpoints, MatchesRegex("(.|\n)*segments=tcp://127\\.0\\.0\\.1:"
                                      "[1-9][0-9]*,tcp://127\\.0\\.0\\.2:[1-9]"
                                      "[0-9]*\n(.|\n)*"))
      << endpoints;
  EXPECT_THAT(ReadText(run_dir + "/ranks"), HasSubstr("1 127.0.0.2 0 -"));

  const std::string metrics = run_dir + "/learner/metrics.csv";
  ASSERT_TRUE(
      PollUntil([&] { return CsvRows(metrics) >= kUpdates; }, kTrainSeconds))
      << "no " << kUpdates << " updates within " << kTrainSeconds << " s ("
      << CsvRows(metrics) << ")\n"
      << TailOf(run_dir + "/hosts/127.0.0.1/logs/learner.log");

  const ProcessResult status =
      RunWithin({"bash", kScript, "status", run_dir}, kToolSeconds, env);
  EXPECT_EQ(status.exit_code, 0) << status;
  for (const char* text :
       {"[127.0.0.1]", "[127.0.0.2]", "league_server: running (pid ",
        "learner: running (pid ", "learner-1: running (pid ",
        "actor-0: running (pid ", "actor-1: running (pid ",
        "league.registered "}) {
    EXPECT_THAT(status.out, HasSubstr(text)) << status;
  }

  const ProcessResult stop =
      RunWithin({"bash", kScript, "stop", run_dir}, kStopSeconds, env);
  EXPECT_EQ(stop.exit_code, 0) << stop;
  for (const char* name :
       {"actor-0", "actor-1", "learner", "learner-1", "league_server"}) {
    EXPECT_THAT(stop.out, HasSubstr(absl::StrCat(name, ": stopped (exit 0)")))
        << stop;
  }
  // 127.0.0.x is this machine: the hosts' folders are already here.
  const ProcessResult collect =
      RunWithin({"bash", kScript, "collect", run_dir}, kToolSeconds, env);
  EXPECT_EQ(collect.exit_code, 0) << collect;

  const FinalWeights rank0 =
      FinalWeightsOf(run_dir + "/hosts/127.0.0.1/logs/learner.log", 1)[0];
  const FinalWeights rank1 =
      FinalWeightsOf(run_dir + "/hosts/127.0.0.2/logs/learner-1.log", 1)[0];
  EXPECT_EQ(rank0.rank, 0);
  EXPECT_EQ(rank1.rank, 1);
  EXPECT_GE(rank0.update, kUpdates);
  EXPECT_EQ(rank0.update, rank1.update);
  EXPECT_EQ(rank0.checksum, rank1.checksum);
  EXPECT_THAT(ReadText(run_dir + "/hosts/127.0.0.1/logs/learner.log"),
              HasSubstr("weights agree on 2 ranks at update "));
  EXPECT_THAT(ReadText(run_dir + "/hosts/127.0.0.1/logs/actor-0.log"),
              HasSubstr("actor 0: playing with version "));
  EXPECT_THAT(ReadText(run_dir + "/hosts/127.0.0.2/logs/actor-1.log"),
              HasSubstr("actor 1: playing with version "));
}

// The hosts file is checked before anything starts (no ssh is needed).
TEST(SshLaunchTest, HostsFileMistakesAreRefused) {
  ScopedTestFolder scoped;
  const std::string hosts = scoped.path() + "/hosts";
  const std::string run_dir = scoped.path() + "/run";
  struct Case {
    const char* file;
    const char* error;
  };
  for (const Case& c : std::vector<Case>{
           {"10.0.0.5 league learner actors=1 bind=10.0.0.5\n",
            "bind=10.0.0.5 is not a loopback address; add the word 'public'"},
           {"a league learner actors=1\nb league actors=1\n",
            "a second league line"},
           {"a learner actors=1\n", "no line says league"},
           {"a league actors=1\n", "no line says learner"},
           {"a league learner actors=1 gpus=2\n", "unknown word 'gpus=2'"},
           {"a league learner actors=1\na actors=2\n", "a is on two lines"},
           {"a league learner actors=1 bind=localhost\n",
            "bind=localhost is not an IPv4 address"}}) {
    WriteText(hosts, c.file);
    const ProcessResult r =
        RunWithin({"bash", kScript, "hosts", hosts, run_dir}, kToolSeconds,
                  {"LUXRL_SSH=false"});  // never reached
    EXPECT_EQ(r.exit_code, 1) << c.file << r;
    EXPECT_THAT(r.err, HasSubstr(c.error)) << c.file << r;
  }
}

// `launch.sh local --learners 2`: rank 0 picks the rendezvous port, rank 1
// joins it, the actors connect to both, and stop ends both ranks together.
// Two learner ranks through `launch.sh local --learners 2`: they train with
// identical weights and stop together; `local` again resumes both ranks
// from rank 0's checkpoint; kill -9 of rank 1 makes rank 0 exit 1 naming
// it, and `wait --restarts 1` restarts the run from the last checkpoint.
TEST(SshLaunchTest, LocalRunWithTwoLearnerRanks) {
  ScopedTestFolder scoped;
  const std::string run_dir = scoped.path() + "/run";
  RunCleanup cleanup(run_dir);
  const std::vector<std::string> env = {"LUXRL_BUILD_DIR=" LUXRL_BUILD_DIR};
  const std::string metrics = run_dir + "/learner/metrics.csv";
  const std::string log = run_dir + "/logs/learner.log";
  // local returns once the run is up; the run stays in its process group,
  // killed when `local` goes away (RunCleanup kills the rest).
  const auto start = [&](std::unique_ptr<Subprocess>* keep) {
    return RunWithin(
        Concat(Concat({"bash", kScript, "local", run_dir, "--learners", "2",
                       "--actors", "1"},
                      SmallFastRun(LUXRL_REPO_DIR)),
               {"--set", "learner.peer_timeout_seconds=5"}),
        kStartSeconds, env, keep);
  };
  const auto stop = [&] {
    return RunWithin({"bash", kScript, "stop", run_dir}, kStopSeconds, env);
  };

  std::unique_ptr<Subprocess> first;
  const ProcessResult started = start(&first);
  ASSERT_EQ(started.exit_code, 0) << started;
  EXPECT_THAT(started.out,
              HasSubstr("league_server, 2 learner ranks and 1 actor(s)"));
  EXPECT_THAT(ReadText(run_dir + "/learner/learner.rendezvous"),
              HasSubstr("master_port="));
  EXPECT_THAT(ReadText(run_dir + "/endpoints"),
              MatchesRegex("(.|\n)*segments=tcp://127\\.0\\.0\\.1:[1-9][0-9]*,"
                           "tcp://127\\.0\\.0\\.1:[1-9][0-9]*\n(.|\n)*"));
  ASSERT_TRUE(
      PollUntil([&] { return CsvRows(metrics) >= kUpdates; }, kTrainSeconds))
      << TailOf(log);
  const ProcessResult status =
      RunWithin({"bash", kScript, "status", run_dir}, kToolSeconds, env);
  EXPECT_THAT(status.out, HasSubstr("learner-1: running (pid ")) << status;
  const ProcessResult stopped = stop();
  EXPECT_EQ(stopped.exit_code, 0) << stopped;
  for (const char* name :
       {"actor-0", "learner", "learner-1", "league_server"}) {
    EXPECT_THAT(stopped.out,
                HasSubstr(absl::StrCat(name, ": stopped (exit 0)")))
        << stopped;
  }
  const FinalWeights rank0 = FinalWeightsOf(log, 1)[0];
  const FinalWeights rank1 =
      FinalWeightsOf(run_dir + "/logs/learner-1.log", 1)[0];
  EXPECT_EQ(rank1.rank, 1);
  EXPECT_EQ(rank0.update, rank1.update);
  EXPECT_EQ(rank0.checksum, rank1.checksum);

  // Resumed: both ranks continue rank 0's checkpoint of the stop.
  std::unique_ptr<Subprocess> second;
  const ProcessResult resumed = start(&second);
  ASSERT_EQ(resumed.exit_code, 0) << resumed;
  EXPECT_THAT(resumed.out, HasSubstr("resuming the learner")) << resumed;
  const int64_t rows = CsvRows(metrics);
  EXPECT_EQ(rows, rank0.update);  // appended on resume, none lost
  ASSERT_TRUE(
      PollUntil([&] { return CsvRows(metrics) >= rows + 3; }, kTrainSeconds))
      << TailOf(log);
  EXPECT_THAT(ReadText(log),
              HasSubstr(absl::StrCat("weights agree on 2 ranks at update ",
                                     rank0.update, " ")));

  // A lost rank: rank 0 stops with an error naming it, and `wait
  // --restarts 1` starts the run again from the last checkpoint.
  std::unique_ptr<Subprocess> waiter = Subprocess::Start(
      {"timeout", "-k", "5", "400", "bash", kScript, "wait", run_dir,
       "--restarts", "1"},
      env);
  ASSERT_NE(waiter, nullptr);
  const std::string rank1_pid = ReadText(run_dir + "/pids/learner-1.pid");
  ASSERT_FALSE(rank1_pid.empty());
  const int64_t before_kill = CsvRows(metrics);
  ASSERT_EQ(kill(std::stoi(rank1_pid), SIGKILL), 0);
  ASSERT_TRUE(PollUntil(
      [&] {
        return absl::StrContains(ReadText(log), "rank 1 sent no heartbeat");
      },
      60))
      << "rank 0 did not name the lost rank within 60 s\n"
      << EventsOf(log) << EventsOf(run_dir + "/logs/learner-1.log");
  ASSERT_TRUE(PollUntil([&] { return CsvRows(metrics) >= before_kill + 2; },
                        kStartSeconds + kTrainSeconds))
      << "the run did not continue after the restart\n"
      << TailOf(log);
  const ProcessResult last = stop();
  EXPECT_EQ(last.exit_code, 0) << last;
  const ProcessResult waited = waiter->Wait();
  EXPECT_EQ(waited.exit_code, 0) << waited;
  EXPECT_THAT(waited.out,
              HasSubstr("the learner failed (exit 1); restart 1 of 1 from its "
                        "last checkpoint"))
      << waited;
  EXPECT_THAT(waited.out, HasSubstr("the learner finished (exit 0)")) << waited;
  const std::vector<FinalWeights> ends0 = FinalWeightsIn(ReadText(log));
  const std::vector<FinalWeights> ends1 =
      FinalWeightsIn(ReadText(run_dir + "/logs/learner-1.log"));
  ASSERT_FALSE(ends0.empty());
  ASSERT_FALSE(ends1.empty());
  EXPECT_EQ(ends0.back().update, ends1.back().update);
  EXPECT_EQ(ends0.back().checksum, ends1.back().checksum);
  EXPECT_GT(ends0.back().update, rank0.update);
}

}  // namespace
}  // namespace luxrl
