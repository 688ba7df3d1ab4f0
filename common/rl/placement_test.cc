#include "common/rl/placement.h"

#include <algorithm>
#include <cstdlib>
#include <limits>
#include <vector>

#include "common/lux/mapgen.h"
#include "common/lux/testing/random_game.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"

namespace luxrl::rl {
namespace {

using lux::Game;
using lux::Phase;

PlacementConfig Config(PlacementPolicy policy) {
  PlacementConfig c;
  c.policy = policy;
  return c;
}

// The published score by brute force: sorted Manhattan distances to every ice /
// ore tile.
int BruteForcePublished(const lux::Board& b, double ice_weight) {
  const double w[4] = {1.0, 1.0 / 2, 1.0 / 3, 1.0 / 4};
  std::vector<int> ice_tiles, ore_tiles;
  for (int t = 0; t < b.NumCells(); ++t) {
    if (b.ice[t]) ice_tiles.push_back(t);
    if (b.ore[t]) ore_tiles.push_back(t);
  }
  auto weighted = [&](const std::vector<int>& tiles, int x, int y) {
    std::vector<int> d;
    for (int t : tiles)
      d.push_back(std::abs(t / b.size - x) + std::abs(t % b.size - y));
    std::sort(d.begin(), d.end());
    while (d.size() < 4) d.push_back(2 * b.size);
    double s = 0;
    for (int i = 0; i < 4; ++i) s += w[i] * d[i];
    return s;
  };
  int best = -1;
  double best_score = std::numeric_limits<double>::infinity();
  for (int t = 0; t < b.NumCells(); ++t) {
    if (!b.valid_spawns_mask[t]) continue;
    const int x = t / b.size, y = t % b.size;
    const double s =
        ice_weight * weighted(ice_tiles, x, y) + weighted(ore_tiles, x, y);
    if (s < best_score) {
      best_score = s;
      best = t;
    }
  }
  return best;
}

Game AfterBid(Game game) {
  game.Step({lux::MakeBid(0, 0), lux::MakeBid(0, 0)});
  return game;
}

TEST(PlacementTest, ChosenSpawnsAreValidOnManySeeds) {
  lux::EnvConfig config;
  for (PlacementPolicy policy :
       {PlacementPolicy::kPublished, PlacementPolicy::kImproved}) {
    const PlacementConfig pc = Config(policy);
    for (int64_t seed = 1; seed <= 40; ++seed) {
      ASSERT_OK_AND_ASSIGN(Game game, lux::ResetGame(config, seed));
      game = AfterBid(game);
      const int n = game.state().board.factories_per_team;
      while (game.phase() == Phase::kPlacement) {
        const int turn = game.IsPlacementTurn(0) ? 0 : 1;
        const lux::PlayerAction a = ChoosePlacement(game, turn, pc);
        const lux::PlayerAction other = ChoosePlacement(game, 1 - turn, pc);
        EXPECT_EQ(other.placement.kind, lux::PlacementAction::Kind::kSkip);
        ASSERT_EQ(a.placement.kind, lux::PlacementAction::Kind::kPlace);
        const lux::Board& b = game.state().board;
        ASSERT_TRUE(b.OnMap(static_cast<int>(a.placement.spawn_x),
                            static_cast<int>(a.placement.spawn_y)));
        EXPECT_EQ(
            b.valid_spawns_mask[b.Index(static_cast<int>(a.placement.spawn_x),
                                        static_cast<int>(a.placement.spawn_y))],
            1)
            << "seed " << seed;
        if (policy == PlacementPolicy::kPublished) {
          EXPECT_EQ(b.Index(static_cast<int>(a.placement.spawn_x),
                            static_cast<int>(a.placement.spawn_y)),
                    BruteForcePublished(b, pc.ice_weight))
              << "seed " << seed;
        }
        const size_t before = game.state().factories[turn].size();
        lux::JointAction joint;
        joint[turn] = a;
        joint[1 - turn] = other;
        ASSERT_FALSE(game.Step(joint).done);
        EXPECT_EQ(game.state().factories[turn].size(), before + 1)
            << "seed " << seed;
      }
      EXPECT_EQ(static_cast<int>(game.state().factories[0].size()), n);
      EXPECT_EQ(static_cast<int>(game.state().factories[1].size()), n);
    }
  }
}

TEST(PlacementTest, PlayBidAndPlacementReachesMainTurnZero) {
  lux::EnvConfig config;
  for (PlacementPolicy policy :
       {PlacementPolicy::kPublished, PlacementPolicy::kImproved}) {
    for (int64_t seed = 100; seed < 130; ++seed) {
      ASSERT_OK_AND_ASSIGN(Game fresh, lux::ResetGame(config, seed));
      ASSERT_OK_AND_ASSIGN(Game game,
                           PlayBidAndPlacement(fresh, Config(policy)));
      EXPECT_EQ(game.phase(), Phase::kMain);
      EXPECT_EQ(game.state().real_env_steps(), 0);
      EXPECT_FALSE(game.done());
      const int n = game.state().board.factories_per_team;
      const int pool = config.init_water_metal_per_factory * n;
      for (int p = 0; p < 2; ++p) {
        const lux::Team& team = game.state().teams[p];
        EXPECT_EQ(team.factories_to_place, 0);
        ASSERT_EQ(static_cast<int>(game.state().factories[p].size()), n)
            << "seed " << seed;
        int water = team.init_water, metal = team.init_metal;
        for (const lux::Factory& f : game.state().factories[p]) {
          water += f.cargo.water;
          metal += f.cargo.metal;
          EXPECT_EQ(f.cargo.water, f.cargo.metal);
          EXPECT_EQ(f.cargo.water,
                    config.init_water_metal_per_factory);  // bid 0: 150 each
        }
        EXPECT_EQ(water, pool);
        EXPECT_EQ(metal, pool);
        EXPECT_EQ(team.init_water, 0);
      }
      // Deterministic, and the same as choosing step by step.
      ASSERT_OK_AND_ASSIGN(Game again,
                           PlayBidAndPlacement(fresh, Config(policy)));
      Game stepwise = AfterBid(fresh);
      while (stepwise.phase() == Phase::kPlacement) {
        stepwise.Step({ChoosePlacement(stepwise, 0, Config(policy)),
                       ChoosePlacement(stepwise, 1, Config(policy))});
      }
      EXPECT_EQ(lux::testing::StateHash(stepwise.state()),
                lux::testing::StateHash(game.state()));
      for (int p = 0; p < 2; ++p) {
        ASSERT_EQ(again.state().factories[p].size(),
                  game.state().factories[p].size());
        for (size_t i = 0; i < game.state().factories[p].size(); ++i) {
          EXPECT_EQ(again.state().factories[p][i].pos,
                    game.state().factories[p][i].pos);
        }
      }
    }
  }
}

TEST(PlacementTest, UnevenPoolGivesTheRemainderToTheLastFactory) {
  // A pool that does not divide: 3 factories, 100 water and metal each side.
  lux::EnvConfig config;
  config.init_water_metal_per_factory = 100;
  lux::Board board = lux::Board::Empty(config.map_size, 3);
  for (int y : {10, 24, 38}) board.ice[board.Index(20, y)] = 1;
  board.ComputeInitialSpawnMask();
  ASSERT_OK_AND_ASSIGN(Game fresh, Game::FromBoard(config, board));
  Game game = AfterBid(fresh);
  // Player 0 bids 0 and wins the tie; take 7 off its pool by placing one
  // factory by hand.
  ASSERT_TRUE(game.IsPlacementTurn(0));
  game.Step({lux::MakePlacement(5, 5, 93, 93), lux::PlayerAction{}});
  ASSERT_EQ(game.state().teams[0].init_water, 207);
  while (game.phase() == Phase::kPlacement) {
    game.Step({ChoosePlacement(game, 0, {}), ChoosePlacement(game, 1, {})});
  }
  std::vector<int> water;
  for (const lux::Factory& f : game.state().factories[0])
    water.push_back(f.cargo.water);
  EXPECT_THAT(water, testing::ElementsAre(93, 103, 104));
  EXPECT_EQ(game.state().teams[0].init_water, 0);
}

TEST(PlacementTest, NoActionWhenNotThePlayersTurnOrNotPlacement) {
  lux::EnvConfig config;
  ASSERT_OK_AND_ASSIGN(Game fresh, lux::ResetGame(config, 7));
  EXPECT_EQ(ChoosePlacement(fresh, 0, {}).placement.kind,
            lux::PlacementAction::Kind::kSkip);
  ASSERT_OK_AND_ASSIGN(Game main, PlayBidAndPlacement(fresh, {}));
  EXPECT_EQ(ChoosePlacement(main, 0, {}).placement.kind,
            lux::PlacementAction::Kind::kSkip);
  EXPECT_EQ(ChoosePlacement(main, 1, {}).placement.kind,
            lux::PlacementAction::Kind::kSkip);
  EXPECT_EQ(ChoosePlacement(main, 2, {}).placement.kind,
            lux::PlacementAction::Kind::kSkip);
  // A game in the main phase is returned as it is.
  ASSERT_OK_AND_ASSIGN(Game same, PlayBidAndPlacement(main, {}));
  EXPECT_EQ(same.state().env_steps, main.state().env_steps);
}

// Player 0 places at (8, 24); one ice tile at (18, 24). The best spawns for
// player 1 are the four at distance 2 from it: (16, 24), 8 from the enemy, and
// three more 12 from it.
TEST(PlacementTest, ImprovedPolicyAvoidsEnemyFactories) {
  lux::EnvConfig config;
  lux::Board board = lux::Board::Empty(config.map_size, 2);
  board.ice[board.Index(18, 24)] = 1;
  board.ComputeInitialSpawnMask();
  ASSERT_OK_AND_ASSIGN(Game fresh, Game::FromBoard(config, board));
  Game game = AfterBid(fresh);
  ASSERT_TRUE(game.IsPlacementTurn(0));
  game.Step({lux::MakePlacement(8, 24, 150, 150), lux::PlayerAction{}});
  ASSERT_EQ(game.state().factories[0].size(), 1u);
  ASSERT_TRUE(game.IsPlacementTurn(1));

  const lux::PlayerAction published =
      ChoosePlacement(game, 1, Config(PlacementPolicy::kPublished));
  const lux::PlayerAction improved =
      ChoosePlacement(game, 1, Config(PlacementPolicy::kImproved));
  auto enemy_distance = [](const lux::PlayerAction& a) {
    return std::abs(a.placement.spawn_x - 8) +
           std::abs(a.placement.spawn_y - 24);
  };
  // The published heuristic takes the lowest index among the equal best: (16,
  // 24).
  EXPECT_EQ(published.placement.spawn_x, 16);
  EXPECT_EQ(published.placement.spawn_y, 24);
  EXPECT_LT(enemy_distance(published), 10);
  EXPECT_GE(enemy_distance(improved), 10);
  // Still next to the ice.
  EXPECT_EQ(std::abs(improved.placement.spawn_x - 18) +
                std::abs(improved.placement.spawn_y - 24),
            2);
  EXPECT_EQ(improved.placement.water.int_value, 150);
}

TEST(PlacementTest, ImprovedPolicyAvoidsRubble) {
  lux::EnvConfig config;
  lux::Board board = lux::Board::Empty(config.map_size, 1);
  board.ice[board.Index(24, 24)] = 1;
  board.ComputeInitialSpawnMask();
  // Rubble around the lowest-index best spawns (22, 24) and (24, 22).
  for (int x = 18; x <= 24; ++x) {
    for (int y = 18; y <= 24; ++y) {
      if (!board.ice[board.Index(x, y)]) board.rubble[board.Index(x, y)] = 80;
    }
  }
  ASSERT_OK_AND_ASSIGN(Game fresh, Game::FromBoard(config, board));
  Game game = AfterBid(fresh);
  const lux::PlayerAction published =
      ChoosePlacement(game, 0, Config(PlacementPolicy::kPublished));
  const lux::PlayerAction improved =
      ChoosePlacement(game, 0, Config(PlacementPolicy::kImproved));
  EXPECT_EQ(published.placement.spawn_x, 22);
  EXPECT_EQ(published.placement.spawn_y, 24);
  auto rubble_near = [&](const lux::PlayerAction& a) {
    int sum = 0;
    for (int t = 0; t < board.NumCells(); ++t) {
      const int d =
          std::abs(t / board.size - static_cast<int>(a.placement.spawn_x)) +
          std::abs(t % board.size - static_cast<int>(a.placement.spawn_y));
      if (d <= 3) sum += board.rubble[t];
    }
    return sum;
  };
  EXPECT_GT(rubble_near(published), 0);
  EXPECT_LT(rubble_near(improved), rubble_near(published));
  EXPECT_LE(std::abs(improved.placement.spawn_x - 24) +
                std::abs(improved.placement.spawn_y - 24),
            3);
}

}  // namespace
}  // namespace luxrl::rl
