// The Lux AI S2 kit protocol (docs/kit-protocol-and-replays.md §1-§5), both
// ends of it:
//
//   KitSession     the agent's end: reads the runner's input lines (full
//                  observation at step 0, deltas after), keeps the game in
//                  step with them (rebuilt from the observation every turn),
//                  asks an Agent and writes the answer line. Watches the
//                  per-turn time budget: when the agent's recent turns would
//                  not fit in what is left (3 s + the overage pool), it
//                  answers a cheap action instead of timing out.
//   ExternalAgent  the runner's end, as an Agent: starts a command (through
//                  /bin/sh), sends it one line per engine step as the
//                  official runner does and reads one line back with the
//                  runner's time rules and 128 KiB limit. An answer that
//                  cannot be read or parsed is a null action (the agent
//                  fails, as under the runner). The process gets SIGKILL
//                  when its game ends, as under the runner.
//
// Thread-safety: one thread per object. An ExternalAgent's process is also
// killed when the thread that started it (its first Act of a game) exits
// (PR_SET_PDEATHSIG follows the thread): keep an agent on one thread.
#ifndef LUXRL_COMMON_AGENTS_KIT_PROTOCOL_H_
#define LUXRL_COMMON_AGENTS_KIT_PROTOCOL_H_

#include <sys/types.h>

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>

#include <nlohmann/json.hpp>

#include "absl/status/statusor.h"
#include "common/agents/scripted_agent.h"
#include "common/lux/config.h"
#include "common/lux/game.h"

namespace luxrl::agents {

// The runner's limits (luxai_runner v2.1.9).
inline constexpr double kTurnSeconds = 3.0;
inline constexpr double kOverageSeconds = 60.0;
inline constexpr size_t kMaxLineBytes = 131072;

struct KitSessionOptions {
  // Kept back from the budget for parsing, writing and the pipe.
  double safety_seconds = 0.5;
  // Seconds on a monotonic clock; empty = util::MonotonicSeconds (tests
  // inject their own).
  std::function<double()> clock;
};

class KitSession {
 public:
  // `agent` plays whichever player the input lines name.
  KitSession(std::unique_ptr<Agent> agent, KitSessionOptions options = {});

  // The answer line (without '\n') to one input line. Errors for a line that
  // is not the protocol's (not JSON, missing keys, a delta before the full
  // observation, an observation the engine cannot load); the caller answers
  // "{}" then, which the runner takes as a no-op in every phase but the bid.
  absl::StatusOr<std::string> Answer(std::string_view line);

  // The game as rebuilt from the last observation (valid after a successful
  // Answer).
  const lux::Game* game() const { return game_.get(); }
  // Turns answered with the cheap action because of the time budget.
  int fallbacks() const { return fallbacks_; }

 private:
  std::unique_ptr<Agent> agent_;
  KitSessionOptions options_;
  lux::EnvConfig config_;
  nlohmann::ordered_json full_;  // the last full observation
  bool started_ = false;
  std::unique_ptr<lux::Game> game_;
  double slowest_recent_seconds_ = 0;  // decays, so one slow turn is forgiven
  int fallbacks_ = 0;
};

// The input line the runner sends `player` at the game's current step:
// {"obs", "step", "remainingOverageTime", "player", "reward", "info"}, the
// full observation at step 0 (with info.env_cfg), else the delta against
// `previous_full` (which it replaces with the new full observation).
std::string KitInputLine(const lux::Game& game, int player,
                         double remaining_overage_seconds,
                         nlohmann::ordered_json& previous_full);

struct ExternalAgentOptions {
  std::string command;  // run with /bin/sh -c, stdout and stdin piped
  std::string name;     // empty: the command
  double turn_seconds = kTurnSeconds;
  double overage_seconds = kOverageSeconds;
};

class ExternalAgent : public Agent {
 public:
  explicit ExternalAgent(ExternalAgentOptions options);
  ~ExternalAgent() override;
  ExternalAgent(const ExternalAgent&) = delete;
  ExternalAgent& operator=(const ExternalAgent&) = delete;

  const std::string& name() const override { return name_; }
  // Starts the process at step 0 (a new one for every game), then exchanges
  // one line. A failure is a null action (see last_error()).
  lux::PlayerAction Act(const lux::Game& game, int player) override;

  // Why the last failed exchange failed ("" when none has): the process
  // could not start, exited, timed out, sent an over-long line or a line
  // that is not a JSON object.
  const std::string& last_error() const { return last_error_; }
  double remaining_overage_seconds() const { return overage_; }

 private:
  absl::Status Start();
  void Stop();
  absl::StatusOr<std::string> Exchange(const std::string& line,
                                       double deadline_seconds);

  ExternalAgentOptions options_;
  std::string name_;
  pid_t pid_ = -1;
  int to_child_ = -1;
  int from_child_ = -1;
  std::string pending_;  // bytes read past the last answer line
  nlohmann::ordered_json previous_full_;
  double overage_ = 0;
  bool failed_ = false;
  std::string last_error_;
};

}  // namespace luxrl::agents

#endif  // LUXRL_COMMON_AGENTS_KIT_PROTOCOL_H_
