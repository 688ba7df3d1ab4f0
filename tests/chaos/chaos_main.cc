// luxrl_chaos: a local run (league server, learner, N actors) under faults,
// and the checks that it survived them (issue 15).
//
//   luxrl_chaos --dir DIR [--minutes M] [--seed S] [--actors N]
//               [--actor_kill_every SECONDS] [--max_stall_seconds S]
//               [--set FIELD=VALUE]...
//
// After the first update, for M minutes, with a seeded RNG: kill -9 of a
// random actor every ~actor_kill_every s (restarted at once, same id; none
// for 25 s after the learner's or the league's kill, so that a stall those
// cause cannot hide behind a fresh actor), kill
// -9 of the learner once (restarted with --resume on the same endpoints), of
// the league server once (restarted on the same endpoint and folder); near
// the end segments of another run id and of an older protocol version are
// pushed to the learner. Then every process is stopped with SIGTERM and the
// run is checked:
//   - the learner's updates went on after every fault (each fault's stall:
//     seconds to the next update; the longest gap between updates);
//   - no acknowledged checkpoint lost: the resumed learner's update >= the
//     one its checkpoints/LATEST named when it was killed;
//   - no acknowledged league data lost: games_reported and the pool after
//     the league's restart >= before its kill; the results the actors were
//     told were accepted <= the games the league holds at the end;
//   - no foreign segment trained on: the learner dropped exactly the
//     injected ones (dropped_run_id, dropped_protocol_version);
//   - every actor rejoined: its newest incarnation plays a version within
//     learner.max_policy_lag of the learner's.
// Prints the timeline and the figures; exit 0 when every check holds, 1 when
// one fails, 2 for bad arguments. Logs: DIR/logs/NAME.log. Every process it
// starts dies with it (own process group, PR_SET_PDEATHSIG).
#include <fcntl.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <optional>
#include <random>
#include <regex>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "absl/strings/ascii.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_format.h"
#include "absl/strings/str_join.h"
#include "absl/strings/str_split.h"
#include "common/net/zmq_util.h"
#include "common/trajectory/segment.h"
#include "league/client.h"
#include "proto/trajectory.pb.h"

namespace {

using Clock = std::chrono::steady_clock;

double Now() {
  static const Clock::time_point start = Clock::now();
  return std::chrono::duration<double>(Clock::now() - start).count();
}

void Sleep(double seconds) {
  std::this_thread::sleep_for(std::chrono::duration<double>(seconds));
}

std::string ReadText(const std::string& path) {
  std::ifstream in(path);
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

std::map<std::string, std::string> KeyValues(const std::string& text) {
  std::map<std::string, std::string> out;
  for (absl::string_view line : absl::StrSplit(text, '\n')) {
    const size_t eq = line.find('=');
    if (eq != absl::string_view::npos) {
      out[std::string(line.substr(0, eq))] = std::string(line.substr(eq + 1));
    }
  }
  return out;
}

// One process of the run; restarted under the same name.
struct Process {
  std::string name;
  std::vector<std::string> argv;
  pid_t pid = -1;
  int starts = 0;
  int64_t log_offset = 0;  // where the newest incarnation's log begins
  int exit_code = 0;       // of the last incarnation that ended by itself
};

class Run {
 public:
  explicit Run(std::string dir) : dir_(std::move(dir)) {}
  ~Run() {
    for (auto& [name, p] : processes_) KillHard(p);
  }

  const std::string& dir() const { return dir_; }
  std::string LogOf(const std::string& name) const {
    return dir_ + "/logs/" + name + ".log";
  }

  Process& Add(const std::string& name, std::vector<std::string> argv) {
    Process& p = processes_[name];
    p.name = name;
    p.argv = std::move(argv);
    return p;
  }
  Process& Get(const std::string& name) { return processes_.at(name); }

  bool Start(Process& p) {
    std::error_code ignored;
    p.log_offset = static_cast<int64_t>(
        std::filesystem::exists(LogOf(p.name))
            ? std::filesystem::file_size(LogOf(p.name), ignored)
            : 0);
    const std::string log = LogOf(p.name);
    std::vector<char*> argv;
    for (std::string& a : p.argv) argv.push_back(a.data());
    argv.push_back(nullptr);
    const pid_t pid = fork();
    if (pid < 0) return false;
    if (pid == 0) {
      setpgid(0, 0);
      prctl(PR_SET_PDEATHSIG, SIGKILL);
      const int out = open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
      const int in = open("/dev/null", O_RDONLY);
      if (out < 0 || in < 0) _exit(127);
      dup2(in, 0);
      dup2(out, 1);
      dup2(out, 2);
      execv(argv[0], argv.data());
      _exit(127);
    }
    setpgid(pid, pid);
    p.pid = pid;
    ++p.starts;
    return true;
  }

  // Whether the process runs; one that ended is reaped and its code kept.
  bool Alive(Process& p) {
    if (p.pid <= 0) return false;
    int status = 0;
    if (waitpid(p.pid, &status, WNOHANG) == p.pid) {
      p.exit_code = WIFEXITED(status) ? WEXITSTATUS(status) : -WTERMSIG(status);
      p.pid = -1;
      return false;
    }
    return true;
  }

  void KillHard(Process& p) {
    if (p.pid <= 0) return;
    kill(-p.pid, SIGKILL);
    waitpid(p.pid, nullptr, 0);
    p.pid = -1;
  }

  // SIGTERM, then at most `seconds` for it to end (then SIGKILL); its exit
  // code, or nullopt when it had to be killed.
  std::optional<int> Stop(Process& p, double seconds) {
    if (!Alive(p)) return p.exit_code;
    kill(p.pid, SIGTERM);
    const double deadline = Now() + seconds;
    while (Now() < deadline) {
      if (!Alive(p)) return p.exit_code;
      Sleep(0.05);
    }
    KillHard(p);
    return std::nullopt;
  }

  // The newest incarnation's log.
  std::string CurrentLog(const Process& p) const {
    const std::string all = ReadText(LogOf(p.name));
    return p.log_offset < static_cast<int64_t>(all.size())
               ? all.substr(static_cast<size_t>(p.log_offset))
               : std::string();
  }

 private:
  std::string dir_;
  std::map<std::string, Process> processes_;
};

// Waits for a non-empty file while `p` runs.
std::optional<std::string> WaitForFile(Run& run, Process& p,
                                       const std::string& path,
                                       double seconds) {
  const double deadline = Now() + seconds;
  while (Now() < deadline) {
    const std::string text = ReadText(path);
    if (!text.empty() && text.back() == '\n') return text;
    if (!run.Alive(p)) return std::nullopt;
    Sleep(0.05);
  }
  return std::nullopt;
}

// The learner's metrics.csv: rows and the columns of the last one.
struct Metrics {
  int64_t rows = 0;
  std::map<std::string, double> last;
};

Metrics ReadMetrics(const std::string& path) {
  Metrics m;
  std::vector<std::string> header;
  std::ifstream in(path);
  std::string line, last_line;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    if (header.empty()) {
      header = absl::StrSplit(line, ',');
      continue;
    }
    if (line.find_first_not_of("0123456789.,-+eEnaNif") != std::string::npos) {
      continue;  // a header again (a moved-aside file) or a torn line
    }
    ++m.rows;
    last_line = line;
  }
  const std::vector<std::string> values = absl::StrSplit(last_line, ',');
  for (size_t i = 0; i < header.size() && i < values.size(); ++i) {
    double v = 0;
    if (absl::SimpleAtod(values[i], &v)) m.last[header[i]] = v;
  }
  return m;
}

// "ckpt-00000027" in checkpoints/LATEST -> 27.
std::optional<int64_t> LatestCheckpoint(const std::string& run_dir) {
  std::string text = ReadText(run_dir + "/checkpoints/LATEST");
  text.erase(text.find_last_not_of(" \n") + 1);
  int64_t update = 0;
  if (text.rfind("ckpt-", 0) != 0 ||
      !absl::SimpleAtoi(text.substr(5), &update)) {
    return std::nullopt;
  }
  return update;
}

std::optional<int64_t> FirstMatch(const std::string& text,
                                  const std::regex& pattern, bool last) {
  std::optional<int64_t> found;
  for (std::sregex_iterator it(text.begin(), text.end(), pattern), end;
       it != end; ++it) {
    int64_t v = 0;
    if (absl::SimpleAtoi((*it)[1].str(), &v)) {
      found = v;
      if (!last) break;
    }
  }
  return found;
}

struct LeagueFacts {
  int64_t games_reported = -1;
  int64_t pool_size = -1;
  int64_t next_id = -1;
};

std::optional<LeagueFacts> QueryLeague(zmq::context_t& context,
                                       const std::string& endpoint) {
  luxrl::league::ClientOptions options;
  options.endpoint = endpoint;
  options.timeout_ms = 3000;
  absl::StatusOr<std::unique_ptr<luxrl::league::LeagueClient>> client =
      luxrl::league::LeagueClient::Connect(context, options);
  if (!client.ok()) return std::nullopt;
  absl::StatusOr<luxrl::proto::StatsReply> stats = (*client)->Stats();
  if (!stats.ok()) return std::nullopt;
  LeagueFacts facts;
  facts.pool_size = stats->pool_size();
  facts.next_id = stats->next_id();
  for (const auto& counter : stats->counters()) {
    if (counter.name() == "league.games_reported") {
      facts.games_reported = counter.value();
    }
  }
  return facts;
}

struct Fault {
  double at = 0;
  std::string what;
  double recovered_after = -1;  // seconds to the next update; -1 = never
};

// Seconds after the learner's and the league's kill without an actor kill.
constexpr double kQuietSeconds = 25;

struct Args {
  std::string dir;
  double minutes = 3;
  uint64_t seed = 1;
  int actors = 3;
  double actor_kill_every = 20;
  double max_stall_seconds = 20;
  std::vector<std::string> sets;
};

int Usage(const std::string& why) {
  std::fprintf(stderr,
               "luxrl_chaos: %s\nusage: luxrl_chaos --dir DIR [--minutes M] "
               "[--seed S] [--actors N] [--actor_kill_every SECONDS] "
               "[--max_stall_seconds S] [--set FIELD=VALUE]...\n",
               why.c_str());
  return 2;
}

double Median(std::vector<double> v) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v.size() % 2 ? v[v.size() / 2]
                      : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

}  // namespace

int main(int argc, char** argv) {
  Args args;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&](const char* name) -> std::optional<std::string> {
      if (a != name) return std::nullopt;
      if (i + 1 >= argc) return std::nullopt;
      return std::string(argv[++i]);
    };
    std::optional<std::string> v;
    if ((v = value("--dir"))) {
      args.dir = *v;
    } else if ((v = value("--minutes"))) {
      if (!absl::SimpleAtod(*v, &args.minutes) || args.minutes <= 0 ||
          args.minutes > 24 * 60) {
        return Usage("--minutes must be in (0, 1440]");
      }
    } else if ((v = value("--seed"))) {
      if (!absl::SimpleAtoi(*v, &args.seed)) return Usage("bad --seed");
    } else if ((v = value("--actors"))) {
      if (!absl::SimpleAtoi(*v, &args.actors) || args.actors < 1 ||
          args.actors > 64) {
        return Usage("--actors must be in 1..64");
      }
    } else if ((v = value("--actor_kill_every"))) {
      if (!absl::SimpleAtod(*v, &args.actor_kill_every) ||
          args.actor_kill_every < 2) {
        return Usage("--actor_kill_every must be >= 2 seconds");
      }
    } else if ((v = value("--max_stall_seconds"))) {
      if (!absl::SimpleAtod(*v, &args.max_stall_seconds) ||
          args.max_stall_seconds <= 0) {
        return Usage("--max_stall_seconds must be > 0");
      }
    } else if ((v = value("--set"))) {
      args.sets.push_back("--set");
      args.sets.push_back(*v);
    } else {
      return Usage("unknown or incomplete argument " + a);
    }
  }
  if (args.dir.empty()) return Usage("--dir is required");
  std::error_code error;
  std::filesystem::create_directories(args.dir + "/logs", error);
  if (error) return Usage("cannot create " + args.dir + ": " + error.message());
  if (std::filesystem::exists(args.dir + "/learner/checkpoints")) {
    return Usage(args.dir + " holds a run already; give an empty folder");
  }
  args.dir = std::filesystem::absolute(args.dir).string();
  signal(SIGPIPE, SIG_IGN);

  // A small run for 2 cores (about 5 updates a second).
  std::vector<std::string> run_settings;
  for (const char* setting :
       {"env.num_envs=2", "env.num_threads=1", "ppo.num_steps=8",
        "ppo.minibatch_size=16", "ppo.update_epochs=1",
        "model.stage_channels=4", "model.blocks_per_stage=1",
        "model.head_hidden=8", "model.critic_hidden=8",
        // Checkpoints (and snapshots, which checkpoint too) lag the
        // published version, as in a real run: a restarted learner resumes
        // behind what the actors hold.
        "self_play.snapshot_every_updates=25",
        "logging.checkpoint_every_updates=25", "actor.segment_steps=8",
        "actor.status_every_seconds=0.5", "torch_threads=1",
        "self_play.pool_size=1000", "actor.report_every_seconds=1"}) {
    run_settings.push_back("--set");
    run_settings.push_back(setting);
  }
  run_settings.insert(run_settings.end(), args.sets.begin(), args.sets.end());
  auto with_settings = [&](std::vector<std::string> head,
                           std::vector<std::string> tail) {
    head.insert(head.end(), run_settings.begin(), run_settings.end());
    head.insert(head.end(), tail.begin(), tail.end());
    return head;
  };

  Run run(args.dir);
  std::mt19937_64 rng(args.seed);
  std::vector<std::string> failures;
  int64_t lost = 0;  // acknowledged items missing afterwards
  auto fail = [&](const std::string& why) {
    std::printf("[%7.1f] CHECK FAILED: %s\n", Now(), why.c_str());
    failures.push_back(why);
  };
  std::setvbuf(stdout, nullptr, _IOLBF, 0);

  // --- Start: league, learner, actors. ---
  const std::string league_file = args.dir + "/league.endpoint";
  Process& league = run.Add(
      "league_server",
      with_settings(
          {LEAGUE_SERVER_BIN, "--league_dir", args.dir + "/league",
           "--endpoint", "tcp://127.0.0.1:0", "--endpoint_file", league_file},
          {}));
  if (!run.Start(league)) return Usage("cannot start league_server");
  std::optional<std::string> league_text =
      WaitForFile(run, league, league_file, 30);
  if (!league_text) {
    std::printf("league_server did not start (%s)\n",
                run.LogOf("league_server").c_str());
    return 1;
  }
  const std::string league_endpoint =
      std::string(absl::StripAsciiWhitespace(*league_text));
  // Restarts bind the same endpoint, where the others look for it.
  league.argv =
      with_settings({LEAGUE_SERVER_BIN, "--league_dir", args.dir + "/league",
                     "--endpoint", league_endpoint},
                    {});

  const std::string learner_dir = args.dir + "/learner";
  Process& learner = run.Add(
      "learner",
      with_settings({LEARNER_BIN},
                    {"--set", "logging.run_dir=" + learner_dir, "--set",
                     "league.endpoint=" + league_endpoint, "--set",
                     "cluster.segment_endpoint=tcp://127.0.0.1:0", "--set",
                     "cluster.parameter_endpoint=tcp://127.0.0.1:0", "--set",
                     "cluster.parameter_request_endpoint=tcp://127.0.0.1:0"}));
  if (!run.Start(learner)) return Usage("cannot start learner");
  std::optional<std::string> endpoints_text =
      WaitForFile(run, learner, learner_dir + "/learner.endpoints", 60);
  if (!endpoints_text) {
    std::printf("the learner did not start (%s)\n",
                run.LogOf("learner").c_str());
    return 1;
  }
  std::map<std::string, std::string> endpoints = KeyValues(*endpoints_text);
  uint64_t run_id = 0;
  if (!absl::SimpleHexAtoi(endpoints["run_id"], &run_id)) {
    std::printf("learner.endpoints has no run_id:\n%s",
                endpoints_text->c_str());
    return 1;
  }
  learner.argv = with_settings(
      {LEARNER_BIN},
      {"--set", "logging.run_dir=" + learner_dir, "--set",
       "league.endpoint=" + league_endpoint, "--set",
       "cluster.segment_endpoint=" + endpoints["segments"], "--set",
       "cluster.parameter_endpoint=" + endpoints["parameters"], "--set",
       "cluster.parameter_request_endpoint=" + endpoints["parameter_requests"],
       "--resume"});
  std::vector<Process*> actors;
  for (int a = 0; a < args.actors; ++a) {
    Process& actor = run.Add(
        absl::StrCat("actor-", a),
        with_settings(
            {ACTOR_BIN},
            {"--actor_id", absl::StrCat(a), "--set",
             "league.endpoint=" + league_endpoint, "--set",
             "cluster.segment_endpoint=" + endpoints["segments"], "--set",
             "cluster.parameter_endpoint=" + endpoints["parameters"], "--set",
             "cluster.parameter_request_endpoint=" +
                 endpoints["parameter_requests"]}));
    if (!run.Start(actor)) return Usage("cannot start an actor");
    actors.push_back(&actor);
  }
  std::printf(
      "[%7.1f] run %016llx: league %s, learner %s, %d actors (logs %s/logs)\n",
      Now(), static_cast<unsigned long long>(run_id), league_endpoint.c_str(),
      endpoints["segments"].c_str(), args.actors, args.dir.c_str());

  const std::string metrics_path = learner_dir + "/metrics.csv";
  const double warm_deadline = Now() + 120;
  while (ReadMetrics(metrics_path).rows == 0) {
    if (Now() > warm_deadline || !run.Alive(learner)) {
      std::printf("no first update within 120 s (%s)\n",
                  run.LogOf("learner").c_str());
      return 1;
    }
    Sleep(0.1);
  }

  // --- The fault schedule (seconds after the first update). ---
  const double t0 = Now();
  const double duration = args.minutes * 60;
  std::uniform_real_distribution<double> unit(0, 1);
  struct Planned {
    double at;
    std::string what;  // "actor", "learner", "league", "inject"
  };
  std::vector<Planned> plan;
  for (double t = args.actor_kill_every * (0.75 + 0.5 * unit(rng));
       t < duration - 5;
       t += args.actor_kill_every * (0.75 + 0.5 * unit(rng))) {
    plan.push_back({t, "actor"});
  }
  const double learner_at = duration * (0.25 + 0.15 * unit(rng));
  const double league_at = duration * (0.55 + 0.15 * unit(rng));
  // No actor is killed (a fresh actor takes any version) for a while after
  // the learner's and the league's: a stall they cause must show.
  plan.erase(std::remove_if(plan.begin(), plan.end(),
                            [&](const Planned& p) {
                              return (p.at >= learner_at &&
                                      p.at < learner_at + kQuietSeconds) ||
                                     (p.at >= league_at &&
                                      p.at < league_at + kQuietSeconds);
                            }),
             plan.end());
  plan.push_back({learner_at, "learner"});
  plan.push_back({league_at, "league"});
  plan.push_back({duration * 0.85, "inject"});
  std::sort(plan.begin(), plan.end(),
            [](const Planned& a, const Planned& b) { return a.at < b.at; });

  std::vector<Fault> faults;
  std::vector<double> update_times;  // when the row count grew
  int64_t rows_seen = ReadMetrics(metrics_path).rows;
  update_times.push_back(Now());
  std::optional<int64_t> checkpoint_at_kill;
  std::optional<LeagueFacts> league_before;
  bool learner_resume_checked = false;
  const int kInjected = 5;
  zmq::context_t context(1);
  size_t next = 0;

  auto record = [&](const std::string& what) {
    faults.push_back({Now(), what});
    std::printf("[%7.1f] %s\n", Now(), what.c_str());
  };
  auto restart = [&](Process& p) {
    if (!run.Start(p)) fail("could not restart " + p.name);
  };
  while (Now() - t0 < duration) {
    const double now = Now();
    // Progress.
    const Metrics m = ReadMetrics(metrics_path);
    if (m.rows > rows_seen) {
      rows_seen = m.rows;
      update_times.push_back(now);
      for (Fault& f : faults) {
        if (f.recovered_after < 0) f.recovered_after = now - f.at;
      }
    }
    // A process that ended by itself is a defect; it is restarted so that
    // the run goes on.
    for (Process* p : {&league, &learner}) {
      if (p->pid > 0 && !run.Alive(*p)) {
        fail(absl::StrCat(p->name, " exited by itself (code ", p->exit_code,
                          "); restarted"));
        restart(*p);
      }
    }
    for (Process* a : actors) {
      if (a->pid > 0 && !run.Alive(*a)) {
        fail(absl::StrCat(a->name, " exited by itself (code ", a->exit_code,
                          "); restarted"));
        restart(*a);
      }
    }
    if (learner.starts > 1 && !learner_resume_checked) {
      static const std::regex resumed(R"(resuming from \S+ \(update (\d+))");
      const std::optional<int64_t> at =
          FirstMatch(run.CurrentLog(learner), resumed, false);
      if (at) {
        learner_resume_checked = true;
        std::printf(
            "[%7.1f] learner resumed at update %lld (LATEST named %lld "
            "when it was killed)\n",
            now, static_cast<long long>(*at),
            static_cast<long long>(checkpoint_at_kill.value_or(-1)));
        if (checkpoint_at_kill && *at < *checkpoint_at_kill) {
          lost += *checkpoint_at_kill - *at;
        }
        if (!checkpoint_at_kill || *at < *checkpoint_at_kill) {
          fail(absl::StrCat("the resumed learner's update ", *at,
                            " is behind its last checkpoint ",
                            checkpoint_at_kill.value_or(-1)));
        }
      }
    }
    if (next < plan.size() && now - t0 >= plan[next].at) {
      const std::string what = plan[next++].what;
      if (what == "actor") {
        Process& victim = *actors[std::uniform_int_distribution<size_t>(
            0, actors.size() - 1)(rng)];
        run.KillHard(victim);
        restart(victim);
        rows_seen = ReadMetrics(metrics_path).rows;
        record("kill -9 " + victim.name);
      } else if (what == "learner") {
        checkpoint_at_kill = LatestCheckpoint(learner_dir);
        run.KillHard(learner);
        restart(learner);
        // Rows the dying learner wrote are no recovery.
        rows_seen = ReadMetrics(metrics_path).rows;
        record("kill -9 learner");
      } else if (what == "league") {
        league_before = QueryLeague(context, league_endpoint);
        if (!league_before) fail("the league did not answer before its kill");
        run.KillHard(league);
        restart(league);
        record("kill -9 league_server");
        // What it held is back once it answers again.
        const double deadline = Now() + 30;
        std::optional<LeagueFacts> after;
        while (!after && Now() < deadline)
          after = QueryLeague(context, league_endpoint);
        if (!after) {
          fail("the restarted league did not answer within 30 s");
        } else if (league_before) {
          std::printf(
              "[%7.1f] league back: games_reported %lld -> %lld, pool %lld -> "
              "%lld\n",
              Now(), static_cast<long long>(league_before->games_reported),
              static_cast<long long>(after->games_reported),
              static_cast<long long>(league_before->pool_size),
              static_cast<long long>(after->pool_size));
          lost +=
              std::max<int64_t>(
                  0, league_before->games_reported - after->games_reported) +
              std::max<int64_t>(0, league_before->pool_size - after->pool_size);
          if (after->games_reported < league_before->games_reported ||
              after->pool_size < league_before->pool_size ||
              after->next_id < league_before->next_id) {
            fail("the restarted league lost acknowledged games or entries");
          }
        }
      } else if (what == "inject") {
        // Segments of another run and of an older protocol version, through
        // the actors' own socket type; a learner must drop every one.
        absl::StatusOr<luxrl::net::Socket> push =
            luxrl::net::Socket::Create(context, zmq::socket_type::push);
        if (!push.ok() || !push->Connect(endpoints["segments"]).ok()) {
          fail("cannot connect to the learner's segment endpoint");
        } else {
          for (int k = 0; k < 2 * kInjected; ++k) {
            luxrl::proto::Segment s;
            const bool foreign_run = k < kInjected;
            s.set_protocol_version(
                foreign_run
                    ? luxrl::trajectory::kTrajectoryProtocolVersion
                    : luxrl::trajectory::kTrajectoryProtocolVersion - 1);
            s.set_run_id(foreign_run ? run_id ^ 0x5a5a5a5aULL : run_id);
            s.set_actor_id(1000 + k);
            const std::string bytes = s.SerializeAsString();
            if (!push->SendStrings({bytes}, 5000).ok()) {
              fail("the learner took no injected segment in 5 s");
              break;
            }
          }
          // ZeroMQ delivers before the socket closes (linger).
          push->raw().set(zmq::sockopt::linger, 5000);
        }
        std::printf(
            "[%7.1f] pushed %d segments of another run id and %d of "
            "protocol version %u\n",
            now, kInjected, kInjected,
            luxrl::trajectory::kTrajectoryProtocolVersion - 1);
      }
    }
    Sleep(0.1);
  }

  const double faults_end = Now();

  // --- Every actor's newest incarnation plays a current version. ---
  static const std::regex version_re(R"(\| version (\d+) \|)");
  const double lag = 4;  // learner.max_policy_lag's default
  const double rejoin_deadline = Now() + 60;
  std::map<std::string, int64_t> actor_version;
  while (true) {
    const Metrics m = ReadMetrics(metrics_path);
    const double current = m.last.count("update") ? m.last.at("update") : 0;
    bool all = true;
    for (Process* a : actors) {
      const std::optional<int64_t> v =
          FirstMatch(run.CurrentLog(*a), version_re, true);
      actor_version[a->name] = v.value_or(-1);
      if (!v || current - static_cast<double>(*v) > lag + 2) all = false;
    }
    if (all) break;
    if (Now() > rejoin_deadline) {
      fail(absl::StrCat(
          "not every actor plays a current version (learner at ", current,
          "): ",
          absl::StrJoin(actor_version, ", ", absl::PairFormatter(" v"))));
      break;
    }
    Sleep(0.2);
  }
  const Metrics before_stop = ReadMetrics(metrics_path);

  // --- Stop: actors, learner, league. ---
  for (Process* a : actors) {
    const std::optional<int> code = run.Stop(*a, 60);
    if (!code || *code != 0) fail(a->name + " did not stop cleanly on SIGTERM");
  }
  const std::optional<int> learner_code = run.Stop(learner, 120);
  if (!learner_code || *learner_code != 0) {
    fail("the learner did not stop cleanly on SIGTERM");
  }
  const std::optional<LeagueFacts> league_end =
      QueryLeague(context, league_endpoint);
  const std::optional<int> league_code = run.Stop(league, 60);
  if (!league_code || *league_code != 0)
    fail("league_server did not stop cleanly");

  // Results the actors were told were accepted, over every incarnation (a
  // killed one's last status line is a lower bound).
  int64_t acknowledged = 0;
  {
    static const std::regex reported(
        R"(actor \d+: games .*league: \d+ fetched, (\d+) reported)");
    for (Process* a : actors) {
      // Each incarnation starts with "playing with version" and counts from 0.
      const std::string log = ReadText(run.LogOf(a->name));
      int64_t last = 0;
      for (std::sregex_iterator it(log.begin(), log.end(), reported), end;
           it != end; ++it) {
        int64_t v = 0;
        absl::SimpleAtoi((*it)[1].str(), &v);
        if (v < last) acknowledged += last;  // a new incarnation
        last = v;
      }
      acknowledged += last;
    }
  }
  if (!league_end) {
    fail("the league did not answer at the end");
  } else if (league_end->games_reported < acknowledged) {
    lost += acknowledged - league_end->games_reported;
    fail(absl::StrCat("the league holds ", league_end->games_reported,
                      " games, the actors were told ", acknowledged,
                      " were accepted"));
  }
  // The injected segments, in the final learner's counters.
  const double dropped_run = before_stop.last.count("dropped_run_id")
                                 ? before_stop.last.at("dropped_run_id")
                                 : -1;
  const double dropped_protocol =
      before_stop.last.count("dropped_protocol_version")
          ? before_stop.last.at("dropped_protocol_version")
          : -1;
  if (dropped_run != kInjected || dropped_protocol != kInjected) {
    fail(absl::StrCat("the learner dropped ", dropped_run,
                      " segments of "
                      "another run and ",
                      dropped_protocol,
                      " of an old "
                      "protocol; ",
                      kInjected, " of each were pushed"));
  }
  if (!learner_resume_checked) fail("the restarted learner never resumed");

  // --- Figures. ---
  std::vector<double> stalls;
  bool all_recovered = true;
  for (const Fault& f : faults) {
    if (f.recovered_after < 0) {
      all_recovered = false;
      fail("no update after: " + f.what);
    } else {
      stalls.push_back(f.recovered_after);
    }
  }
  // Up to the end of the faults: a learner that stopped for good near the
  // end is a stall too.
  double longest_gap = faults_end - update_times.back();
  for (size_t i = 1; i < update_times.size(); ++i) {
    longest_gap = std::max(longest_gap, update_times[i] - update_times[i - 1]);
  }
  if (longest_gap > args.max_stall_seconds) {
    fail(absl::StrCat("the learner stalled ", longest_gap, " s (limit ",
                      args.max_stall_seconds, ")"));
  }
  int actor_kills = 0;
  for (const Fault& f : faults)
    actor_kills += f.what.rfind("kill -9 actor", 0) == 0;
  std::map<std::string, double> worst;
  for (const Fault& f : faults) {
    const std::string kind =
        f.what.rfind("kill -9 actor", 0) == 0 ? "actor" : f.what.substr(8);
    worst[kind] = std::max(worst[kind], f.recovered_after);
  }
  std::printf(
      "\nchaos: %.1f min after the first update, seed %llu, %d actors\n",
      args.minutes, static_cast<unsigned long long>(args.seed), args.actors);
  std::printf(
      "faults injected: %zu (%d actor kills, 1 learner kill, 1 league kill) + "
      "%d foreign segments\n",
      faults.size(), actor_kills, 2 * kInjected);
  std::printf(
      "updates: %lld rows in metrics.csv, learner at update %.0f at the end\n",
      static_cast<long long>(before_stop.rows),
      before_stop.last.count("update") ? before_stop.last.at("update") : -1.0);
  std::printf(
      "stall after a fault (s to the next update): max %.1f, median %.1f%s\n",
      stalls.empty() ? 0 : *std::max_element(stalls.begin(), stalls.end()),
      Median(stalls), all_recovered ? "" : " (some never recovered)");
  for (const auto& [kind, seconds] : worst) {
    std::printf("  worst after %s kill: %.1f s\n", kind.c_str(), seconds);
  }
  std::printf("longest gap between updates: %.1f s\n", longest_gap);
  std::printf("checkpoint: LATEST at the learner's kill %lld, resumed %s\n",
              static_cast<long long>(checkpoint_at_kill.value_or(-1)),
              learner_resume_checked ? "at or after it" : "NOT");
  std::printf(
      "league: %lld games held at the end, %lld acknowledged to actors\n",
      static_cast<long long>(league_end ? league_end->games_reported : -1),
      static_cast<long long>(acknowledged));
  std::printf(
      "foreign segments dropped: %.0f of another run, %.0f of an old "
      "protocol\n",
      dropped_run, dropped_protocol);
  std::printf(
      "actors at the end: %s\n",
      absl::StrJoin(actor_version, ", ", absl::PairFormatter(" v")).c_str());
  std::printf("data lost (acknowledged items): %lld\n",
              static_cast<long long>(lost));
  if (!failures.empty()) {
    std::printf("FAILED: %zu check(s):\n  %s\n", failures.size(),
                absl::StrJoin(failures, "\n  ").c_str());
    return 1;
  }
  std::printf("OK: every check held\n");
  return 0;
}
