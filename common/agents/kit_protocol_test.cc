#include "common/agents/kit_protocol.h"

#include <memory>
#include <string>
#include <utility>

#include <nlohmann/json.hpp>

#include "common/agents/match.h"
#include "common/lux/action_json.h"
#include "common/lux/mapgen.h"
#include "common/lux/obs_json.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::agents {
namespace {

using Json = nlohmann::ordered_json;
using ::testing::HasSubstr;

// An agent behind the protocol without a process: the runner's input lines
// (KitInputLine) go to a KitSession, its answer lines are parsed as the
// runner parses them.
class ThroughTheProtocol : public Agent {
 public:
  explicit ThroughTheProtocol(std::unique_ptr<Agent> agent)
      : name_(agent->name()), session_(std::move(agent)) {}
  const std::string& name() const override { return name_; }
  lux::PlayerAction Act(const lux::Game& game, int player) override {
    const std::string line =
        KitInputLine(game, player, kOverageSeconds, previous_full_);
    absl::StatusOr<std::string> answer = session_.Answer(line);
    EXPECT_OK(answer.status()) << "step " << game.state().env_steps;
    if (!answer.ok()) return {};
    // The session's game is the engine's, rebuilt from the observations.
    EXPECT_EQ(Json(lux::FullObservation(session_.game()->state())),
              Json(lux::FullObservation(game.state())));
    Json joint = Json::object();
    joint[player == 0 ? "player_0" : "player_1"] = Json::parse(*answer);
    return (*lux::JointActionFromJson(joint, game.phase(), game.config()))
        [player];
  }

 private:
  std::string name_;
  KitSession session_;
  Json previous_full_;
};

struct Played {
  GameOutcome outcome;
  Json actions;
};

Played Play(int64_t seed, Agent& a, Agent& b) {
  Json replay;
  absl::StatusOr<GameOutcome> o = PlayGame(lux::EnvConfig(), seed, a, b, &replay);
  EXPECT_OK(o.status());
  return {o.ok() ? *o : GameOutcome(), replay["actions"]};
}

// A game played through the protocol (both players) is the game played in
// process: the same actions at every step, the same end.
TEST(KitProtocolTest, GameThroughTheProtocolEqualsTheGameInProcess) {
  for (const auto& [first, second] :
       {std::pair<const char*, const char*>{"ice_miner", "random"},
        {"random", "idle"}}) {
    SCOPED_TRACE(absl::StrCat(first, " vs ", second));
    std::unique_ptr<Agent> a = *MakeScriptedAgent(first, 5);
    std::unique_ptr<Agent> b = *MakeScriptedAgent(second, 6);
    const Played in_process = Play(17, *a, *b);
    ThroughTheProtocol pa(*MakeScriptedAgent(first, 5));
    ThroughTheProtocol pb(*MakeScriptedAgent(second, 6));
    const Played through = Play(17, pa, pb);
    EXPECT_EQ(through.outcome.turns, in_process.outcome.turns);
    EXPECT_EQ(through.outcome.rewards, in_process.outcome.rewards);
    EXPECT_EQ(through.outcome.lichen, in_process.outcome.lichen);
    ASSERT_EQ(through.actions.size(), in_process.actions.size());
    for (size_t k = 0; k < through.actions.size(); ++k) {
      ASSERT_EQ(through.actions[k], in_process.actions[k]) << "step " << k;
    }
    EXPECT_GT(in_process.outcome.turns, 50);
  }
}

// The runner's line: keys in its order, the full observation with env_cfg at
// step 0, deltas after, the overage an int until it is spent, player_1's
// reward for both.
TEST(KitProtocolTest, InputLinesHaveTheRunnersShape) {
  ASSERT_OK_AND_ASSIGN(lux::Game game, lux::ResetGame(lux::EnvConfig(), 42));
  Json previous;
  const Json first = Json::parse(KitInputLine(game, 0, 60, previous));
  std::vector<std::string> keys;
  for (const auto& [key, value] : first.items()) keys.push_back(key);
  EXPECT_EQ(keys, (std::vector<std::string>{"obs", "step",
                                            "remainingOverageTime", "player",
                                            "reward", "info"}));
  EXPECT_EQ(first["step"], 0);
  EXPECT_TRUE(first["remainingOverageTime"].is_number_integer());
  EXPECT_EQ(first["player"], "player_0");
  EXPECT_EQ(first["obs"], lux::FullObservation(game.state()));
  EXPECT_EQ(first["info"]["env_cfg"]["map_size"], 48);
  EXPECT_EQ(previous, first["obs"]);
  lux::JointAction bids = {lux::MakeBid(0, 0), lux::MakeBid(1, 0)};
  game.Step(bids);
  const Json second = Json::parse(KitInputLine(game, 1, 58.5, previous));
  EXPECT_EQ(second["step"], 1);
  EXPECT_EQ(second["remainingOverageTime"], 58.5);
  EXPECT_EQ(second["player"], "player_1");
  EXPECT_EQ(second["info"], Json::object());
  EXPECT_FALSE(second["obs"]["board"].contains("ice"));
  EXPECT_TRUE(second["obs"]["board"]["rubble"].is_object());
}

TEST(KitSessionTest, RefusesLinesThatAreNotTheProtocols) {
  KitSession session(*MakeScriptedAgent("idle", 1));
  EXPECT_THAT(session.Answer("not json").status(),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(session.Answer("[1, 2]").status(),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(session.Answer(R"({"step": 0, "player": "player_0"})").status(),
              StatusIs(absl::StatusCode::kInvalidArgument));
  ASSERT_OK_AND_ASSIGN(lux::Game game, lux::ResetGame(lux::EnvConfig(), 3));
  Json previous;
  Json line = Json::parse(KitInputLine(game, 0, 60, previous));
  line["player"] = "player_7";
  EXPECT_THAT(session.Answer(line.dump()).status(),
              StatusIs(absl::StatusCode::kInvalidArgument));
  // A delta before the full observation.
  line["player"] = "player_0";
  line["step"] = 1;
  EXPECT_THAT(session.Answer(line.dump()).status(),
              StatusIs(absl::StatusCode::kFailedPrecondition));
  // The step must match the observation's.
  line["step"] = 0;
  line["obs"]["real_env_steps"] = -5;
  EXPECT_FALSE(session.Answer(line.dump()).ok());
}

// With no time left (the budget, 3 s + the pool - the safety margin, below
// what the agent took), main-phase turns are answered with {}; bid and
// placement are always played.
TEST(KitSessionTest, AnswersACheapActionWhenTheBudgetIsSpent) {
  const auto first_main_turns = [](double overage, int* fallbacks) {
    lux::Game game = *lux::ResetGame(lux::EnvConfig(), 8);
    KitSession session(*MakeScriptedAgent("ice_miner", 1));
    std::unique_ptr<Agent> other = *MakeScriptedAgent("idle", 2);
    Json previous;
    std::vector<std::string> answers;
    while (!game.done() && answers.size() < 3) {
      absl::StatusOr<std::string> answer =
          session.Answer(KitInputLine(game, 0, overage, previous));
      EXPECT_OK(answer.status());
      if (!answer.ok()) break;
      if (game.phase() == lux::Phase::kMain) answers.push_back(*answer);
      if (game.phase() == lux::Phase::kBid) {
        EXPECT_THAT(*answer, HasSubstr("faction"));
      }
      Json joint = {{"player_0", Json::parse(*answer)}};
      lux::JointAction actions =
          *lux::JointActionFromJson(joint, game.phase(), game.config());
      actions[1] = other->Act(game, 1);
      game.Step(actions);
    }
    *fallbacks = session.fallbacks();
    return answers;
  };
  int fallbacks = -1;
  const std::vector<std::string> in_time = first_main_turns(60, &fallbacks);
  ASSERT_EQ(in_time.size(), 3u);
  EXPECT_NE(in_time[0], "{}");  // ice_miner builds its heavies
  EXPECT_EQ(fallbacks, 0);
  const std::vector<std::string> no_time = first_main_turns(-3, &fallbacks);
  EXPECT_EQ(no_time, std::vector<std::string>(3, "{}"));
  EXPECT_EQ(fallbacks, 3);
}

// An agent slower than what is left (3.5 s a turn, 0.4 s of pool: a budget
// of 2.9 s) is never asked in the main phase, also not after many cheap
// turns (the estimate does not decay while it is not measured); with the
// pool full it plays every turn.
TEST(KitSessionTest, ASlowAgentIsNotAskedAgainWhileItCannotFit) {
  double now = 0;
  class Slow : public Agent {
   public:
    Slow(std::unique_ptr<Agent> inner, double* now)
        : inner_(std::move(inner)), now_(now) {}
    const std::string& name() const override { return inner_->name(); }
    lux::PlayerAction Act(const lux::Game& game, int player) override {
      *now_ += 3.5;
      ++calls;
      return inner_->Act(game, player);
    }
    int calls = 0;

   private:
    std::unique_ptr<Agent> inner_;
    double* now_;
  };
  for (const double pool : {0.4, 60.0}) {
    SCOPED_TRACE(pool);
    auto slow = std::make_unique<Slow>(*MakeScriptedAgent("ice_miner", 1), &now);
    Slow* agent = slow.get();
    KitSessionOptions options;
    options.clock = [&now] { return now; };
    KitSession session(std::move(slow), options);
    lux::Game game = *lux::ResetGame(lux::EnvConfig(), 8);
    std::unique_ptr<Agent> other = *MakeScriptedAgent("idle", 2);
    Json previous;
    int main_turns = 0;
    while (!game.done() && main_turns < 30) {
      if (game.phase() == lux::Phase::kMain) ++main_turns;
      ASSERT_OK_AND_ASSIGN(std::string answer,
                           session.Answer(KitInputLine(game, 0, pool, previous)));
      Json joint = {{"player_0", Json::parse(answer)}};
      lux::JointAction actions =
          *lux::JointActionFromJson(joint, game.phase(), game.config());
      actions[1] = other->Act(game, 1);
      game.Step(actions);
    }
    const int setup_turns = 1 + 2 * game.state().board.factories_per_team;
    if (pool < 1) {
      EXPECT_EQ(agent->calls, setup_turns);  // bid and placement only
      EXPECT_EQ(session.fallbacks(), 30);
    } else {
      EXPECT_EQ(agent->calls, setup_turns + 30);
      EXPECT_EQ(session.fallbacks(), 0);
    }
  }
}

// Agents that break the protocol fail as under the runner: the game ends
// after that step with -1000 for them, and the agent says why.
TEST(ExternalAgentTest, ProtocolBreachesFailTheAgent) {
  struct Case {
    const char* command;
    const char* error;
    double turn_seconds;  // generous, but for the case that must time out
  };
  for (const Case& c : {
           Case{"exit 3", "exited", 10},
           Case{"while read l; do echo '[]'; done", "cannot parse action '[]'",
                10},
           Case{"while read l; do echo 'hello'; done", "cannot parse action",
                10},
           Case{"cat > /dev/null", "timed out", 0.2},
           Case{"head -c 200000 /dev/zero | tr '\\0' x; cat > /dev/null",
                "longer than 131072 bytes", 10},
           Case{"/nonexistent/agent", "exited", 10},
       }) {
    SCOPED_TRACE(c.command);
    ExternalAgentOptions o;
    o.command = c.command;
    o.turn_seconds = c.turn_seconds;
    o.overage_seconds = 0.3;
    ExternalAgent bad(o);
    std::unique_ptr<Agent> idle = *MakeScriptedAgent("idle", 1);
    ASSERT_OK_AND_ASSIGN(GameOutcome outcome,
                         PlayGame(lux::EnvConfig(), 4, bad, *idle));
    EXPECT_TRUE(outcome.failed[0]);
    EXPECT_FALSE(outcome.failed[1]);
    EXPECT_EQ(outcome.rewards[0], -1000);
    EXPECT_EQ(outcome.winner, 1);
    EXPECT_THAT(bad.last_error(), HasSubstr(c.error));
    EXPECT_THAT(bad.last_error(), HasSubstr("step 0"));
  }
}

// A slow agent spends its overage pool; the next line says what is left.
TEST(ExternalAgentTest, SlowAnswersSpendTheOveragePool) {
  ExternalAgentOptions o;
  o.command =
      "read l; echo '{\"faction\": \"AlphaStrike\", \"bid\": 0}'; "
      "read l; sleep 1.6; echo '{}'; cat > /dev/null";
  o.turn_seconds = 1;
  o.overage_seconds = 5;
  ExternalAgent slow(o);
  ASSERT_OK_AND_ASSIGN(lux::Game game, lux::ResetGame(lux::EnvConfig(), 4));
  slow.Act(game, 0);
  EXPECT_EQ(slow.last_error(), "");
  // The quick answer spent nothing (a loaded machine may take some of it).
  EXPECT_GT(slow.remaining_overage_seconds(), 4.5);
  lux::JointAction bids = {lux::MakeBid(0, 0), lux::MakeBid(1, 0)};
  game.Step(bids);
  slow.Act(game, 0);
  EXPECT_EQ(slow.last_error(), "");
  // 1.6 s for a 1 s turn: at least 0.6 s of the pool spent.
  EXPECT_LT(slow.remaining_overage_seconds(), 4.45);
  EXPECT_GT(slow.remaining_overage_seconds(), 0);
}

}  // namespace
}  // namespace luxrl::agents
