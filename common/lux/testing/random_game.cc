#include "common/lux/testing/random_game.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <initializer_list>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include "common/lux/action_json.h"
#include "common/lux/obs_json.h"
#include "common/util/check.h"

namespace luxrl::lux::testing {
namespace {

using Json = nlohmann::ordered_json;

// Tiles a placed factory can clear from the spawn mask (a Manhattan diamond of
// radius 6).
constexpr int kSpawnDiamondTiles = 85;

// ---------------------------------------------------------------------------------------------
// Small helpers.

template <typename T>
const T& Pick(std::mt19937_64& rng, const std::vector<T>& v) {
  LUXRL_CHECK(!v.empty());
  return v[static_cast<size_t>(
      UniformInt(rng, 0, static_cast<int64_t>(v.size()) - 1))];
}

template <typename T>
void Shuffle(std::mt19937_64& rng, std::vector<T>& v) {
  for (size_t i = v.size(); i > 1; --i) {
    const size_t j =
        static_cast<size_t>(UniformInt(rng, 0, static_cast<int64_t>(i) - 1));
    std::swap(v[i - 1], v[j]);
  }
}

// Index drawn with the given (non-negative, not all zero) weights.
int Weighted(std::mt19937_64& rng, std::initializer_list<double> weights) {
  double total = 0;
  for (double w : weights) total += w;
  double r = UniformDouble(rng) * total;
  int i = 0;
  for (double w : weights) {
    if (r < w) return i;
    r -= w;
    ++i;
  }
  return static_cast<int>(weights.size()) - 1;
}

std::string UnitKey(int32_t id) { return "unit_" + std::to_string(id); }
std::string FactoryKey(int32_t id) { return "factory_" + std::to_string(id); }

// A fraction in [0, 0.99) that keeps truncation / floor of a non-negative value
// unchanged.
double Fraction(std::mt19937_64& rng) {
  return 0.01 * static_cast<double>(UniformInt(rng, 1, 98));
}

// `obj` with `key: value` inserted at position `pos` (0 = first). Keeps the
// other entries.
Json InsertAt(const Json& obj, size_t pos, const std::string& key, Json value) {
  Json out = Json::object();
  size_t i = 0;
  bool done = false;
  for (const auto& [k, v] : obj.items()) {
    if (i++ == pos) {
      out[key] = std::move(value);
      done = true;
    }
    if (k != key) out[k] = v;
  }
  if (!done) out[key] = std::move(value);
  return out;
}

Json InsertRandom(std::mt19937_64& rng, const Json& obj, const std::string& key,
                  Json value) {
  const size_t pos =
      static_cast<size_t>(UniformInt(rng, 0, static_cast<int64_t>(obj.size())));
  return InsertAt(obj, pos, key, std::move(value));
}

// Interesting numbers for malformed inputs.
Json SpecialNumber(std::mt19937_64& rng) {
  switch (UniformInt(rng, 0, 20)) {
    case 0:
      return 1e300;
    case 1:
      return -1e300;
    case 2:
      return static_cast<uint64_t>(1) << 63;  // 2^63: one past int64
    case 3:
      return std::numeric_limits<int64_t>::min();  // -2^63
    case 4:
      return std::numeric_limits<int64_t>::max();
    case 5:
      return std::numeric_limits<uint64_t>::max();
    case 6:
      return 1e19;
    case 7:
      return -1e19;
    case 8:
      return std::numeric_limits<int32_t>::max();
    case 9:
      return std::numeric_limits<int32_t>::min();
    case 10:
      return static_cast<int64_t>(1) << 31;
    case 11:
      return 9007199254740993.0;  // 2^53 + 1 (rounds)
    case 12:
      return -0.0;
    case 13:
      return 1e-300;
    case 14:
      return 0.5;
    case 15:
      return -0.5;
    case 16:
      return 1.99;
    case 17:
      return -1;
    case 18:
      return 10000;
    case 19:
      return 3002;
    default:
      return 2.0;
  }
}

// Any JSON value (depth-limited).
Json Garbage(std::mt19937_64& rng, int depth = 2) {
  switch (UniformInt(rng, 0, depth > 0 ? 8 : 6)) {
    case 0:
      return nullptr;
    case 1:
      return Chance(rng, 0.5);
    case 2:
      return UniformInt(rng, -10, 10);
    case 3:
      return SpecialNumber(rng);
    case 4: {
      static const char* kStrings[] = {
          "",   "abc", "1",    " 7 ",       "1_0", "1e3", "1.5",  "unit_0",
          "-0", "nan", "True", "factory_0", "\n",  "ñ",   "0x10", "null"};
      return kStrings[UniformInt(rng, 0, 15)];
    }
    case 5:
      return UniformDouble(rng) * 200 - 100;
    case 6:
      return Json::array();
    case 7: {
      Json a = Json::array();
      const int n = static_cast<int>(UniformInt(rng, 0, 7));
      for (int i = 0; i < n; ++i) a.push_back(Garbage(rng, depth - 1));
      return a;
    }
    default: {
      Json o = Json::object();
      const int n = static_cast<int>(UniformInt(rng, 0, 3));
      for (int i = 0; i < n; ++i) {
        o[Chance(rng, 0.3) ? std::string() : "k" + std::to_string(i)] =
            Garbage(rng, depth - 1);
      }
      return o;
    }
  }
}

// Garbage that is not a JSON object.
Json NonObjectGarbage(std::mt19937_64& rng) {
  for (;;) {
    Json g = Garbage(rng);
    if (!g.is_object()) return g;
  }
}

// ---------------------------------------------------------------------------------------------
// Boards.

void PlaceClusters(std::mt19937_64& rng, Board& b, std::vector<int32_t>& res,
                   const std::vector<int32_t>& other, int clusters) {
  for (int c = 0; c < clusters; ++c) {
    int x = static_cast<int>(UniformInt(rng, 0, b.size - 1));
    int y = static_cast<int>(UniformInt(rng, 0, b.size - 1));
    const int len = static_cast<int>(UniformInt(rng, 1, 8));
    for (int i = 0; i < len; ++i) {
      if (other[b.Index(x, y)] == 0) res[b.Index(x, y)] = 1;
      const int d = static_cast<int>(UniformInt(rng, 1, 4));
      x = std::clamp(x + kDeltaX[d], 0, b.size - 1);
      y = std::clamp(y + kDeltaY[d], 0, b.size - 1);
    }
  }
}

int CountValidSpawns(const Board& b) {
  int n = 0;
  for (uint8_t v : b.valid_spawns_mask) n += v != 0;
  return n;
}

int NeededSpawns(int factories_per_team) {
  return kSpawnDiamondTiles * (2 * factories_per_team - 1) + 1;
}

// ---------------------------------------------------------------------------------------------
// In-space random actions.

int64_t RandomAmount(std::mt19937_64& rng, const EnvConfig& c,
                     const UnitConfig& uc) {
  const int64_t max_amount = static_cast<int64_t>(c.max_transfer_amount) + 1;
  switch (Weighted(rng, {0.15, 0.35, 0.2, 0.1, 0.1, 0.1})) {
    case 0:
      return 0;
    case 1:
      return UniformInt(rng, 1, std::min<int64_t>(max_amount, 100));
    case 2:
      return UniformInt(rng, 0,
                        std::min<int64_t>(max_amount, uc.battery_capacity));
    case 3:
      return max_amount;
    case 4:
      return std::min<int64_t>(max_amount, uc.cargo_space);
    default:
      return UniformInt(rng, 0, max_amount);
  }
}

int64_t RandomRepeat(std::mt19937_64& rng) {
  switch (Weighted(rng, {0.6, 0.3, 0.07, 0.03})) {
    case 0:
      return 0;
    case 1:
      return UniformInt(rng, 1, 10);
    case 2:
      return UniformInt(rng, 0, 9999);
    default:
      return 9999;
  }
}

int64_t RandomN(std::mt19937_64& rng) {
  switch (Weighted(rng, {0.6, 0.3, 0.07, 0.03})) {
    case 0:
      return 1;
    case 1:
      return UniformInt(rng, 2, 10);
    case 2:
      return UniformInt(rng, 1, 9999);
    default:
      return 9999;
  }
}

UnitAction RandomUnitAction(std::mt19937_64& rng, const EnvConfig& c,
                            const UnitConfig& uc) {
  // move, transfer, pickup, dig, self-destruct, recharge
  const int type = Weighted(rng, {0.35, 0.15, 0.13, 0.22, 0.02, 0.13});
  std::array<int64_t, 6> v = {type,
                              UniformInt(rng, 0, kNumDirections - 1),
                              UniformInt(rng, 0, kNumResources - 1),
                              RandomAmount(rng, c, uc),
                              RandomRepeat(rng),
                              RandomN(rng)};
  if (type == static_cast<int>(ActionType::kRecharge) && Chance(rng, 0.7)) {
    v[3] = UniformInt(rng, 0,
                      std::min(uc.battery_capacity, c.max_transfer_amount + 1));
  }
  return FormatUnitAction(v);
}

std::vector<UnitAction> RandomQueue(std::mt19937_64& rng, const EnvConfig& c,
                                    const UnitConfig& uc) {
  const int64_t max_len = c.unit_action_queue_size;
  int64_t len = 0;
  switch (Weighted(rng, {0.1, 0.35, 0.3, 0.15, 0.1})) {
    case 0:
      len = 0;
      break;
    case 1:
      len = 1;
      break;
    case 2:
      len = UniformInt(rng, 1, std::min<int64_t>(5, max_len));
      break;
    case 3:
      len = UniformInt(rng, 1, max_len);
      break;
    default:
      len = max_len;
      break;
  }
  std::vector<UnitAction> q;
  for (int64_t i = 0; i < len; ++i) q.push_back(RandomUnitAction(rng, c, uc));
  return q;
}

class MainPolicy {
 public:
  MainPolicy(const Game& game, int player, std::mt19937_64& rng,
             const PolicyOptions& options)
      : game_(game),
        s_(game.state()),
        b_(s_.board),
        c_(s_.config),
        player_(player),
        rng_(rng),
        options_(options) {}

  MainAction Act() {
    MainAction m;
    m.kind = MainAction::Kind::kObject;
    bool tiles_ready = false;
    for (const Unit& u : s_.units[player_]) {
      if (!Chance(rng_, options_.unit_update_prob)) continue;
      const UnitConfig& uc = c_.Robot(u.type);
      std::vector<UnitAction> q;
      if (Chance(rng_, options_.goal_directed_prob)) {
        if (!tiles_ready) {
          CollectTiles();
          tiles_ready = true;
        }
        q = GoalQueue(u);
        if (q.size() > static_cast<size_t>(c_.unit_action_queue_size)) {
          q.resize(c_.unit_action_queue_size);
        }
      } else {
        q = RandomQueue(rng_, c_, uc);
      }
      m.entries.push_back(MakeQueueEntry(u.id, std::move(q)));
    }
    const int num_units = static_cast<int>(s_.units[player_].size());
    const int max_action = options_.allow_water ? 2 : 1;
    for (const Factory& f : s_.factories[player_]) {
      int action = -1;
      if (f.cargo.metal >= c_.Robot(UnitType::kHeavy).metal_cost &&
          Chance(rng_, 0.2)) {
        action = 1;
      } else if (f.cargo.metal >= c_.Robot(UnitType::kLight).metal_cost &&
                 num_units <
                     8 * static_cast<int>(s_.factories[player_].size()) &&
                 Chance(rng_, 0.1)) {
        action = 0;
      } else if (options_.allow_water && f.cargo.water > 120 &&
                 Chance(rng_, 0.4)) {
        action = 2;
      }
      if (Chance(rng_, options_.factory_action_prob)) {
        action = static_cast<int>(UniformInt(rng_, 0, max_action));
      }
      if (action >= 0) {
        m.entries.push_back(
            MakeFactoryEntry(f.id, static_cast<FactoryAction>(action)));
      }
    }
    if (Chance(rng_, 0.5)) Shuffle(rng_, m.entries);
    return m;
  }

 private:
  void CollectTiles() {
    for (int t = 0; t < b_.NumCells(); ++t) {
      if (b_.ice[t]) ice_.push_back(t);
      if (b_.ore[t]) ore_.push_back(t);
    }
    for (const Factory& f : s_.factories[player_])
      home_.push_back(b_.Index(f.pos));
  }

  int Nearest(Pos from, const std::vector<int>& tiles) const {
    int best = -1;
    int best_d = 0;
    for (int t : tiles) {
      const int d =
          std::abs(t / b_.size - from.x) + std::abs(t % b_.size - from.y);
      if (best == -1 || d < best_d) {
        best = t;
        best_d = d;
      }
    }
    return best;
  }

  // A move toward `target` (a tile index), n steps along one axis.
  UnitAction MoveToward(Pos from, int target) {
    const int dx = target / b_.size - from.x;
    const int dy = target % b_.size - from.y;
    if (dx == 0 && dy == 0) return MakeMove(0);
    const bool along_x =
        dy == 0 ||
        (dx != 0 &&
         UniformInt(rng_, 1, std::abs(dx) + std::abs(dy)) <= std::abs(dx));
    const int dir = along_x ? (dx > 0 ? 2 : 4) : (dy > 0 ? 3 : 1);
    const int dist = along_x ? std::abs(dx) : std::abs(dy);
    return MakeMove(dir, 0, UniformInt(rng_, 1, std::min(dist, 5)));
  }

  bool OwnFactoryTile(int x, int y) const {
    if (!b_.OnMap(x, y)) return false;
    return game_.FindFactory(player_, b_.factory_occupancy[b_.Index(x, y)]) !=
           nullptr;
  }

  std::vector<UnitAction> GoalQueue(const Unit& u) {
    const UnitConfig& uc = c_.Robot(u.type);
    const int max_amount = c_.max_transfer_amount + 1;
    const int tile = b_.Index(u.pos);
    const int carried = u.cargo.ice + u.cargo.ore;
    std::vector<UnitAction> q;
    // Deliver to an own factory on or next to the unit.
    if (carried > 0) {
      for (int d = 0; d < kNumDirections; ++d) {
        if (!OwnFactoryTile(u.pos.x + kDeltaX[d], u.pos.y + kDeltaY[d]))
          continue;
        if (u.cargo.ice > 0)
          q.push_back(MakeTransfer(d, 0, std::min(u.cargo.ice, max_amount)));
        if (u.cargo.ore > 0)
          q.push_back(MakeTransfer(d, 1, std::min(u.cargo.ore, max_amount)));
        return q;
      }
    }
    if (OwnFactoryTile(u.pos.x, u.pos.y) && u.power < uc.battery_capacity / 3) {
      q.push_back(MakePickup(
          4, std::min(uc.battery_capacity / 2 - u.power, max_amount)));
      return q;
    }
    const bool on_resource =
        b_.factory_occupancy[tile] == -1 && (b_.ice[tile] || b_.ore[tile]);
    if (on_resource && carried < uc.cargo_space && u.power >= uc.dig_cost) {
      q.push_back(MakeDig(0, UniformInt(rng_, 1, 5)));
      return q;
    }
    int target = -1;
    if (carried >= uc.cargo_space / 4 || u.power < uc.battery_capacity / 5) {
      target = Nearest(u.pos, home_);
    } else {
      target = Nearest(u.pos, Chance(rng_, 0.7) || ore_.empty() ? ice_ : ore_);
    }
    if (target < 0) return RandomQueue(rng_, c_, uc);
    q.push_back(MoveToward(u.pos, target));
    if (Chance(rng_, 0.3)) q.push_back(MakeDig(0, UniformInt(rng_, 1, 3)));
    return q;
  }

  const Game& game_;
  const State& s_;
  const Board& b_;
  const EnvConfig& c_;
  const int player_;
  std::mt19937_64& rng_;
  const PolicyOptions& options_;
  std::vector<int> ice_, ore_, home_;
};

BidAction RandomBid(const Game& game, std::mt19937_64& rng,
                    const PolicyOptions& options) {
  const int64_t pool =
      static_cast<int64_t>(game.config().init_water_metal_per_factory) *
      game.state().board.factories_per_team;
  BidAction a;
  a.kind = BidAction::Kind::kValid;
  a.faction = static_cast<int>(UniformInt(rng, 0, kFactionNames.size() - 1));
  a.bid = JsonNumber::Int(0);
  if (!Chance(rng, options.nonzero_bid_prob)) return a;
  switch (Weighted(rng, {0.35, 0.2, 0.15, 0.1, 0.1, 0.04, 0.04, 0.02})) {
    case 0:
      a.bid = JsonNumber::Int(UniformInt(rng, 1, std::min<int64_t>(pool, 40)));
      break;
    case 1:
      a.bid = JsonNumber::Int(-UniformInt(rng, 1, std::min<int64_t>(pool, 40)));
      break;
    case 2:
      a.bid = JsonNumber::Float((UniformDouble(rng) * 2 - 1) *
                                std::min<int64_t>(pool, 60));
      break;
    case 3:
      a.bid = JsonNumber::Float(Chance(rng, 0.5) ? -0.5 : 0.5);
      break;
    case 4:
      a.bid = {JsonNumber::Kind::kBool, Chance(rng, 0.5) ? 1 : 0, 0.0};
      break;
    case 5:
      a.bid = JsonNumber::Int(UniformInt(rng, -pool, pool));
      break;
    case 6:
      a.bid = JsonNumber::Int(Chance(rng, 0.5) ? pool : -pool);
      break;
    default:
      // floor(|bid|) == pool: valid, the winner's factories get no water
      // (7b.8).
      a.bid = JsonNumber::Float(static_cast<double>(pool) + 0.9);
      break;
  }
  return a;
}

JsonNumber RandomPlacementAmount(std::mt19937_64& rng, int pool, int to_place) {
  const int base = pool / std::max(1, to_place);
  int64_t v = 0;
  switch (Weighted(rng, {0.7, 0.1, 0.1, 0.1})) {
    case 0:
      v = std::max(
          0, base + static_cast<int>(UniformInt(rng, -base / 4, base / 4)));
      break;
    case 1:
      v = pool;
      break;
    case 2:
      v = static_cast<int64_t>(pool) +
          UniformInt(rng, 1, 1000);  // clipped to the pool
      break;
    default:
      v = UniformInt(rng, 0, std::max(0, pool));
      break;
  }
  if (Chance(rng, 0.2))
    return JsonNumber::Float(static_cast<double>(v) + Fraction(rng));
  return JsonNumber::Int(v);
}

PlacementAction RandomPlacement(const Game& game, int player,
                                std::mt19937_64& rng,
                                const PolicyOptions& options) {
  const State& s = game.state();
  const Board& b = s.board;
  const Team& team = s.teams[player];
  PlacementAction a;
  a.kind = PlacementAction::Kind::kSkip;
  const bool turn = game.IsPlacementTurn(player);
  if (!turn && !Chance(rng, options.out_of_turn_placement_prob)) return a;
  std::vector<int> valid, invalid;
  for (int t = 0; t < b.NumCells(); ++t)
    (b.valid_spawns_mask[t] ? valid : invalid).push_back(t);
  int spawn = -1;
  a.water =
      RandomPlacementAmount(rng, team.init_water, team.factories_to_place);
  a.metal =
      RandomPlacementAmount(rng, team.init_metal, team.factories_to_place);
  if (turn && Chance(rng, options.bad_placement_prob)) {
    switch (UniformInt(rng, 0, 3)) {
      case 0:
        return a;  // skip: this placement opportunity is lost
      case 1:
        if (!invalid.empty()) spawn = Pick(rng, invalid);
        break;
      case 2:
        a.water = JsonNumber::Int(-UniformInt(rng, 1, 100));
        break;
      default:
        a.metal = JsonNumber::Float(-Fraction(rng));
        break;
    }
  }
  if (spawn < 0) {
    if (valid.empty()) return a;
    spawn = Pick(rng, valid);
    if (Chance(rng, options.goal_directed_prob)) {
      // Near ice, like a sensible agent: the best of a few random candidates.
      std::vector<int> ice;
      for (int t = 0; t < b.NumCells(); ++t) {
        if (b.ice[t]) ice.push_back(t);
      }
      int best_d = -1;
      for (int k = 0; k < 24 && !ice.empty(); ++k) {
        const int cand = k == 0 ? spawn : Pick(rng, valid);
        int d = -1;
        for (int t : ice) {
          const int dt = std::abs(t / b.size - cand / b.size) +
                         std::abs(t % b.size - cand % b.size);
          if (d < 0 || dt < d) d = dt;
        }
        if (best_d < 0 || d < best_d) {
          best_d = d;
          spawn = cand;
        }
      }
    }
  }
  a.kind = PlacementAction::Kind::kPlace;
  a.spawn_x = spawn / b.size;
  a.spawn_y = spawn % b.size;
  return a;
}

// One 6-vector as JSON, canonical or with an equivalent random encoding.
Json VectorToJson(const UnitAction& a, const EnvConfig& c,
                  std::mt19937_64* rng) {
  std::array<int64_t, 6> v = {a.type,   a.direction, a.resource,
                              a.amount, a.repeat,    a.n};
  if (rng == nullptr) return Json(v);
  if (Chance(*rng, 0.5)) {
    // Fields the type ignores may carry any in-bounds value.
    const bool keeps_dir = a.type == 0 || a.type == 1;
    const bool keeps_res = a.type == 1 || a.type == 2;
    const bool keeps_amount = a.type == 1 || a.type == 2 || a.type == 5;
    if (!keeps_dir) v[1] = UniformInt(*rng, 0, kNumDirections - 1);
    if (!keeps_res) v[2] = UniformInt(*rng, 0, kNumResources - 1);
    if (!keeps_amount) v[3] = UniformInt(*rng, 0, c.max_transfer_amount + 1);
  }
  Json out = Json::array();
  switch (Weighted(*rng, {0.7, 0.15, 0.15})) {
    case 0:
      for (int64_t x : v) out.push_back(x);
      break;
    case 1:  // floats truncate toward zero (all values are non-negative)
      for (int64_t x : v) {
        if (Chance(*rng, 0.5)) {
          out.push_back(static_cast<double>(x) + Fraction(*rng));
        } else {
          out.push_back(x);
        }
      }
      break;
    default:  // decimal strings, no floats in the same vector
      for (int64_t x : v) {
        if (Chance(*rng, 0.5)) {
          out.push_back(std::to_string(x));
        } else {
          out.push_back(x);
        }
      }
      break;
  }
  return out;
}

Json MainToJson(const MainAction& m, const EnvConfig& c, std::mt19937_64* rng) {
  if (m.kind == MainAction::Kind::kNull) return nullptr;
  if (m.kind == MainAction::Kind::kNotObject) return 0;
  Json out = Json::object();
  for (const ActionEntry& e : m.entries) {
    switch (e.target) {
      case ActionEntry::Target::kFactory: {
        Json v = static_cast<int>(e.factory_action);
        if (rng != nullptr && e.factory_action <= 1 && Chance(*rng, 0.2)) {
          v = e.factory_action == 1;
        }
        out[FactoryKey(e.id)] = std::move(v);
        break;
      }
      case ActionEntry::Target::kUnit: {
        Json q = Json::array();
        for (const UnitAction& a : e.queue)
          q.push_back(VectorToJson(a, c, rng));
        out[UnitKey(e.id)] = std::move(q);
        break;
      }
      case ActionEntry::Target::kOther:
        out["other_" + std::to_string(e.id)] = 0;
        break;
    }
  }
  return out;
}

Json BidToJson(const BidAction& a, std::mt19937_64* rng) {
  switch (a.kind) {
    case BidAction::Kind::kFailNoTeam:
      return nullptr;
    case BidAction::Kind::kFailWithTeam:
      return Json{{"faction", kFactionNames[a.faction]}, {"bid", "0"}};
    case BidAction::Kind::kValid:
      break;
  }
  Json out = Json::object();
  const bool bid_first = rng != nullptr && Chance(*rng, 0.3);
  if (bid_first) out["bid"] = JsonNumberToJson(a.bid);
  out["faction"] = kFactionNames[a.faction];
  if (!bid_first) out["bid"] = JsonNumberToJson(a.bid);
  if (rng != nullptr && Chance(*rng, 0.1)) out["comment"] = Garbage(*rng);
  return out;
}

Json PlacementAmountToJson(const JsonNumber& n, std::mt19937_64* rng) {
  if (rng != nullptr && n.kind == JsonNumber::Kind::kInt && n.int_value >= 0 &&
      n.int_value < (int64_t{1} << 40) && Chance(*rng, 0.2)) {
    return static_cast<double>(n.int_value) + Fraction(*rng);
  }
  return JsonNumberToJson(n);
}

Json PlacementToJson(const PlacementAction& a, std::mt19937_64* rng) {
  switch (a.kind) {
    case PlacementAction::Kind::kNull:
      return nullptr;
    case PlacementAction::Kind::kRaises:
      return 5;
    case PlacementAction::Kind::kSkip: {
      if (rng == nullptr) return Json::object();
      switch (UniformInt(*rng, 0, 5)) {
        case 0:
          return Json::object();
        case 1:
          return Json{{"spawn", {a.spawn_x, a.spawn_y}}};
        case 2:
          return Json{{"water", 10}, {"metal", 10}};
        case 3:
          return Json::array();
        case 4:
          return "skip";
        default:
          return Json::array({"spawn", "water"});
      }
    }
    case PlacementAction::Kind::kPlace:
      break;
  }
  std::vector<std::pair<std::string, Json>> fields = {
      {"spawn", Json::array({a.spawn_x, a.spawn_y})},
      {"water", PlacementAmountToJson(a.water, rng)},
      {"metal", PlacementAmountToJson(a.metal, rng)}};
  if (rng != nullptr) {
    if (Chance(*rng, 0.3)) Shuffle(*rng, fields);
    if (Chance(*rng, 0.1)) fields.emplace_back("note", Garbage(*rng));
  }
  Json out = Json::object();
  for (auto& [k, v] : fields) out[k] = std::move(v);
  return out;
}

// ---------------------------------------------------------------------------------------------
// Malformed actions.

MalformedAction MalformedBid(const Game& game, std::mt19937_64& rng) {
  const int64_t pool =
      static_cast<int64_t>(game.config().init_water_metal_per_factory) *
      game.state().board.factories_per_team;
  const std::string faction =
      kFactionNames[UniformInt(rng, 0, kFactionNames.size() - 1)];
  MalformedAction m;
  switch (UniformInt(rng, 0, 9)) {
    case 0:
      m = {nullptr, true, "bid: null"};
      break;
    case 1:
      m = {NonObjectGarbage(rng), true, "bid: not an object"};
      break;
    case 2:
      m = {Json{{"bid", 0}}, true, "bid: no faction"};
      break;
    case 3:
      m = {Json{{"faction", faction}}, true, "bid: no bid"};
      break;
    case 4: {
      Json f = Garbage(rng);
      if (f.is_string())
        f = f.get<std::string>() + "X";  // never a faction name
      m = {Json{{"faction", f}, {"bid", 0}}, true, "bid: bad faction"};
      break;
    }
    case 5: {
      Json bid;
      switch (UniformInt(rng, 0, 4)) {
        case 0:
          bid = "5";
          break;
        case 1:
          bid = nullptr;
          break;
        case 2:
          bid = Json::array({1});
          break;
        case 3:
          bid = Json::object();
          break;
        default:
          bid = "abc";
          break;
      }
      m = {Json{{"faction", faction}, {"bid", bid}}, true,
           "bid: bid not a number"};
      break;
    }
    case 6: {
      Json bid;
      switch (UniformInt(rng, 0, 7)) {
        case 0:
          bid = 1e300;
          break;
        case 1:
          bid = -1e300;
          break;
        case 2:
          bid = static_cast<uint64_t>(1) << 63;
          break;
        case 3:
          bid = std::numeric_limits<int64_t>::min();
          break;
        case 4:
          bid = std::numeric_limits<int64_t>::max();
          break;
        case 5:
          bid = pool + 1;
          break;
        case 6:
          bid = -(pool + 1);
          break;
        default:
          bid = static_cast<double>(pool) + 1.0;
          break;
      }
      m = {Json{{"faction", faction}, {"bid", bid}}, true,
           "bid: above the pool: " + bid.dump()};
      break;
    }
    case 7: {
      Json bid;
      switch (UniformInt(rng, 0, 5)) {
        case 0:
          bid = static_cast<double>(pool) + 0.9;
          break;
        case 1:
          bid = -static_cast<double>(pool) - 0.9;
          break;
        case 2:
          bid = true;
          break;
        case 3:
          bid = -0.0;
          break;
        case 4:
          bid = 1e-300;
          break;
        default:
          bid = -pool;
          break;
      }
      m = {Json{{"faction", faction}, {"bid", bid}}, false,
           "bid: borderline " + bid.dump()};
      break;
    }
    default: {
      Json o = Json{{"faction", faction}, {"bid", UniformInt(rng, -3, 3)}};
      o[Chance(rng, 0.5) ? std::string() : "extra"] = Garbage(rng);
      m = {o, false, "bid: extra key"};
      break;
    }
  }
  return m;
}

MalformedAction MalformedPlacement(const Game& game, int player,
                                   std::mt19937_64& rng) {
  const State& s = game.state();
  const int size = s.board.size;
  const Team& team = s.teams[player];
  // Whether this player's placement is actually looked at (otherwise most
  // values are ignored).
  const bool live = team.exists && game.IsPlacementTurn(player) &&
                    team.factories_to_place > 0;
  const Json spawn =
      Json::array({UniformInt(rng, 1, size - 2), UniformInt(rng, 1, size - 2)});
  const Json water = UniformInt(rng, 0, 300);
  const Json metal = UniformInt(rng, 0, 300);
  auto place = [&](Json sp, Json w, Json me) {
    Json o = Json::object();
    o["spawn"] = std::move(sp);
    o["water"] = std::move(w);
    o["metal"] = std::move(me);
    return o;
  };
  switch (UniformInt(rng, 0, 9)) {
    case 0:
      return {nullptr, true, "placement: null"};
    case 1: {
      Json v = Chance(rng, 0.5) ? Json(Chance(rng, 0.5)) : SpecialNumber(rng);
      return {v, live, "placement: number " + v.dump()};
    }
    case 2: {
      Json v = Chance(rng, 0.5) ? Json::array({"metal", "spawn", 3, "water"})
                                : Json("spawn+water+metal");
      return {v, live, "placement: container holding the key names"};
    }
    case 3: {
      Json v;
      switch (UniformInt(rng, 0, 4)) {
        case 0:
          v = Json::object();
          break;
        case 1:
          v = Json{{"spawn", Garbage(rng)}, {"water", Garbage(rng)}};
          break;
        case 2:
          v = Json{{"", 1}};
          break;
        case 3:
          v = Json::array({Garbage(rng)});
          break;
        default:
          v = "abc";
          break;
      }
      return {v, false, "placement: skip-like " + v.dump()};
    }
    case 4: {
      Json sp;
      switch (UniformInt(rng, 0, 12)) {
        case 0:
          sp = Json::array(
              {static_cast<double>(spawn[0].get<int64_t>()), spawn[1]});
          break;
        case 1:
          sp = Json::array({size, spawn[1]});
          break;
        case 2:
          sp = Json::array({spawn[0], size + UniformInt(rng, 0, 100)});
          break;
        case 3:
          sp = Json::array({1e300, 1});
          break;
        case 4:
          sp = Json::array({static_cast<uint64_t>(1) << 63, 0});
          break;
        case 5:
          sp = Json::array({std::numeric_limits<int64_t>::min(), 0});
          break;
        case 6:
          sp = Json::array({spawn[0]});
          break;
        case 7:
          sp = Json::array({spawn[0], spawn[1], 0});
          break;
        case 8:
          sp = nullptr;
          break;
        case 9:
          sp = "1,1";
          break;
        case 10:
          sp = Json::array({Json::array({1}), Json::array({2})});
          break;
        case 11:
          sp = Json::array({-size - 1, 1});
          break;
        default:
          sp = Json::array({spawn[0], 2.5});
          break;
      }
      return {place(sp, water, metal), live,
              "placement: bad spawn " + sp.dump()};
    }
    case 5: {
      Json bad;
      switch (UniformInt(rng, 0, 3)) {
        case 0:
          bad = "10";
          break;
        case 1:
          bad = nullptr;
          break;
        case 2:
          bad = Json::array();
          break;
        default:
          bad = Json::object();
          break;
      }
      const bool bad_water = Chance(rng, 0.5);
      return {place(spawn, bad_water ? bad : water, bad_water ? metal : bad),
              live,
              std::string("placement: non-number ") +
                  (bad_water ? "water " : "metal ") + bad.dump()};
    }
    case 6: {
      Json w = Chance(rng, 0.5) ? SpecialNumber(rng) : water;
      Json me = Chance(rng, 0.5) ? SpecialNumber(rng) : metal;
      return {place(spawn, w, me), false,
              "placement: odd amounts " + w.dump() + " " + me.dump()};
    }
    case 7: {
      // Negative coordinates wrap (garbage but no failure), bools count as
      // integers.
      Json sp = Chance(rng, 0.5) ? Json::array({-1, -UniformInt(rng, 1, size)})
                                 : Json::array({true, false});
      return {place(sp, water, metal), false,
              "placement: wrapping spawn " + sp.dump()};
    }
    case 8: {
      // Mixed: a negative amount is ignored (or the other value raises): no
      // promise.
      Json v = place(spawn, -1, Garbage(rng));
      return {v, false, "placement: negative water with odd metal"};
    }
    default: {
      Json v = place(spawn, water, metal);
      v[Chance(rng, 0.5) ? std::string() : "extra"] = Garbage(rng);
      return {v, false, "placement: extra key"};
    }
  }
}

// A valid 6-vector as a JSON array of integers.
Json ValidVector(std::mt19937_64& rng, const EnvConfig& c,
                 const UnitConfig& uc) {
  const UnitAction a = RandomUnitAction(rng, c, uc);
  return Json::array(
      {a.type, a.direction, a.resource, a.amount, a.repeat, a.n});
}

// An out-of-space 6-vector (or a value standing in for one), always failing.
Json BadVector(std::mt19937_64& rng, const EnvConfig& c, const UnitConfig& uc,
               std::string& what) {
  Json v = ValidVector(rng, c, uc);
  const int64_t max_amount = static_cast<int64_t>(c.max_transfer_amount) + 1;
  switch (UniformInt(rng, 0, 8)) {
    case 0: {
      const int64_t len =
          Chance(rng, 0.5) ? UniformInt(rng, 0, 5) : UniformInt(rng, 7, 9);
      Json w = Json::array();
      for (int64_t i = 0; i < len; ++i) w.push_back(i < 6 ? v[i] : Json(0));
      what = "vector of length " + std::to_string(len);
      return w;
    }
    case 1: {
      static const std::array<std::pair<int, int64_t>, 13> kBad = {
          {{0, 6},
           {0, -1},
           {0, 100},
           {1, 5},
           {1, -1},
           {2, 5},
           {2, -1},
           {3, -1},
           {3, -2},
           {4, -1},
           {4, 10000},
           {5, 0},
           {5, 10000}}};
      const auto& [field, value] = kBad[UniformInt(rng, 0, kBad.size() - 1)];
      v[field] = value;
      if (field == 3 && value == -2) v[3] = max_amount + 1;
      what = "out-of-bounds field " + std::to_string(field);
      return v;
    }
    case 2: {
      static const Json kHuge[] = {1e300,
                                   -1e300,
                                   static_cast<uint64_t>(1) << 63,
                                   std::numeric_limits<int64_t>::min(),
                                   std::numeric_limits<int64_t>::max(),
                                   std::numeric_limits<uint64_t>::max(),
                                   1e19,
                                   -1e19};
      const int field = static_cast<int>(UniformInt(rng, 0, 5));
      v[field] = kHuge[UniformInt(rng, 0, 7)];
      what = "huge field " + std::to_string(field) + " = " + v[field].dump();
      return v;
    }
    case 3:
      v[5] = Chance(rng, 0.5) ? 0.9 : -0.2;  // truncates to 0
      what = "float n truncating to 0";
      return v;
    case 4:
      v[4] = -1.5;  // truncates to -1
      what = "float repeat -1.5";
      return v;
    case 5: {
      const int field = static_cast<int>(UniformInt(rng, 0, 5));
      static const Json kNotNumbers[] = {nullptr,
                                         Json::array(),
                                         Json::array({1}),
                                         Json::object(),
                                         "abc",
                                         "1.5",
                                         "",
                                         "1e3"};
      v[field] = kNotNumbers[UniformInt(rng, 0, 7)];
      what = "non-number field " + v[field].dump();
      return v;
    }
    case 6: {
      // Strings and floats in one vector: numpy makes a string array, "1.5" is
      // no int literal.
      Json w = Json::array();
      for (const Json& x : v) w.push_back(x.dump());
      w[UniformInt(rng, 0, 5)] = 1.5;
      what = "strings mixed with a float";
      return w;
    }
    case 7:
      what = "nested vector";
      return Json::array({v});
    default:
      what = "object instead of a vector";
      return Json{{"type", 0}};
  }
}

MalformedAction MalformedMain(const Game& game, int player,
                              std::mt19937_64& rng) {
  const State& s = game.state();
  const EnvConfig& c = s.config;
  const int enemy = 1 - player;
  PolicyOptions options;
  options.unit_update_prob = 0.5;
  Json obj = RandomPlayerActionJson(game, player, rng, options);
  MalformedAction m;
  const int64_t rounds = UniformInt(rng, 1, 3);
  std::vector<std::string> mutated;
  for (int64_t r = 0; r < rounds; ++r) {
    const std::vector<Unit>& units = s.units[player];
    const std::vector<Factory>& factories = s.factories[player];
    auto add_key = [&](const std::string& key, Json value) {
      if (obj.contains(key)) return false;
      obj = InsertRandom(rng, obj, key, std::move(value));
      mutated.push_back(key);
      return true;
    };
    auto is_mutated = [&](const std::string& key) {
      return std::find(mutated.begin(), mutated.end(), key) != mutated.end();
    };
    // An own unit / factory whose entry no earlier mutation touched (so that a
    // later one cannot undo an earlier must-fail), or nullptr.
    auto free_unit = [&]() -> const Unit* {
      std::vector<const Unit*> free;
      for (const Unit& u : units) {
        if (!is_mutated(UnitKey(u.id))) free.push_back(&u);
      }
      return free.empty() ? nullptr : Pick(rng, free);
    };
    auto free_factory = [&]() -> const Factory* {
      std::vector<const Factory*> free;
      for (const Factory& f : factories) {
        if (!is_mutated(FactoryKey(f.id))) free.push_back(&f);
      }
      return free.empty() ? nullptr : Pick(rng, free);
    };
    auto set_key = [&](const std::string& key, Json value) {
      obj[key] = std::move(value);
      mutated.push_back(key);
    };
    auto note = [&](bool must, const std::string& what) {
      m.must_fail = m.must_fail || must;
      if (!m.description.empty()) m.description += "; ";
      m.description += what;
    };
    const UnitConfig& light = c.Robot(UnitType::kLight);
    switch (UniformInt(rng, 0, 13)) {
      case 0:
        m.value = nullptr;
        note(true, "main: null");
        return m;
      case 1:
        m.value = NonObjectGarbage(rng);
        note(true, "main: not an object " + m.value.dump());
        return m;
      case 2: {
        const int32_t id =
            s.global_id + static_cast<int32_t>(UniformInt(rng, 0, 5));
        const bool unit = Chance(rng, 0.5);
        if (add_key(
                unit ? UnitKey(id) : FactoryKey(id),
                unit ? Json::array({ValidVector(rng, c, light)}) : Json(0))) {
          note(true, "main: unknown id " + std::to_string(id));
        }
        break;
      }
      case 3: {
        if (!s.units[enemy].empty() && Chance(rng, 0.5)) {
          const int32_t id = Pick(rng, s.units[enemy]).id;
          if (add_key(UnitKey(id), Json::array()))
            note(true, "main: enemy unit");
        } else if (!s.factories[enemy].empty()) {
          const int32_t id = Pick(rng, s.factories[enemy]).id;
          if (add_key(FactoryKey(id), 0)) note(true, "main: enemy factory");
        }
        break;
      }
      case 4: {
        // Own ids under the wrong prefix, and ids no longer alive.
        std::vector<std::string> keys;
        for (const Factory& f : factories) keys.push_back(UnitKey(f.id));
        for (const Unit& u : units) keys.push_back(FactoryKey(u.id));
        for (int32_t id = 0; id < s.global_id; ++id) {
          if (game.FindUnit(player, id) == nullptr &&
              game.FindFactory(player, id) == nullptr &&
              game.FindUnit(enemy, id) == nullptr &&
              game.FindFactory(enemy, id) == nullptr) {
            keys.push_back(Chance(rng, 0.5) ? UnitKey(id) : FactoryKey(id));
          }
        }
        if (keys.empty()) break;
        const std::string key = Pick(rng, keys);
        const bool is_unit = key.rfind("unit_", 0) == 0;
        if (add_key(key, is_unit ? Json::array() : Json(0)))
          note(true, "main: key " + key);
        break;
      }
      case 5: {
        static const char* kKeys[] = {"",
                                      "foo",
                                      "unit",
                                      "unit_",
                                      "factory_",
                                      "Unit_1",
                                      "unit_ 1",
                                      "unit_1x",
                                      "unit_-1",
                                      "unit_+1",
                                      "factory_unit_1",
                                      "unit_99999999999999999999",
                                      "unit_1e3",
                                      "player_0",
                                      "factory_0.0"};
        std::string key = kKeys[UniformInt(rng, 0, 14)];
        if (key == "unit_1x" && !units.empty())
          key = UnitKey(units[0].id) + "x";
        if (!units.empty() && Chance(rng, 0.3)) {
          key = "unit_0" + std::to_string(units[0].id);  // leading zero
        }
        if (add_key(key, Chance(rng, 0.5) ? Json::array() : Json(0))) {
          note(true, "main: bad key '" + key + "'");
        }
        break;
      }
      case 6: {
        const Unit* u = free_unit();
        if (u == nullptr) break;
        static const Json kNotLists[] = {
            0, 1, 2.5, "[]", nullptr, Json::object(), true, 1e300};
        const Json v = kNotLists[UniformInt(rng, 0, 7)];
        set_key(UnitKey(u->id), v);
        note(true, "main: unit value " + v.dump());
        break;
      }
      case 7: {
        const Unit* u = free_unit();
        if (u == nullptr) break;
        Json q = Json::array();
        const int64_t len = c.unit_action_queue_size + UniformInt(rng, 1, 10);
        for (int64_t i = 0; i < len; ++i)
          q.push_back(ValidVector(rng, c, light));
        set_key(UnitKey(u->id), std::move(q));
        note(true, "main: queue of " + std::to_string(len));
        break;
      }
      case 8: {
        const Unit* u = free_unit();
        if (u == nullptr) break;
        set_key(UnitKey(u->id), ValidVector(rng, c, light));
        note(true, "main: flat vector");
        break;
      }
      case 9: {
        const Unit* up = free_unit();
        if (up == nullptr) break;
        const Unit& u = *up;
        Json q = Json::array();
        const int64_t len =
            UniformInt(rng, 1, std::max(1, c.unit_action_queue_size));
        const int64_t bad_at = UniformInt(rng, 0, len - 1);
        std::string what;
        for (int64_t i = 0; i < len; ++i) {
          q.push_back(i == bad_at ? BadVector(rng, c, c.Robot(u.type), what)
                                  : ValidVector(rng, c, c.Robot(u.type)));
        }
        set_key(UnitKey(u.id), std::move(q));
        note(true,
             "main: bad vector (" + what + ") at " + std::to_string(bad_at));
        break;
      }
      case 10: {
        const Factory* f = free_factory();
        if (f == nullptr) break;
        static const Json kBad[] = {3,
                                    -1,
                                    2.5,
                                    1.0,
                                    "1",
                                    nullptr,
                                    Json::array(),
                                    Json::object(),
                                    1e300,
                                    static_cast<uint64_t>(1) << 63,
                                    std::numeric_limits<int64_t>::min(),
                                    Json::array({1})};
        const Json v = kBad[UniformInt(rng, 0, 11)];
        set_key(FactoryKey(f->id), v);
        note(true, "main: factory value " + v.dump());
        break;
      }
      case 11: {
        // Borderline encodings that are in the action space (or at least
        // promise nothing).
        const Unit* up = free_unit();
        if (up == nullptr) break;
        const Unit& u = *up;
        Json q = Json::array();
        switch (UniformInt(rng, 0, 4)) {
          case 0:
            break;  // empty queue: valid
          case 1:
            q.push_back(Json::array({false, true, false, 0, 0, true}));
            break;
          case 2:
            q.push_back(Json::array({"0", " 2", "+0", "0", "1_0", "3"}));
            break;
          case 3:
            q.push_back(Json::array({0, 1, 0, 0, -0.5, 1.99}));
            break;
          default:
            q.push_back(Json::array({"5", "0", "0", "3001", "0", "9999"}));
            break;
        }
        set_key(UnitKey(u.id), std::move(q));
        note(false, "main: borderline vector");
        break;
      }
      case 12: {
        const Factory* f = free_factory();
        if (f == nullptr) break;
        set_key(FactoryKey(f->id), Chance(rng, 0.5));
        note(false, "main: bool factory action");
        break;
      }
      default: {
        // Garbage queue elements.
        const Unit* u = free_unit();
        if (u == nullptr) break;
        Json q = Json::array();
        const int64_t len = UniformInt(rng, 1, 4);
        for (int64_t i = 0; i < len; ++i) q.push_back(Garbage(rng));
        const bool all_vectors = std::all_of(
            q.begin(), q.end(),
            [](const Json& x) { return x.is_array() && x.size() == 6; });
        set_key(UnitKey(u->id), std::move(q));
        note(!all_vectors, "main: garbage queue");
        break;
      }
    }
  }
  m.value = std::move(obj);
  if (m.description.empty())
    m.description = "main: valid (no mutation applied)";
  return m;
}

// ---------------------------------------------------------------------------------------------
// Hashing.

class Fnv {
 public:
  void Add(int64_t v) {
    uint64_t u = static_cast<uint64_t>(v);
    for (int i = 0; i < 8; ++i) {
      h_ ^= (u >> (8 * i)) & 0xff;
      h_ *= 1099511628211ull;
    }
  }
  void AddBytes(const std::string& s) {
    for (unsigned char ch : s) {
      h_ ^= ch;
      h_ *= 1099511628211ull;
    }
  }
  template <typename T>
  void AddAll(const std::vector<T>& v) {
    Add(static_cast<int64_t>(v.size()));
    for (const T& x : v) Add(static_cast<int64_t>(x));
  }
  void Add(const Cargo& c) {
    Add(c.ice);
    Add(c.ore);
    Add(c.water);
    Add(c.metal);
  }
  void Add(const JsonNumber& n) {
    Add(static_cast<int64_t>(n.kind));
    Add(n.int_value);
    uint64_t bits = 0;
    static_assert(sizeof(bits) == sizeof(n.float_value));
    std::memcpy(&bits, &n.float_value, sizeof(bits));
    Add(static_cast<int64_t>(bits));
  }
  void Add(const UnitTypeCounts& c) {
    Add(c.light);
    Add(c.heavy);
  }
  uint64_t value() const { return h_; }

 private:
  uint64_t h_ = 14695981039346656037ull;
};

}  // namespace

// ---------------------------------------------------------------------------------------------
// Public API.

int64_t UniformInt(std::mt19937_64& rng, int64_t lo, int64_t hi) {
  LUXRL_CHECK(lo <= hi);
  const uint64_t range =
      static_cast<uint64_t>(hi) - static_cast<uint64_t>(lo) + 1;
  const uint64_t r = rng();
  if (range == 0) return static_cast<int64_t>(r);  // the full 64-bit range
  const uint64_t offset =
      static_cast<uint64_t>((static_cast<unsigned __int128>(r) * range) >> 64);
  return static_cast<int64_t>(static_cast<uint64_t>(lo) + offset);
}

double UniformDouble(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * (1.0 / 9007199254740992.0);
}

bool Chance(std::mt19937_64& rng, double p) { return UniformDouble(rng) < p; }

Board RandomBoard(const EnvConfig& config, uint64_t seed) {
  std::mt19937_64 rng(seed);
  return RandomBoard(config, rng);
}

Board RandomBoard(const EnvConfig& config, std::mt19937_64& rng) {
  const int size = config.map_size;
  LUXRL_CHECK(size >= 18);
  LUXRL_CHECK(config.min_factories >= 1 &&
              config.min_factories <= config.max_factories);
  Board b = Board::Empty(size, 0);

  // Rubble: bilinear value noise on a coarse grid, cut off below a threshold
  // (rubble-free plains), plus a little per-tile noise, rubble-free discs and
  // some fully blocked tiles.
  const int cell = static_cast<int>(UniformInt(rng, 4, 10));
  const int gw = size / cell + 2;
  std::vector<double> grid(gw * gw);
  for (double& g : grid) g = UniformDouble(rng);
  const double threshold = 0.15 + 0.3 * UniformDouble(rng);
  const double scale = 0.5 + 0.5 * UniformDouble(rng);
  for (int x = 0; x < size; ++x) {
    for (int y = 0; y < size; ++y) {
      const double fx = static_cast<double>(x) / cell;
      const double fy = static_cast<double>(y) / cell;
      const int ix = static_cast<int>(fx);
      const int iy = static_cast<int>(fy);
      const double tx = fx - ix;
      const double ty = fy - iy;
      const double v = (1 - tx) * (1 - ty) * grid[ix * gw + iy] +
                       tx * (1 - ty) * grid[(ix + 1) * gw + iy] +
                       (1 - tx) * ty * grid[ix * gw + iy + 1] +
                       tx * ty * grid[(ix + 1) * gw + iy + 1];
      int r = 0;
      if (v >= threshold) {
        r = static_cast<int>(
                std::lround((v - threshold) / (1 - threshold) * 100 * scale)) +
            static_cast<int>(UniformInt(rng, -5, 5));
      }
      b.rubble[b.Index(x, y)] = std::clamp(r, 0, config.max_rubble);
    }
  }
  const int discs = static_cast<int>(UniformInt(rng, 2, 5));
  for (int d = 0; d < discs; ++d) {
    const int cx = static_cast<int>(UniformInt(rng, 0, size - 1));
    const int cy = static_cast<int>(UniformInt(rng, 0, size - 1));
    const int radius =
        static_cast<int>(UniformInt(rng, 2, std::max(2, size / 6)));
    for (int x = std::max(0, cx - radius); x <= std::min(size - 1, cx + radius);
         ++x) {
      for (int y = std::max(0, cy - radius);
           y <= std::min(size - 1, cy + radius); ++y) {
        if ((x - cx) * (x - cx) + (y - cy) * (y - cy) <= radius * radius) {
          b.rubble[b.Index(x, y)] = 0;
        }
      }
    }
  }
  const int blocked = static_cast<int>(UniformInt(rng, 0, size / 2));
  for (int i = 0; i < blocked; ++i) {
    b.rubble[UniformInt(rng, 0, b.NumCells() - 1)] = config.max_rubble;
  }

  // Factories per team, capped by what an empty map could hold.
  const int interior = (size - 2) * (size - 2);
  int n = static_cast<int>(
      UniformInt(rng, config.min_factories, config.max_factories));
  while (n > config.min_factories && NeededSpawns(n) > interior) --n;
  LUXRL_CHECK(NeededSpawns(n) <= interior);
  b.factories_per_team = n;

  // Ice and ore clusters, thinned until every factory is sure to find a spawn.
  double density = 1.0;
  const int ice_clusters =
      static_cast<int>(UniformInt(rng, size / 8, size / 3));
  const int ore_clusters =
      static_cast<int>(UniformInt(rng, size / 8, size / 3));
  for (int attempt = 0;; ++attempt) {
    std::fill(b.ice.begin(), b.ice.end(), 0);
    std::fill(b.ore.begin(), b.ore.end(), 0);
    if (attempt < 6) {
      PlaceClusters(rng, b, b.ice, b.ore,
                    std::max(1, static_cast<int>(ice_clusters * density)));
      PlaceClusters(rng, b, b.ore, b.ice,
                    std::max(1, static_cast<int>(ore_clusters * density)));
    }
    b.ComputeInitialSpawnMask();
    if (CountValidSpawns(b) >= NeededSpawns(n)) break;
    LUXRL_CHECK(attempt < 6);
    density *= 0.6;
  }
  return b;
}

PlayerAction RandomPlayerAction(const Game& game, int player,
                                std::mt19937_64& rng,
                                const PolicyOptions& options) {
  PlayerAction a;
  switch (game.phase()) {
    case Phase::kBid:
      a.bid = RandomBid(game, rng, options);
      break;
    case Phase::kPlacement:
      a.placement = RandomPlacement(game, player, rng, options);
      break;
    case Phase::kMain:
      a.main = MainPolicy(game, player, rng, options).Act();
      break;
  }
  return a;
}

Json RandomPlayerActionJson(const Game& game, int player, std::mt19937_64& rng,
                            const PolicyOptions& options) {
  const PlayerAction a = RandomPlayerAction(game, player, rng, options);
  return PlayerActionToJson(a, game.phase(), game.config(), &rng);
}

Json PlayerActionToJson(const PlayerAction& action, Phase phase,
                        const EnvConfig& config, std::mt19937_64* rng) {
  switch (phase) {
    case Phase::kBid:
      return BidToJson(action.bid, rng);
    case Phase::kPlacement:
      return PlacementToJson(action.placement, rng);
    case Phase::kMain:
      return MainToJson(action.main, config, rng);
  }
  return nullptr;
}

Json JointJson(Json player_0, Json player_1) {
  Json j = Json::object();
  j["player_0"] = std::move(player_0);
  j["player_1"] = std::move(player_1);
  return j;
}

RandomPolicy::RandomPolicy(uint64_t seed, PolicyOptions options)
    : rng_(seed), options_(options) {}

PlayerAction RandomPolicy::Act(const Game& game, int player) {
  return RandomPlayerAction(game, player, rng_, options_);
}

Json RandomPolicy::ActJson(const Game& game, int player) {
  return RandomPlayerActionJson(game, player, rng_, options_);
}

JointAction RandomPolicy::ActJoint(const Game& game) {
  JointAction joint;
  joint[0] = Act(game, 0);
  joint[1] = Act(game, 1);
  return joint;
}

MalformedAction RandomMalformedAction(const Game& game, int player,
                                      std::mt19937_64& rng) {
  switch (game.phase()) {
    case Phase::kBid:
      return MalformedBid(game, rng);
    case Phase::kPlacement:
      return MalformedPlacement(game, player, rng);
    case Phase::kMain:
      return MalformedMain(game, player, rng);
  }
  return {};
}

uint64_t StateHash(const State& s, bool include_lichen_caches) {
  Fnv h;
  h.Add(s.env_steps);
  h.Add(s.global_id);
  const Board& b = s.board;
  h.Add(b.size);
  h.Add(b.factories_per_team);
  h.AddAll(b.rubble);
  h.AddAll(b.ice);
  h.AddAll(b.ore);
  h.AddAll(b.lichen);
  h.AddAll(b.lichen_strains);
  h.AddAll(b.factory_occupancy);
  h.AddAll(b.valid_spawns_mask);
  for (int p = 0; p < kNumPlayers; ++p) {
    h.Add(static_cast<int64_t>(s.units[p].size()));
    for (const Unit& u : s.units[p]) {
      h.Add(u.id);
      h.Add(u.team);
      h.Add(static_cast<int64_t>(u.type));
      h.Add(u.pos.x);
      h.Add(u.pos.y);
      h.Add(u.power);
      h.Add(u.cargo);
      h.Add(static_cast<int64_t>(u.action_queue.size()));
      for (const UnitAction& a : u.action_queue) {
        for (int64_t x :
             {a.type, a.direction, a.resource, a.amount, a.repeat, a.n})
          h.Add(x);
      }
    }
    h.Add(static_cast<int64_t>(s.factories[p].size()));
    for (const Factory& f : s.factories[p]) {
      h.Add(f.id);
      h.Add(f.team);
      h.Add(f.pos.x);
      h.Add(f.pos.y);
      h.Add(f.power);
      h.Add(f.cargo);
      h.AddAll(f.action_queue);
      if (include_lichen_caches) {
        std::vector<int32_t> grow = f.grow_lichen_positions;
        std::vector<int32_t> connected = f.connected_lichen_positions;
        std::sort(grow.begin(), grow.end());
        std::sort(connected.begin(), connected.end());
        h.AddAll(grow);
        h.AddAll(connected);
      }
    }
    const Team& t = s.teams[p];
    h.Add(t.exists);
    h.Add(t.team_id);
    h.Add(t.faction);
    h.Add(t.init_water);
    h.Add(t.init_metal);
    h.Add(t.factories_to_place);
    h.AddAll(t.factory_strains);
    h.Add(t.place_first);
    h.Add(t.bid);
    const Stats& st = s.stats[p];
    h.Add(st.action_queue_updates_total);
    h.Add(st.action_queue_updates_success);
    h.Add(st.consumption.power);
    h.Add(st.consumption.factory_power);
    h.Add(st.consumption.water);
    h.Add(st.consumption.metal);
    h.Add(st.consumption.ice);
    h.Add(st.consumption.ore);
    h.Add(st.destroyed.factory);
    h.Add(st.destroyed.robots);
    h.Add(st.destroyed.rubble);
    h.Add(st.destroyed.lichen);
    h.Add(st.generation.power);
    h.Add(st.generation.factory_power);
    h.Add(st.generation.water);
    h.Add(st.generation.metal);
    h.Add(st.generation.ice);
    h.Add(st.generation.ore);
    h.Add(st.generation.lichen);
    h.Add(st.generation.built);
    for (int64_t x : st.pickup) h.Add(x);
    for (int64_t x : st.transfer) h.Add(x);
  }
  return h.value();
}

uint64_t FullObservationHash(const State& state) {
  Fnv h;
  h.AddBytes(FullObservation(state).dump());
  return h.value();
}

RandomGameRecord RunRandomGame(const EnvConfig& config, uint64_t seed,
                               const RandomGameOptions& options) {
  absl::StatusOr<Game> game =
      Game::FromBoard(config, RandomBoard(config, seed));
  LUXRL_CHECK(game.ok());
  return RunRandomGame(*std::move(game),
                       seed * 0x9E3779B97F4A7C15ull + 0x632BE59BD9B4E019ull,
                       options);
}

RandomGameRecord RunRandomGame(Game game, uint64_t policy_seed,
                               const RandomGameOptions& options) {
  std::mt19937_64 rng(policy_seed);
  RandomGameRecord record;
  auto hash = [&]() {
    return options.hash_full_observation ? FullObservationHash(game.state())
                                         : StateHash(game.state());
  };
  record.hashes.push_back(hash());
  for (int step = 0; options.max_steps == 0 || step < options.max_steps;
       ++step) {
    JointAction joint;
    const Phase phase = game.phase();
    if (options.json_actions) {
      Json j = Json::object();
      for (int p = 0; p < kNumPlayers; ++p) {
        j[p == 0 ? "player_0" : "player_1"] =
            RandomPlayerActionJson(game, p, rng, options.policy);
      }
      absl::StatusOr<JointAction> parsed =
          JointActionFromJson(j, phase, game.config());
      LUXRL_CHECK(parsed.ok());
      joint = *std::move(parsed);
    } else {
      for (int p = 0; p < kNumPlayers; ++p) {
        joint[p] = RandomPlayerAction(game, p, rng, options.policy);
      }
    }
    record.results.push_back(game.Step(joint));
    record.hashes.push_back(hash());
    if (record.results.back().done) break;
  }
  record.final_state = game.state();
  return record;
}

}  // namespace luxrl::lux::testing
