#include "common/agents/kit_protocol.h"

#include <fcntl.h>
#include <poll.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <mutex>
#include <utility>

#include "absl/strings/str_cat.h"
#include "common/lux/action_json.h"
#include "common/lux/obs_json.h"
#include "common/util/clock.h"

namespace luxrl::agents {
namespace {

using Json = nlohmann::ordered_json;

const char* PlayerName(int player) {
  return player == 0 ? "player_0" : "player_1";
}

}  // namespace

KitSession::KitSession(std::unique_ptr<Agent> agent, KitSessionOptions options)
    : agent_(std::move(agent)), options_(std::move(options)) {
  if (!options_.clock) options_.clock = util::MonotonicSeconds;
}

absl::StatusOr<std::string> KitSession::Answer(std::string_view line) {
  Json in = Json::parse(line.begin(), line.end(), nullptr,
                        /*allow_exceptions=*/false);
  if (in.is_discarded() || !in.is_object()) {
    return absl::InvalidArgumentError("the input line is not a JSON object");
  }
  const auto step_it = in.find("step");
  const auto player_it = in.find("player");
  const auto obs_it = in.find("obs");
  if (step_it == in.end() || !step_it->is_number_integer() ||
      player_it == in.end() || !player_it->is_string() || obs_it == in.end() ||
      !obs_it->is_object()) {
    return absl::InvalidArgumentError(
        "the input line lacks an integer \"step\", a \"player\" or an "
        "\"obs\" object");
  }
  const int64_t step = step_it->get<int64_t>();
  const std::string player_name = player_it->get<std::string>();
  if (player_name != "player_0" && player_name != "player_1") {
    return absl::InvalidArgumentError(
        absl::StrCat("unknown player \"", player_name, "\""));
  }
  const int player = player_name == "player_0" ? 0 : 1;
  if (step == 0) {
    config_ = lux::EnvConfig();
    const auto info = in.find("info");
    if (info != in.end() && info->is_object() && info->contains("env_cfg")) {
      absl::StatusOr<lux::EnvConfig> config =
          lux::EnvConfigFromJson((*info)["env_cfg"].dump());
      if (!config.ok()) return config.status();
      config_ = *config;
    }
    full_ = std::move(*obs_it);
    started_ = true;
  } else if (!started_) {
    return absl::FailedPreconditionError(
        absl::StrCat("step ", step, " came before the full observation of "
                     "step 0"));
  } else {
    absl::StatusOr<Json> full =
        lux::ApplyChangeObservation(full_, *obs_it, config_.map_size);
    if (!full.ok()) return full.status();
    full_ = *std::move(full);
  }
  absl::StatusOr<lux::Game> game = lux::GameFromObservation(full_, config_);
  if (!game.ok()) return game.status();
  game_ = std::make_unique<lux::Game>(*std::move(game));
  if (game_->state().env_steps != step) {
    return absl::InvalidArgumentError(
        absl::StrCat("the observation is of engine step ",
                     game_->state().env_steps, " but the line says step ",
                     step));
  }

  double overage = kOverageSeconds;
  const auto overage_it = in.find("remainingOverageTime");
  if (overage_it != in.end() && overage_it->is_number()) {
    overage = overage_it->get<double>();
  }
  const lux::Phase phase = game_->phase();
  const double budget = kTurnSeconds + overage - options_.safety_seconds;
  if (phase == lux::Phase::kMain && slowest_recent_seconds_ > budget) {
    // No queue changes: every unit keeps its queue, which costs nothing. The
    // estimate stays: a fallback turn spends nothing of the pool, so the next
    // real turn must fit into what is left as it is.
    ++fallbacks_;
    return std::string("{}");
  }
  const double start = options_.clock();
  const lux::PlayerAction action = agent_->Act(*game_, player);
  const double took = options_.clock() - start;
  slowest_recent_seconds_ = std::max(took, slowest_recent_seconds_ * 0.9);
  return lux::PlayerActionToJson(action, phase).dump();
}

std::string KitInputLine(const lux::Game& game, int player,
                         double remaining_overage_seconds,
                         Json& previous_full) {
  const lux::State& s = game.state();
  Json full = lux::FullObservation(s);
  Json line = Json::object();
  if (s.env_steps == 0) {
    line["obs"] = full;
  } else {
    line["obs"] = lux::ChangeObservation(s, previous_full);
  }
  previous_full = std::move(full);
  line["step"] = s.env_steps;
  // An int until the agent has gone over its budget, as the runner sends it.
  if (remaining_overage_seconds == std::floor(remaining_overage_seconds)) {
    line["remainingOverageTime"] =
        static_cast<int64_t>(remaining_overage_seconds);
  } else {
    line["remainingOverageTime"] = remaining_overage_seconds;
  }
  line["player"] = PlayerName(player);
  // The runner sends player_1's reward to both (its bug, kept).
  line["reward"] =
      s.real_env_steps() >= 1 ? static_cast<double>(game.LichenScores()[1])
                              : 0.0;
  line["info"] = Json::object();
  if (s.env_steps == 0) {
    line["info"]["env_cfg"] = Json::parse(lux::EnvConfigToJson(s.config));
  }
  return line.dump();
}

ExternalAgent::ExternalAgent(ExternalAgentOptions options)
    : options_(std::move(options)),
      name_(options_.name.empty() ? options_.command : options_.name) {
  // A write to an agent that exited must be an error, not the end of us.
  static std::once_flag ignore_sigpipe;
  std::call_once(ignore_sigpipe, [] { signal(SIGPIPE, SIG_IGN); });
}

ExternalAgent::~ExternalAgent() { Stop(); }

absl::Status ExternalAgent::Start() {
  int in_pipe[2], out_pipe[2];
  if (pipe2(in_pipe, O_CLOEXEC) != 0) {
    return absl::InternalError(absl::StrCat("pipe: ", std::strerror(errno)));
  }
  if (pipe2(out_pipe, O_CLOEXEC) != 0) {
    close(in_pipe[0]);
    close(in_pipe[1]);
    return absl::InternalError(absl::StrCat("pipe: ", std::strerror(errno)));
  }
  const pid_t parent = getpid();
  const pid_t pid = fork();
  if (pid < 0) {
    for (int fd : {in_pipe[0], in_pipe[1], out_pipe[0], out_pipe[1]}) close(fd);
    return absl::InternalError(absl::StrCat("fork: ", std::strerror(errno)));
  }
  if (pid == 0) {
    // Only async-signal-safe calls until exec (the parent may have threads).
    setpgid(0, 0);
    prctl(PR_SET_PDEATHSIG, SIGKILL);
    signal(SIGPIPE, SIG_DFL);  // ours is ignored; the agent gets the default
    if (getppid() != parent) _exit(127);
    dup2(in_pipe[0], STDIN_FILENO);
    dup2(out_pipe[1], STDOUT_FILENO);
    execl("/bin/sh", "sh", "-c", options_.command.c_str(),
          static_cast<char*>(nullptr));
    _exit(127);
  }
  close(in_pipe[0]);
  close(out_pipe[1]);
  pid_ = pid;
  to_child_ = in_pipe[1];
  from_child_ = out_pipe[0];
  for (int fd : {to_child_, from_child_}) {
    fcntl(fd, F_SETFL, fcntl(fd, F_GETFL) | O_NONBLOCK);
  }
  pending_.clear();
  return absl::OkStatus();
}

void ExternalAgent::Stop() {
  if (to_child_ >= 0) close(to_child_);
  if (from_child_ >= 0) close(from_child_);
  to_child_ = from_child_ = -1;
  if (pid_ > 0) {
    // Like the runner: no goodbye, the whole process group is killed.
    kill(-pid_, SIGKILL);
    kill(pid_, SIGKILL);
    int status = 0;
    while (waitpid(pid_, &status, 0) < 0 && errno == EINTR) {
    }
    pid_ = -1;
  }
}

absl::StatusOr<std::string> ExternalAgent::Exchange(const std::string& line,
                                                    double deadline_seconds) {
  const auto wait_for = [&](int fd, short events) -> absl::Status {
    while (true) {
      const double left = deadline_seconds - util::MonotonicSeconds();
      if (left <= 0) return absl::DeadlineExceededError("timed out");
      pollfd p{fd, events, 0};
      const int n = poll(&p, 1, static_cast<int>(std::ceil(left * 1000)));
      if (n > 0) return absl::OkStatus();
      if (n < 0 && errno != EINTR) {
        return absl::InternalError(absl::StrCat("poll: ", std::strerror(errno)));
      }
    }
  };
  size_t written = 0;
  while (written < line.size()) {
    const ssize_t n =
        write(to_child_, line.data() + written, line.size() - written);
    if (n > 0) {
      written += static_cast<size_t>(n);
      continue;
    }
    if (n < 0 && errno == EINTR) continue;
    if (n < 0 && errno == EAGAIN) {
      absl::Status ready = wait_for(to_child_, POLLOUT);
      if (!ready.ok()) return ready;
      continue;
    }
    return absl::UnavailableError("the agent closed its input (it exited)");
  }
  while (true) {
    const size_t newline = pending_.find('\n');
    if (newline != std::string::npos) {
      if (newline > kMaxLineBytes) break;
      std::string answer = pending_.substr(0, newline);
      pending_.erase(0, newline + 1);
      return answer;
    }
    if (pending_.size() > kMaxLineBytes) break;
    char buffer[65536];
    const ssize_t n = read(from_child_, buffer, sizeof(buffer));
    if (n > 0) {
      pending_.append(buffer, static_cast<size_t>(n));
      continue;
    }
    if (n == 0) return absl::UnavailableError("the agent exited (end of its output)");
    if (errno == EINTR) continue;
    if (errno != EAGAIN) {
      return absl::InternalError(absl::StrCat("read: ", std::strerror(errno)));
    }
    absl::Status ready = wait_for(from_child_, POLLIN);
    if (!ready.ok()) return ready;
  }
  return absl::ResourceExhaustedError(
      absl::StrCat("the answer line is longer than ", kMaxLineBytes, " bytes"));
}

lux::PlayerAction ExternalAgent::Act(const lux::Game& game, int player) {
  // A null action: the engine fails the agent (JointActionFromJson of a
  // missing player).
  const auto failed_action = [&] {
    return (*lux::JointActionFromJson(Json::object(), game.phase(),
                                      game.config()))[player];
  };
  if (game.state().env_steps == 0) {
    Stop();
    overage_ = options_.overage_seconds;
    failed_ = false;
    last_error_.clear();
    previous_full_ = Json();
    absl::Status started = Start();
    if (!started.ok()) {
      failed_ = true;
      last_error_ = std::string(started.message());
    }
  }
  if (failed_) return failed_action();
  // Timed from before the line is made, as the runner does.
  const double start = util::MonotonicSeconds();
  const std::string line =
      KitInputLine(game, player, overage_, previous_full_) + "\n";
  absl::StatusOr<std::string> answer =
      Exchange(line, start + options_.turn_seconds + overage_);
  const double took = util::MonotonicSeconds() - start;
  overage_ -= std::max(0.0, took - options_.turn_seconds);
  const std::string where =
      absl::StrCat(name_, " (", PlayerName(player), ", step ",
                   game.state().env_steps, "): ");
  if (!answer.ok() || overage_ <= 0) {
    failed_ = true;
    last_error_ =
        absl::StrCat(where, answer.ok() ? "its overage time ran out"
                                        : std::string(answer.status().message()));
    return failed_action();
  }
  Json parsed = Json::parse(*answer, nullptr, /*allow_exceptions=*/false);
  if (parsed.is_discarded() || !parsed.is_object()) {
    failed_ = true;
    last_error_ = absl::StrCat(where, "cannot parse action '",
                               answer->substr(0, 200), "'");
    return failed_action();
  }
  Json joint = Json::object();
  joint[PlayerName(player)] = std::move(parsed);
  return (*lux::JointActionFromJson(joint, game.phase(), game.config()))[player];
}

}  // namespace luxrl::agents
