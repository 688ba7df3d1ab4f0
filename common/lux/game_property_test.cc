// Property tests of the Lux engine on many random games: state invariants after
// every step, determinism (same seed, copied games, games rebuilt from
// observations), typed and JSON actions agreeing, and malformed inputs never
// crashing while out-of-space actions fail the agent.
//
// Environment variables:
//   LUXRL_PROPERTY_GAMES  number of random games of the main invariant test
//   (default 40); the
//                         other tests scale with it. Lower it for slow
//                         (sanitizer) builds.
//   LUXRL_PROPERTY_SEED   base seed (default 0); failure messages name the seed
//   of the game.

#include <algorithm>
#include <cstdint>
#include <cstdlib>
#include <iostream>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <string>
#include <vector>

#include "absl/strings/str_cat.h"
#include "common/lux/action.h"
#include "common/lux/action_json.h"
#include "common/lux/config.h"
#include "common/lux/game.h"
#include "common/lux/obs_json.h"
#include "common/lux/state.h"
#include "common/lux/testing/random_game.h"
#include "common/util/check.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::lux {
namespace {

namespace lt = ::luxrl::lux::testing;
using Json = nlohmann::ordered_json;

// ---------------------------------------------------------------------------------------------
// Parameters.

int64_t EnvInt(const char* name, int64_t default_value) {
  const char* v = std::getenv(name);
  if (v == nullptr || *v == '\0') return default_value;
  return std::strtoll(v, nullptr, 10);
}

int NumGames() {
  return static_cast<int>(
      std::max<int64_t>(1, EnvInt("LUXRL_PROPERTY_GAMES", 40)));
}
// `count` at the default of 40 games, scaled with LUXRL_PROPERTY_GAMES (at
// least 1).
int Scaled(int count) { return std::max(1, count * NumGames() / 40); }
uint64_t BaseSeed() {
  return static_cast<uint64_t>(EnvInt("LUXRL_PROPERTY_SEED", 0));
}

// The seed of game `i` of test `salt`.
uint64_t GameSeed(uint64_t salt, int i) {
  return BaseSeed() * 1000003ull + salt * 7919ull + static_cast<uint64_t>(i);
}

// A config with a random map size and episode length, sometimes with other
// bounds.
EnvConfig RandomConfig(uint64_t seed) {
  std::mt19937_64 rng(seed ^ 0xC0FFEEull);
  EnvConfig c;
  static const int kSizes[] = {48, 48, 48, 48, 32, 32, 24, 64};
  c.map_size = kSizes[lt::UniformInt(rng, 0, 7)];
  static const int kLengths[] = {1000, 1000, 500, 300};
  c.max_episode_length = kLengths[lt::UniformInt(rng, 0, 3)];
  if (lt::Chance(rng, 0.1))
    c.unit_action_queue_size = static_cast<int>(lt::UniformInt(rng, 1, 8));
  if (lt::Chance(rng, 0.1))
    c.max_transfer_amount = static_cast<int>(lt::UniformInt(rng, 50, 500));
  if (lt::Chance(rng, 0.1)) {
    c.min_factories = static_cast<int>(lt::UniformInt(rng, 1, 3));
    c.max_factories =
        c.min_factories + static_cast<int>(lt::UniformInt(rng, 0, 3));
  }
  return c;
}

// A policy that mostly mines ice and brings it home, so that games tend to run
// long.
lt::PolicyOptions SurvivalOptions() {
  lt::PolicyOptions o;
  o.goal_directed_prob = 0.9;
  o.factory_action_prob = 0.05;
  return o;
}

Game NewGame(const EnvConfig& config, uint64_t seed) {
  absl::StatusOr<Game> game =
      Game::FromBoard(config, lt::RandomBoard(config, seed));
  LUXRL_CHECK(game.ok());
  return *std::move(game);
}

std::string Describe(uint64_t seed, const State& s) {
  return absl::StrCat("seed ", seed, ", env_steps ", s.env_steps, " (map ",
                      s.config.map_size, ")");
}

// ---------------------------------------------------------------------------------------------
// Invariants.

class Violations {
 public:
  void Add(const std::string& what) {
    if (list_.size() < 20) list_.push_back(what);
  }
  bool empty() const { return list_.empty(); }
  std::string ToString() const {
    std::string out;
    for (const std::string& s : list_) absl::StrAppend(&out, "\n  ", s);
    return out;
  }

 private:
  std::vector<std::string> list_;
};

int64_t OwnLichen(const State& s, int p) {
  const Board& b = s.board;
  const std::vector<int32_t>& strains = s.teams[p].factory_strains;
  int64_t sum = 0;
  for (int t = 0; t < b.NumCells(); ++t) {
    if (b.lichen_strains[t] >= 0 &&
        std::find(strains.begin(), strains.end(), b.lichen_strains[t]) !=
            strains.end()) {
      sum += b.lichen[t];
    }
  }
  return sum;
}

// Records `msg` in `v` when `cond` is false; `msg` is only built on failure.
#define INVARIANT(v, cond, msg) \
  do {                          \
    if (!(cond)) (v).Add(msg);  \
  } while (false)

// Invariants of any state between steps.
void CheckState(const Game& game, Violations& v) {
  const State& s = game.state();
  const Board& b = s.board;
  const EnvConfig& c = s.config;
  const int n = b.NumCells();
  INVARIANT(v, b.size == c.map_size, "board size != map_size");
  for (const auto* grid : {&b.rubble, &b.ice, &b.ore, &b.lichen,
                           &b.lichen_strains, &b.factory_occupancy}) {
    INVARIANT(v, static_cast<int>(grid->size()) == n,
              "board grid of the wrong size");
  }
  INVARIANT(v, static_cast<int>(b.valid_spawns_mask.size()) == n,
            "spawn mask of the wrong size");
  if (!v.empty()) return;

  // Ids: unique across units and factories of both teams, below global_id,
  // ascending per list.
  std::vector<int> id_uses(std::max(0, s.global_id), 0);
  auto use_id = [&](int32_t id, const char* what) {
    INVARIANT(v, id >= 0 && id < s.global_id,
              absl::StrCat(what, " id ", id, " outside [0, global_id ",
                           s.global_id, ")"));
    if (id >= 0 && id < s.global_id) {
      INVARIANT(v, ++id_uses[id] == 1, absl::StrCat("id ", id, " used twice"));
    }
  };
  std::vector<int32_t> unit_at(n, -1);
  std::vector<int32_t> expected_occupancy(n, -1);
  std::vector<uint8_t> strain_known(std::max(0, s.global_id), 0);
  for (int p = 0; p < kNumPlayers; ++p) {
    for (int32_t st : s.teams[p].factory_strains) {
      INVARIANT(v, st >= 0 && st < s.global_id,
                absl::StrCat("strain ", st, " out of range"));
      if (st >= 0 && st < s.global_id) strain_known[st] = 1;
    }
  }
  for (int p = 0; p < kNumPlayers; ++p) {
    const std::vector<Unit>& units = s.units[p];
    for (size_t i = 0; i < units.size(); ++i) {
      const Unit& u = units[i];
      const UnitConfig& uc = c.Robot(u.type);
      const std::string name = absl::StrCat("unit_", u.id, " of player ", p);
      use_id(u.id, "unit");
      if (i > 0)
        INVARIANT(v, units[i - 1].id < u.id, name + " breaks creation order");
      INVARIANT(v, u.team == p, name + " has the wrong team");
      INVARIANT(v, u.type == UnitType::kLight || u.type == UnitType::kHeavy,
                name + " bad type");
      INVARIANT(v, b.OnMap(u.pos.x, u.pos.y), name + " is off the map");
      if (!b.OnMap(u.pos.x, u.pos.y)) continue;
      const int t = b.Index(u.pos);
      INVARIANT(v, unit_at[t] == -1,
                absl::StrCat(name, " shares tile ", u.pos.x, ",", u.pos.y,
                             " with unit_", unit_at[t]));
      unit_at[t] = u.id;
      INVARIANT(v, u.power >= 0, absl::StrCat(name, " has power ", u.power));
      INVARIANT(v, u.power <= uc.battery_capacity,
                absl::StrCat(name, " has power ", u.power, " > battery ",
                             uc.battery_capacity));
      for (int x : {u.cargo.ice, u.cargo.ore, u.cargo.water, u.cargo.metal}) {
        INVARIANT(v, x >= 0 && x <= uc.cargo_space,
                  absl::StrCat(name, " has cargo ", x));
      }
      INVARIANT(
          v,
          static_cast<int>(u.action_queue.size()) <= c.unit_action_queue_size,
          absl::StrCat(name, " has a queue of ", u.action_queue.size()));
      INVARIANT(v, game.FindUnit(p, u.id) == &u,
                name + " not found by FindUnit");
      INVARIANT(v, game.FindUnit(1 - p, u.id) == nullptr,
                name + " found for the other player");
      INVARIANT(v, game.FindFactory(p, u.id) == nullptr,
                name + " found as a factory");
      INVARIANT(v, game.UnitAt(u.pos.x, u.pos.y) == &u,
                name + " not found by UnitAt");
    }
    const std::vector<Factory>& factories = s.factories[p];
    for (size_t i = 0; i < factories.size(); ++i) {
      const Factory& f = factories[i];
      const std::string name = absl::StrCat("factory_", f.id, " of player ", p);
      use_id(f.id, "factory");
      if (i > 0)
        INVARIANT(v, factories[i - 1].id < f.id,
                  name + " breaks creation order");
      INVARIANT(v, f.team == p, name + " has the wrong team");
      INVARIANT(v, f.power >= 0, absl::StrCat(name, " has power ", f.power));
      for (int x : {f.cargo.ice, f.cargo.ore, f.cargo.water, f.cargo.metal}) {
        INVARIANT(v, x >= 0, absl::StrCat(name, " has cargo ", x));
      }
      INVARIANT(v, game.FindFactory(p, f.id) == &f,
                name + " not found by FindFactory");
      INVARIANT(v, game.FindUnit(p, f.id) == nullptr,
                name + " found as a unit");
      const std::vector<int32_t>& strains = s.teams[p].factory_strains;
      INVARIANT(
          v, std::find(strains.begin(), strains.end(), f.id) != strains.end(),
          name + " is not in its team's factory_strains");
      const bool inside = f.pos.x >= 1 && f.pos.y >= 1 &&
                          f.pos.x <= b.size - 2 && f.pos.y <= b.size - 2;
      INVARIANT(v, inside, name + " footprint off the map");
      if (!inside) continue;
      for (int dx = -1; dx <= 1; ++dx) {
        for (int dy = -1; dy <= 1; ++dy) {
          const int t = b.Index(f.pos.x + dx, f.pos.y + dy);
          INVARIANT(v, expected_occupancy[t] == -1,
                    name + " overlaps another factory");
          expected_occupancy[t] = f.id;
        }
      }
    }
    // Stats agree with the lists.
    const Stats& st = s.stats[p];
    const int64_t built = st.generation.built.light + st.generation.built.heavy;
    const int64_t lost = st.destroyed.robots.light + st.destroyed.robots.heavy;
    INVARIANT(v, static_cast<int64_t>(units.size()) == built - lost,
              absl::StrCat("player ", p, " has ", units.size(),
                           " units but built ", built, " and lost ", lost));
    INVARIANT(
        v,
        static_cast<int64_t>(factories.size()) ==
            static_cast<int64_t>(s.teams[p].factory_strains.size()) -
                st.destroyed.factory,
        absl::StrCat("player ", p,
                     " factory count disagrees with strains - destroyed"));
    const Team& team = s.teams[p];
    if (team.exists) {
      INVARIANT(v, team.factories_to_place >= 0, "factories_to_place < 0");
      INVARIANT(v, team.init_water >= 0 && team.init_metal >= 0,
                "negative placement pool");
    }
  }

  // Board.
  for (int t = 0; t < n; ++t) {
    auto at = [&]() {
      return absl::StrCat(" at ", t / b.size, ",", t % b.size);
    };
    INVARIANT(v, b.rubble[t] >= 0 && b.rubble[t] <= c.max_rubble,
              absl::StrCat("rubble ", b.rubble[t], at()));
    INVARIANT(v, b.lichen[t] >= 0 && b.lichen[t] <= c.max_lichen_per_tile,
              absl::StrCat("lichen ", b.lichen[t], at()));
    INVARIANT(v, (b.lichen[t] == 0) == (b.lichen_strains[t] == -1),
              absl::StrCat("lichen ", b.lichen[t], " with strain ",
                           b.lichen_strains[t], at()));
    const int32_t strain = b.lichen_strains[t];
    INVARIANT(v,
              strain == -1 ||
                  (strain >= 0 && strain < s.global_id && strain_known[strain]),
              absl::StrCat("unknown strain ", strain, at()));
    INVARIANT(v, b.ice[t] == 0 || b.ice[t] == 1, "ice not 0/1" + at());
    INVARIANT(v, b.ore[t] == 0 || b.ore[t] == 1, "ore not 0/1" + at());
    INVARIANT(v, b.factory_occupancy[t] == expected_occupancy[t],
              absl::StrCat("factory_occupancy ", b.factory_occupancy[t],
                           " expected ", expected_occupancy[t], at()));
    if (expected_occupancy[t] != -1) {
      INVARIANT(v, b.rubble[t] == 0,
                absl::StrCat("rubble ", b.rubble[t], " on a factory", at()));
      INVARIANT(v, b.lichen[t] == 0,
                absl::StrCat("lichen ", b.lichen[t], " on a factory", at()));
      INVARIANT(v, b.ice[t] == 0 && b.ore[t] == 0,
                "resource under a factory" + at());
      const Unit* u =
          unit_at[t] == -1 ? nullptr : game.UnitAt(t / b.size, t % b.size);
      if (u != nullptr) {
        INVARIANT(v,
                  game.FindFactory(u->team, expected_occupancy[t]) != nullptr,
                  absl::StrCat("unit_", u->id, " on an enemy factory", at()));
      }
    }
    if (unit_at[t] == -1) {
      INVARIANT(v, game.UnitAt(t / b.size, t % b.size) == nullptr,
                "UnitAt finds a ghost" + at());
    }
  }
}

// Invariants of one step, from `before` to the game's current state.
void CheckStep(const State& before, const Game& game, const StepResult& r,
               Violations& v) {
  const State& s = game.state();
  const Board& b = s.board;
  const Board& pb = before.board;
  INVARIANT(v, s.env_steps == before.env_steps + 1,
            absl::StrCat("env_steps ", before.env_steps, " -> ", s.env_steps));
  INVARIANT(v, s.global_id >= before.global_id, "global_id decreased");
  const bool main_phase = before.real_env_steps() >= 0;
  for (int p = 0; p < kNumPlayers; ++p) {
    const Team& team = s.teams[p];
    if (!team.exists)
      INVARIANT(v, r.failed[p],
                absl::StrCat("player ", p, " has no team, not failed"));
    if (team.exists && main_phase && s.factories[p].empty()) {
      INVARIANT(
          v, r.failed[p],
          absl::StrCat("player ", p, " has no factories but is not failed"));
    }
    // Factory actions are popped every turn, except those of a failing player.
    if (!r.failed[p]) {
      for (const Factory& f : s.factories[p]) {
        INVARIANT(
            v, f.action_queue.empty(),
            absl::StrCat("factory_", f.id, " has a leftover factory action"));
      }
    }
    const int64_t expected = r.failed[p] ? -1000 : OwnLichen(s, p);
    INVARIANT(v, r.rewards[p] == expected,
              absl::StrCat("player ", p, " reward ", r.rewards[p], " expected ",
                           expected));
    // Strains never shrink; new units and factories get fresh ids.
    const std::vector<int32_t>& now = team.factory_strains;
    const std::vector<int32_t>& was = before.teams[p].factory_strains;
    INVARIANT(v,
              now.size() >= was.size() &&
                  std::equal(was.begin(), was.end(), now.begin()),
              absl::StrCat("player ", p, " factory_strains changed"));
    for (const Unit& u : s.units[p]) {
      auto it = std::find_if(before.units[p].begin(), before.units[p].end(),
                             [&](const Unit& o) { return o.id == u.id; });
      if (it == before.units[p].end()) {
        INVARIANT(v, u.id >= before.global_id,
                  absl::StrCat("new unit_", u.id, " reuses an id"));
        INVARIANT(v, main_phase, "a unit appeared outside the main phase");
        continue;
      }
      INVARIANT(v, it->type == u.type,
                absl::StrCat("unit_", u.id, " changed type"));
      INVARIANT(
          v, std::abs(it->pos.x - u.pos.x) + std::abs(it->pos.y - u.pos.y) <= 1,
          absl::StrCat("unit_", u.id, " moved more than one tile"));
    }
    for (const Factory& f : s.factories[p]) {
      auto it =
          std::find_if(before.factories[p].begin(), before.factories[p].end(),
                       [&](const Factory& o) { return o.id == f.id; });
      if (it == before.factories[p].end()) {
        INVARIANT(v, f.id >= before.global_id,
                  absl::StrCat("new factory_", f.id, " reuses an id"));
        INVARIANT(v, before.real_env_steps() < 0 && before.env_steps > 0,
                  "a factory appeared outside the placement phase");
      } else {
        INVARIANT(v, it->pos == f.pos,
                  absl::StrCat("factory_", f.id, " moved"));
      }
    }
  }
  if (before.env_steps == 0) {
    INVARIANT(v,
              s.units[0].empty() && s.units[1].empty() &&
                  s.factories[0].empty() && s.factories[1].empty(),
              "units or factories after the bid");
  }
  if (!main_phase) {
    INVARIANT(v, s.units[0].empty() && s.units[1].empty(),
              "units before the main phase");
    const size_t added = s.factories[0].size() + s.factories[1].size() -
                         before.factories[0].size() -
                         before.factories[1].size();
    INVARIANT(v, added <= 1,
              absl::StrCat(added, " factories placed in one step"));
  }
  for (int t = 0; t < b.NumCells(); ++t) {
    const bool new_factory_tile =
        pb.factory_occupancy[t] == -1 && b.factory_occupancy[t] != -1;
    INVARIANT(v, b.ice[t] == pb.ice[t] || (new_factory_tile && b.ice[t] == 0),
              "ice changed");
    INVARIANT(v, b.ore[t] == pb.ore[t] || (new_factory_tile && b.ore[t] == 0),
              "ore changed");
    INVARIANT(v, b.valid_spawns_mask[t] <= pb.valid_spawns_mask[t],
              "a spawn became valid");
  }
  const bool expected_done =
      s.real_env_steps() >= s.config.max_episode_length || r.failed[0] ||
      r.failed[1];
  INVARIANT(v, r.done == expected_done,
            absl::StrCat("done ", r.done, " expected ", expected_done));
  INVARIANT(v, game.done() == r.done,
            "Game::done() disagrees with the step result");
}

// Coverage counters over many games, printed so that a run shows what it
// exercised.
struct Coverage {
  int64_t games = 0;
  int64_t steps = 0;
  int64_t turn_limit_games = 0;
  int64_t failed_games = 0;
  int64_t units_built = 0;
  int64_t units_lost = 0;
  int64_t factories_lost = 0;
  int64_t lichen_grown = 0;
  int64_t ice_dug = 0;
  int64_t transferred = 0;
  int64_t picked_up = 0;
  int64_t max_units = 0;
  int64_t max_lichen_reward = 0;

  void AddFinal(const State& s, const StepResult& last) {
    ++games;
    if (last.failed[0] || last.failed[1]) {
      ++failed_games;
    } else {
      ++turn_limit_games;
    }
    for (int p = 0; p < kNumPlayers; ++p) {
      const Stats& st = s.stats[p];
      units_built += st.generation.built.light + st.generation.built.heavy;
      units_lost += st.destroyed.robots.light + st.destroyed.robots.heavy;
      factories_lost += st.destroyed.factory;
      lichen_grown += st.generation.lichen;
      ice_dug += st.generation.ice.light + st.generation.ice.heavy;
      for (int64_t x : st.transfer) transferred += x;
      for (int64_t x : st.pickup) picked_up += x;
    }
  }
  void AddStep(const State& s, const StepResult& r) {
    ++steps;
    max_units =
        std::max<int64_t>(max_units, s.units[0].size() + s.units[1].size());
    max_lichen_reward =
        std::max({max_lichen_reward, r.rewards[0], r.rewards[1]});
  }
  void Print(const char* name) const {
    std::cout << "[coverage " << name << "] games " << games << ", steps "
              << steps << ", ended by turn limit " << turn_limit_games
              << ", ended by failure " << failed_games << ", units built "
              << units_built << ", units lost " << units_lost
              << ", factories lost " << factories_lost << ", lichen grown "
              << lichen_grown << ", ice dug " << ice_dug << ", transferred "
              << transferred << ", picked up " << picked_up << ", max units "
              << max_units << ", max reward " << max_lichen_reward << std::endl;
  }
};

// ---------------------------------------------------------------------------------------------
// Boards and the policy.

TEST(RandomBoardTest, RespectsTheConfigAndLeavesRoomForEveryFactory) {
  for (int i = 0; i < Scaled(40); ++i) {
    const uint64_t seed = GameSeed(1, i);
    const EnvConfig config = RandomConfig(seed);
    const Board b = lt::RandomBoard(config, seed);
    SCOPED_TRACE(absl::StrCat("seed ", seed));
    ASSERT_EQ(b.size, config.map_size);
    ASSERT_EQ(static_cast<int>(b.rubble.size()), b.NumCells());
    EXPECT_GE(b.factories_per_team, config.min_factories);
    EXPECT_LE(b.factories_per_team, config.max_factories);
    int zero_rubble = 0;
    int valid = 0;
    for (int t = 0; t < b.NumCells(); ++t) {
      ASSERT_GE(b.rubble[t], 0);
      ASSERT_LE(b.rubble[t], config.max_rubble);
      ASSERT_EQ(b.lichen[t], 0);
      ASSERT_EQ(b.lichen_strains[t], -1);
      ASSERT_EQ(b.factory_occupancy[t], -1);
      ASSERT_FALSE(b.ice[t] && b.ore[t]);
      zero_rubble += b.rubble[t] == 0;
      valid += b.valid_spawns_mask[t];
    }
    EXPECT_GT(zero_rubble, 0);
    EXPECT_GT(valid, 85 * (2 * b.factories_per_team - 1));
    Board recomputed = b;
    recomputed.ComputeInitialSpawnMask();
    EXPECT_EQ(recomputed.valid_spawns_mask, b.valid_spawns_mask);
    EXPECT_EQ(lt::RandomBoard(config, seed).rubble, b.rubble);
    EXPECT_EQ(lt::RandomBoard(config, seed).ice, b.ice);
    EXPECT_NE(lt::RandomBoard(config, seed + 1000).rubble, b.rubble);
  }
}

TEST(RandomBoardTest, ValidPlacementsAlwaysPlaceEveryFactory) {
  lt::PolicyOptions options;
  options.bad_placement_prob = 0;
  for (int i = 0; i < Scaled(40); ++i) {
    const uint64_t seed = GameSeed(2, i);
    const EnvConfig config = RandomConfig(seed);
    Game game = NewGame(config, seed);
    std::mt19937_64 rng(seed);
    while (game.phase() != Phase::kMain) {
      JointAction joint;
      for (int p = 0; p < kNumPlayers; ++p) {
        joint[p] = lt::RandomPlayerAction(game, p, rng, options);
      }
      // Bids that empty the pool leave factories without water, which is fine
      // here.
      StepResult r = game.Step(joint);
      ASSERT_FALSE(r.failed[0] || r.failed[1]) << "seed " << seed;
    }
    for (int p = 0; p < kNumPlayers; ++p) {
      EXPECT_EQ(static_cast<int>(game.state().factories[p].size()),
                game.state().board.factories_per_team)
          << "seed " << seed << " player " << p;
    }
  }
}

// The typed main-phase action is keyed by own actors and in space; its JSON
// parses back to it.
TEST(RandomPolicyTest, MainActionsAreInSpaceAndRoundTripThroughJson) {
  int checked_entries = 0;
  for (int i = 0; i < Scaled(8); ++i) {
    const uint64_t seed = GameSeed(3, i);
    const EnvConfig config = RandomConfig(seed);
    Game game = NewGame(config, seed);
    std::mt19937_64 rng(seed);
    for (int step = 0; step < 250 && !game.done(); ++step) {
      JointAction joint;
      for (int p = 0; p < kNumPlayers; ++p) {
        joint[p] = lt::RandomPlayerAction(game, p, rng);
        if (game.phase() != Phase::kMain) continue;
        const MainAction& m = joint[p].main;
        ASSERT_EQ(m.kind, MainAction::Kind::kObject);
        for (int render = 0; render < 2; ++render) {
          const Json j = lt::PlayerActionToJson(joint[p], Phase::kMain, config,
                                                render == 0 ? nullptr : &rng);
          const MainAction parsed = MainActionFromJson(j, config);
          ASSERT_EQ(parsed.entries.size(), m.entries.size()) << j.dump();
          for (size_t k = 0; k < m.entries.size(); ++k) {
            const ActionEntry& a = m.entries[k];
            const ActionEntry& e = parsed.entries[k];
            EXPECT_EQ(e.target, a.target);
            EXPECT_EQ(e.id, a.id);
            EXPECT_TRUE(e.value_in_space) << j.dump();
            EXPECT_FALSE(e.unit_format_raises);
            EXPECT_EQ(e.factory_action, a.factory_action);
            EXPECT_EQ(e.queue, a.queue) << j.dump();
          }
        }
        for (const ActionEntry& e : m.entries) {
          ++checked_entries;
          if (e.target == ActionEntry::Target::kUnit) {
            ASSERT_NE(game.FindUnit(p, e.id), nullptr);
            ASSERT_LE(static_cast<int>(e.queue.size()),
                      config.unit_action_queue_size);
            for (const UnitAction& a : e.queue) {
              ASSERT_TRUE(UnitVectorInSpace(
                  {a.type, a.direction, a.resource, a.amount, a.repeat, a.n},
                  config.max_transfer_amount));
            }
          } else {
            ASSERT_EQ(e.target, ActionEntry::Target::kFactory);
            ASSERT_NE(game.FindFactory(p, e.id), nullptr);
            ASSERT_GE(e.factory_action, 0);
            ASSERT_LE(e.factory_action, 2);
          }
        }
      }
      game.Step(joint);
    }
  }
  EXPECT_GT(checked_entries, 100);
}

// ---------------------------------------------------------------------------------------------
// Invariants over whole games.

// Games with a violation are reported and abandoned; a test stops after this
// many.
constexpr int kMaxReportedGames = 5;

TEST(RandomGamesTest, InvariantsHoldAfterEveryStep) {
  Coverage coverage;
  int failures = 0;
  for (int i = 0; i < NumGames(); ++i) {
    const uint64_t seed = GameSeed(4, i);
    const EnvConfig config = RandomConfig(seed);
    Game game = NewGame(config, seed);
    std::mt19937_64 rng(seed * 31 + 7);
    const bool json = i % 2 == 1;  // every other game sends its actions as JSON
    // Half the games play mostly goal-directed (they last longer: more units,
    // lichen, nights and turn-limit endings); the others mostly random.
    const lt::PolicyOptions options =
        i % 4 >= 2 ? SurvivalOptions() : lt::PolicyOptions{};
    {
      Violations v;
      CheckState(game, v);
      ASSERT_TRUE(v.empty()) << Describe(seed, game.state()) << v.ToString();
    }
    StepResult last;
    bool ok = true;
    while (ok && !game.done()) {
      const State before = game.state();
      const Phase phase = game.phase();
      JointAction joint;
      if (json) {
        const Json j =
            lt::JointJson(lt::RandomPlayerActionJson(game, 0, rng, options),
                          lt::RandomPlayerActionJson(game, 1, rng, options));
        ASSERT_OK_AND_ASSIGN(joint, JointActionFromJson(j, phase, config));
      } else {
        joint = {lt::RandomPlayerAction(game, 0, rng, options),
                 lt::RandomPlayerAction(game, 1, rng, options)};
      }
      last = game.Step(joint);
      coverage.AddStep(game.state(), last);
      Violations v;
      CheckState(game, v);
      CheckStep(before, game, last, v);
      // The policy's actions are in space: an agent only fails by losing its
      // last factory.
      for (int p = 0; p < kNumPlayers; ++p) {
        if (last.failed[p]) {
          INVARIANT(
              v, phase == Phase::kMain && game.state().factories[p].empty(),
              absl::StrCat("player ", p, " failed with an in-space action"));
        }
      }
      if (!v.empty()) {
        // Report and go on with the next game, so one run shows several
        // distinct problems.
        ADD_FAILURE() << Describe(seed, before) << (json ? " (json)" : "")
                      << v.ToString();
        ok = false;
        if (++failures >= kMaxReportedGames) return;
      }
    }
    if (ok) coverage.AddFinal(game.state(), last);
  }
  coverage.Print("invariants");
  // Keep the random games meaningful: they must exercise the main mechanics.
  EXPECT_GT(coverage.units_built, 0);
  EXPECT_GT(coverage.units_lost, 0);
  EXPECT_GT(coverage.lichen_grown, 0);
  EXPECT_GT(coverage.ice_dug, 0);
  EXPECT_GT(coverage.transferred, 0);
  EXPECT_GT(coverage.picked_up, 0);
  EXPECT_GT(coverage.factories_lost, 0);
  if (NumGames() >= 20) {
    EXPECT_GT(coverage.turn_limit_games, 0);
  }
}

// Typed actions and their (randomly encoded) JSON drive a game identically.
TEST(RandomGamesTest, TypedAndJsonActionsAgree) {
  for (int i = 0; i < Scaled(8); ++i) {
    const uint64_t seed = GameSeed(5, i);
    const EnvConfig config = RandomConfig(seed);
    Game typed = NewGame(config, seed);
    Game via_json = typed;
    std::mt19937_64 rng(seed);
    std::mt19937_64 render_rng(seed + 1);
    while (!typed.done()) {
      const Phase phase = typed.phase();
      const JointAction joint = {lt::RandomPlayerAction(typed, 0, rng),
                                 lt::RandomPlayerAction(typed, 1, rng)};
      const bool canonical = lt::Chance(render_rng, 0.2);
      const Json j = lt::JointJson(
          lt::PlayerActionToJson(joint[0], phase, config,
                                 canonical ? nullptr : &render_rng),
          lt::PlayerActionToJson(joint[1], phase, config,
                                 canonical ? nullptr : &render_rng));
      ASSERT_OK_AND_ASSIGN(const JointAction parsed,
                           JointActionFromJson(j, phase, config));
      const StepResult a = typed.Step(joint);
      const StepResult b = via_json.Step(parsed);
      ASSERT_EQ(a.rewards, b.rewards) << Describe(seed, typed.state());
      ASSERT_EQ(a.failed, b.failed) << Describe(seed, typed.state());
      ASSERT_EQ(a.done, b.done);
      ASSERT_EQ(lt::StateHash(typed.state()), lt::StateHash(via_json.state()))
          << Describe(seed, typed.state()) << " after " << j.dump();
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Determinism.

TEST(DeterminismTest, SameSeedGivesIdenticalFullObservations) {
  int total_steps = 0;
  for (int i = 0; i < Scaled(3); ++i) {
    const uint64_t seed = GameSeed(6, i);
    const EnvConfig config = RandomConfig(seed);
    lt::RandomGameOptions options;
    options.hash_full_observation = true;
    options.max_steps = 200;
    options.json_actions = i % 2 == 0;
    const lt::RandomGameRecord a = lt::RunRandomGame(config, seed, options);
    const lt::RandomGameRecord b = lt::RunRandomGame(config, seed, options);
    total_steps += static_cast<int>(a.results.size());
    EXPECT_EQ(a.hashes, b.hashes) << "seed " << seed;
    EXPECT_EQ(FullObservation(a.final_state), FullObservation(b.final_state))
        << "seed " << seed;
    EXPECT_EQ(lt::StateHash(a.final_state), lt::StateHash(b.final_state));
    ASSERT_EQ(a.results.size(), b.results.size());
    for (size_t k = 0; k < a.results.size(); ++k) {
      EXPECT_EQ(a.results[k].rewards, b.results[k].rewards);
      EXPECT_EQ(a.results[k].failed, b.results[k].failed);
    }
    // A different seed gives a different game.
    lt::RandomGameOptions short_options = options;
    short_options.max_steps = 20;
    const lt::RandomGameRecord c =
        lt::RunRandomGame(config, seed + 12345, short_options);
    const size_t n = std::min(a.hashes.size(), c.hashes.size());
    EXPECT_NE(a.hashes[n - 1], c.hashes[n - 1]);
  }
  EXPECT_GT(total_steps, 50);
}

TEST(DeterminismTest, SameSeedGivesIdenticalStates) {
  for (int i = 0; i < Scaled(10); ++i) {
    const uint64_t seed = GameSeed(7, i);
    const EnvConfig config = RandomConfig(seed);
    lt::RandomGameOptions options;
    options.json_actions = i % 2 == 1;
    const lt::RandomGameRecord a = lt::RunRandomGame(config, seed, options);
    const lt::RandomGameRecord b = lt::RunRandomGame(config, seed, options);
    EXPECT_EQ(a.hashes, b.hashes) << "seed " << seed;
  }
}

// Steps both games with the same actions (drawn from `a`) and compares them
// after every step. `first_options` applies to the first step only.
void ExpectLockstep(Game& a, Game& b, std::mt19937_64& rng, int steps,
                    bool compare_caches, const lt::PolicyOptions& first_options,
                    const std::string& what) {
  for (int k = 0; k < steps && !a.done(); ++k) {
    const lt::PolicyOptions options =
        k == 0 ? first_options : lt::PolicyOptions{};
    const JointAction joint = {lt::RandomPlayerAction(a, 0, rng, options),
                               lt::RandomPlayerAction(a, 1, rng, options)};
    const StepResult ra = a.Step(joint);
    const StepResult rb = b.Step(joint);
    ASSERT_EQ(ra.rewards, rb.rewards) << what << ", step " << k;
    ASSERT_EQ(ra.failed, rb.failed) << what << ", step " << k;
    ASSERT_EQ(ra.done, rb.done) << what << ", step " << k;
    ASSERT_EQ(b.done(), a.done());
    if (compare_caches) {
      ASSERT_EQ(lt::StateHash(a.state()), lt::StateHash(b.state()))
          << what << ", step " << k;
    }
    if (k % 5 == 0 || k + 1 == steps || a.done()) {
      const Json oa = FullObservation(a.state());
      const Json ob = FullObservation(b.state());
      ASSERT_TRUE(oa == ob) << what << ", step " << k << ": "
                            << Json::diff(oa, ob).dump().substr(0, 2000);
    }
  }
}

TEST(DeterminismTest, CopiedGameStepsIdenticallyToTheOriginal) {
  int copies = 0;
  for (int i = 0; i < Scaled(10); ++i) {
    const uint64_t seed = GameSeed(8, i);
    const EnvConfig config = RandomConfig(seed);
    Game game = NewGame(config, seed);
    std::mt19937_64 rng(seed);
    // Copy at several points, the bid and placement phases included.
    std::vector<int> copy_at = {0, 1,
                                2 * game.state().board.factories_per_team};
    for (int k = 0; k < 4; ++k)
      copy_at.push_back(static_cast<int>(lt::UniformInt(rng, 1, 600)));
    std::sort(copy_at.begin(), copy_at.end());
    for (int step = 0; !game.done(); ++step) {
      if (std::find(copy_at.begin(), copy_at.end(), step) != copy_at.end()) {
        const uint64_t original_hash = lt::StateHash(game.state());
        Game copy(game);  // copy-constructed mid-game
        ASSERT_EQ(lt::StateHash(copy.state()), original_hash);
        Game original = game;
        std::mt19937_64 lock_rng(seed + step);
        ExpectLockstep(original, copy, lock_rng, 40, /*compare_caches=*/true,
                       {},
                       absl::StrCat("copy at ", Describe(seed, game.state())));
        if (::testing::Test::HasFatalFailure()) return;
        // Stepping the copies left the game itself untouched.
        ASSERT_EQ(lt::StateHash(game.state()), original_hash);
        ++copies;
        // Copy-assignment too.
        Game assigned = NewGame(config, seed + 1);
        assigned = game;
        ASSERT_EQ(lt::StateHash(assigned.state()), original_hash);
      }
      game.Step({lt::RandomPlayerAction(game, 0, rng),
                 lt::RandomPlayerAction(game, 1, rng)});
    }
  }
  EXPECT_GT(copies, 0);
}

TEST(DeterminismTest, GameRebuiltFromObservationStepsIdentically) {
  // The lichen caches of a rebuilt game start empty (lux-s2-rules.md 7.14),
  // which only changes the water validation of its first turn: the first step
  // waters nothing.
  lt::PolicyOptions no_water;
  no_water.allow_water = false;
  int rebuilds = 0;
  for (int i = 0; i < Scaled(10); ++i) {
    const uint64_t seed = GameSeed(9, i);
    const EnvConfig config = RandomConfig(seed);
    Game game = NewGame(config, seed);
    std::mt19937_64 rng(seed);
    std::vector<int> rebuild_at = {0};  // real turn 0
    for (int k = 0; k < 3; ++k) {
      rebuild_at.push_back(static_cast<int>(lt::UniformInt(rng, 1, 500)));
    }
    while (!game.done()) {
      const int real = game.state().real_env_steps();
      if (game.phase() == Phase::kMain &&
          std::find(rebuild_at.begin(), rebuild_at.end(), real) !=
              rebuild_at.end()) {
        const std::string what =
            absl::StrCat("rebuilt at ", Describe(seed, game.state()));
        const Json obs = FullObservation(game.state());
        ASSERT_OK_AND_ASSIGN(Game rebuilt, GameFromObservation(obs, config));
        ASSERT_TRUE(FullObservation(rebuilt.state()) == obs) << what;
        Game original = game;
        std::mt19937_64 lock_rng(seed + real);
        ExpectLockstep(original, rebuilt, lock_rng, 30,
                       /*compare_caches=*/false, no_water, what);
        if (::testing::Test::HasFatalFailure()) return;
        // Game::FromState of a copied state behaves the same way.
        ASSERT_OK_AND_ASSIGN(Game from_state, Game::FromState(game.state()));
        Game original2 = game;
        std::mt19937_64 lock_rng2(seed + real + 1);
        ExpectLockstep(original2, from_state, lock_rng2, 30,
                       /*compare_caches=*/false, no_water,
                       what + " (FromState)");
        if (::testing::Test::HasFatalFailure()) return;
        ++rebuilds;
      }
      game.Step({lt::RandomPlayerAction(game, 0, rng),
                 lt::RandomPlayerAction(game, 1, rng)});
    }
  }
  EXPECT_GT(rebuilds, 0);
}

// The client-side rebuild of delta observations gives back the full observation
// at every step.
TEST(ObservationTest, DeltaObservationsRebuildTheFullObservation) {
  for (int i = 0; i < Scaled(4); ++i) {
    const uint64_t seed = GameSeed(12, i);
    const EnvConfig config = RandomConfig(seed);
    Game game = NewGame(config, seed);
    std::mt19937_64 rng(seed);
    Json previous = FullObservation(game.state());
    Json rebuilt = previous;
    for (int step = 0; step < 100 && !game.done(); ++step) {
      game.Step({lt::RandomPlayerAction(game, 0, rng),
                 lt::RandomPlayerAction(game, 1, rng)});
      const Json full = FullObservation(game.state());
      const Json delta = ChangeObservation(game.state(), previous);
      ASSERT_OK_AND_ASSIGN(
          rebuilt, ApplyChangeObservation(rebuilt, delta, config.map_size));
      ASSERT_TRUE(rebuilt == full)
          << Describe(seed, game.state()) << ": "
          << Json::diff(rebuilt, full).dump().substr(0, 2000);
      previous = full;
    }
  }
}

// ---------------------------------------------------------------------------------------------
// Malformed inputs.

// Plays a game with the valid policy; at every `every`-th step, steps copies of
// it with malformed joint actions and checks that nothing breaks. With
// validation on, an agent whose value is certainly out of space must fail. With
// validation off, the copy plays on for a few steps so that the stored odd
// queues get executed.
void RunMalformedGames(int games, uint64_t salt, bool validate, int every) {
  int64_t malformed_steps = 0;
  int64_t must_fail_checked = 0;
  int failures = 0;
  for (int i = 0; i < games; ++i) {
    const uint64_t seed = GameSeed(salt, i);
    EnvConfig config = RandomConfig(seed);
    config.validate_action_space = validate;
    config.max_episode_length = std::min(config.max_episode_length, 300);
    Game game = NewGame(config, seed);
    std::mt19937_64 rng(seed * 17 + 3);
    bool ok = true;
    while (ok && !game.done()) {
      const bool probe =
          game.phase() != Phase::kMain || game.state().env_steps % every == 0;
      for (int trial = 0; probe && trial < 3; ++trial) {
        Game copy = game;
        const Phase phase = copy.phase();
        std::array<lt::MalformedAction, 2> mal;
        std::array<bool, 2> malformed = {false, false};
        Json joint = Json::object();
        const int which =
            static_cast<int>(lt::UniformInt(rng, 0, 2));  // 0, 1 or both
        for (int p = 0; p < kNumPlayers; ++p) {
          const std::string name = p == 0 ? "player_0" : "player_1";
          malformed[p] = which == 2 || which == p;
          if (malformed[p]) {
            mal[p] = lt::RandomMalformedAction(copy, p, rng);
            if (lt::Chance(rng, 0.03)) {
              mal[p] = {nullptr, true, "missing player key"};
              continue;  // a missing player is a null action
            }
            joint[name] = mal[p].value;
          } else {
            joint[name] = lt::RandomPlayerActionJson(copy, p, rng);
          }
        }
        if (lt::Chance(rng, 0.02)) {
          EXPECT_FALSE(
              JointActionFromJson(Json::array({joint}), phase, config).ok());
        }
        absl::StatusOr<JointAction> parsed =
            JointActionFromJson(joint, phase, config);
        ASSERT_TRUE(parsed.ok()) << parsed.status();
        const State before = copy.state();
        const StepResult r = copy.Step(*parsed);
        ++malformed_steps;
        const std::string what = absl::StrCat(
            Describe(seed, before), ", actions ", joint.dump().substr(0, 3000));
        Violations v;
        CheckState(copy, v);
        CheckStep(before, copy, r, v);
        for (int p = 0; p < kNumPlayers; ++p) {
          if (!validate || !malformed[p] || !mal[p].must_fail) continue;
          ++must_fail_checked;
          INVARIANT(v, r.failed[p] && r.rewards[p] == -1000 && r.done,
                    absl::StrCat("player ", p, " sent an out-of-space action (",
                                 mal[p].description, ") but did not fail"));
        }
        if (!v.empty()) {
          ADD_FAILURE() << what << v.ToString();
          ok = false;
          if (++failures >= kMaxReportedGames) return;
          break;
        }
        // Let odd stored queues run (only possible when the game goes on).
        for (int k = 0; k < 5 && !copy.done(); ++k) {
          const State prev = copy.state();
          const StepResult rk =
              copy.Step({lt::RandomPlayerAction(copy, 0, rng),
                         lt::RandomPlayerAction(copy, 1, rng)});
          Violations vk;
          CheckState(copy, vk);
          CheckStep(prev, copy, rk, vk);
          if (!vk.empty()) {
            ADD_FAILURE() << "after " << what << ", follow-up step " << k
                          << vk.ToString();
            ok = false;
            if (++failures >= kMaxReportedGames) return;
            break;
          }
        }
        if (!ok) break;
      }
      game.Step({lt::RandomPlayerAction(game, 0, rng),
                 lt::RandomPlayerAction(game, 1, rng)});
    }
  }
  std::cout << "[coverage malformed validate=" << validate
            << "] malformed steps " << malformed_steps << ", must-fail checks "
            << must_fail_checked << std::endl;
  if (validate) {
    EXPECT_GT(must_fail_checked, 0);
  }
}

TEST(MalformedActionsTest, NeverCrashAndOutOfSpaceActionsFailTheAgent) {
  RunMalformedGames(Scaled(12), 10, /*validate=*/true, /*every=*/7);
}

TEST(MalformedActionsTest, NeverCrashWithoutActionSpaceValidation) {
  RunMalformedGames(Scaled(6), 11, /*validate=*/false, /*every=*/11);
}

// floor(|bid|) of -2^63 is 2^63, above any pool: the agent fails
// (lux-s2-rules.md 4.1).
TEST(MalformedActionsTest, BidOfMinusTwoToThe63FailsTheAgent) {
  const EnvConfig config;
  for (const Json& bid :
       {Json(std::numeric_limits<int64_t>::min()),
        Json(std::numeric_limits<int64_t>::min() + 1), Json(-1e300)}) {
    Game game = NewGame(config, 5);
    const Json j = lt::JointJson(Json{{"faction", "AlphaStrike"}, {"bid", bid}},
                                 Json{{"faction", "MotherMars"}, {"bid", 0}});
    ASSERT_OK_AND_ASSIGN(const JointAction joint,
                         JointActionFromJson(j, Phase::kBid, config));
    const StepResult r = game.Step(joint);
    EXPECT_TRUE(r.failed[0]) << "bid " << bid.dump();
    EXPECT_EQ(r.rewards[0], -1000) << "bid " << bid.dump();
    EXPECT_TRUE(r.done) << "bid " << bid.dump();
    EXPECT_FALSE(r.failed[1]) << "bid " << bid.dump();
  }
}

// A main-phase game in which player 0 owns one light robot (built on real turn
// 0).
Game MainPhaseGameWithUnit(const EnvConfig& config) {
  Game game = NewGame(config, 5);
  std::mt19937_64 rng(5);
  lt::PolicyOptions safe;
  safe.nonzero_bid_prob = 0;
  safe.bad_placement_prob = 0;
  while (game.phase() != Phase::kMain) {
    game.Step({lt::RandomPlayerAction(game, 0, rng, safe),
               lt::RandomPlayerAction(game, 1, rng, safe)});
  }
  JointAction build;
  build[0].main.entries.push_back(MakeFactoryEntry(
      game.state().factories[0][0].id, FactoryAction::kBuildLight));
  game.Step(build);
  LUXRL_CHECK(game.state().units[0].size() == 1 && !game.done());
  return game;
}

// Without action-space validation a queue may hold n = -2^63; executing it
// decrements n (the reference's numpy int64 wraps around). Under UBSan this
// must not be a signed overflow.
TEST(MalformedActionsTest, ExtremeCountWithoutValidationDoesNotOverflow) {
  EnvConfig config;
  config.validate_action_space = false;
  Game game = MainPhaseGameWithUnit(config);
  const int32_t id = game.state().units[0][0].id;
  for (const Json& n : {Json(std::numeric_limits<int64_t>::min()),
                        Json(std::numeric_limits<int64_t>::min() + 1)}) {
    Game copy = game;
    Json unit_action = Json::object();
    unit_action["unit_" + std::to_string(id)] = Json::array(
        {Json::array({0, 0, 0, 0, 0, n})});  // move center: always executes
    const Json j = lt::JointJson(unit_action, Json::object());
    ASSERT_OK_AND_ASSIGN(const JointAction joint,
                         JointActionFromJson(j, Phase::kMain, config));
    for (int k = 0; k < 3 && !copy.done(); ++k) {
      const State before = copy.state();
      const StepResult r = copy.Step(k == 0 ? joint : JointAction{});
      EXPECT_FALSE(r.failed[0]) << n.dump();
      Violations v;
      CheckState(copy, v);
      CheckStep(before, copy, r, v);
      EXPECT_TRUE(v.empty()) << n.dump() << v.ToString();
    }
  }
}

// Deterministic corner cases of the JSON entry point.
TEST(MalformedActionsTest, JointActionFromJsonCornerCases) {
  const EnvConfig config;
  for (const Phase phase : {Phase::kBid, Phase::kPlacement, Phase::kMain}) {
    for (const Json& top :
         {Json(nullptr), Json(1), Json("x"), Json::array(), Json(true)}) {
      EXPECT_FALSE(JointActionFromJson(top, phase, config).ok()) << top.dump();
    }
    EXPECT_TRUE(JointActionFromJson(Json::object(), phase, config).ok());
  }
  // Both players missing: both fail at every phase.
  Game game = NewGame(config, 99);
  std::mt19937_64 rng(99);
  lt::PolicyOptions safe;
  safe.nonzero_bid_prob = 0;
  safe.bad_placement_prob = 0;
  for (int step = 0; step < 2 * game.state().board.factories_per_team + 3;
       ++step) {
    Game copy = game;
    ASSERT_OK_AND_ASSIGN(
        const JointAction missing,
        JointActionFromJson(Json::object(), copy.phase(), config));
    const StepResult r = copy.Step(missing);
    EXPECT_TRUE(r.failed[0] && r.failed[1] && r.done) << "env_steps " << step;
    EXPECT_EQ(r.rewards[0], -1000);
    EXPECT_EQ(r.rewards[1], -1000);
    game.Step({lt::RandomPlayerAction(game, 0, rng, safe),
               lt::RandomPlayerAction(game, 1, rng, safe)});
    ASSERT_FALSE(game.done());
  }
}

}  // namespace
}  // namespace luxrl::lux
