#include "common/lux/testing/state_builder.h"

#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>

#include "absl/status/statusor.h"
#include "common/util/check.h"

namespace luxrl::lux::testing {

StateBuilder::StateBuilder(int size, int turn, int factories_per_team) {
  state_.config.map_size = size;
  state_.board = Board::Empty(size, factories_per_team);
  state_.env_steps = 2 * factories_per_team + 1 + turn;
  for (int p = 0; p < kNumPlayers; ++p) {
    state_.teams[p].exists = true;
    state_.teams[p].team_id = p;
    state_.teams[p].faction = p;
  }
}

int32_t StateBuilder::AddFactory(int team, int x, int y, const Cargo& cargo,
                                 int power) {
  LUXRL_CHECK(team >= 0 && team < kNumPlayers);
  Factory f;
  f.id = state_.global_id++;
  f.team = team;
  f.pos = {x, y};
  f.power = power;
  f.cargo = cargo;
  for (int dx = -1; dx <= 1; ++dx) {
    for (int dy = -1; dy <= 1; ++dy) {
      const int t = Cell(x + dx, y + dy);
      state_.board.factory_occupancy[t] = f.id;
      state_.board.rubble[t] = 0;
    }
  }
  state_.teams[team].factory_strains.push_back(f.id);
  state_.factories[team].push_back(std::move(f));
  return state_.factories[team].back().id;
}

int32_t StateBuilder::AddUnit(int team, UnitType type, int x, int y, int power,
                              std::vector<UnitAction> queue,
                              const Cargo& cargo) {
  LUXRL_CHECK(team >= 0 && team < kNumPlayers);
  Cell(x, y);
  Unit u;
  u.id = state_.global_id++;
  u.team = team;
  u.type = type;
  u.pos = {x, y};
  u.power = power;
  u.cargo = cargo;
  u.action_queue = std::move(queue);
  state_.units[team].push_back(std::move(u));
  return state_.units[team].back().id;
}

void StateBuilder::SetRubble(int x, int y, int rubble) {
  state_.board.rubble[Cell(x, y)] = rubble;
}

void StateBuilder::SetIce(int x, int y) { state_.board.ice[Cell(x, y)] = 1; }

void StateBuilder::SetOre(int x, int y) { state_.board.ore[Cell(x, y)] = 1; }

void StateBuilder::SetLichen(int x, int y, int amount, int32_t strain) {
  const int t = Cell(x, y);
  state_.board.lichen[t] = amount;
  state_.board.lichen_strains[t] = strain;
}

Game StateBuilder::Build() const {
  absl::StatusOr<Game> game = Game::FromState(state_);
  if (!game.ok()) {
    std::fprintf(stderr, "StateBuilder::Build: invalid state: %s\n",
                 game.status().ToString().c_str());
    std::abort();
  }
  return *std::move(game);
}

int StateBuilder::Cell(int x, int y) const {
  LUXRL_CHECK(state_.board.OnMap(x, y));
  return state_.board.Index(x, y);
}

}  // namespace luxrl::lux::testing
