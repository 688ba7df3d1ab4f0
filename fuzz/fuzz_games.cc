#include "fuzz/fuzz_games.h"

#include <memory>

#include "common/agents/scripted_agent.h"
#include "common/lux/mapgen.h"
#include "common/util/check.h"

namespace luxrl::fuzz {

const FuzzGames& Games() {
  static const FuzzGames* const games = [] {
    absl::StatusOr<lux::Game> made = lux::ResetGame(lux::EnvConfig(), 42);
    LUXRL_CHECK(made.ok());
    lux::Game game = *made;
    const lux::Game bid = game;
    std::unique_ptr<agents::Agent> a = *agents::MakeScriptedAgent("ice_miner", 1);
    std::unique_ptr<agents::Agent> b = *agents::MakeScriptedAgent("ice_miner", 2);
    const auto step = [&] {
      lux::JointAction actions = {a->Act(game, 0), b->Act(game, 1)};
      game.Step(actions);
    };
    step();  // the bid
    const lux::Game placement = game;
    while (game.phase() != lux::Phase::kMain) step();
    for (int turn = 0; turn < 20; ++turn) step();
    LUXRL_CHECK(!game.done());
    return new FuzzGames{bid, placement, game};
  }();
  return *games;
}

}  // namespace luxrl::fuzz
