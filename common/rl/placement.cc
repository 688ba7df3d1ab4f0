#include "common/rl/placement.h"

#include <algorithm>
#include <array>
#include <cstdlib>
#include <limits>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"

namespace luxrl::rl {
namespace {

constexpr int kNearest = 4;
constexpr double kNearestWeights[kNearest] = {1.0, 1.0 / 2, 1.0 / 3, 1.0 / 4};
// kImproved: rubble is summed within this Manhattan distance of the spawn, and
// enemy factory centres closer than kEnemyRadius cost enemy_weight per tile.
constexpr int kRubbleRadius = 3;
constexpr int kEnemyRadius = 10;

// Per tile, the Manhattan distances to the kNearest nearest tiles of a set
// (ascending), by a multi-source BFS in which every tile accepts the first
// kNearest distinct sources that reach it. On a grid without obstacles BFS
// distance is Manhattan distance, and the accepted distances are the true
// kNearest smallest ones (a source that a tile turns away is beaten there by
// kNearest others that also reach the next tile no later). Tiles reached by
// fewer than kNearest sources (fewer set tiles than kNearest) hold `missing` in
// the unused slots.
struct NearestCell {
  std::array<int32_t, kNearest> source;
  std::array<int32_t, kNearest> dist;
  int32_t count;
};

// Scratch reused between calls on the same thread (no allocation in steady
// state).
struct NearestScratch {
  std::vector<NearestCell> cells;
  std::vector<int32_t> queue;  // tile * kNearest + slot
};

void ComputeNearest(const lux::Board& b, const std::vector<int32_t>& set,
                    int32_t missing, NearestScratch& out) {
  const int n = b.NumCells();
  const int size = b.size;
  out.cells.assign(n, NearestCell{{}, {missing, missing, missing, missing}, 0});
  out.queue.resize(static_cast<size_t>(n) * kNearest);
  NearestCell* cells = out.cells.data();
  int32_t* queue = out.queue.data();
  size_t tail = 0;
  for (int t = 0; t < n; ++t) {
    if (set[t] == 0) continue;
    cells[t].source[0] = t;
    cells[t].dist[0] = 0;
    cells[t].count = 1;
    queue[tail++] = t * kNearest;
  }
  for (size_t head = 0; head < tail; ++head) {
    const int32_t tile = queue[head] / kNearest;
    const int32_t slot = queue[head] % kNearest;
    const int32_t source = cells[tile].source[slot];
    const int32_t nd = cells[tile].dist[slot] + 1;
    const int x = tile / size;
    const int y = tile - x * size;
    auto offer = [&](int32_t nt) {
      NearestCell& c = cells[nt];
      const int32_t k = c.count;
      if (k >= kNearest) return;
      for (int i = 0; i < k; ++i) {
        if (c.source[i] == source) return;
      }
      c.source[k] = source;
      c.dist[k] = nd;
      c.count = k + 1;
      queue[tail++] = nt * kNearest + k;
    };
    if (x > 0) offer(tile - size);
    if (x < size - 1) offer(tile + size);
    if (y > 0) offer(tile - 1);
    if (y < size - 1) offer(tile + 1);
  }
}

double WeightedNearest(const std::array<int32_t, kNearest>& d) {
  double s = 0;
  for (int i = 0; i < kNearest; ++i) s += kNearestWeights[i] * d[i];
  return s;
}

// The resource part of the score per tile, ice_weight * weighted ice distances
// + weighted ore distances, with the ice and ore maps it was computed for.
// Valid placements never change ice or ore (a spawn's footprint holds none), so
// one computation serves a whole placement phase.
struct ResourceScores {
  std::vector<int32_t> ice;
  std::vector<int32_t> ore;
  double ice_weight = 0;
  std::vector<double> score;

  void Update(const lux::Board& b, double weight) {
    if (!score.empty() && ice_weight == weight && ice == b.ice &&
        ore == b.ore) {
      return;
    }
    const int32_t missing = 2 * b.size;  // beyond any tile on the map
    thread_local NearestScratch ice_nearest, ore_nearest;
    ComputeNearest(b, b.ice, missing, ice_nearest);
    ComputeNearest(b, b.ore, missing, ore_nearest);
    const int n = b.NumCells();
    score.resize(n);
    for (int t = 0; t < n; ++t) {
      score[t] = weight * WeightedNearest(ice_nearest.cells[t].dist) +
                 WeightedNearest(ore_nearest.cells[t].dist);
    }
    ice = b.ice;
    ore = b.ore;
    ice_weight = weight;
  }
};

lux::PlayerAction ChooseWithScores(const lux::Game& game, int player,
                                   const PlacementConfig& config,
                                   ResourceScores& scores) {
  lux::PlayerAction action;  // placement kSkip: ignored by the engine
  if (player < 0 || player > 1) return action;
  if (game.phase() != lux::Phase::kPlacement || !game.IsPlacementTurn(player))
    return action;
  const lux::State& state = game.state();
  const lux::Team& team = state.teams[player];
  if (!team.exists || team.factories_to_place <= 0) return action;
  const lux::Board& b = state.board;
  const int n = b.NumCells();
  scores.Update(b, config.ice_weight);

  const bool improved = config.policy == PlacementPolicy::kImproved;
  const std::vector<lux::Factory>& enemies = state.factories[1 - player];

  int best = -1;
  double best_score = std::numeric_limits<double>::infinity();
  for (int t = 0; t < n; ++t) {
    if (!b.valid_spawns_mask[t]) continue;
    const int x = t / b.size;
    const int y = t % b.size;
    // The engine also refuses spawns whose footprint leaves the map or overlaps
    // a factory.
    if (!b.OnMap(x - 1, y - 1) || !b.OnMap(x + 1, y + 1)) continue;
    bool blocked = false;
    for (int dx = -1; dx <= 1 && !blocked; ++dx) {
      for (int dy = -1; dy <= 1; ++dy) {
        if (b.factory_occupancy[b.Index(x + dx, y + dy)] != -1) {
          blocked = true;
          break;
        }
      }
    }
    if (blocked) continue;
    double score = scores.score[t];
    if (improved) {
      int64_t rubble = 0;
      for (int dx = -kRubbleRadius; dx <= kRubbleRadius; ++dx) {
        const int r = kRubbleRadius - std::abs(dx);
        for (int dy = -r; dy <= r; ++dy) {
          if (b.OnMap(x + dx, y + dy))
            rubble += b.rubble[b.Index(x + dx, y + dy)];
        }
      }
      score += config.rubble_weight * static_cast<double>(rubble);
      int nearest_enemy = std::numeric_limits<int>::max();
      for (const lux::Factory& f : enemies) {
        nearest_enemy = std::min(nearest_enemy,
                                 std::abs(f.pos.x - x) + std::abs(f.pos.y - y));
      }
      if (nearest_enemy < kEnemyRadius) {
        score += config.enemy_weight * (kEnemyRadius - nearest_enemy);
      }
    }
    if (score < best_score) {
      best_score = score;
      best = t;
    }
  }
  if (best < 0) return action;  // no valid spawn left
  const int64_t water = team.init_water / team.factories_to_place;
  const int64_t metal = team.init_metal / team.factories_to_place;
  return lux::MakePlacement(best / b.size, best % b.size, water, metal);
}

}  // namespace

lux::PlayerAction ChoosePlacement(const lux::Game& game, int player,
                                  const PlacementConfig& config) {
  ResourceScores scores;
  return ChooseWithScores(game, player, config, scores);
}

absl::StatusOr<lux::Game> PlayBidAndPlacement(lux::Game game,
                                              const PlacementConfig& config) {
  if (game.done())
    return absl::FailedPreconditionError("the game has already ended");
  if (game.phase() == lux::Phase::kBid) {
    const lux::JointAction bids = {lux::MakeBid(0, 0), lux::MakeBid(0, 0)};
    if (game.Step(bids).done)
      return absl::FailedPreconditionError("the game ended at the bid");
  }
  ResourceScores scores;
  while (game.phase() == lux::Phase::kPlacement) {
    const lux::JointAction actions = {
        ChooseWithScores(game, 0, config, scores),
        ChooseWithScores(game, 1, config, scores)};
    if (game.Step(actions).done) {
      return absl::FailedPreconditionError(
          absl::StrCat("the game ended during placement (env step ",
                       game.state().env_steps, ")"));
    }
  }
  return game;
}

}  // namespace luxrl::rl
