// league_server as a process: what it says about settings a stored league
// config overrides, and the loopback endpoints it serves on.
#include <csignal>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "common/lux/testing/gzip_files.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/testing/subprocess.h"

namespace luxrl {
namespace {

using ::luxrl::lux::testing::ScopedTestFolder;
using ::luxrl::testing::ProcessResult;
using ::luxrl::testing::RunProcess;
using ::luxrl::testing::Subprocess;
using ::testing::AllOf;
using ::testing::HasSubstr;
using ::testing::Not;
using ::testing::StartsWith;

constexpr char kWarning[] = "warning";

std::vector<std::string> ServerArgs(const std::string& folder,
                                    const std::string& endpoint,
                                    const std::vector<std::string>& flags) {
  std::vector<std::string> args = {LEAGUE_SERVER_BIN, "--league_dir", folder,
                                   "--endpoint", endpoint};
  args.insert(args.end(), flags.begin(), flags.end());
  return args;
}

// Starts a server on `folder` with `flags`; once it serves, `while_serving`
// gets the "serving" line, then SIGTERM stops it. Returns how it ended.
ProcessResult Serve(
    const std::string& folder, const std::vector<std::string>& flags,
    const std::string& endpoint = "tcp://127.0.0.1:0",
    const std::function<void(const std::string&)>& while_serving = nullptr) {
  std::unique_ptr<Subprocess> server =
      Subprocess::Start(ServerArgs(folder, endpoint, flags));
  if (server == nullptr) return ProcessResult{};
  const std::optional<std::string> serving =
      server->ReadStdoutUntil("league_server: serving");
  if (serving.has_value()) {
    if (while_serving) while_serving(*serving);
    server->Signal(SIGTERM);
  }
  const ProcessResult result = server->Wait();
  EXPECT_TRUE(serving.has_value()) << "the server did not serve: " << result;
  return result;
}

// The league in `folder` keeps the config it was created with; settings
// given later that differ were ignored without a word.
TEST(LeagueServerProcessTest, SettingsTheStoredConfigOverridesAreReported) {
  ScopedTestFolder scoped;
  const std::string folder = scoped.path() + "/league";
  ProcessResult r = Serve(folder, {"--pool_limit", "3"});
  EXPECT_EQ(r.exit_code, 0) << r;
  EXPECT_THAT(r.err, Not(HasSubstr(kWarning))) << r;

  r = Serve(folder, {"--pool_limit", "5", "--ts_tau=0.5"});
  EXPECT_EQ(r.exit_code, 0) << r;
  EXPECT_THAT(r.err,
              AllOf(HasSubstr("warning: the league in " + folder +
                              " keeps the config it was created with"),
                    HasSubstr("--use_stored_config=false"),
                    HasSubstr("  pool_limit: given 5, stored 3 (used)\n"),
                    HasSubstr("  trueskill.tau: given 0.5, stored 0.083"),
                    Not(HasSubstr("eviction")), Not(HasSubstr("trueskill.mu"))))
      << r;

  // The same settings, or none: nothing to say.
  for (const std::vector<std::string>& flags :
       {std::vector<std::string>{"--pool_limit=3"},
        std::vector<std::string>{}}) {
    r = Serve(folder, flags);
    EXPECT_EQ(r.exit_code, 0) << r;
    EXPECT_THAT(r.err, Not(HasSubstr(kWarning))) << r;
  }

  // Refused instead, on request.
  r = RunProcess(ServerArgs(folder, "tcp://127.0.0.1:0",
                            {"--use_stored_config=false", "--pool_limit=5"}));
  EXPECT_EQ(r.exit_code, 1) << r;
  EXPECT_THAT(r.err, HasSubstr("pool_limit 3 (stored) vs 5 (options)")) << r;
}

TEST(LeagueServerProcessTest, BadSettingsAreRefusedForAnExistingLeagueToo) {
  ScopedTestFolder scoped;
  const std::string folder = scoped.path() + "/league";
  ASSERT_EQ(Serve(folder, {}).exit_code, 0);
  for (const std::vector<std::string>& flags :
       {std::vector<std::string>{"--ts_sigma=-1"},
        std::vector<std::string>{"--eviction", "bogus"},
        std::vector<std::string>{"--pool_limit=-1"},
        std::vector<std::string>{"--set", "league.payoff_decay=2"}}) {
    const ProcessResult r =
        RunProcess(ServerArgs(folder, "tcp://127.0.0.1:0", flags));
    EXPECT_EQ(r.exit_code, 2) << flags[0] << ": " << r;
    EXPECT_THAT(r.err, StartsWith("league_server: ")) << r;
    EXPECT_THAT(r.out, Not(HasSubstr("serving"))) << r;
  }
}

// tcp://localhost:P passed the loopback check and then failed to bind with
// "No such device".
TEST(LeagueServerProcessTest, ServesOnLocalhost) {
  ScopedTestFolder scoped;
  const std::string folder = scoped.path() + "/league";
  const ProcessResult r =
      Serve(folder, {}, "tcp://localhost:0", [](const std::string& serving) {
        // "league_server: serving DIR on ENDPOINT (0 entries)"
        const size_t on = serving.find(" on ") + 4;
        const std::string endpoint =
            serving.substr(on, serving.find(' ', on) - on);
        EXPECT_THAT(endpoint, StartsWith("tcp://127.0.0.1:")) << serving;
        const std::string port = endpoint.substr(endpoint.rfind(':') + 1);
        const ProcessResult stats = RunProcess(
            {LEAGUE_CTL_BIN, "--endpoint", "tcp://localhost:" + port, "stats"});
        EXPECT_EQ(stats.exit_code, 0) << stats;
        EXPECT_THAT(stats.out, HasSubstr("pool_size 0")) << stats;
      });
  EXPECT_EQ(r.exit_code, 0) << r;
}

}  // namespace
}  // namespace luxrl
