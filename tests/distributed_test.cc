// A distributed training run as processes on loopback, as a user starts it:
// league_server, the learner and two actors with free ports read back from
// the files they write (league_server's --endpoint_file, the learner's
// learner.endpoints), then an actor killed with SIGKILL and restarted, then
// SIGTERM to every process; and the same run through deploy/launch.sh.
//
// Every wait has a deadline: each child's stdout is read by a thread of its
// own (Child), so the test waits on lines with a timeout instead of blocking
// on a pipe, and a child that hangs fails the test instead of holding it.
#include <signal.h>
#include <sys/types.h>
#include <sys/wait.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <iterator>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <utility>
#include <vector>
#include <zmq.hpp>

#include "absl/strings/match.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "absl/strings/strip.h"
#include "common/lux/testing/gzip_files.h"
#include "common/metrics/testing/event_file_reader.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "tests/testing/subprocess.h"

namespace luxrl {
namespace {

using ::luxrl::lux::testing::ScopedTestFolder;
using ::luxrl::testing::ProcessResult;
using ::luxrl::testing::Subprocess;
using ::testing::Contains;
using ::testing::Each;
using ::testing::HasSubstr;
using ::testing::Le;
using ::testing::MatchesRegex;
using ::testing::Not;
using ::testing::StartsWith;

using Clock = std::chrono::steady_clock;

// Generous bounds for a loaded 2-core machine; a healthy run takes a small
// part of each.
constexpr double kStartSeconds = 60;   // a process writes its endpoints
constexpr double kPhaseSeconds = 120;  // one step of the scenario
constexpr double kStopSeconds = 60;    // a process exits after SIGTERM
constexpr double kToolSeconds = 30;    // league_ctl, launch.sh status

// Updates before the actors are looked at, and after the kill.
constexpr int64_t kFirstUpdates = 10;
constexpr int64_t kUpdatesAfterKill = 5;
// learner.max_policy_lag's default: no update takes older segments.
constexpr double kMaxPolicyLag = 4;
// ppo.num_steps x env.num_envs of the config below.
constexpr int64_t kStepsPerUpdate = 8 * 2;

Clock::time_point In(double seconds) {
  return Clock::now() + std::chrono::duration_cast<Clock::duration>(
                            std::chrono::duration<double>(seconds));
}

// A small run for 2 cores: about 5 updates a second, games of ~150 turns
// (the factories run dry). The league keeps every snapshot (a pool of 5
// with a snapshot every 2 updates would evict both sides of a game before
// it ends, and the league rejects its result) and the actors report each
// second, so that results arrive within the test.
std::vector<std::string> TinyRun() {
  std::vector<std::string> args;
  for (const char* setting :
       {"env.num_envs=2", "env.num_threads=1", "ppo.num_steps=8",
        "ppo.minibatch_size=16", "ppo.update_epochs=1",
        "model.stage_channels=4", "model.blocks_per_stage=1",
        "model.head_hidden=8", "model.critic_hidden=8",
        "self_play.snapshot_every_updates=2",
        "logging.checkpoint_every_updates=2", "actor.segment_steps=8",
        "actor.status_every_seconds=0.5", "torch_threads=1",
        "self_play.pool_size=1000", "actor.report_every_seconds=1"}) {
    args.push_back("--set");
    args.push_back(setting);
  }
  return args;
}

std::vector<std::string> Concat(
    std::initializer_list<std::vector<std::string>> parts) {
  std::vector<std::string> all;
  for (const std::vector<std::string>& part : parts) {
    all.insert(all.end(), part.begin(), part.end());
  }
  return all;
}

// A child process whose stdout lines are collected by a thread of its own,
// so that the test can wait for them with a deadline. The child is reaped
// (and its exit known) only once both its pipes closed; it is never
// signalled after that, so a signal cannot reach a reused pid. Destruction
// kills its process group. On a failed test it prints the child's last
// output.
class Child {
 public:
  static std::unique_ptr<Child> Start(
      std::string name, const std::vector<std::string>& argv,
      const std::vector<std::string>& env = {}) {
    std::unique_ptr<Subprocess> process = Subprocess::Start(argv, env);
    if (process == nullptr) return nullptr;
    return std::unique_ptr<Child>(
        new Child(std::move(name), std::move(process)));
  }

  ~Child() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      if (!ended_) kill(-pid_, SIGKILL);
    }
    reader_.join();
    if (report_on_failure_ && ::testing::Test::HasFailure()) {
      std::lock_guard<std::mutex> lock(mu_);
      const size_t first = lines_.size() > 30 ? lines_.size() - 30 : 0;
      std::string text =
          absl::StrCat("--- ", name_, " (pid ", pid_, ", ", result_.exit_code,
                       " / signal ", result_.signal, "): last stdout lines:\n");
      for (size_t i = first; i < lines_.size(); ++i) {
        absl::StrAppend(&text, lines_[i], "\n");
      }
      const std::string& err = result_.err;
      absl::StrAppend(&text, "--- ", name_, " stderr (end):\n",
                      err.size() > 4000 ? err.substr(err.size() - 4000) : err);
      std::fprintf(stderr, "%s\n", text.c_str());
    }
  }

  Child(const Child&) = delete;
  Child& operator=(const Child&) = delete;

  const std::string& name() const { return name_; }

  // Whether the destructor prints the output in a failed test (default).
  void set_report_on_failure(bool report) { report_on_failure_ = report; }

  // The index of the first stdout line at or after `from` for which `match`
  // holds (called once per line, in order); nullopt at the deadline or when
  // the output ended without one.
  std::optional<size_t> WaitForLine(
      const std::function<bool(const std::string&)>& match, size_t from,
      Clock::time_point deadline) {
    std::unique_lock<std::mutex> lock(mu_);
    size_t next = from;
    while (true) {
      for (; next < lines_.size(); ++next) {
        if (match(lines_[next])) return next;
      }
      if (ended_) return std::nullopt;
      if (cv_.wait_until(lock, deadline) == std::cv_status::timeout &&
          next == lines_.size()) {
        return std::nullopt;
      }
    }
  }

  std::optional<size_t> WaitForLineWith(absl::string_view text, size_t from,
                                        Clock::time_point deadline) {
    return WaitForLine(
        [text](const std::string& line) {
          return absl::StrContains(line, text);
        },
        from, deadline);
  }

  std::vector<std::string> Lines() const {
    std::lock_guard<std::mutex> lock(mu_);
    return lines_;
  }

  size_t NumLines() const {
    std::lock_guard<std::mutex> lock(mu_);
    return lines_.size();
  }

  // Sends `signal` to the child (not its group) unless it was reaped.
  void Signal(int signal) {
    std::lock_guard<std::mutex> lock(mu_);
    if (!ended_) kill(pid_, signal);
  }

  // Waits until the child exited (whether or not its pipes closed: a
  // background process it started may hold them); then its exit code, -1
  // when a signal killed it. nullopt at the deadline.
  std::optional<int> WaitForExit(Clock::time_point deadline) {
    std::unique_lock<std::mutex> lock(mu_);
    while (true) {
      if (ended_) return result_.exit_code;
      siginfo_t info{};
      if (waitid(P_PID, static_cast<id_t>(pid_), &info,
                 WEXITED | WNOHANG | WNOWAIT) == 0 &&
          info.si_pid == pid_) {
        return info.si_code == CLD_EXITED ? info.si_status : -1;
      }
      if (Clock::now() >= deadline) return std::nullopt;
      cv_.wait_until(lock, std::min(deadline, In(0.02)));
    }
  }

  // Waits until the child exited and both its pipes closed; then its output
  // and how it ended. nullopt at the deadline.
  std::optional<ProcessResult> Finish(Clock::time_point deadline) {
    std::unique_lock<std::mutex> lock(mu_);
    if (!cv_.wait_until(lock, deadline, [this] { return ended_; })) {
      return std::nullopt;
    }
    return result_;
  }

 private:
  Child(std::string name, std::unique_ptr<Subprocess> process)
      : name_(std::move(name)),
        process_(std::move(process)),
        pid_(process_->pid()),
        reader_([this] { Read(); }) {}

  void Read() {
    while (std::optional<std::string> line = process_->ReadStdoutUntil("")) {
      std::lock_guard<std::mutex> lock(mu_);
      lines_.push_back(*std::move(line));
      cv_.notify_all();
    }
    // Both pipes closed. Wait for the exit without reaping, then reap under
    // the lock, so that Signal never targets a pid that may be reused.
    siginfo_t info{};
    while (waitid(P_PID, static_cast<id_t>(pid_), &info, WEXITED | WNOWAIT) <
               0 &&
           errno == EINTR) {
    }
    std::lock_guard<std::mutex> lock(mu_);
    result_ = process_->Wait();
    ended_ = true;
    cv_.notify_all();
  }

  const std::string name_;
  const std::unique_ptr<Subprocess> process_;  // used by reader_ only
  const pid_t pid_;
  mutable std::mutex mu_;
  std::condition_variable cv_;
  std::vector<std::string> lines_;  // stdout, without newlines
  bool ended_ = false;              // reaped; result_ is final
  ProcessResult result_;
  bool report_on_failure_ = true;
  std::thread reader_;  // last: starts once the rest is ready
};

// Runs argv to its end, at most `seconds`; nullopt (a failure) when it took
// longer (it is killed).
std::optional<ProcessResult> RunTool(const std::vector<std::string>& argv,
                                     double seconds,
                                     const std::vector<std::string>& env = {}) {
  std::unique_ptr<Child> child = Child::Start(argv[0], argv, env);
  if (child == nullptr) return std::nullopt;
  child->set_report_on_failure(false);  // the caller's checks show it
  std::optional<ProcessResult> result = child->Finish(In(seconds));
  EXPECT_TRUE(result.has_value())
      << absl::StrJoin(argv, " ") << " did not finish within " << seconds
      << " s";
  return result;
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

// The file's text once it exists and is not empty (both writers write it
// atomically); nullopt when `writer` exited first or at the deadline.
std::optional<std::string> WaitForFile(const std::string& path, Child& writer,
                                       Clock::time_point deadline) {
  while (true) {
    std::string text = ReadText(path);
    if (!text.empty()) return text;
    if (Clock::now() >= deadline) return std::nullopt;
    // Also the poll interval.
    if (writer.WaitForExit(std::min(deadline, In(0.02))).has_value()) {
      text = ReadText(path);
      if (!text.empty()) return text;
      return std::nullopt;
    }
  }
}

std::map<std::string, std::string> KeyValues(absl::string_view text) {
  std::map<std::string, std::string> values;
  for (absl::string_view line : absl::StrSplit(text, '\n', absl::SkipEmpty())) {
    const size_t eq = line.find('=');
    if (eq == absl::string_view::npos) continue;
    values[std::string(line.substr(0, eq))] = std::string(line.substr(eq + 1));
  }
  return values;
}

// The learner's progress line "update   12 | ... | from actors 0,1".
struct UpdateLine {
  int64_t update = -1;
  std::set<int64_t> actors;
};

std::optional<UpdateLine> ParseUpdate(absl::string_view line) {
  line = absl::StripLeadingAsciiWhitespace(line);
  if (!absl::ConsumePrefix(&line, "update ")) return std::nullopt;
  const size_t bar = line.find(" |");
  UpdateLine u;
  if (bar == absl::string_view::npos ||
      !absl::SimpleAtoi(absl::StripAsciiWhitespace(line.substr(0, bar)),
                        &u.update)) {
    return std::nullopt;
  }
  constexpr absl::string_view kFrom = "| from actors ";
  const size_t from = line.rfind(kFrom);
  if (from == absl::string_view::npos) return std::nullopt;
  absl::string_view ids = line.substr(from + kFrom.size());
  ids = ids.substr(0, ids.find(" |"));  // an evaluation part may follow
  for (absl::string_view id : absl::StrSplit(ids, ',', absl::SkipEmpty())) {
    int64_t actor;
    if (!absl::SimpleAtoi(id, &actor)) return std::nullopt;
    u.actors.insert(actor);
  }
  return u;
}

// The newest update the learner printed (0 before the first).
int64_t LastUpdate(const Child& learner) {
  const std::vector<std::string> lines = learner.Lines();
  for (auto it = lines.rbegin(); it != lines.rend(); ++it) {
    if (std::optional<UpdateLine> u = ParseUpdate(*it)) return u->update;
  }
  return 0;
}

// The version in an actor's status line "actor N: games G | ... | version V
// | ...".
std::optional<int64_t> StatusVersion(absl::string_view line) {
  if (!absl::StrContains(line, ": games ")) return std::nullopt;
  constexpr absl::string_view kVersion = "| version ";
  const size_t at = line.find(kVersion);
  if (at == absl::string_view::npos) return std::nullopt;
  absl::string_view rest = line.substr(at + kVersion.size());
  int64_t version;
  if (!absl::SimpleAtoi(rest.substr(0, rest.find(' ')), &version)) {
    return std::nullopt;
  }
  return version;
}

std::vector<int64_t> StatusVersions(const Child& actor) {
  std::vector<int64_t> versions;
  for (const std::string& line : actor.Lines()) {
    if (std::optional<int64_t> v = StatusVersion(line)) versions.push_back(*v);
  }
  return versions;
}

// "actor N: playing with version V of run R".
struct Playing {
  int64_t version = -1;
  std::string run;
};

std::optional<Playing> ParsePlaying(absl::string_view line) {
  constexpr absl::string_view kPlaying = ": playing with version ";
  const size_t at = line.find(kPlaying);
  if (at == absl::string_view::npos) return std::nullopt;
  const std::vector<absl::string_view> words =
      absl::StrSplit(line.substr(at + kPlaying.size()), ' ');
  Playing p;
  if (words.size() != 4 || words[1] != "of" || words[2] != "run" ||
      !absl::SimpleAtoi(words[0], &p.version)) {
    return std::nullopt;
  }
  p.run = std::string(words[3]);
  return p;
}

// league_ctl stats: "name value" lines.
std::map<std::string, int64_t> Counters(const std::string& stats) {
  std::map<std::string, int64_t> counters;
  for (absl::string_view line :
       absl::StrSplit(stats, '\n', absl::SkipEmpty())) {
    const std::vector<absl::string_view> words = absl::StrSplit(line, ' ');
    int64_t value;
    if (words.size() == 2 && absl::SimpleAtoi(words[1], &value)) {
      counters[std::string(words[0])] = value;
    }
  }
  return counters;
}

std::optional<ProcessResult> LeagueCtl(const std::string& endpoint,
                                       const std::string& command) {
  return RunTool({LEAGUE_CTL_BIN, "--endpoint", endpoint, command},
                 kToolSeconds);
}

// metrics.csv as columns of numbers ("nan" is NaN).
std::map<std::string, std::vector<double>> ReadCsv(const std::string& path) {
  std::map<std::string, std::vector<double>> columns;
  const std::vector<std::string> lines =
      absl::StrSplit(ReadText(path), '\n', absl::SkipEmpty());
  if (lines.empty()) return columns;
  const std::vector<std::string> names = absl::StrSplit(lines[0], ',');
  for (size_t i = 1; i < lines.size(); ++i) {
    const std::vector<std::string> cells = absl::StrSplit(lines[i], ',');
    EXPECT_EQ(cells.size(), names.size()) << path << " row " << i;
    for (size_t c = 0; c < names.size() && c < cells.size(); ++c) {
      double value;
      if (!absl::SimpleAtod(cells[c], &value)) value = std::nan("");
      columns[names[c]].push_back(value);
    }
  }
  return columns;
}

// Sends SIGTERM and expects exit code 0 within `seconds`.
void ExpectStopsOnSigterm(Child& child, double seconds = kStopSeconds) {
  child.Signal(SIGTERM);
  const std::optional<ProcessResult> r = child.Finish(In(seconds));
  ASSERT_TRUE(r.has_value())
      << child.name() << " did not stop within " << seconds << " s of SIGTERM";
  EXPECT_EQ(r->exit_code, 0) << child.name() << ": " << *r;
  EXPECT_EQ(r->signal, 0) << child.name() << ": " << *r;
}

// league_server in dir/league on a free port; its endpoint in *endpoint.
// nullptr (a failure) when it does not start.
std::unique_ptr<Child> StartLeague(const std::string& dir,
                                   std::string* endpoint) {
  std::unique_ptr<Child> league =
      Child::Start("league_server",
                   Concat({{LEAGUE_SERVER_BIN, "--league_dir", dir + "/league",
                            "--endpoint", "tcp://127.0.0.1:0",
                            "--endpoint_file", dir + "/league.endpoint"},
                           TinyRun()}));
  if (league == nullptr) return nullptr;
  const std::optional<std::string> file =
      WaitForFile(dir + "/league.endpoint", *league, In(kStartSeconds));
  if (!file.has_value()) {
    ADD_FAILURE() << "league_server wrote no endpoint file";
    return nullptr;
  }
  *endpoint = std::string(absl::StripAsciiWhitespace(*file));
  EXPECT_THAT(*endpoint, MatchesRegex("tcp://127\\.0\\.0\\.1:[1-9][0-9]*"));
  return league;
}

// The learner with run folder run_dir and the league at `league`, on free
// ports; its learner.endpoints in *endpoints. nullptr (a failure) when it
// does not write them.
std::unique_ptr<Child> StartLearner(
    const std::string& run_dir, const std::string& league,
    std::string* endpoints, const std::vector<std::string>& extra = {}) {
  std::unique_ptr<Child> learner = Child::Start(
      "learner",
      Concat({{LEARNER_BIN},
              TinyRun(),
              extra,
              {"--set", "logging.run_dir=" + run_dir, "--set",
               "league.endpoint=" + league, "--set",
               "cluster.segment_endpoint=tcp://127.0.0.1:0", "--set",
               "cluster.parameter_endpoint=tcp://127.0.0.1:0", "--set",
               "cluster.parameter_request_endpoint=tcp://127.0.0.1:0"}}));
  if (learner == nullptr) return nullptr;
  const std::optional<std::string> file =
      WaitForFile(run_dir + "/learner.endpoints", *learner, In(kStartSeconds));
  if (!file.has_value()) {
    ADD_FAILURE() << "the learner wrote no endpoints";
    return nullptr;
  }
  *endpoints = *file;
  return learner;
}

// Actor `id` of the run whose league is at `league` and whose learner wrote
// `endpoints` (learner.endpoints as key/values), with `extra` arguments.
std::unique_ptr<Child> StartActor(
    int id, const std::string& league,
    const std::map<std::string, std::string>& endpoints,
    const std::vector<std::string>& extra = {}) {
  const auto at = [&](const char* key) {
    auto it = endpoints.find(key);
    return it == endpoints.end() ? std::string() : it->second;
  };
  return Child::Start(
      absl::StrCat("actor ", id),
      Concat({{ACTOR_BIN},
              TinyRun(),
              extra,
              {"--actor_id", absl::StrCat(id), "--set",
               "league.endpoint=" + league, "--set",
               "cluster.segment_endpoint=" + at("segments"), "--set",
               "cluster.parameter_endpoint=" + at("parameters"), "--set",
               "cluster.parameter_request_endpoint=" +
                   at("parameter_requests")}}));
}

// The whole run: league, learner, two actors; versions advance and reach
// both actors, both actors' segments are learned from, the league gets
// snapshots and game results, a killed actor does not stop the learner and
// a restarted one rejoins at the current version, and SIGTERM stops every
// process with exit code 0.
TEST(DistributedTest, TwoActorsTrainSurviveAKillAndStopCleanly) {
  ScopedTestFolder scoped;
  const std::string dir = scoped.path();

  // The league and the learner, on free ports.
  std::string league_endpoint, endpoints_file;
  std::unique_ptr<Child> league = StartLeague(dir, &league_endpoint);
  ASSERT_NE(league, nullptr);
  const std::string run_dir = dir + "/learner";
  std::unique_ptr<Child> learner =
      StartLearner(run_dir, league_endpoint, &endpoints_file);
  ASSERT_NE(learner, nullptr);
  std::map<std::string, std::string> endpoints = KeyValues(endpoints_file);
  for (const char* key : {"segments", "parameters", "parameter_requests"}) {
    ASSERT_THAT(endpoints[key],
                MatchesRegex("tcp://127\\.0\\.0\\.1:[1-9][0-9]*"))
        << key << " in\n"
        << endpoints_file;
  }
  const std::string run_id = endpoints["run_id"];
  ASSERT_THAT(run_id, MatchesRegex("[0-9a-f]{16}")) << endpoints_file;

  const auto start_actor = [&](int id) {
    return StartActor(id, league_endpoint, endpoints);
  };
  std::unique_ptr<Child> actors[2] = {start_actor(0), start_actor(1)};
  ASSERT_NE(actors[0], nullptr);
  ASSERT_NE(actors[1], nullptr);

  // kFirstUpdates updates, with segments of both actors among them.
  {
    SCOPED_TRACE("the first updates");
    std::set<int64_t> from;
    const std::optional<size_t> line = learner->WaitForLine(
        [&](const std::string& text) {
          const std::optional<UpdateLine> u = ParseUpdate(text);
          if (!u.has_value()) return false;
          from.insert(u->actors.begin(), u->actors.end());
          return u->update >= kFirstUpdates && from.count(0) == 1 &&
                 from.count(1) == 1;
        },
        0, In(kPhaseSeconds));
    ASSERT_TRUE(line.has_value())
        << "no " << kFirstUpdates << " updates with segments of both actors "
        << "within " << kPhaseSeconds
        << " s (or the learner ended); actors seen: "
        << absl::StrJoin(from, ",") << "; last update " << LastUpdate(*learner);
  }

  // Both actors play with the learner's weights of this run, and their
  // versions advance.
  for (int id = 0; id < 2; ++id) {
    SCOPED_TRACE(absl::StrCat("actor ", id));
    Child& actor = *actors[id];
    const std::optional<size_t> playing =
        actor.WaitForLineWith(": playing with version ", 0, In(kPhaseSeconds));
    ASSERT_TRUE(playing.has_value());
    const std::optional<Playing> p = ParsePlaying(actor.Lines()[*playing]);
    ASSERT_TRUE(p.has_value()) << actor.Lines()[*playing];
    EXPECT_EQ(p->run, run_id);
    EXPECT_GE(p->version, 0);
    // A status line with a version past the first one played.
    const std::optional<size_t> later = actor.WaitForLine(
        [&](const std::string& text) {
          const std::optional<int64_t> v = StatusVersion(text);
          return v.has_value() && *v > std::max<int64_t>(p->version, 1);
        },
        *playing, In(kPhaseSeconds));
    ASSERT_TRUE(later.has_value()) << "no status line with a newer version";
    const std::vector<int64_t> versions = StatusVersions(actor);
    EXPECT_TRUE(std::is_sorted(versions.begin(), versions.end()))
        << absl::StrJoin(versions, " ");
  }

  // SIGKILL to actor 1: the learner goes on with actor 0's segments.
  {
    SCOPED_TRACE("actor 1 killed");
    const size_t kill_line = learner->NumLines();
    const int64_t update_at_kill = LastUpdate(*learner);
    actors[1]->Signal(SIGKILL);
    const std::optional<ProcessResult> killed =
        actors[1]->Finish(In(kStopSeconds));
    ASSERT_TRUE(killed.has_value()) << "actor 1 did not die of SIGKILL";
    EXPECT_EQ(killed->signal, SIGKILL) << *killed;
    // Segments of actor 1 still queued at the learner may go into the next
    // updates (or be dropped as too old); later ones are actor 0's alone.
    const std::optional<size_t> line = learner->WaitForLine(
        [&](const std::string& text) {
          const std::optional<UpdateLine> u = ParseUpdate(text);
          return u.has_value() &&
                 u->update >= update_at_kill + kUpdatesAfterKill &&
                 u->actors == std::set<int64_t>{0};
        },
        kill_line, In(kPhaseSeconds));
    ASSERT_TRUE(line.has_value())
        << "the learner made no update " << update_at_kill + kUpdatesAfterKill
        << "+ of actor 0's segments alone after actor 1 was killed at update "
        << update_at_kill << "; last update " << LastUpdate(*learner);
    EXPECT_FALSE(actors[0]->WaitForExit(In(0)).has_value()) << "actor 0 exited";
  }

  // Actor 1 restarted with the same id: it plays with the current version
  // and its segments are learned from again.
  {
    SCOPED_TRACE("actor 1 restarted");
    const size_t restart_line = learner->NumLines();
    const int64_t update_at_restart = LastUpdate(*learner);
    actors[1] = start_actor(1);
    ASSERT_NE(actors[1], nullptr);
    const std::optional<size_t> playing = actors[1]->WaitForLineWith(
        ": playing with version ", 0, In(kPhaseSeconds));
    ASSERT_TRUE(playing.has_value()) << "the restarted actor 1 did not play";
    const std::optional<Playing> p = ParsePlaying(actors[1]->Lines()[*playing]);
    ASSERT_TRUE(p.has_value()) << actors[1]->Lines()[*playing];
    EXPECT_EQ(p->run, run_id);
    EXPECT_GE(p->version, update_at_restart - 1)
        << "the restarted actor began with an old version; the learner was at "
        << "update " << update_at_restart;
    // An update after that version with its segments (older segments of the
    // killed actor 1 were all used or dropped: updates of actor 0 alone came
    // in between).
    const std::optional<size_t> line = learner->WaitForLine(
        [&](const std::string& text) {
          const std::optional<UpdateLine> u = ParseUpdate(text);
          return u.has_value() && u->update > p->version &&
                 u->actors.count(1) == 1;
        },
        restart_line, In(kPhaseSeconds));
    ASSERT_TRUE(line.has_value())
        << "no update with segments of the restarted actor 1; last update "
        << LastUpdate(*learner);
    const std::optional<size_t> later = actors[1]->WaitForLine(
        [&](const std::string& text) {
          const std::optional<int64_t> v = StatusVersion(text);
          return v.has_value() && *v > p->version;
        },
        *playing, In(kPhaseSeconds));
    EXPECT_TRUE(later.has_value())
        << "the restarted actor's status shows no newer version";
  }

  // The league: the learner's snapshots, and results of finished games
  // (about 150 turns each in this run).
  {
    SCOPED_TRACE("the league");
    std::map<std::string, int64_t> counters;
    int64_t updates = 0;  // printed before the counters were read
    const Clock::time_point deadline = In(kPhaseSeconds);
    while (true) {
      updates = LastUpdate(*learner);
      const std::optional<ProcessResult> stats =
          LeagueCtl(league_endpoint, "stats");
      ASSERT_TRUE(stats.has_value());
      ASSERT_EQ(stats->exit_code, 0) << *stats;
      counters = Counters(stats->out);
      if (counters["league.games_reported"] > 0) break;
      ASSERT_LT(Clock::now(), deadline)
          << "no game result reached the league within " << kPhaseSeconds
          << " s:\n"
          << stats->out;
      // Also the poll interval.
      ASSERT_FALSE(actors[0]->WaitForExit(In(0.5)).has_value())
          << "actor 0 exited";
    }
    // A snapshot at update 0 and every 2 updates, registered before the
    // update's line (one may be pending: a retry after the next update).
    EXPECT_GE(counters["league.registered"], updates / 2)
        << "update " << updates;
    // Nothing evicted (pool_size 1000), so no result was refused.
    EXPECT_EQ(counters["league.evicted"], 0);
    EXPECT_EQ(counters["league.reports_rejected"], 0);

    const std::optional<ProcessResult> pool =
        LeagueCtl(league_endpoint, "pool");
    ASSERT_TRUE(pool.has_value());
    ASSERT_EQ(pool->exit_code, 0) << *pool;
    // id player version env_steps mu sigma expose games anchor blob_bytes
    const std::vector<std::string> lines =
        absl::StrSplit(pool->out, '\n', absl::SkipEmpty());
    ASSERT_GE(lines.size(), 3u) << pool->out;
    std::set<int64_t> versions;
    int64_t games = 0;
    for (size_t i = 1; i + 1 < lines.size(); ++i) {
      const std::vector<std::string> cells =
          absl::StrSplit(lines[i], ' ', absl::SkipEmpty());
      ASSERT_EQ(cells.size(), 10u) << lines[i];
      EXPECT_EQ(cells[1], "main") << lines[i];
      int64_t version = -1, env_steps = -1, entry_games = -1, blob_bytes = 0;
      EXPECT_TRUE(absl::SimpleAtoi(cells[2], &version) &&
                  absl::SimpleAtoi(cells[3], &env_steps) &&
                  absl::SimpleAtoi(cells[7], &entry_games) &&
                  absl::SimpleAtoi(cells[9], &blob_bytes))
          << lines[i];
      EXPECT_EQ(version % 2, 0) << lines[i];
      EXPECT_EQ(env_steps, version * kStepsPerUpdate) << lines[i];
      EXPECT_EQ(cells[8], "no") << lines[i];
      EXPECT_GT(blob_bytes, 0) << lines[i];
      versions.insert(version);
      games += entry_games;
    }
    EXPECT_EQ(static_cast<int64_t>(versions.size()),
              static_cast<int64_t>(lines.size()) - 2)
        << "one entry per snapshot:\n"
        << pool->out;
    EXPECT_GE(versions.size(), 2u) << pool->out;
    EXPECT_GT(games, 0) << pool->out;
    EXPECT_THAT(lines.back(), MatchesRegex("[0-9]+ entries \\(0 anchors\\)"));

    const std::optional<ProcessResult> board =
        LeagueCtl(league_endpoint, "leaderboard");
    ASSERT_TRUE(board.has_value());
    EXPECT_EQ(board->exit_code, 0) << *board;
    EXPECT_THAT(board->out, StartsWith("leaderboard: ")) << board->out;
    EXPECT_THAT(board->out, HasSubstr(" entries by expose")) << board->out;
  }

  // SIGTERM: the actors (they flush to the learner and the league), then
  // the learner (final checkpoint), then the league; each exits 0.
  const int64_t last_before_stop = LastUpdate(*learner);
  for (std::unique_ptr<Child>& actor : actors) actor->Signal(SIGTERM);
  for (std::unique_ptr<Child>& actor : actors) {
    const std::optional<ProcessResult> r = actor->Finish(In(kStopSeconds));
    ASSERT_TRUE(r.has_value()) << actor->name() << " did not stop";
    EXPECT_EQ(r->exit_code, 0) << actor->name() << ": " << *r;
    EXPECT_THAT(r->out, Not(HasSubstr("not sent"))) << *r;
    EXPECT_THAT(r->out, Not(HasSubstr("not reported"))) << *r;
  }
  ASSERT_NO_FATAL_FAILURE(ExpectStopsOnSigterm(*learner));
  const int64_t final_update = LastUpdate(*learner);
  EXPECT_GE(final_update, last_before_stop);
  const std::vector<std::string> learner_lines = learner->Lines();
  EXPECT_THAT(learner_lines, Contains(absl::StrCat(
                                 "learner: stopped at update ", final_update)));
  EXPECT_THAT(learner_lines,
              Contains(StartsWith(
                  absl::StrCat("learner: done: ", final_update, " updates, ",
                               final_update * kStepsPerUpdate, " env steps"))));
  EXPECT_THAT(learner_lines, Each(Not(HasSubstr("not registered"))));
  ASSERT_NO_FATAL_FAILURE(ExpectStopsOnSigterm(*league));

  // The learner's outputs: a final checkpoint, one metrics row per update.
  EXPECT_EQ(
      absl::StripAsciiWhitespace(ReadText(run_dir + "/checkpoints/LATEST")),
      absl::StrFormat("ckpt-%08d", final_update));
  std::map<std::string, std::vector<double>> metrics =
      ReadCsv(run_dir + "/metrics.csv");
  const std::vector<double>& update = metrics["update"];
  ASSERT_EQ(static_cast<int64_t>(update.size()), final_update);
  for (size_t i = 0; i < update.size(); ++i) {
    EXPECT_EQ(update[i], static_cast<double>(i + 1));
    EXPECT_EQ(metrics["env_steps"][i],
              static_cast<double>((i + 1) * kStepsPerUpdate));
    EXPECT_THAT(metrics["actors"][i], Le(2.0)) << "update " << i + 1;
    if (!std::isnan(metrics["lag_max"][i])) {
      EXPECT_THAT(metrics["lag_max"][i], Le(kMaxPolicyLag))
          << "update " << i + 1;
    }
  }
  EXPECT_THAT(metrics["actors"], Contains(2.0));
  for (const char* column : {"dropped_policy_lag", "dropped_run_id",
                             "dropped_fingerprint", "bytes_per_step"}) {
    EXPECT_EQ(metrics.count(column), 1u) << column;
  }
  // Bytes per learner step: every segment carries its game's state at its
  // first step, so the segments that a new version or a stop cuts short
  // weigh more; over the run (updates weigh alike: each is 16 steps) it is
  // well under 1 KB.
  double sum = 0;
  int64_t counted = 0;
  for (double b : metrics["bytes_per_step"]) {
    if (std::isnan(b)) continue;
    EXPECT_GT(b, 0);
    sum += b;
    ++counted;
  }
  ASSERT_GT(counted, 0);
  EXPECT_LT(sum / static_cast<double>(counted), 1024.0);
  // The league's figures, known from the first snapshot on.
  EXPECT_GE(metrics["league_pool_size"].back(), 1.0);
  EXPECT_TRUE(std::isfinite(metrics["league_top_expose"].back()));

  // Every row is also a TensorBoard event, stepped by the update.
  const auto scalars = metrics::testing::ScalarsInFolder(run_dir + "/tb");
  ASSERT_EQ(scalars.count("progress/update"), 1u) << scalars.size();
  const auto& updates = scalars.at("progress/update");
  ASSERT_EQ(static_cast<int64_t>(updates.size()), final_update);
  EXPECT_EQ(updates.back().first, final_update);
  EXPECT_EQ(updates.back().second, static_cast<float>(final_update));
  for (const char* tag :
       {"throughput/sps", "actors/lag_p95", "actors/queue_depth",
        "actors/actors_live", "dropped/policy_lag", "ppo/entropy",
        "ppo/approx_kl", "ppo/clip_fraction", "league/pool_size"}) {
    EXPECT_EQ(scalars.count(tag), 1u) << tag;
  }
}

// SIGTERM while the learner starts (its endpoints are written, it still
// waits for the league to register its first snapshot): it stops, exit 0.
TEST(DistributedTest, LearnerStopsOnSigtermDuringStartUp) {
  ScopedTestFolder scoped;
  const std::string dir = scoped.path();
  // A league endpoint where nothing answers any more: a stopped server's.
  std::string gone, endpoints;
  {
    std::unique_ptr<Child> league = StartLeague(dir, &gone);
    ASSERT_NE(league, nullptr);
    ASSERT_NO_FATAL_FAILURE(ExpectStopsOnSigterm(*league));
  }
  // The endpoints are written before the league is tried (for 3 s).
  const std::string run_dir = dir + "/learner";
  std::unique_ptr<Child> learner = StartLearner(run_dir, gone, &endpoints);
  ASSERT_NE(learner, nullptr);
  // 3 s for the league, then a checkpoint of the fresh net.
  ASSERT_NO_FATAL_FAILURE(ExpectStopsOnSigterm(*learner, 20));
  EXPECT_EQ(
      absl::StripAsciiWhitespace(ReadText(run_dir + "/checkpoints/LATEST")),
      "ckpt-00000000");
}

// `launch.sh status`'s learner lines: the newest update in them (0: none).
int64_t StatusUpdate(const std::string& status) {
  int64_t newest = 0;
  for (absl::string_view line : absl::StrSplit(status, '\n')) {
    if (std::optional<UpdateLine> u = ParseUpdate(line)) {
      newest = std::max(newest, u->update);
    }
  }
  return newest;
}

// deploy/launch.sh: local starts the run and returns, status shows the
// learner's updates, stop ends every process with exit code 0.
// The run uses CURVE (--curve): every process talks through the run's keys,
// and a client without them gets nothing.
TEST(DistributedTest, LaunchScriptStartsShowsAndStopsALocalRun) {
  ScopedTestFolder scoped;
  const std::string run_dir = scoped.path() + "/run";
  const std::string script = LUXRL_REPO_DIR "/deploy/launch.sh";
  const std::vector<std::string> env = {"LUXRL_BUILD_DIR=" LUXRL_BUILD_DIR};

  // local starts the processes in the background and returns; they stay in
  // its process group, so `local` (destroyed last) kills what is left.
  std::unique_ptr<Child> local = Child::Start(
      "launch.sh local",
      Concat({{"bash", script, "local", run_dir, "--actors", "2", "--curve"},
              TinyRun()}),
      env);
  ASSERT_NE(local, nullptr);
  const std::optional<int> local_exit = local->WaitForExit(In(kPhaseSeconds));
  ASSERT_TRUE(local_exit.has_value())
      << "launch.sh local did not return within " << kPhaseSeconds << " s";
  EXPECT_EQ(*local_exit, 0);
  // Its output ends with it: the processes it started in the background
  // must not hold its stdout or stderr (`out=$(launch.sh local ...)` would
  // wait for the whole run).
  EXPECT_TRUE(local->Finish(In(10)).has_value())
      << "launch.sh local exited but its stdout/stderr stay open (held by the "
         "processes it started)";
  EXPECT_TRUE(local
                  ->WaitForLineWith("league_server, learner and 2 actor(s) "
                                    "started",
                                    0, In(0))
                  .has_value());

  const std::map<std::string, std::string> endpoints =
      KeyValues(ReadText(run_dir + "/endpoints"));
  for (const char* key :
       {"league", "segments", "parameters", "parameter_requests"}) {
    EXPECT_THAT(endpoints.count(key) == 1 ? endpoints.at(key) : "",
                MatchesRegex("tcp://127\\.0\\.0\\.1:[1-9][0-9]*"))
        << key;
  }

  // status until the learner shows a few updates.
  const Clock::time_point deadline = In(kPhaseSeconds);
  std::string status;
  while (true) {
    const std::optional<ProcessResult> r =
        RunTool({"bash", script, "status", run_dir}, kToolSeconds, env);
    ASSERT_TRUE(r.has_value());
    status = r->out;
    ASSERT_EQ(r->exit_code, 0) << *r;
    for (const char* name :
         {"league_server", "learner", "actor-0", "actor-1"}) {
      ASSERT_THAT(status, HasSubstr(absl::StrCat(name, ": running (pid ")))
          << status;
    }
    if (StatusUpdate(status) >= 4) break;
    ASSERT_LT(Clock::now(), deadline)
        << "the learner showed no 4 updates within " << kPhaseSeconds << " s:\n"
        << status;
    // The poll interval.
    std::this_thread::sleep_for(std::chrono::milliseconds(200));
  }
  EXPECT_THAT(status, HasSubstr("league.registered ")) << status;
  // status draws the curves (luxrl_plot) and says where.
  EXPECT_THAT(status, HasSubstr("curves: " + run_dir + "/curves.png"))
      << status;
  EXPECT_TRUE(std::filesystem::exists(run_dir + "/curves.png"));
  // The keys are the owner's; without them the league answers nothing.
  EXPECT_EQ(std::filesystem::status(run_dir + "/keys").permissions(),
            std::filesystem::perms::owner_all);
  const std::optional<ProcessResult> stranger =
      RunTool({LEAGUE_CTL_BIN, "--endpoint", endpoints.at("league"),
               "--timeout_ms", "500", "stats"},
              kToolSeconds);
  ASSERT_TRUE(stranger.has_value());
  EXPECT_EQ(stranger->exit_code, 1) << *stranger;
  EXPECT_THAT(stranger->err, HasSubstr("no reply")) << *stranger;
  const std::optional<ProcessResult> member =
      RunTool({LEAGUE_CTL_BIN, "--endpoint", endpoints.at("league"),
               "--curve_keys_dir", run_dir + "/keys", "stats"},
              kToolSeconds);
  ASSERT_TRUE(member.has_value());
  EXPECT_EQ(member->exit_code, 0) << *member;

  const std::optional<ProcessResult> stop =
      RunTool({"bash", script, "stop", run_dir}, 4 * kStopSeconds, env);
  ASSERT_TRUE(stop.has_value());
  EXPECT_EQ(stop->exit_code, 0) << *stop;
  for (const char* name : {"actor-0", "actor-1", "learner", "league_server"}) {
    EXPECT_THAT(stop->out, HasSubstr(absl::StrCat(name, ": stopped (exit 0)")))
        << *stop;
  }
  // Now nothing of the run holds local's output.
  const std::optional<ProcessResult> local_result =
      local->Finish(In(kStopSeconds));
  ASSERT_TRUE(local_result.has_value())
      << "launch.sh local's output stays open";
  EXPECT_EQ(local_result->exit_code, 0) << *local_result;

  const std::map<std::string, std::vector<double>> metrics =
      ReadCsv(run_dir + "/learner/metrics.csv");
  ASSERT_EQ(metrics.count("update"), 1u);
  EXPECT_GE(metrics.at("update").size(), 4u);
  EXPECT_THAT(ReadText(run_dir + "/logs/actor-0.log"),
              HasSubstr("actor 0: playing with version "));
  EXPECT_THAT(ReadText(run_dir + "/logs/actor-1.log"),
              HasSubstr("actor 1: playing with version "));
}

// Data-parallel learner ranks (issue 13).
constexpr int kWeightCheckEvery = 3;

// What the ranks' run sets on top of TinyRun().
std::vector<std::string> RankSettings() {
  return {
      "--set",
      absl::StrCat("learner.weight_check_every_updates=", kWeightCheckEvery),
      "--set", "learner.peer_timeout_seconds=5"};
}

std::vector<std::string> RankRun() {
  return Concat({TinyRun(), RankSettings()});
}

// Rank `rank` of two, run folder run_dir; rank 0 picks the rendezvous
// port, the others get `port`.
std::unique_ptr<Child> StartRank(int rank, const std::string& run_dir,
                                 const std::string& league, int port,
                                 bool resume) {
  std::vector<std::string> argv =
      Concat({{LEARNER_BIN},
              RankRun(),
              {"--set", "logging.run_dir=" + run_dir, "--set",
               "league.endpoint=" + league, "--set",
               "cluster.segment_endpoint=tcp://127.0.0.1:0", "--set",
               "cluster.parameter_endpoint=tcp://127.0.0.1:0", "--set",
               "cluster.parameter_request_endpoint=tcp://127.0.0.1:0", "--rank",
               absl::StrCat(rank), "--world_size", "2", "--master_addr",
               "127.0.0.1", "--master_port", absl::StrCat(port)}});
  if (resume) argv.push_back("--resume");
  return Child::Start(absl::StrCat("learner rank ", rank), argv);
}

// Both ranks started; the rendezvous file and learner.endpoints read back.
struct Ranks {
  std::unique_ptr<Child> rank[2];
  std::map<std::string, std::string> endpoints;
};

std::optional<Ranks> StartRanks(const std::string& run_dir,
                                const std::string& league, bool resume) {
  std::filesystem::remove(run_dir + "/learner.rendezvous");
  std::filesystem::remove(run_dir + "/learner.endpoints");
  Ranks ranks;
  ranks.rank[0] = StartRank(0, run_dir, league, 0, resume);
  if (ranks.rank[0] == nullptr) return std::nullopt;
  const std::optional<std::string> rendezvous = WaitForFile(
      run_dir + "/learner.rendezvous", *ranks.rank[0], In(kStartSeconds));
  if (!rendezvous.has_value()) {
    ADD_FAILURE() << "rank 0 wrote no learner.rendezvous";
    return std::nullopt;
  }
  int port = 0;
  if (!absl::SimpleAtoi(KeyValues(*rendezvous)["master_port"], &port) ||
      port <= 0) {
    ADD_FAILURE() << "bad learner.rendezvous:\n" << *rendezvous;
    return std::nullopt;
  }
  ranks.rank[1] = StartRank(1, run_dir, league, port, resume);
  if (ranks.rank[1] == nullptr) return std::nullopt;
  const std::optional<std::string> file = WaitForFile(
      run_dir + "/learner.endpoints", *ranks.rank[0], In(kStartSeconds));
  if (!file.has_value()) {
    ADD_FAILURE() << "rank 0 wrote no learner.endpoints";
    return std::nullopt;
  }
  ranks.endpoints = KeyValues(*file);
  return ranks;
}

std::unique_ptr<Child> StartRankActor(
    int id, const std::string& league,
    std::map<std::string, std::string>& endpoints) {
  return StartActor(id, league, endpoints, RankSettings());
}

// "learner: rank R final weights checksum HEX at update N" -> "HEX at
// update N".
std::optional<std::string> FinalChecksum(const Child& rank, int r) {
  const std::string prefix =
      absl::StrCat("learner: rank ", r, " final weights checksum ");
  for (const std::string& line : rank.Lines()) {
    if (absl::StartsWith(line, prefix)) return line.substr(prefix.size());
  }
  return std::nullopt;
}

// Two ranks train one model: both take every update (rank 1's progress
// lines), their weights agree at each check and at the end; SIGTERM to rank
// 0 alone stops both at the same update; --resume on both continues from
// rank 0's checkpoint; a hung rank 1 (SIGSTOP) makes rank 0 exit 1 within
// twice the peer timeout, naming rank 1.
TEST(DistributedTest, TwoLearnerRanksTrainAsOneStopTogetherAndResume) {
  ScopedTestFolder scoped;
  const std::string dir = scoped.path();
  std::string league_endpoint;
  std::unique_ptr<Child> league = StartLeague(dir, &league_endpoint);
  ASSERT_NE(league, nullptr);
  const std::string run_dir = dir + "/learner";

  int64_t stopped_at = -1;
  {
    SCOPED_TRACE("first start");
    std::optional<Ranks> ranks = StartRanks(run_dir, league_endpoint, false);
    ASSERT_TRUE(ranks.has_value());
    EXPECT_EQ(ranks->endpoints["world_size"], "2");
    const std::vector<std::string> segments =
        absl::StrSplit(ranks->endpoints["segments"], ',');
    ASSERT_EQ(segments.size(), 2u) << ranks->endpoints["segments"];
    EXPECT_NE(segments[0], segments[1]);
    std::unique_ptr<Child> actors[2] = {
        StartRankActor(0, league_endpoint, ranks->endpoints),
        StartRankActor(1, league_endpoint, ranks->endpoints)};
    ASSERT_NE(actors[0], nullptr);
    ASSERT_NE(actors[1], nullptr);
    const std::string agree = absl::StrCat(
        "weights agree on 2 ranks at update ", 2 * kWeightCheckEvery, " ");
    ASSERT_TRUE(ranks->rank[0]
                    ->WaitForLineWith(agree, 0, In(kPhaseSeconds))
                    .has_value())
        << "no \"" << agree << "\" within " << kPhaseSeconds << " s";
    ASSERT_TRUE(ranks->rank[1]
                    ->WaitForLine(
                        [](const std::string& line) {
                          absl::string_view rest = line;
                          if (!absl::ConsumePrefix(&rest, "learner rank 1: ")) {
                            return false;
                          }
                          const std::optional<UpdateLine> u = ParseUpdate(rest);
                          return u.has_value() &&
                                 u->update >= 2 * kWeightCheckEvery;
                        },
                        0, In(kPhaseSeconds))
                    .has_value())
        << "rank 1 prints no progress lines";
    // The stop request of one rank reaches the other through the store.
    ExpectStopsOnSigterm(*ranks->rank[0]);
    const std::optional<ProcessResult> other =
        ranks->rank[1]->Finish(In(kStopSeconds));
    ASSERT_TRUE(other.has_value()) << "rank 1 did not stop with rank 0";
    EXPECT_EQ(other->exit_code, 0) << *other;
    const std::optional<std::string> c0 = FinalChecksum(*ranks->rank[0], 0);
    const std::optional<std::string> c1 = FinalChecksum(*ranks->rank[1], 1);
    ASSERT_TRUE(c0.has_value() && c1.has_value());
    EXPECT_EQ(*c0, *c1);
    const size_t at = c0->find(" at update ");
    ASSERT_NE(at, std::string::npos);
    ASSERT_TRUE(absl::SimpleAtoi(c0->substr(at + 11), &stopped_at)) << *c0;
    EXPECT_GE(stopped_at, 2 * kWeightCheckEvery);
    for (auto& actor : actors) ExpectStopsOnSigterm(*actor);
  }
  EXPECT_EQ(
      absl::StripAsciiWhitespace(ReadText(run_dir + "/checkpoints/LATEST")),
      absl::StrFormat("ckpt-%08d", stopped_at));

  {
    SCOPED_TRACE("resumed");
    std::optional<Ranks> ranks = StartRanks(run_dir, league_endpoint, true);
    ASSERT_TRUE(ranks.has_value());
    ASSERT_TRUE(ranks->rank[0]
                    ->WaitForLineWith(absl::StrCat("weights agree on 2 ranks "
                                                   "at update ",
                                                   stopped_at, " "),
                                      0, In(kStartSeconds))
                    .has_value())
        << "the resumed ranks do not start from update " << stopped_at;
    std::unique_ptr<Child> actor =
        StartRankActor(2, league_endpoint, ranks->endpoints);
    ASSERT_NE(actor, nullptr);
    ASSERT_TRUE(ranks->rank[0]
                    ->WaitForLine(
                        [&](const std::string& line) {
                          std::optional<UpdateLine> u = ParseUpdate(line);
                          return u.has_value() && u->update >= stopped_at + 3;
                        },
                        0, In(kPhaseSeconds))
                    .has_value());
    // A hung rank (SIGSTOP keeps its connections open, so a collective
    // with it never fails, unlike one with a dead rank: ssh_launch_test
    // kills one): the survivor stops with an error that names it, within
    // the peer timeout twice (the verdict, then the stuck collective).
    ranks->rank[1]->Signal(SIGSTOP);
    const std::optional<ProcessResult> r0 =
        ranks->rank[0]->Finish(In(kStopSeconds));
    ranks->rank[1]->Signal(SIGKILL);
    ASSERT_TRUE(r0.has_value()) << "rank 0 hangs after rank 1 hung";
    EXPECT_EQ(r0->exit_code, 1) << *r0;
    EXPECT_THAT(r0->err, HasSubstr("rank 1 sent no heartbeat")) << *r0;
    ExpectStopsOnSigterm(*actor);
  }
  ExpectStopsOnSigterm(*league);
}

// Evaluation during training: every 3 updates the actor plays the
// published version against each scripted anchor on its evaluation thread
// (not trained on); the learner logs the win rates with their intervals in
// metrics.csv and on the progress line.
TEST(DistributedTest, ActorsEvaluateAgainstScriptedAnchors) {
  ScopedTestFolder scoped;
  const std::string dir = scoped.path();
  const std::vector<std::string> evaluation = {
      "--set", "evaluation.every_updates=3",
      "--set", "evaluation.anchors=idle,ice_miner",
      "--set", "evaluation.games_per_actor=2"};
  std::string league_endpoint, endpoints_file;
  std::unique_ptr<Child> league = StartLeague(dir, &league_endpoint);
  ASSERT_NE(league, nullptr);
  const std::string run_dir = dir + "/learner";
  std::unique_ptr<Child> learner =
      StartLearner(run_dir, league_endpoint, &endpoints_file, evaluation);
  ASSERT_NE(learner, nullptr);
  std::map<std::string, std::string> endpoints = KeyValues(endpoints_file);
  std::unique_ptr<Child> actor =
      StartActor(0, league_endpoint, endpoints, evaluation);
  ASSERT_NE(actor, nullptr);
  // A progress line with both anchors' results of one round.
  const std::optional<size_t> line = learner->WaitForLine(
      [](const std::string& text) {
        static const std::regex* const kBoth = new std::regex(
            " \\| eval@[0-9]+ idle [0-9.]+ \\[[0-9. ]+\\] n=2 ice_miner "
            "[0-9.]+ \\[[0-9. ]+\\] n=2");
        return std::regex_search(text, *kBoth);
      },
      0, In(kPhaseSeconds));
  ASSERT_TRUE(line.has_value()) << "no evaluation results on the progress line";
  EXPECT_TRUE(
      actor->WaitForLineWith(": evaluating version ", 0, In(1)).has_value());
  // The learner registered both anchors with the league, and the actor
  // rated its evaluation games there (the learner's snapshot vs the anchor).
  EXPECT_TRUE(
      learner->WaitForLineWith("scripted:idle (mu 10)", 0, In(1)).has_value());
  EXPECT_TRUE(learner->WaitForLineWith("scripted:ice_miner (mu 25)", 0, In(1))
                  .has_value());
  const std::optional<size_t> rated = actor->WaitForLine(
      [](const std::string& text) {
        static const std::regex* const kRated =
            new std::regex("evaluation games [0-9]+ \\([1-9][0-9]* rated\\)");
        return std::regex_search(text, *kRated);
      },
      0, In(kPhaseSeconds));
  EXPECT_TRUE(rated.has_value()) << "no evaluation game rated in the league";
  ExpectStopsOnSigterm(*actor);
  ExpectStopsOnSigterm(*learner);
  ExpectStopsOnSigterm(*league);

  std::map<std::string, std::vector<double>> metrics =
      ReadCsv(run_dir + "/metrics.csv");
  for (const char* column :
       {"eval_version", "eval_idle_games", "eval_idle_win_rate",
        "eval_idle_low", "eval_idle_high", "eval_ice_miner_games",
        "eval_ice_miner_win_rate", "eval_ice_miner_low",
        "eval_ice_miner_high"}) {
    ASSERT_EQ(metrics.count(column), 1u) << column;
  }
  const std::vector<double>& games = metrics["eval_ice_miner_games"];
  ASSERT_FALSE(games.empty());
  size_t row = games.size() - 1;
  while (row > 0 && games[row] < 2) --row;
  ASSERT_GE(games[row], 2) << "no round with two games against ice_miner";
  // The version evaluated: one the learner published by then.
  EXPECT_GE(metrics["eval_version"][row], 0.0);
  EXPECT_LE(metrics["eval_version"][row], metrics["update"][row]);
  for (const char* anchor : {"idle", "ice_miner"}) {
    SCOPED_TRACE(anchor);
    const double rate =
        metrics[absl::StrCat("eval_", anchor, "_win_rate")][row];
    const double low = metrics[absl::StrCat("eval_", anchor, "_low")][row];
    const double high = metrics[absl::StrCat("eval_", anchor, "_high")][row];
    EXPECT_LE(0.0, low);
    EXPECT_LE(low, rate);
    EXPECT_LE(rate, high);
    EXPECT_LE(high, 1.0);
  }
  // An untrained policy starves its factories: ice_miner wins.
  EXPECT_EQ(metrics["eval_ice_miner_win_rate"][row], 0.0);
}

// A league and a learner (with `extra` settings) in `dir`; the learner's
// endpoints read back. Null members when one did not start.
struct LeagueAndLearner {
  std::unique_ptr<Child> league, learner;
  std::string league_endpoint;
  std::map<std::string, std::string> endpoints;
};

LeagueAndLearner StartLeagueAndLearner(
    const std::string& dir, const std::vector<std::string>& extra = {}) {
  LeagueAndLearner run;
  run.league = StartLeague(dir, &run.league_endpoint);
  if (run.league == nullptr) return run;
  std::string endpoints_file;
  run.learner = StartLearner(dir + "/learner", run.league_endpoint,
                             &endpoints_file, extra);
  run.endpoints = KeyValues(endpoints_file);
  return run;
}

// Frames over the learner's limits (a segment over learner.max_segment_bytes
// on its PULL socket, a request over 4 KB on its request socket) are dropped
// by ZeroMQ before they are read: the learner neither grows nor fails, and
// an actor that joins afterwards trains with it as usual.
TEST(DistributedTest, OverLimitFramesAreDroppedAndTheRunGoesOn) {
  ScopedTestFolder scoped;
  const std::string dir = scoped.path();
  LeagueAndLearner run =
      StartLeagueAndLearner(dir, {"--set", "learner.max_segment_bytes=65536"});
  ASSERT_NE(run.league, nullptr);
  ASSERT_NE(run.learner, nullptr);
  std::unique_ptr<Child>& league = run.league;
  std::unique_ptr<Child>& learner = run.learner;
  const std::string& league_endpoint = run.league_endpoint;
  std::map<std::string, std::string>& endpoints = run.endpoints;
  {
    zmq::context_t context(1);
    zmq::socket_t push(context, zmq::socket_type::push);
    push.set(zmq::sockopt::linger, 2000);
    push.connect(endpoints["segments"]);
    // 16x the limit, and no protobuf (were it read, it would not parse).
    const std::string big(1 << 20, '\xff');
    for (int i = 0; i < 3; ++i) {
      ASSERT_TRUE(push.send(zmq::buffer(big), zmq::send_flags::none));
    }
    zmq::socket_t dealer(context, zmq::socket_type::dealer);
    dealer.set(zmq::sockopt::linger, 2000);
    dealer.set(zmq::sockopt::rcvtimeo, 2000);
    dealer.connect(endpoints["parameter_requests"]);
    ASSERT_TRUE(dealer.send(zmq::message_t(), zmq::send_flags::sndmore));
    ASSERT_TRUE(dealer.send(zmq::buffer(std::string(100000, 'r')),
                            zmq::send_flags::none));
    zmq::message_t reply;
    // No answer: the learner's socket dropped the connection unread.
    EXPECT_FALSE(dealer.recv(reply, zmq::recv_flags::none).has_value());
  }
  std::unique_ptr<Child> actor = StartActor(0, league_endpoint, endpoints);
  ASSERT_NE(actor, nullptr);
  const std::optional<size_t> trained = learner->WaitForLine(
      [](const std::string& text) {
        const std::optional<UpdateLine> u = ParseUpdate(text);
        return u.has_value() && u->update >= 3;
      },
      0, In(kPhaseSeconds));
  EXPECT_TRUE(trained.has_value()) << "the learner did not train after the "
                                      "over-limit frames";
  ExpectStopsOnSigterm(*actor);
  ExpectStopsOnSigterm(*learner);
  ExpectStopsOnSigterm(*league);
  // Never read: had the frames reached the learner, it would have counted
  // them as unparsable segments.
  std::map<std::string, std::vector<double>> metrics =
      ReadCsv(dir + "/learner/metrics.csv");
  ASSERT_FALSE(metrics["dropped_unparsable"].empty());
  EXPECT_EQ(metrics["dropped_unparsable"].back(), 0.0);
}

// Liveness (issue 15): the learner's progress line counts the actors heard
// from lately, the league names its clients with the seconds since it
// heard from each, and an actor whose learner went silent says so in its
// status line and keeps retrying.
TEST(DistributedTest, LivenessIsShownOnBothSides) {
  ScopedTestFolder scoped;
  LeagueAndLearner run = StartLeagueAndLearner(scoped.path());
  ASSERT_NE(run.league, nullptr);
  ASSERT_NE(run.learner, nullptr);
  std::unique_ptr<Child>& league = run.league;
  std::unique_ptr<Child>& learner = run.learner;
  const std::string& league_endpoint = run.league_endpoint;
  std::map<std::string, std::string>& endpoints = run.endpoints;
  std::unique_ptr<Child> actor =
      StartActor(0, league_endpoint, endpoints,
                 {"--set", "actor.heartbeat_seconds=0.2", "--set",
                  "actor.learner_silence_seconds=1"});
  ASSERT_NE(actor, nullptr);
  EXPECT_TRUE(learner->WaitForLineWith("actors live 1/1", 0, In(kPhaseSeconds))
                  .has_value())
      << "no update line counted the actor as live";
  // The league heard from both by name (the actor's first heartbeat goes
  // out before its first game ends).
  const Clock::time_point deadline = In(kPhaseSeconds);
  std::map<std::string, int64_t> counters;
  while (true) {
    const std::optional<ProcessResult> stats =
        LeagueCtl(league_endpoint, "stats");
    ASSERT_TRUE(stats.has_value());
    counters = Counters(stats->out);
    if (counters.count("league.seconds_since.actor-0") == 1 &&
        counters.count("league.seconds_since.learner") == 1) {
      break;
    }
    ASSERT_LT(Clock::now(), deadline) << stats->out;
    std::this_thread::sleep_for(std::chrono::milliseconds(200));  // poll
  }
  EXPECT_GE(counters["league.clients_live_60s"], 2);
  EXPECT_LE(counters["league.seconds_since.actor-0"], 60);

  // The learner goes away: the actor says so and keeps running.
  learner->Signal(SIGKILL);
  ASSERT_TRUE(learner->Finish(In(kStopSeconds)).has_value());
  const size_t from = actor->NumLines();
  EXPECT_TRUE(actor
                  ->WaitForLineWith("no word from the learner for ", from,
                                    In(kPhaseSeconds))
                  .has_value())
      << "the actor's status did not say that the learner went silent";
  ExpectStopsOnSigterm(*actor);
  ExpectStopsOnSigterm(*league);
}

}  // namespace
}  // namespace luxrl
