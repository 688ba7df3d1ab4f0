// deploy/league.sh as a user runs it: stop and status act on the pid in
// RUN_DIR/league.pid only when it is a running league_server.
#include <sys/types.h>

#include <csignal>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <sstream>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/lux/testing/gzip_files.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/testing/subprocess.h"

namespace luxrl {
namespace {

namespace fs = std::filesystem;
using ::luxrl::lux::testing::ScopedTestFolder;
using ::luxrl::testing::ProcessResult;
using ::luxrl::testing::RunProcess;
using ::luxrl::testing::Subprocess;
using ::testing::AllOf;
using ::testing::HasSubstr;
using ::testing::IsEmpty;
using ::testing::StartsWith;

constexpr char kScript[] = LUXRL_REPO_DIR "/deploy/league.sh";

std::vector<std::string> ScriptArgs(const std::vector<std::string>& args) {
  std::vector<std::string> all = {"bash", kScript};
  all.insert(all.end(), args.begin(), args.end());
  return all;
}

// The binaries of this build; any free port.
std::vector<std::string> ScriptEnv() {
  return {"LUXRL_BUILD_DIR=" LUXRL_BUILD_DIR,
          "LUXRL_LEAGUE_ENDPOINT=tcp://127.0.0.1:0"};
}

ProcessResult Script(const std::vector<std::string>& args) {
  return RunProcess(ScriptArgs(args), ScriptEnv());
}

// Makes the run folder's league.pid hold `text` (and a newline).
void WritePidFile(const ScopedTestFolder& run, const std::string& text) {
  run.Write("league.pid", text + "\n");
}

std::string PidFile(const std::string& run_dir) {
  return run_dir + "/league.pid";
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// A pid file naming a live process that is no league server (a stale file
// whose pid was reused): stop sent it SIGTERM.
TEST(LeagueScriptTest, StopLeavesAProcessThatIsNoLeagueServerAlone) {
  std::unique_ptr<Subprocess> sleeper = Subprocess::Start({"sleep", "1000"});
  ASSERT_NE(sleeper, nullptr);
  ScopedTestFolder run;
  const std::string& run_dir = run.path();
  WritePidFile(run, absl::StrCat(sleeper->pid()));

  ProcessResult r = Script({"stop", run_dir});
  EXPECT_EQ(r.exit_code, 0) << r;
  EXPECT_EQ(r.out, "not running\n") << r;
  EXPECT_THAT(r.err, AllOf(HasSubstr(absl::StrCat("pid ", sleeper->pid())),
                           HasSubstr("is 'sleep', not a league_server"),
                           HasSubstr("not signalling it"),
                           HasSubstr("removing the stale pid file")))
      << r;
  EXPECT_TRUE(sleeper->Running());
  EXPECT_FALSE(fs::exists(PidFile(run_dir)));

  // status does not take it for the server either.
  WritePidFile(run, absl::StrCat(sleeper->pid()));
  r = Script({"status", run_dir});
  EXPECT_EQ(r.exit_code, 1) << r;
  EXPECT_EQ(r.out, "not running\n") << r;
  EXPECT_TRUE(sleeper->Running());
}

TEST(LeagueScriptTest, StopRemovesThePidFileOfAnExitedProcess) {
  std::unique_ptr<Subprocess> done = Subprocess::Start({"true"});
  ASSERT_NE(done, nullptr);
  ASSERT_EQ(done->Wait().exit_code, 0);  // reaped: the pid runs nothing
  ScopedTestFolder run;
  const std::string& run_dir = run.path();
  WritePidFile(run, absl::StrCat(done->pid()));
  const ProcessResult r = Script({"stop", run_dir});
  EXPECT_EQ(r.exit_code, 0) << r;
  EXPECT_EQ(r.out, "not running\n") << r;
  EXPECT_THAT(r.err, HasSubstr("is not running; removing the stale pid file"))
      << r;
  EXPECT_FALSE(fs::exists(PidFile(run_dir)));
}

// Text that kill would take for something else ("0" is the caller's own
// process group) is never passed to it.
TEST(LeagueScriptTest, StopRefusesAPidFileWithoutAPid) {
  for (const std::string text : {"0", "abc", "", "12 34", "007"}) {
    ScopedTestFolder run;
    const std::string& run_dir = run.path();
    WritePidFile(run, text);
    const ProcessResult r = Script({"stop", run_dir});
    EXPECT_EQ(r.exit_code, 0) << "'" << text << "': " << r;
    EXPECT_EQ(r.out, "not running\n") << r;
    EXPECT_THAT(r.err, HasSubstr("holds no pid")) << r;
    EXPECT_FALSE(fs::exists(PidFile(run_dir)));
  }
}

// The case stop is for: the pid file names the league server.
TEST(LeagueScriptTest, StopStopsTheLeagueServer) {
  ScopedTestFolder run;
  const std::string& run_dir = run.path();
  std::unique_ptr<Subprocess> server =
      Subprocess::Start({LEAGUE_SERVER_BIN, "--league_dir", run_dir + "/league",
                         "--endpoint", "tcp://127.0.0.1:0"});
  ASSERT_NE(server, nullptr);
  ASSERT_TRUE(server->ReadStdoutUntil("league_server: serving").has_value());
  WritePidFile(run, absl::StrCat(server->pid()));
  std::unique_ptr<Subprocess> stop =
      Subprocess::Start(ScriptArgs({"stop", run_dir}), ScriptEnv());
  ASSERT_NE(stop, nullptr);
  // The server is this test's child: reaping it as it exits lets the
  // script see it gone.
  const ProcessResult served = server->Wait();
  EXPECT_EQ(served.exit_code, 0) << served;
  EXPECT_THAT(served.out, HasSubstr("league_server: stopped")) << served;
  const ProcessResult r = stop->Wait();
  EXPECT_EQ(r.exit_code, 0) << r;
  EXPECT_EQ(r.out, "stopped\n") << r;
  EXPECT_THAT(r.err, IsEmpty()) << r;
  EXPECT_FALSE(fs::exists(PidFile(run_dir)));
}

// start is not kept from starting by a stale pid file; stop then stops the
// server it started and nothing else.
TEST(LeagueScriptTest, StartReplacesAStalePidFile) {
  std::unique_ptr<Subprocess> sleeper = Subprocess::Start({"sleep", "1000"});
  ASSERT_NE(sleeper, nullptr);
  ScopedTestFolder run;
  const std::string& run_dir = run.path();
  WritePidFile(run, absl::StrCat(sleeper->pid()));
  // Kept until the end: destroying it kills its process group, which the
  // server started in the background belongs to (cleanup if stop fails).
  std::unique_ptr<Subprocess> start =
      Subprocess::Start(ScriptArgs({"start", run_dir}), ScriptEnv());
  ASSERT_NE(start, nullptr);
  ProcessResult r = start->Wait();
  EXPECT_EQ(r.exit_code, 0) << r << "\n--- league.log:\n"
                            << ReadText(run_dir + "/league.log");
  EXPECT_THAT(r.out, StartsWith("league server pid ")) << r;
  EXPECT_THAT(r.out, HasSubstr(" on tcp://127.0.0.1:")) << r;
  EXPECT_THAT(r.err, HasSubstr("not a league_server")) << r;
  const std::string pid = ReadText(PidFile(run_dir));
  EXPECT_NE(pid, absl::StrCat(sleeper->pid(), "\n"));

  r = Script({"stop", run_dir});
  EXPECT_EQ(r.exit_code, 0) << r;
  EXPECT_EQ(r.out, "stopped\n") << r;
  EXPECT_TRUE(sleeper->Running());
}

}  // namespace
}  // namespace luxrl
