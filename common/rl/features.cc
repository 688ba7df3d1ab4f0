// Observation planes and their transport encoding.
//
// Every plane value is computed as an integer numerator k and a per-plane
// integer scale s, and written as static_cast<float>(k) / static_cast<float>(s)
// (scale 1 for 0/1/sign planes). The same code path (`Featurize`, templated on
// where the numerators go) feeds both `WritePlanes` (floats) and `EncodePlanes`
// (numerators), so decoding reproduces the floats bit for bit.
//
// Scales (k in brackets; sign + for `player`'s things, - for the opponent's):
//   is_day 1 [0/1], rubble 100 [rubble], ore/ice/is_resource 1 [0/1], lichen
//   100 [lichen], light/heavy_units 1 [+-1], unit_ice/unit_ore 3000 [+-cargo],
//   unit_power 1000 [+-power], unit_on_factory 1 [+-1], factories 1 [+-1],
//   factory_ice/ore/water/metal 150 [+-cargo],
//   unit_has_*/factory_has_*/factory_will_survive 1 [+-1],
//   turn_progress max_episode_length [real turn, >= 0],
//   day_countdown cycle_length [turns until the day/night flip, 1..],
//   lichen_owner 100 [+-lichen by strain owner], team_water/team_metal 1000
//   [own - opponent], team_units 50 [own - opponent robots], queue_head_type 6
//   [+-(type + 1)], queue_head_direction 4 [+-direction], own_factories 5
//   [own count], opponent_factories 5 [-opponent's count].
//
// Transport format (`EncodedPlanes::values`, a sequence of int16 tokens):
//   Header: for each plane p in spec order, its scale s_p (int32 >= 1) as two
//   tokens, the high then the low 16 bits.
//   Body: the C*H*W numerators in the float layout order (plane, y, x):
//     -32768 n      (zero run) n zeros; n is read as uint16, 1..65535;
//     -32767 hi lo  (wide) one int32 numerator (hi:lo), for k outside
//                   -32765..32767;
//     -32766 n      (repeat) n more copies of the previous numerator, 1..65535
//                   (broadcast planes, flat rubble);
//     v             any other token: the numerator v itself (0 included).
//   Runs may cross plane boundaries; each value decodes to
//   float(k) / float(s_p) for the plane p it lands in. The body must cover
//   exactly num_planes * num_cells values. Decoding checks the sizes, scales
//   and every token and returns InvalidArgument on a mismatch (never reading or
//   writing out of bounds); `out` is then partly written.
#include "common/rl/features.h"

#include <algorithm>
#include <array>
#include <cstring>
#include <limits>

#if defined(__SSE2__)
#include <emmintrin.h>
#endif

#include "absl/strings/str_cat.h"
#include "common/util/check.h"

namespace luxrl::rl {
namespace {

constexpr int kNumPlaneKinds = static_cast<int>(Plane::kCount);
constexpr int16_t kRunToken = std::numeric_limits<int16_t>::min();  // -32768
constexpr int16_t kWideToken = kRunToken + 1;                       // -32767
constexpr int16_t kRepeatToken = kRunToken + 2;                     // -32766
// Numerators in (kLiteralMin, 32767] are sent as one token.
constexpr int32_t kLiteralMin = kRepeatToken;
constexpr int kMaxRun = 65535;

int32_t Clamp32(int64_t v) {
  return static_cast<int32_t>(
      std::clamp<int64_t>(v, std::numeric_limits<int32_t>::min() / 2,
                          std::numeric_limits<int32_t>::max() / 2));
}

// Python's modulo (non-negative for positive m).
int PyMod(int a, int m) {
  const int r = a % m;
  return r < 0 ? r + m : r;
}

int32_t PlaneScale(Plane plane, const lux::EnvConfig& c) {
  switch (plane) {
    case Plane::kRubble:
    case Plane::kLichen:
    case Plane::kOwnLichenStrain:
      return 100;
    case Plane::kUnitIce:
    case Plane::kUnitOre:
      return 3000;
    case Plane::kUnitPower:
      return 1000;
    case Plane::kFactoryIce:
    case Plane::kFactoryOre:
    case Plane::kFactoryWater:
    case Plane::kFactoryMetal:
      return 150;
    case Plane::kTurnProgress:
      return std::max(1, c.max_episode_length);
    case Plane::kDayCountdown:
      return std::max(1, c.cycle_length);
    case Plane::kTeamWaterTotal:
    case Plane::kTeamMetalTotal:
      return 1000;
    case Plane::kTeamUnitCount:
      return 50;
    case Plane::kOwnFactoryCount:
    case Plane::kOpponentFactoryCount:
      return 5;
    case Plane::kQueueHeadType:
      return 6;
    case Plane::kQueueHeadDirection:
      return 4;
    default:
      return 1;
  }
}

// Planes that `Featurize` writes in full (every cell); all others are cleared
// first and then only their non-zero cells are written.
bool IsDense(Plane plane) {
  switch (plane) {
    case Plane::kRubble:
    case Plane::kLichen:
    case Plane::kIsDay:
    case Plane::kTurnProgress:
    case Plane::kDayCountdown:
    case Plane::kTeamWaterTotal:
    case Plane::kTeamMetalTotal:
    case Plane::kTeamUnitCount:
    case Plane::kOwnFactoryCount:
    case Plane::kOpponentFactoryCount:
      return true;
    default:
      return false;
  }
}

// Writes floats k / scale.
class FloatSink {
 public:
  FloatSink(const Spec& spec, const lux::EnvConfig& config, float* out)
      : out_(out), n_(spec.num_cells()) {
    for (int p = 0; p < spec.num_planes(); ++p) {
      scale_[p] = static_cast<float>(PlaneScale(spec.planes()[p], config));
    }
  }
  void Clear(int p) {
    std::memset(out_ + static_cast<size_t>(p) * n_, 0, n_ * sizeof(float));
  }
  using Value = float;
  // float(k) / scale (x / 1.0f == x exactly, so scale 1 skips the division).
  float Make(int p, int32_t k) const {
    const float f = static_cast<float>(k);
    return scale_[p] == 1.0f ? f : f / scale_[p];
  }
  void Put(int p, int cell, float v) {
    out_[static_cast<size_t>(p) * n_ + cell] = v;
  }
  void Set(int p, int cell, int32_t k) { Put(p, cell, Make(p, k)); }
  void Fill(int p, int32_t k) {
    const float v = Make(p, k);
    std::fill_n(out_ + static_cast<size_t>(p) * n_, n_, v);
  }
  // A plane's destination and scale in locals, for the whole-board loops (no
  // reloads through `this` after each store).
  struct Writer {
    float* dst;
    float scale;
    void Set(int cell, int32_t k) const {
      dst[cell] = static_cast<float>(k) / scale;
    }
  };
  Writer PlaneWriter(int p) const {
    if (p < 0) return {nullptr, 1.0f};
    return {out_ + static_cast<size_t>(p) * n_, scale_[p]};
  }

 private:
  float* out_;
  int n_;
  std::array<float, kNumPlaneKinds> scale_{};
};

// Writes the numerators k.
class IntSink {
 public:
  IntSink(int num_cells, int32_t* out) : out_(out), n_(num_cells) {}
  void Clear(int p) { std::fill_n(out_ + static_cast<size_t>(p) * n_, n_, 0); }
  using Value = int32_t;
  int32_t Make(int, int32_t k) const { return k; }
  void Put(int p, int cell, int32_t k) {
    out_[static_cast<size_t>(p) * n_ + cell] = k;
  }
  void Set(int p, int cell, int32_t k) { Put(p, cell, k); }
  void Fill(int p, int32_t k) {
    std::fill_n(out_ + static_cast<size_t>(p) * n_, n_, k);
  }
  struct Writer {
    int32_t* dst;
    void Set(int cell, int32_t k) const { dst[cell] = k; }
  };
  Writer PlaneWriter(int p) const {
    if (p < 0) return {nullptr};
    return {out_ + static_cast<size_t>(p) * n_};
  }

 private:
  int32_t* out_;
  int n_;
};

template <typename Sink>
void Featurize(const Spec& spec, const lux::Game& game, int player,
               Sink& sink) {
  const lux::State& s = game.state();
  const lux::Board& b = s.board;
  const lux::EnvConfig& c = s.config;
  LUXRL_CHECK(b.size == spec.map_size());
  LUXRL_CHECK(player == 0 || player == 1);
  const int size = b.size;
  const int opp = 1 - player;

  std::array<int, kNumPlaneKinds> idx;
  idx.fill(-1);
  for (int p = 0; p < spec.num_planes(); ++p) {
    const Plane plane = spec.planes()[p];
    idx[static_cast<int>(plane)] = p;
    if (!IsDense(plane)) sink.Clear(p);
  }
  auto at = [&](Plane plane) { return idx[static_cast<int>(plane)]; };

  // ---- Broadcast planes.
  const int turn = s.real_env_steps();
  const int cycle = std::max(1, c.cycle_length);
  const int phase = PyMod(turn, cycle);
  if (int p = at(Plane::kIsDay); p >= 0)
    sink.Fill(p, phase < c.day_length ? 1 : 0);
  if (int p = at(Plane::kTurnProgress); p >= 0) sink.Fill(p, std::max(0, turn));
  if (int p = at(Plane::kDayCountdown); p >= 0) {
    sink.Fill(p, phase < c.day_length ? c.day_length - phase : cycle - phase);
  }
  if (int p = at(Plane::kTeamWaterTotal); p >= 0) {
    int64_t total = 0;
    for (const lux::Factory& f : s.factories[player]) total += f.cargo.water;
    for (const lux::Factory& f : s.factories[opp]) total -= f.cargo.water;
    sink.Fill(p, Clamp32(total));
  }
  if (int p = at(Plane::kTeamMetalTotal); p >= 0) {
    int64_t total = 0;
    for (const lux::Factory& f : s.factories[player]) total += f.cargo.metal;
    for (const lux::Factory& f : s.factories[opp]) total -= f.cargo.metal;
    sink.Fill(p, Clamp32(total));
  }
  if (int p = at(Plane::kTeamUnitCount); p >= 0) {
    sink.Fill(p, static_cast<int32_t>(s.units[player].size()) -
                     static_cast<int32_t>(s.units[opp].size()));
  }

  if (int p = at(Plane::kOwnFactoryCount); p >= 0) {
    sink.Fill(p, static_cast<int32_t>(s.factories[player].size()));
  }
  if (int p = at(Plane::kOpponentFactoryCount); p >= 0) {
    sink.Fill(p, -static_cast<int32_t>(s.factories[opp].size()));
  }

  // ---- Whole-board planes.
  if (int p = at(Plane::kRubble); p >= 0) {
    const typename Sink::Writer rubble = sink.PlaneWriter(p);
    for (int x = 0; x < size; ++x) {
      const int32_t* col = b.rubble.data() + static_cast<size_t>(x) * size;
      for (int y = 0; y < size; ++y) rubble.Set(spec.Cell(x, y), col[y]);
    }
  }
  const int p_ice = at(Plane::kIce);
  const int p_ore = at(Plane::kOre);
  const int p_res = at(Plane::kIsResource);
  if (p_ice >= 0 || p_ore >= 0 || p_res >= 0) {
    const typename Sink::Writer ice_w = sink.PlaneWriter(p_ice);
    const typename Sink::Writer ore_w = sink.PlaneWriter(p_ore);
    const typename Sink::Writer res_w = sink.PlaneWriter(p_res);
    for (int x = 0; x < size; ++x) {
      const int32_t* ice = b.ice.data() + static_cast<size_t>(x) * size;
      const int32_t* ore = b.ore.data() + static_cast<size_t>(x) * size;
      for (int y = 0; y < size; ++y) {
        // Skip resource-free stretches eight tiles at a time.
        if (y + 8 <= size) {
          int32_t any = 0;
          for (int m = 0; m < 8; ++m) any |= ice[y + m] | ore[y + m];
          if (any == 0) {
            y += 7;
            continue;
          }
        }
        if ((ice[y] | ore[y]) == 0) continue;
        const int cell = spec.Cell(x, y);
        if (ice_w.dst != nullptr && ice[y] != 0) ice_w.Set(cell, 1);
        if (ore_w.dst != nullptr && ore[y] != 0) ore_w.Set(cell, 1);
        if (res_w.dst != nullptr) res_w.Set(cell, 1);
      }
    }
  }
  if (int p = at(Plane::kLichen); p >= 0) {
    const typename Sink::Writer lichen = sink.PlaneWriter(p);
    for (int x = 0; x < size; ++x) {
      const int32_t* col = b.lichen.data() + static_cast<size_t>(x) * size;
      for (int y = 0; y < size; ++y) lichen.Set(spec.Cell(x, y), col[y]);
    }
  }
  if (int p = at(Plane::kOwnLichenStrain); p >= 0) {
    const std::vector<int32_t>* strains[2] = {nullptr, nullptr};
    if (s.teams[player].exists) strains[0] = &s.teams[player].factory_strains;
    if (s.teams[opp].exists) strains[1] = &s.teams[opp].factory_strains;
    auto owns = [](const std::vector<int32_t>* list, int32_t strain) {
      return list != nullptr &&
             std::find(list->begin(), list->end(), strain) != list->end();
    };
    const typename Sink::Writer strain_w = sink.PlaneWriter(p);
    // Owner sign of the last strain looked up (neighbouring tiles mostly share
    // a strain).
    int32_t last_strain = -1;
    int32_t last_sign = 0;
    for (int x = 0; x < size; ++x) {
      const size_t column = static_cast<size_t>(x) * size;
      const int32_t* lichen = b.lichen.data() + column;
      for (int y = 0; y < size; ++y) {
        const int32_t v = lichen[y];
        if (v == 0) continue;
        const int32_t strain = b.lichen_strains[column + y];
        if (strain != last_strain) {
          last_strain = strain;
          last_sign = owns(strains[0], strain)   ? 1
                      : owns(strains[1], strain) ? -1
                                                 : 0;
        }
        if (last_sign != 0) strain_w.Set(spec.Cell(x, y), last_sign * v);
      }
    }
  }

  // ---- Robots.
  const int p_light = at(Plane::kLightUnits);
  const int p_heavy = at(Plane::kHeavyUnits);
  const int p_uice = at(Plane::kUnitIce);
  const int p_uore = at(Plane::kUnitOre);
  const int p_upow = at(Plane::kUnitPower);
  const int p_onf = at(Plane::kUnitOnFactory);
  const int p_uhice = at(Plane::kUnitHasIce);
  const int p_uhore = at(Plane::kUnitHasOre);
  const int p_qtype = at(Plane::kQueueHeadType);
  const int p_qdir = at(Plane::kQueueHeadDirection);
  for (int q = 0; q < lux::kNumPlayers; ++q) {
    const int32_t sign = q == player ? 1 : -1;
    for (const lux::Unit& u : s.units[q]) {
      const int cell = spec.Cell(u.pos.x, u.pos.y);
      const int pt = u.type == lux::UnitType::kLight ? p_light : p_heavy;
      if (pt >= 0) sink.Set(pt, cell, sign);
      if (p_uice >= 0 && u.cargo.ice != 0)
        sink.Set(p_uice, cell, sign * u.cargo.ice);
      if (p_uore >= 0 && u.cargo.ore != 0)
        sink.Set(p_uore, cell, sign * u.cargo.ore);
      if (p_upow >= 0 && u.power != 0) sink.Set(p_upow, cell, sign * u.power);
      if (p_uhice >= 0 && u.cargo.ice > 0) sink.Set(p_uhice, cell, sign);
      if (p_uhore >= 0 && u.cargo.ore > 0) sink.Set(p_uhore, cell, sign);
      if (p_onf >= 0) {
        const int32_t occ = b.factory_occupancy[b.Index(u.pos)];
        if (occ >= 0 && game.FindFactory(q, occ) != nullptr)
          sink.Set(p_onf, cell, sign);
      }
      if (!u.action_queue.empty()) {
        const lux::UnitAction& a = u.action_queue.front();
        if (p_qtype >= 0) sink.Set(p_qtype, cell, sign * (Clamp32(a.type) + 1));
        if (p_qdir >= 0 && a.direction != 0)
          sink.Set(p_qdir, cell, sign * Clamp32(a.direction));
      }
    }
  }

  // ---- Factories (their 3x3 footprints).
  const int p_fac = at(Plane::kFactories);
  const int p_fice = at(Plane::kFactoryIce);
  const int p_fore = at(Plane::kFactoryOre);
  const int p_fwater = at(Plane::kFactoryWater);
  const int p_fmetal = at(Plane::kFactoryMetal);
  const int p_fhice = at(Plane::kFactoryHasIce);
  const int p_fhore = at(Plane::kFactoryHasOre);
  const int p_fsurv = at(Plane::kFactoryWillSurvive);
  // Turns still to be played, this one included; a factory loses
  // factory_water_consumption water in each.
  const int64_t remaining =
      std::max(0, c.max_episode_length - std::max(0, turn));
  const int64_t water_needed = remaining * c.factory_water_consumption;
  for (int q = 0; q < lux::kNumPlayers; ++q) {
    const int32_t sign = q == player ? 1 : -1;
    for (const lux::Factory& f : s.factories[q]) {
      const lux::Cargo& cg = f.cargo;
      const bool survives = cg.water >= water_needed;
      // The (plane, value) pairs of this factory, then its 9 cells.
      std::array<int, 8> planes;
      std::array<typename Sink::Value, 8> values;
      int m = 0;
      auto add = [&](int p, bool cond, int32_t k) {
        if (p < 0 || !cond) return;
        planes[m] = p;
        values[m] = sink.Make(p, k);
        ++m;
      };
      add(p_fac, true, sign);
      add(p_fice, cg.ice != 0, sign * cg.ice);
      add(p_fore, cg.ore != 0, sign * cg.ore);
      add(p_fwater, cg.water != 0, sign * cg.water);
      add(p_fmetal, cg.metal != 0, sign * cg.metal);
      add(p_fhice, cg.ice > 0, sign);
      add(p_fhore, cg.ore > 0, sign);
      add(p_fsurv, survives, sign);
      for (int dy = -1; dy <= 1; ++dy) {
        for (int dx = -1; dx <= 1; ++dx) {
          const int x = f.pos.x + dx;
          const int y = f.pos.y + dy;
          if (x < 0 || y < 0 || x >= size || y >= size) continue;
          const int cell = spec.Cell(x, y);
          for (int i = 0; i < m; ++i) sink.Put(planes[i], cell, values[i]);
        }
      }
    }
  }
}

int16_t* PutWide(int16_t* o, int32_t k) {
  const uint32_t u = static_cast<uint32_t>(k);
  *o++ = static_cast<int16_t>(static_cast<uint16_t>(u >> 16));
  *o++ = static_cast<int16_t>(static_cast<uint16_t>(u & 0xFFFFu));
  return o;
}

int32_t ReadWide(int16_t hi, int16_t lo) {
  const uint32_t u = (static_cast<uint32_t>(static_cast<uint16_t>(hi)) << 16) |
                     static_cast<uint32_t>(static_cast<uint16_t>(lo));
  return static_cast<int32_t>(u);
}

// The first index >= i (and <= total) where k differs from v; sixteen values
// at a time while they all equal v (long zero runs dominate the planes).
size_t RunEnd(const int32_t* k, size_t i, size_t total, int32_t v) {
  // Most runs are short: look at a few values one by one first.
  for (const size_t stop = std::min(total, i + 8); i < stop; ++i) {
    if (k[i] != v) return i;
  }
#if defined(__SSE2__)
  const __m128i vv = _mm_set1_epi32(v);
  while (i + 16 <= total) {
    const __m128i* q = reinterpret_cast<const __m128i*>(k + i);
    const __m128i d =
        _mm_or_si128(_mm_or_si128(_mm_xor_si128(_mm_loadu_si128(q), vv),
                                  _mm_xor_si128(_mm_loadu_si128(q + 1), vv)),
                     _mm_or_si128(_mm_xor_si128(_mm_loadu_si128(q + 2), vv),
                                  _mm_xor_si128(_mm_loadu_si128(q + 3), vv)));
    if (_mm_movemask_epi8(_mm_cmpeq_epi32(d, _mm_setzero_si128())) != 0xFFFF) {
      break;
    }
    i += 16;
  }
#endif
  while (i < total && k[i] == v) ++i;
  return i;
}

// One numerator as a literal or a wide value.
int16_t* PutValue(int16_t* o, int32_t k) {
  if (k > kLiteralMin && k <= std::numeric_limits<int16_t>::max()) {
    *o++ = static_cast<int16_t>(k);
    return o;
  }
  *o++ = kWideToken;
  return PutWide(o, k);
}

// A run token (zero run or repeat) for `count` values, split into chunks.
int16_t* PutRuns(int16_t* o, int16_t token, size_t count) {
  while (count > 0) {
    const size_t chunk = std::min<size_t>(count, kMaxRun);
    *o++ = token;
    *o++ = static_cast<int16_t>(static_cast<uint16_t>(chunk));
    count -= chunk;
  }
  return o;
}

}  // namespace

void WritePlanes(const Spec& spec, const lux::Game& game, int player,
                 float* out) {
  FloatSink sink(spec, game.config(), out);
  Featurize(spec, game, player, sink);
}

EncodedPlanes EncodePlanes(const Spec& spec, const lux::Game& game,
                           int player) {
  const int c = spec.num_planes();
  const int n = spec.num_cells();
  const size_t total = static_cast<size_t>(c) * n;
  thread_local std::vector<int32_t> numerators;
  thread_local std::vector<int16_t> tokens;
  numerators.resize(total);
  // Worst case: every value wide (3 tokens), plus the header.
  tokens.resize(2 * static_cast<size_t>(c) + 3 * total);
  IntSink sink(n, numerators.data());
  Featurize(spec, game, player, sink);

  int16_t* o = tokens.data();
  for (int p = 0; p < c; ++p) {
    o = PutWide(o, PlaneScale(spec.planes()[p], game.config()));
  }
  const int32_t* k = numerators.data();
  size_t i = 0;
  while (i < total) {
    const int32_t v = k[i];
    const size_t j = RunEnd(k, i + 1, total, v);
    const size_t run = j - i;
    if (v == 0) {
      if (run == 1) {
        *o++ = 0;
      } else {
        o = PutRuns(o, kRunToken, run);
      }
    } else {
      o = PutValue(o, v);
      if (run == 2) {
        o = PutValue(o, v);
      } else if (run > 2) {
        o = PutRuns(o, kRepeatToken, run - 1);
      }
    }
    i = j;
  }

  EncodedPlanes enc;
  enc.num_planes = c;
  enc.num_cells = n;
  enc.values.assign(tokens.data(), o);
  return enc;
}

absl::Status DecodePlanes(const Spec& spec, const EncodedPlanes& encoded,
                          float* out) {
  const int c = spec.num_planes();
  const int n = spec.num_cells();
  if (encoded.num_planes != c || encoded.num_cells != n) {
    return absl::InvalidArgumentError(absl::StrCat(
        "encoded planes are ", encoded.num_planes, " x ", encoded.num_cells,
        " values; the spec wants ", c, " x ", n));
  }
  const std::vector<int16_t>& v = encoded.values;
  const size_t header = 2 * static_cast<size_t>(c);
  if (v.size() < header) {
    return absl::InvalidArgumentError(absl::StrCat(
        "encoded planes hold ", v.size(), " tokens, fewer than the ", header,
        "-token scale header"));
  }
  std::array<float, kNumPlaneKinds> scale{};
  for (int p = 0; p < c; ++p) {
    const int32_t s = ReadWide(v[2 * p], v[2 * p + 1]);
    if (s <= 0) {
      return absl::InvalidArgumentError(absl::StrCat(
          "encoded plane ", p, " has scale ", s, "; scales must be positive"));
    }
    scale[p] = static_cast<float>(s);
  }
  const size_t total = static_cast<size_t>(c) * n;
  size_t pos = 0;
  // The plane that `pos` lies in, and where it ends.
  int plane = 0;
  size_t plane_end = n;
  // Writes `count` (<= total - pos) copies of numerator k.
  auto emit = [&](int32_t k, size_t count) {
    if (k == 0) {
      std::memset(out + pos, 0, count * sizeof(float));
      pos += count;
      while (pos >= plane_end && plane + 1 < c) {
        ++plane;
        plane_end += n;
      }
      return;
    }
    while (count > 0) {
      const size_t m = std::min(count, plane_end - pos);
      std::fill_n(out + pos, m, static_cast<float>(k) / scale[plane]);
      pos += m;
      count -= m;
      if (pos == plane_end && plane + 1 < c) {
        ++plane;
        plane_end += n;
      }
    }
  };
  bool has_prev = false;
  int32_t prev = 0;
  size_t i = header;
  while (i < v.size()) {
    const int16_t t = v[i];
    if (t == kRunToken || t == kRepeatToken) {
      if (i + 1 >= v.size()) {
        return absl::InvalidArgumentError(
            absl::StrCat("truncated ", t == kRunToken ? "zero run" : "repeat",
                         " at token ", i));
      }
      const size_t run = static_cast<uint16_t>(v[i + 1]);
      if (run == 0) {
        return absl::InvalidArgumentError(
            absl::StrCat("run of length 0 at token ", i));
      }
      if (run > total - pos) {
        return absl::InvalidArgumentError(
            absl::StrCat("run past the end of the planes at token ", i));
      }
      if (t == kRepeatToken && !has_prev) {
        return absl::InvalidArgumentError("repeat before any value");
      }
      const int32_t k = t == kRunToken ? 0 : prev;
      emit(k, run);
      prev = k;
      has_prev = true;
      i += 2;
      continue;
    }
    if (pos >= total) {
      return absl::InvalidArgumentError(
          absl::StrCat("more values than the planes hold at token ", i));
    }
    if (t > kWideToken) {  // a literal: the common case
      out[pos] = t == 0 ? 0.0f : static_cast<float>(t) / scale[plane];
      if (++pos == plane_end && plane + 1 < c) {
        ++plane;
        plane_end += n;
      }
      prev = t;
      has_prev = true;
      ++i;
      continue;
    }
    int32_t k = t;
    if (t == kWideToken) {
      if (i + 2 >= v.size()) {
        return absl::InvalidArgumentError(
            absl::StrCat("truncated wide value at token ", i));
      }
      k = ReadWide(v[i + 1], v[i + 2]);
      i += 3;
    } else {
      i += 1;
    }
    emit(k, 1);
    prev = k;
    has_prev = true;
  }
  if (pos != total) {
    return absl::InvalidArgumentError(absl::StrCat(
        "encoded planes hold ", pos, " values; the spec wants ", total));
  }
  return absl::OkStatus();
}

}  // namespace luxrl::rl
