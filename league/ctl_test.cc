#include "league/ctl.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <sstream>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "league/client.h"
#include "league/league.h"
#include "league/server.h"
#include "league/sha256.h"
#include "league/testing/league_test_util.h"
#include "league/trueskill.h"
#include "nlohmann/json.hpp"
#include "zmq.hpp"

namespace luxrl::league {
namespace {

namespace fs = std::filesystem;
using ::luxrl::league::testing::EnvOf;
using ::luxrl::league::testing::RatingOf;
using ::luxrl::league::testing::ServerThread;
using ::luxrl::league::testing::TrueSkillCases;
using ::luxrl::league::testing::TrueSkillCasesOfKind;
using ::testing::AllOf;
using ::testing::ElementsAre;
using ::testing::HasSubstr;
using ::testing::IsEmpty;
using ::testing::StartsWith;

// ---------------------------------------------------------------------------
// Helpers.
// ---------------------------------------------------------------------------

struct CtlResult {
  int code = -1;
  std::string out;
  std::string err;
};

CtlResult RunCtl(zmq::context_t& context,
                 const std::vector<std::string>& args) {
  std::ostringstream out, err;
  CtlResult result;
  result.code = RunLeagueCtl(args, out, err, context);
  result.out = out.str();
  result.err = err.str();
  return result;
}

std::ostream& operator<<(std::ostream& os, const CtlResult& r) {
  return os << "exit " << r.code << "\n--- out:\n"
            << r.out << "--- err:\n"
            << r.err;
}

// A process-wide context for the tests that need no server.
zmq::context_t& SharedContext() {
  static zmq::context_t* context = new zmq::context_t();
  return *context;
}

std::vector<std::string> Lines(const std::string& text) {
  return absl::StrSplit(text, '\n', absl::SkipEmpty());
}

std::vector<std::string> Tokens(const std::string& line) {
  return absl::StrSplit(line, ' ', absl::SkipEmpty());
}

std::string Exact(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.17g", value);
  return buffer;
}

std::string Fixed3(double value) {
  char buffer[64];
  std::snprintf(buffer, sizeof(buffer), "%.3f", value);
  return buffer;
}

double ParseDoubleOrDie(const std::string& text) {
  double value = 0;
  EXPECT_TRUE(absl::SimpleAtod(text, &value)) << text;
  return value;
}

std::string ReadFileBytes(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  std::stringstream buffer;
  buffer << in.rdbuf();
  return buffer.str();
}

void WriteFileBytes(const std::string& path, const std::string& bytes) {
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out << bytes;
}

// A fresh, empty folder for this test (and `suffix`).
std::string NewFolder(const std::string& suffix = "") {
  return testing::NewTestFolder("league_ctl_test", suffix);
}

// A TCP port on 127.0.0.1 that was bound and closed again, so nothing
// listens there (the kernel does not hand it out again right away).
int ClosedPort() {
  const int fd = socket(AF_INET, SOCK_STREAM, 0);
  EXPECT_GE(fd, 0);
  sockaddr_in addr{};
  addr.sin_family = AF_INET;
  addr.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  addr.sin_port = 0;
  EXPECT_EQ(bind(fd, reinterpret_cast<sockaddr*>(&addr), sizeof(addr)), 0);
  socklen_t len = sizeof(addr);
  EXPECT_EQ(getsockname(fd, reinterpret_cast<sockaddr*>(&addr), &len), 0);
  close(fd);
  return ntohs(addr.sin_port);
}

// ---------------------------------------------------------------------------
// Reference vectors (the approach of league/trueskill_test.cc).
// ---------------------------------------------------------------------------

constexpr double kRtol = 1e-9;  // README, Mode A

std::string RatingArg(const Rating& r) {
  return absl::StrCat(Exact(r.mu), ",", Exact(r.sigma));
}

std::string EnvArg(const TrueSkillEnv& env) {
  return absl::StrJoin({Exact(env.mu), Exact(env.sigma), Exact(env.beta),
                        Exact(env.tau), Exact(env.draw_probability)},
                       ",");
}

// The arguments of `rate` for a vector case; the default env is left to
// league_ctl's default.
std::vector<std::string> RateArgs(const nlohmann::json& c) {
  std::vector<std::string> args = {
      "rate", "--winner", RatingArg(RatingOf(c.at("winner"))), "--loser",
      RatingArg(RatingOf(c.at("loser")))};
  if (c.at("drawn").get<bool>()) args.push_back("--draw");
  if (c.at("env").at("name").get<std::string>() != "default") {
    args.push_back("--env");
    args.push_back(EnvArg(EnvOf(c.at("env"))));
  }
  return args;
}

// Parses "winner MU SIGMA\nloser MU SIGMA\n".
std::optional<std::pair<Rating, Rating>> ParseRateOutput(
    const std::string& out) {
  const std::vector<std::string> lines = Lines(out);
  if (lines.size() != 2) return std::nullopt;
  const std::vector<std::string> w = Tokens(lines[0]);
  const std::vector<std::string> l = Tokens(lines[1]);
  if (w.size() != 3 || w[0] != "winner" || l.size() != 3 || l[0] != "loser") {
    return std::nullopt;
  }
  return std::make_pair(Rating{ParseDoubleOrDie(w[1]), ParseDoubleOrDie(w[2])},
                        Rating{ParseDoubleOrDie(l[1]), ParseDoubleOrDie(l[2])});
}

// The README's metric: mu relative to max(|mu_ref|, env.sigma), sigma
// relative to sigma_ref.
double RatingError(const Rating& got, const nlohmann::json& ref,
                   const TrueSkillEnv& env) {
  const Rating r = RatingOf(ref);
  return std::max(
      std::fabs(got.mu - r.mu) / std::max(std::fabs(r.mu), env.sigma),
      std::fabs(got.sigma - r.sigma) / r.sigma);
}

// ---------------------------------------------------------------------------
// rate (local).
// ---------------------------------------------------------------------------

TEST(LeagueCtlRateTest, MatchesReferenceVectors) {
  LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS();
  // A handful of each: default-env wins, default-env draws, other envs.
  int wins = 0, draws = 0, custom = 0;
  for (const nlohmann::json* c : TrueSkillCasesOfKind("rate_1vs1")) {
    if (c->value("delicate", false)) continue;
    const bool drawn = c->at("drawn").get<bool>();
    const bool default_env =
        c->at("env").at("name").get<std::string>() == "default";
    int* tally = !default_env ? &custom : drawn ? &draws : &wins;
    if (*tally >= 6) continue;
    ++*tally;

    const std::vector<std::string> args = RateArgs(*c);
    SCOPED_TRACE(absl::StrCat("case ", c->at("id").dump(), ": ",
                              absl::StrJoin(args, " ")));
    const CtlResult r = RunCtl(SharedContext(), args);
    ASSERT_EQ(r.code, 0) << r;
    EXPECT_THAT(r.err, IsEmpty());
    const auto parsed = ParseRateOutput(r.out);
    ASSERT_TRUE(parsed.has_value()) << r;
    const TrueSkillEnv env = EnvOf(c->at("env"));
    EXPECT_LE(RatingError(parsed->first, c->at("out_winner"), env), kRtol) << r;
    EXPECT_LE(RatingError(parsed->second, c->at("out_loser"), env), kRtol) << r;
    // The printed digits are exactly the library function's doubles.
    ASSERT_OK_AND_ASSIGN(const auto direct,
                         Rate1vs1(env, RatingOf(c->at("winner")),
                                  RatingOf(c->at("loser")), drawn));
    EXPECT_EQ(r.out, absl::StrCat("winner ", Exact(direct.first.mu), " ",
                                  Exact(direct.first.sigma), "\nloser ",
                                  Exact(direct.second.mu), " ",
                                  Exact(direct.second.sigma), "\n"));
  }
  EXPECT_EQ(wins, 6);
  EXPECT_EQ(draws, 6);
  EXPECT_EQ(custom, 6);
}

TEST(LeagueCtlRateTest, RaisingVectorsExitOne) {
  LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS();
  const std::vector<const nlohmann::json*> cases =
      TrueSkillCasesOfKind("rate_1vs1_raises");
  ASSERT_FALSE(cases.empty());
  for (const nlohmann::json* c : cases) {
    const std::vector<std::string> args = RateArgs(*c);
    SCOPED_TRACE(absl::StrCat("case ", c->at("id").dump(), ": ",
                              absl::StrJoin(args, " ")));
    const CtlResult r = RunCtl(SharedContext(), args);
    EXPECT_EQ(r.code, 1) << r;
    EXPECT_THAT(r.out, IsEmpty());
    EXPECT_THAT(r.err, AllOf(StartsWith("error: "),
                             HasSubstr(c->at("raises").get<std::string>())))
        << r;
  }
}

TEST(LeagueCtlRateTest, DefaultEnvAndDrawFormat) {
  const CtlResult r = RunCtl(SharedContext(), {"rate", "--winner", "25,8.5",
                                               "--loser", "27,3", "--draw"});
  ASSERT_EQ(r.code, 0) << r;
  ASSERT_OK_AND_ASSIGN(
      const auto direct,
      Rate1vs1(TrueSkillEnv(), Rating{25, 8.5}, Rating{27, 3}, /*drawn=*/true));
  EXPECT_EQ(r.out, absl::StrCat("winner ", Exact(direct.first.mu), " ",
                                Exact(direct.first.sigma), "\nloser ",
                                Exact(direct.second.mu), " ",
                                Exact(direct.second.sigma), "\n"));
  // '=' form and an explicit default env give the same answer.
  const CtlResult same = RunCtl(
      SharedContext(), {"rate", "--draw", "--winner=25,8.5", "--loser=27,3",
                        "--env", EnvArg(TrueSkillEnv())});
  EXPECT_EQ(same.code, 0) << same;
  EXPECT_EQ(same.out, r.out);
}

TEST(LeagueCtlRateTest, RateErrorsExitOne) {
  // Extreme gap: the library raises.
  CtlResult r = RunCtl(SharedContext(),
                       {"rate", "--winner", "25,1", "--loser", "1000,1"});
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_THAT(r.err, StartsWith("error: "));
  EXPECT_THAT(r.out, IsEmpty());
  // A bad env (sigma 0) and a bad rating (sigma <= 0) are Rate1vs1's errors.
  r = RunCtl(SharedContext(), {"rate", "--winner", "25,1", "--loser", "20,1",
                               "--env", "25,0,4,0.1,0.1"});
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_THAT(r.err, StartsWith("error: "));
  r = RunCtl(SharedContext(), {"rate", "--winner", "25,-1", "--loser", "20,1"});
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_THAT(r.err, StartsWith("error: "));
}

TEST(LeagueCtlRateTest, BadArgumentsExitTwo) {
  const std::vector<std::vector<std::string>> cases = {
      {"rate"},
      {"rate", "--winner", "25,8"},
      {"rate", "--loser", "25,8"},
      {"rate", "--winner", "25", "--loser", "25,8"},
      {"rate", "--winner", "25,8,1", "--loser", "25,8"},
      {"rate", "--winner", "25,8x", "--loser", "25,8"},
      {"rate", "--winner", "25,", "--loser", "25,8"},
      {"rate", "--winner", "25, 8", "--loser", "25,8"},
      {"rate", "--winner", "nan,8", "--loser", "25,8"},
      {"rate", "--winner", "inf,8", "--loser", "25,8"},
      {"rate", "--winner", "1e999,8", "--loser", "25,8"},
      {"rate", "--winner", "25,8", "--loser", "25,8", "--env", "1,2,3"},
      {"rate", "--winner", "25,8", "--loser", "25,8", "--env", "1,2,3,4,5,6"},
      {"rate", "--winner", "25,8", "--loser", "25,8", "--env", "25,8,4,0.1,p"},
      {"rate", "--winner", "25,8", "--loser", "25,8", "--bogus"},
      {"rate", "--winner", "25,8", "--loser", "25,8", "extra"},
      {"rate", "--winner", "25,8", "--loser", "25,8", "--draw=yes"},
      {"rate", "--winner", "25,8", "--winner", "25,8", "--loser", "25,8"},
      {"rate", "--winner"},
  };
  for (const auto& args : cases) {
    const CtlResult r = RunCtl(SharedContext(), args);
    EXPECT_EQ(r.code, 2) << absl::StrJoin(args, " ") << "\n" << r;
    EXPECT_THAT(r.err, HasSubstr("usage: league_ctl"));
    EXPECT_THAT(r.out, IsEmpty());
  }
}

// ---------------------------------------------------------------------------
// Usage.
// ---------------------------------------------------------------------------

TEST(LeagueCtlUsageTest, HelpListsCommands) {
  for (const std::vector<std::string>& args :
       std::vector<std::vector<std::string>>{
           {"help"}, {"--help"}, {"-h"}, {"rate", "--help"}, {"get", "-h"}}) {
    const CtlResult r = RunCtl(SharedContext(), args);
    EXPECT_EQ(r.code, 0) << r;
    EXPECT_THAT(r.err, IsEmpty());
    for (const char* word : {"usage: league_ctl", "--endpoint", "--timeout_ms",
                             "pool", "leaderboard", "sample", "report", "get",
                             "stats", "register", "rate", "help"}) {
      EXPECT_THAT(r.out, HasSubstr(word));
    }
  }
  EXPECT_EQ(RunCtl(SharedContext(), {"help"}).out, LeagueCtlUsage());
}

TEST(LeagueCtlUsageTest, UsageErrorsExitTwo) {
  const std::vector<std::vector<std::string>> cases = {
      {},
      {"bogus"},
      {"--bogus", "pool"},
      {"--endpoint"},
      {"--endpoint", "tcp://127.0.0.1:1"},
      {"--endpoint", "not-an-endpoint", "pool"},
      {"--timeout_ms", "0", "pool"},
      {"--timeout_ms", "10x", "pool"},
      {"--timeout_ms", "-5", "pool"},
      {"pool", "extra"},
      {"stats", "--limit", "3"},
      {"leaderboard", "--limit", "0"},
      {"leaderboard", "--limit", "x"},
      {"sample", "--n", "0"},
      {"sample", "--n", "1.5"},
      {"sample", "--requester", "-1"},
      {"sample", "--requester", "1", "--rating", "25,8"},
      {"sample", "--rating", "25"},
      {"sample", "--mixture", "1:nonsense"},
      {"sample", "--mixture", "0:uniform"},
      {"report", "0", "1"},
      {"report", "0", "1", "tie"},
      {"report", "0", "x", "win"},
      {"report", "0", "1", "win", "2"},
      {"get", "0"},
      {"get", "-o", "file"},
      {"get", "x", "-o", "file"},
      {"get", "0", "-o"},
      {"register", "--version", "1", "--blob", "f"},
      {"register", "--player", "p", "--blob", "f"},
      {"register", "--player", "p", "--version", "1"},
      {"register", "--player", "p", "--version", "v1", "--blob", "f"},
      {"register", "--player", "p", "--version", "1", "--blob", "f", "--mu",
       "25"},
      {"register", "--player", "p", "--version", "1", "--anchor"},
  };
  for (const auto& args : cases) {
    const CtlResult r = RunCtl(SharedContext(), args);
    EXPECT_EQ(r.code, 2) << absl::StrJoin(args, " ") << "\n" << r;
    EXPECT_THAT(r.err, AllOf(StartsWith("league_ctl: "),
                             HasSubstr("usage: league_ctl")))
        << absl::StrJoin(args, " ");
    EXPECT_THAT(r.out, IsEmpty());
  }
  // The message names the problem.
  EXPECT_THAT(RunCtl(SharedContext(), {"frobnicate"}).err,
              HasSubstr("unknown command 'frobnicate'"));
  EXPECT_THAT(RunCtl(SharedContext(), {"pool", "--frob"}).err,
              HasSubstr("unknown option '--frob'"));
  EXPECT_THAT(RunCtl(SharedContext(), {"get", "3"}).err,
              HasSubstr("missing -o FILE"));
}

// ---------------------------------------------------------------------------
// No server.
// ---------------------------------------------------------------------------

TEST(LeagueCtlNoServerTest, FailsFastNamingTheEndpoint) {
  const std::string endpoint = absl::StrCat("tcp://127.0.0.1:", ClosedPort());
  for (const char* command : {"pool", "stats", "leaderboard"}) {
    const auto start = std::chrono::steady_clock::now();
    const CtlResult r =
        RunCtl(SharedContext(),
               {"--endpoint", endpoint, "--timeout_ms", "100", command});
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
            .count();
    EXPECT_EQ(r.code, 1) << r;
    EXPECT_THAT(r.err, AllOf(StartsWith("error: "), HasSubstr(endpoint))) << r;
    EXPECT_THAT(r.out, IsEmpty());
    // The contract is "never hangs", not a tight figure: a loaded machine
    // may take far longer than the 100 ms timeout.
    EXPECT_LT(seconds, 10.0) << command;
  }
}

TEST(LeagueCtlNoServerTest, EndpointFromEnvironment) {
  const std::string endpoint = absl::StrCat("tcp://127.0.0.1:", ClosedPort());
  const char* old = std::getenv("LUXRL_LEAGUE_ENDPOINT");
  const std::optional<std::string> saved =
      old == nullptr ? std::nullopt : std::optional<std::string>(old);
  setenv("LUXRL_LEAGUE_ENDPOINT", endpoint.c_str(), 1);
  const CtlResult r = RunCtl(SharedContext(), {"--timeout_ms", "50", "pool"});
  // --endpoint wins over the environment.
  setenv("LUXRL_LEAGUE_ENDPOINT", "bogus", 1);
  const CtlResult flag = RunCtl(
      SharedContext(), {"--timeout_ms", "50", "--endpoint", endpoint, "stats"});
  const CtlResult bad_env = RunCtl(SharedContext(), {"pool"});
  if (saved.has_value()) {
    setenv("LUXRL_LEAGUE_ENDPOINT", saved->c_str(), 1);
  } else {
    unsetenv("LUXRL_LEAGUE_ENDPOINT");
  }
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_THAT(r.err, HasSubstr(endpoint));
  EXPECT_EQ(flag.code, 1) << flag;
  EXPECT_THAT(flag.err, HasSubstr(endpoint));
  EXPECT_EQ(bad_env.code, 2) << bad_env;
  EXPECT_THAT(bad_env.err, HasSubstr("bogus"));
}

// ---------------------------------------------------------------------------
// register --blob: what is read, and how much.
// ---------------------------------------------------------------------------

// `register` with `blob` and these options against an endpoint where nothing
// listens: any error comes from reading the blob, before connecting.
CtlResult RegisterWithoutServer(const std::string& blob,
                                std::vector<std::string> options = {}) {
  std::vector<std::string> args = {
      "--endpoint",
      absl::StrCat("tcp://127.0.0.1:", ClosedPort()),
      "--timeout_ms",
      "100",
      "register",
      "--player",
      "p",
      "--version",
      "1",
      "--blob",
      blob};
  args.insert(args.end(), options.begin(), options.end());
  return RunCtl(SharedContext(), args);
}

// A pipe holding `bytes` (the write end closed); the read end, to be read
// as /dev/fd/N, is returned and must be closed by the caller.
int PipeHolding(const std::string& bytes) {
  int fds[2];
  EXPECT_EQ(pipe(fds), 0);
  EXPECT_EQ(write(fds[1], bytes.data(), bytes.size()),
            static_cast<ssize_t>(bytes.size()));
  close(fds[1]);
  return fds[0];
}

TEST(LeagueCtlRegisterBlobTest, DefaultLimitIsTheLeagues) {
  EXPECT_EQ(kLeagueCtlDefaultMaxBlobBytes, OpenOptions{}.max_blob_bytes);
  EXPECT_THAT(LeagueCtlUsage(), HasSubstr("--max_blob_bytes"));
}

// /dev/zero never ends: league_ctl read it until memory ran out. Devices
// and folders are refused before a byte is read.
TEST(LeagueCtlRegisterBlobTest, RefusesDevicesAndFolders) {
  const std::string folder = NewFolder();
  fs::create_directories(folder);
  for (const std::string& path : {std::string("/dev/zero"), folder}) {
    const CtlResult r = RegisterWithoutServer(path);
    EXPECT_EQ(r.code, 1) << r;
    EXPECT_THAT(r.err, AllOf(StartsWith("error: "), HasSubstr(path),
                             HasSubstr("not a regular file or a pipe")))
        << r;
  }
  fs::remove_all(folder);
}

// A pipe is read up to one byte past the limit, then refused: the rest
// stays unread in the pipe.
TEST(LeagueCtlRegisterBlobTest, StopsReadingAPipeOneBytePastTheLimit) {
  const int fd = PipeHolding(std::string(1000, 'x'));
  const std::string path = absl::StrCat("/dev/fd/", fd);
  const CtlResult r = RegisterWithoutServer(path, {"--max_blob_bytes", "100"});
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_THAT(r.err, AllOf(StartsWith("error: "), HasSubstr(path),
                           HasSubstr("more than 100 bytes"),
                           HasSubstr("--max_blob_bytes")))
      << r;
  char rest[2000];
  EXPECT_EQ(read(fd, rest, sizeof(rest)), 1000 - 101);
  close(fd);
}

TEST(LeagueCtlRegisterBlobTest, RefusesARegularFileOverTheLimitUnread) {
  const std::string folder = NewFolder();
  fs::create_directories(folder);
  const std::string path = folder + "/blob";
  WriteFileBytes(path, std::string(11, 'x'));
  const CtlResult r = RegisterWithoutServer(path, {"--max_blob_bytes=10"});
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_THAT(r.err, AllOf(StartsWith("error: "), HasSubstr(path),
                           HasSubstr("11 bytes"), HasSubstr("limit is 10")))
      << r;
  fs::remove_all(folder);
}

TEST(LeagueCtlRegisterBlobTest, BadLimitIsAUsageError) {
  for (const char* limit : {"-1", "x", ""}) {
    const CtlResult r =
        RegisterWithoutServer("/dev/null", {"--max_blob_bytes", limit});
    EXPECT_EQ(r.code, 2) << r;
    EXPECT_THAT(r.err, HasSubstr("--max_blob_bytes")) << r;
  }
}

// ---------------------------------------------------------------------------
// Against an in-process league_server.
// ---------------------------------------------------------------------------

class LeagueCtlServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    folder_ = NewFolder();
    files_ = NewFolder("_files");
    fs::create_directories(files_);
    OpenOptions options;
    ASSERT_OK_AND_ASSIGN(league_, League::Open(folder_, options));
    ServerOptions server_options;
    server_options.endpoint = "tcp://127.0.0.1:0";
    server_options.service.max_chunk_bytes = 1000;  // multi-chunk downloads
    server_ = std::make_unique<ServerThread>();
    ASSERT_OK(server_->Start(league_.get(), server_options, context_));
  }

  void TearDown() override {
    server_.reset();  // stops it, expecting Serve() to have returned OK
    league_.reset();
    fs::remove_all(folder_);
    fs::remove_all(files_);
  }

  CtlResult Ctl(const std::vector<std::string>& args) {
    std::vector<std::string> full = {"--endpoint", server_->endpoint(),
                                     "--timeout_ms", "10000"};
    full.insert(full.end(), args.begin(), args.end());
    return RunCtl(context_, full);
  }

  // A direct client, to compare league_ctl's output with.
  std::unique_ptr<LeagueClient> Client() {
    ClientOptions options;
    options.endpoint = server_->endpoint();
    auto client = LeagueClient::Connect(context_, options);
    EXPECT_OK(client);
    return client.ok() ? *std::move(client) : nullptr;
  }

  std::string BlobFile(const std::string& name, const std::string& bytes) {
    const std::string path = files_ + "/" + name;
    WriteFileBytes(path, bytes);
    return path;
  }

  // Registers version `version` of player "main" with `blob`; returns the
  // printed id.
  int64_t Register(int64_t version, const std::string& blob) {
    const std::string path = BlobFile(absl::StrCat("blob", version), blob);
    const CtlResult r =
        Ctl({"register", "--player", "main", "--version", absl::StrCat(version),
             "--env_steps", absl::StrCat(version * 100), "--config_hash", "cfg",
             "--blob", path});
    EXPECT_EQ(r.code, 0) << r;
    int64_t id = -1;
    EXPECT_TRUE(
        absl::SimpleAtoi(absl::StripTrailingAsciiWhitespace(r.out), &id))
        << r;
    return id;
  }

  zmq::context_t context_;  // first: outlives every socket
  std::string folder_;
  std::string files_;
  std::unique_ptr<League> league_;
  std::unique_ptr<ServerThread> server_;
};

std::string SomeBlob(size_t size, int seed) {
  std::string blob(size, '\0');
  uint32_t x = 2463534242u + static_cast<uint32_t>(seed);
  for (char& c : blob) {
    x ^= x << 13;
    x ^= x >> 17;
    x ^= x << 5;
    c = static_cast<char>(x & 0xff);
  }
  return blob;
}

TEST_F(LeagueCtlServerTest, RegisterPoolAndGet) {
  const std::string blob0 = SomeBlob(2500, 0);
  const std::string blob1 = SomeBlob(3001, 1);
  EXPECT_EQ(Register(0, blob0), 0);
  EXPECT_EQ(Register(1, blob1), 1);
  // An exact retry is idempotent; a conflicting one is the server's error.
  EXPECT_EQ(Register(1, blob1), 1);
  CtlResult r = Ctl({"register", "--player", "main", "--version", "1", "--blob",
                     BlobFile("other", "different")});
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_THAT(r.err, StartsWith("error: "));
  // An anchor without a blob.
  r = Ctl({"register", "--player", "bot", "--version", "0", "--anchor", "--mu",
           "30", "--sigma", "1.5"});
  EXPECT_EQ(r.code, 0) << r;
  EXPECT_EQ(r.out, "2\n");
  // A missing blob file.
  r = Ctl({"register", "--player", "main", "--version", "7", "--blob",
           files_ + "/nonexistent"});
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_THAT(r.err, AllOf(StartsWith("error: "), HasSubstr("nonexistent")));

  r = Ctl({"pool"});
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_THAT(r.err, IsEmpty());
  const std::vector<std::string> lines = Lines(r.out);
  ASSERT_EQ(lines.size(), 5u) << r.out;
  EXPECT_THAT(Tokens(lines[0]),
              ElementsAre("id", "player", "version", "env_steps", "mu", "sigma",
                          "expose", "games", "anchor", "blob_bytes"));
  EXPECT_THAT(Tokens(lines[1]),
              ElementsAre("0", "main", "0", "0", "25.000", "8.333", "0.000",
                          "0", "no", "2500"));
  EXPECT_THAT(Tokens(lines[2]),
              ElementsAre("1", "main", "1", "100", "25.000", "8.333", "0.000",
                          "0", "no", "3001"));
  EXPECT_THAT(Tokens(lines[3]),
              ElementsAre("2", "bot", "0", "0", "30.000", "1.500", "25.500",
                          "0", "yes", "0"));
  EXPECT_EQ(lines[4], "3 entries (1 anchor)");

  // Downloads, in several chunks (the server's chunk limit is 1000 bytes).
  const std::string out_path = files_ + "/downloaded";
  r = Ctl({"get", "1", "-o", out_path});
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_EQ(ReadFileBytes(out_path), blob1);
  EXPECT_FALSE(fs::exists(out_path + ".tmp"));
  EXPECT_EQ(r.out, absl::StrCat("wrote 3001 bytes to ", out_path,
                                " (id 1, sha256 ", Sha256Hex(blob1), ")\n"));
  // Overwrites an existing file; --output= and --chunk_bytes work too.
  r = Ctl({"get", "0", "--output=" + out_path, "--chunk_bytes", "777"});
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_EQ(ReadFileBytes(out_path), blob0);
  EXPECT_THAT(r.out, HasSubstr(Sha256Hex(blob0)));
  // The empty anchor blob.
  r = Ctl({"get", "2", "-o", out_path});
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_EQ(ReadFileBytes(out_path), "");
  EXPECT_THAT(r.out, HasSubstr("wrote 0 bytes"));
  // An unknown id: the server's error, and the file is untouched.
  r = Ctl({"get", "99", "-o", files_ + "/never"});
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_THAT(r.err, AllOf(StartsWith("error: "), HasSubstr("99")));
  EXPECT_FALSE(fs::exists(files_ + "/never"));
}

// Blobs at the limit go through, from a file or a pipe.
TEST_F(LeagueCtlServerTest, RegistersBlobsAtTheLimitFromFilesAndPipes) {
  const std::string blob = SomeBlob(100, 7);
  CtlResult r = Ctl({"register", "--player", "file", "--version", "0", "--blob",
                     BlobFile("at_limit", blob), "--max_blob_bytes", "100"});
  EXPECT_EQ(r.code, 0) << r;
  EXPECT_EQ(r.out, "0\n");
  const int fd = PipeHolding(blob);
  r = Ctl({"register", "--player", "pipe", "--version", "0", "--blob",
           absl::StrCat("/dev/fd/", fd), "--max_blob_bytes", "100"});
  close(fd);
  EXPECT_EQ(r.code, 0) << r;
  EXPECT_EQ(r.out, "1\n");
  const std::string out_path = files_ + "/downloaded";
  r = Ctl({"get", "1", "-o", out_path});
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_EQ(ReadFileBytes(out_path), blob);
}

TEST_F(LeagueCtlServerTest, ReportAndLeaderboard) {
  for (int v = 0; v < 3; ++v) ASSERT_EQ(Register(v, SomeBlob(100, v)), v);

  CtlResult r = Ctl({"report", "2", "0", "win"});
  ASSERT_EQ(r.code, 0) << r;
  std::vector<std::string> lines = Lines(r.out);
  ASSERT_EQ(lines.size(), 4u) << r.out;
  EXPECT_EQ(lines[0], "accepted: 2 win vs 0");
  EXPECT_THAT(Tokens(lines[1]), ElementsAre("id", "player", "version", "anchor",
                                            "mu", "sigma", "expose", "games"));
  // The printed ratings are the pool's.
  std::unique_ptr<LeagueClient> client = Client();
  ASSERT_NE(client, nullptr);
  ASSERT_OK_AND_ASSIGN(std::vector<proto::EntryMsg> pool, client->ListPool());
  ASSERT_EQ(pool.size(), 3u);
  EXPECT_THAT(Tokens(lines[2]),
              ElementsAre("2", "main", "2", "no", Fixed3(pool[2].rating().mu()),
                          Fixed3(pool[2].rating().sigma()),
                          Fixed3(pool[2].expose()), "1"));
  EXPECT_THAT(Tokens(lines[3]),
              ElementsAre("0", "main", "0", "no", Fixed3(pool[0].rating().mu()),
                          Fixed3(pool[0].rating().sigma()),
                          Fixed3(pool[0].expose()), "1"));
  ASSERT_OK_AND_ASSIGN(const auto expected,
                       Rate1vs1(TrueSkillEnv(), Rating(), Rating(), false));
  EXPECT_EQ(pool[2].rating().mu(), expected.first.mu);
  EXPECT_EQ(pool[0].rating().mu(), expected.second.mu);

  EXPECT_EQ(Ctl({"report", "2", "1", "win"}).code, 0);
  EXPECT_EQ(Ctl({"report", "1", "0", "draw"}).code, 0);
  EXPECT_EQ(Ctl({"report", "0", "2", "loss"}).code, 0);

  // Rejected reports: the server's message, exit 1.
  r = Ctl({"report", "0", "99", "win"});
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_THAT(r.err, AllOf(StartsWith("error: "), HasSubstr("99")));
  EXPECT_THAT(r.out, IsEmpty());
  r = Ctl({"report", "1", "1", "draw"});
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_THAT(r.err, StartsWith("error: "));

  r = Ctl({"leaderboard"});
  ASSERT_EQ(r.code, 0) << r;
  lines = Lines(r.out);
  ASSERT_EQ(lines.size(), 5u) << r.out;
  EXPECT_EQ(lines[0],
            "leaderboard: 3 entries by expose; win rate vs the newest entry "
            "(id 2)");
  EXPECT_THAT(Tokens(lines[1]),
              ElementsAre("rank", "id", "player", "version", "anchor", "mu",
                          "sigma", "expose", "games", "win_vs_newest"));
  ASSERT_OK_AND_ASSIGN(const std::vector<proto::LeaderboardRow> rows,
                       client->Leaderboard());
  ASSERT_EQ(rows.size(), 3u);
  EXPECT_EQ(rows[0].entry().id(), 2);  // won both its games
  for (size_t i = 0; i < rows.size(); ++i) {
    const proto::EntryMsg& e = rows[i].entry();
    EXPECT_THAT(
        Tokens(lines[2 + i]),
        ElementsAre(absl::StrCat(i + 1), absl::StrCat(e.id()), "main",
                    absl::StrCat(e.policy_version()), "no",
                    Fixed3(e.rating().mu()), Fixed3(e.rating().sigma()),
                    Fixed3(e.expose()), absl::StrCat(e.games()),
                    e.id() == 2 ? "-" : Fixed3(rows[i].win_rate_vs_newest())));
  }
  // Entries 0 and 1 each lost to 2.
  EXPECT_THAT(lines[3], HasSubstr("0.000"));

  r = Ctl({"leaderboard", "--limit", "2"});
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_EQ(Lines(r.out).size(), 4u) << r.out;
}

TEST_F(LeagueCtlServerTest, EmptyLeaderboardAndPool) {
  CtlResult r = Ctl({"leaderboard"});
  EXPECT_EQ(r.code, 0) << r;
  EXPECT_EQ(r.out, "leaderboard: empty pool\n");
  r = Ctl({"pool"});
  EXPECT_EQ(r.code, 0) << r;
  EXPECT_THAT(r.out, HasSubstr("0 entries (0 anchors)"));
  // Sampling from an empty pool is the server's error.
  r = Ctl({"sample"});
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_THAT(r.err, StartsWith("error: "));
}

// Parses "count per id (N draws): 1=20 2=30" into {id: count}.
std::map<int64_t, int64_t> ParseCounts(const std::string& line, int* draws) {
  std::map<int64_t, int64_t> counts;
  const size_t colon = line.find("): ");
  EXPECT_NE(colon, std::string::npos) << line;
  if (colon == std::string::npos) return counts;
  EXPECT_EQ(std::sscanf(line.c_str(), "count per id (%d draws)", draws), 1)
      << line;
  for (const std::string& part : Tokens(line.substr(colon + 3))) {
    const std::vector<std::string> kv = absl::StrSplit(part, '=');
    int64_t id = 0, count = 0;
    EXPECT_EQ(kv.size(), 2u) << part;
    if (kv.size() != 2) continue;
    EXPECT_TRUE(absl::SimpleAtoi(kv[0], &id)) << part;
    EXPECT_TRUE(absl::SimpleAtoi(kv[1], &count)) << part;
    counts[id] = count;
  }
  return counts;
}

TEST_F(LeagueCtlServerTest, Sample) {
  for (int v = 0; v < 3; ++v) ASSERT_EQ(Register(v, SomeBlob(10, v)), v);
  ASSERT_EQ(Ctl({"register", "--player", "bot", "--version", "0", "--anchor",
                 "--mu", "20", "--sigma", "1"})
                .code,
            0);

  CtlResult r = Ctl({"sample", "--n", "50", "--requester", "0"});
  ASSERT_EQ(r.code, 0) << r;
  std::vector<std::string> lines = Lines(r.out);
  ASSERT_EQ(lines.size(), 52u) << r.out;
  EXPECT_THAT(Tokens(lines[0]),
              ElementsAre("draw", "id", "player", "version", "component"));
  std::map<int64_t, int64_t> seen;
  for (int i = 1; i <= 50; ++i) {
    const std::vector<std::string> t = Tokens(lines[i]);
    ASSERT_EQ(t.size(), 5u) << lines[i];
    EXPECT_EQ(t[0], absl::StrCat(i));
    int64_t id = -1;
    ASSERT_TRUE(absl::SimpleAtoi(t[1], &id));
    // Not the requester, not the anchor (no --include_anchors).
    EXPECT_TRUE(id == 1 || id == 2) << lines[i];
    EXPECT_EQ(t[2], "main");
    EXPECT_EQ(t[3], absl::StrCat(id));  // version == id here
    EXPECT_EQ(t[4], "0");
    ++seen[id];
  }
  int draws = 0;
  const std::map<int64_t, int64_t> counts = ParseCounts(lines[51], &draws);
  EXPECT_EQ(draws, 50);
  EXPECT_EQ(counts, seen);

  // A mixture that always picks the newest entry.
  r = Ctl({"sample", "--n", "20", "--mixture", "1:uniform:latest",
           "--requester", "0"});
  ASSERT_EQ(r.code, 0) << r;
  lines = Lines(r.out);
  ASSERT_EQ(lines.size(), 22u) << r.out;
  EXPECT_EQ(lines[21], "count per id (20 draws): 2=20");

  // With anchors, by rating: every id of the pool may come.
  r = Ctl({"sample", "--n", "40", "--include_anchors", "--rating", "20,1",
           "--mixture", "0.5:uniform,0.5:trueskill_quality"});
  ASSERT_EQ(r.code, 0) << r;
  lines = Lines(r.out);
  ASSERT_EQ(lines.size(), 42u) << r.out;
  for (const auto& [id, count] : ParseCounts(lines[41], &draws)) {
    EXPECT_TRUE(id >= 0 && id <= 3) << id;
    EXPECT_GT(count, 0);
  }
  EXPECT_EQ(draws, 40);

  // One draw: no summary line.
  r = Ctl({"sample"});
  ASSERT_EQ(r.code, 0) << r;
  EXPECT_EQ(Lines(r.out).size(), 2u) << r.out;

  // An unknown requester is the server's error.
  r = Ctl({"sample", "--requester", "42"});
  EXPECT_EQ(r.code, 1) << r;
  EXPECT_THAT(r.err, AllOf(StartsWith("error: "), HasSubstr("42")));
}

TEST_F(LeagueCtlServerTest, Stats) {
  ASSERT_EQ(Register(0, "a"), 0);
  ASSERT_EQ(Register(1, "b"), 1);
  ASSERT_EQ(Ctl({"report", "0", "1", "draw"}).code, 0);

  const CtlResult r = Ctl({"stats"});
  ASSERT_EQ(r.code, 0) << r;
  const std::vector<std::string> lines = Lines(r.out);
  ASSERT_GE(lines.size(), 7u) << r.out;
  EXPECT_EQ(lines[0], "pool_size 2");
  EXPECT_EQ(lines[1], "anchors 0");
  EXPECT_EQ(lines[2], "next_id 2");
  EXPECT_THAT(lines[3], StartsWith("uptime_seconds "));
  EXPECT_THAT(r.out,
              HasSubstr(absl::StrCat("\nleague_folder ", folder_, "\n")));
  EXPECT_THAT(r.out, HasSubstr("\nconfig "));
  EXPECT_THAT(r.out, HasSubstr("\nleague.registered 2\n"));
  EXPECT_THAT(r.out, HasSubstr("\nleague.games_reported 1\n"));

  // Every counter the server has is printed as "name value".
  std::unique_ptr<LeagueClient> client = Client();
  ASSERT_NE(client, nullptr);
  ASSERT_OK_AND_ASSIGN(const proto::StatsReply stats, client->Stats());
  std::set<std::string> printed;
  bool in_counters = false;
  int64_t listed = -1;
  for (const std::string& line : lines) {
    const std::vector<std::string> t = Tokens(line);
    if (!in_counters) {
      if (t.size() == 2 && t[0] == "counters") {
        in_counters = true;
        ASSERT_TRUE(absl::SimpleAtoi(t[1], &listed)) << line;
      }
      continue;
    }
    ASSERT_EQ(t.size(), 2u) << line;
    int64_t value = 0;
    EXPECT_TRUE(absl::SimpleAtoi(t[1], &value)) << line;
    printed.insert(t[0]);
  }
  EXPECT_EQ(listed, static_cast<int64_t>(printed.size()));
  for (const proto::CounterMsg& counter : stats.counters()) {
    // The direct Stats call may have added its own counters after.
    if (absl::StartsWith(counter.name(), "requests.stats")) continue;
    EXPECT_TRUE(printed.count(counter.name())) << counter.name();
  }
}

}  // namespace
}  // namespace luxrl::league
