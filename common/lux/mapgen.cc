#include "common/lux/mapgen.h"

#include <algorithm>
#include <cmath>
#include <complex>
#include <map>
#include <memory>
#include <mutex>
#include <tuple>
#include <vector>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/lux/numpy_random.h"

namespace luxrl::lux {
namespace {

// Arrays are row-major [row][col] like the generator's numpy arrays; the engine
// reads the row as x, so index r * size + c is also the board's x * size + y.
struct Grid {
  int n = 0;  // rows = cols
  int Index(int r, int c) const { return r * n + c; }
};

// scipy.ndimage "reflect" boundary: (d c b a | a b c d | d c b a).
int Reflect(int i, int n) {
  while (i < 0 || i >= n) {
    if (i < 0) i = -i - 1;
    if (i >= n) i = 2 * n - i - 1;
  }
  return i;
}

const std::vector<float>& NoiseField(int size, Symmetry symmetry, int y_shift) {
  static std::mutex mu;
  static auto* cache =
      new std::map<std::tuple<int, int, int>,
                   std::unique_ptr<const std::vector<float>>>();
  std::lock_guard<std::mutex> lock(mu);
  auto key = std::make_tuple(size, static_cast<int>(symmetry), y_shift);
  auto it = cache->find(key);
  if (it == cache->end()) {
    it = cache
             ->emplace(key, std::make_unique<const std::vector<float>>(
                                SymmetricNoiseField(size, symmetry, y_shift)))
             .first;
  }
  return *it->second;
}

// numpy.percentile(values, percents) with the default "linear" method: the two
// order statistics around (n - 1) * q, interpolated as numpy's _lerp does
// (difference in the array's dtype, the rest in float64). Only the needed order
// statistics are selected (as numpy's partition does), not a full sort.
template <typename T>
std::vector<double> Percentiles(std::vector<T> values,
                                const std::vector<double>& percents) {
  const int n = static_cast<int>(values.size());
  struct Need {
    int prev;
    double gamma;
    bool clamp_last;
  };
  std::vector<Need> needs;
  std::vector<int> ranks;
  for (double percent : percents) {
    const double virtual_index = (n - 1) * (percent / 100.0);
    if (virtual_index >= n - 1) {
      needs.push_back({n - 1, 0, true});
      ranks.push_back(n - 1);
      continue;
    }
    const double previous = virtual_index < 0 ? 0 : std::floor(virtual_index);
    needs.push_back({static_cast<int>(previous),
                     virtual_index < 0 ? 0 : virtual_index - previous, false});
    ranks.push_back(static_cast<int>(previous));
    ranks.push_back(static_cast<int>(previous) + 1);
  }
  std::sort(ranks.begin(), ranks.end());
  ranks.erase(std::unique(ranks.begin(), ranks.end()), ranks.end());
  int lo = 0;
  for (int k : ranks) {
    std::nth_element(values.begin() + lo, values.begin() + k, values.end());
    lo = k + 1;
  }
  std::vector<double> out;
  for (const Need& need : needs) {
    if (need.clamp_last) {
      out.push_back(static_cast<double>(values[n - 1]));
      continue;
    }
    const T a = values[need.prev];
    const T b = values[need.prev + 1];
    const T diff = b - a;
    out.push_back(need.gamma >= 0.5
                      ? static_cast<double>(b) -
                            static_cast<double>(diff) * (1 - need.gamma)
                      : static_cast<double>(a) +
                            static_cast<double>(diff) * need.gamma);
  }
  return out;
}

// The union of the bands (lo < v < hi) for percentile ranges of `values`. For
// float32 arrays numpy compares against the float64 percentile cast to float32
// (value-based casting of scalars).
template <typename T>
std::vector<uint8_t> Bands(
    const std::vector<T>& values,
    const std::vector<std::pair<double, double>>& ranges) {
  std::vector<double> percents;
  for (const auto& [lo, hi] : ranges) {
    percents.push_back(lo);
    percents.push_back(hi);
  }
  const std::vector<double> p = Percentiles(values, percents);
  std::vector<uint8_t> out(values.size(), 0);
  for (size_t r = 0; r < ranges.size(); ++r) {
    const T lo = static_cast<T>(p[2 * r]);
    const T hi = static_cast<T>(p[2 * r + 1]);
    for (size_t i = 0; i < values.size(); ++i)
      out[i] |= values[i] > lo && values[i] < hi;
  }
  return out;
}

struct Layers {
  std::vector<int32_t> rubble;
  std::vector<uint8_t> ice;
  std::vector<uint8_t> ore;
};

// ---------------------------------------------------------------------------------------------
// Cave (generator.py Cave.__init__).

struct CaveBands {
  std::pair<double, double> ice_high, ice_mid, ore_high, ore_mid;
};

CaveBands CaveConfig(MapDistribution d) {
  CaveBands c{{99, 100}, {91, 91.7}, {98.7, 100}, {81, 81.5}};
  if (d == MapDistribution::kLowIceHighOre ||
      d == MapDistribution::kLowIceLowOre) {
    c.ice_high = {99.7, 100};
    c.ice_mid = {91, 91.5};
  }
  if (d == MapDistribution::kHighIceLowOre ||
      d == MapDistribution::kLowIceLowOre) {
    c.ore_high = {99.6, 100};
    c.ore_mid = {81.1, 81.4};
  }
  return c;
}

Layers Cave(int n, Symmetry symmetry, MapDistribution dist,
            NumpyRandomState& rng) {
  const Grid g{n};
  const int cells = n * n;
  std::vector<int> mask(cells);
  for (int i = 0; i < cells; ++i) mask[i] = rng.RandInt(3) >= 1 ? 1 : 0;
  std::vector<int> next(cells);
  for (int pass = 0; pass < 3; ++pass) {
    for (int r = 0; r < n; ++r) {
      for (int c = 0; c < n; ++c) {
        int sum = 0;
        for (int dr = -1; dr <= 1; ++dr) {
          for (int dc = -1; dc <= 1; ++dc) {
            const int rr = r + dr;
            const int cc = c + dc;
            if (rr >= 0 && cc >= 0 && rr < n && cc < n)
              sum += mask[g.Index(rr, cc)];
          }
        }
        next[g.Index(r, c)] = sum / 6;
      }
    }
    mask.swap(next);
  }
  for (int& v : mask) v = 1 - v;
  // maximum_filter(size=4): the even window covers offsets -2..+1 on each axis.
  std::vector<int> rows(cells);
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      int m = mask[g.Index(r, Reflect(c - 2, n))];
      for (int d = -1; d <= 1; ++d)
        m = std::max(m, mask[g.Index(r, Reflect(c + d, n))]);
      rows[g.Index(r, c)] = m;
    }
  }
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      int m = rows[g.Index(Reflect(r - 2, n), c)];
      for (int d = -1; d <= 1; ++d)
        m = std::max(m, rows[g.Index(Reflect(r + d, n), c)]);
      next[g.Index(r, c)] = m;
    }
  }
  for (int i = 0; i < cells; ++i) mask[i] += next[i];

  const std::vector<float>& base = NoiseField(n, symmetry, 0);
  Layers out;
  out.rubble.resize(cells);
  for (int i = 0; i < cells; ++i) {
    float v = std::nearbyint(base[i] * 50.0f + 50.0f);
    if (mask[i] == 1) v = std::floor(v / 5.0f);
    if (mask[i] == 0) v = 0;
    out.rubble[i] = static_cast<int32_t>(v);
  }
  const CaveBands bands = CaveConfig(dist);
  std::vector<float> ice = NoiseField(n, symmetry, 100);
  for (int i = 0; i < cells; ++i) {
    if (mask[i] != 1) ice[i] = 0;
  }
  out.ice = Bands(ice, {bands.ice_mid, bands.ice_high});
  std::vector<float> ore = NoiseField(n, symmetry, -100);
  for (int i = 0; i < cells; ++i) {
    if (mask[i] <= 1) ore[i] = 0;
  }
  out.ore = Bands(ore, {bands.ore_mid, bands.ore_high});
  return out;
}

// ---------------------------------------------------------------------------------------------
// Mountain (generator.py Mountain.__init__ and solve_poisson).

// Weights of scipy.fft.dct(type=1) for size n: w[m * n + k] = 2 cos(pi k m / (n
// - 1)) for the inner samples m = 1..n-2 (cosines computed in long double,
// rounded to double).
const std::vector<double>& DctWeights(int n) {
  static std::mutex mu;
  static auto* cache =
      new std::map<int, std::unique_ptr<const std::vector<double>>>();
  std::lock_guard<std::mutex> lock(mu);
  auto it = cache->find(n);
  if (it == cache->end()) {
    auto w =
        std::make_unique<std::vector<double>>(static_cast<size_t>(n) * n, 0.0L);
    for (int m = 1; m < n - 1; ++m) {
      for (int k = 0; k < n; ++k) {
        const int j = (k * m) % (2 * (n - 1));
        const double c = static_cast<double>(
            std::cos(static_cast<double>(M_PI) * j / (n - 1)));
        (*w)[static_cast<size_t>(m) * n + k] = 2.0L * static_cast<double>(c);
      }
    }
    it = cache->emplace(n, std::move(w)).first;
  }
  return *it->second;
}

// scipy.fft.dct(type=1, norm=None) along one axis of a square row-major array,
// in place: y[k] = x[0] + (-1)^k x[N-1] + 2 sum_{m=1}^{N-2} x[m] cos(pi k m /
// (N-1)), summed in double in increasing m (zero samples skipped: the forward
// transforms are of a sparse array). scipy computes it with pocketfft (a real
// FFT of length 2(N-1)), whose rounding differs in the last bits; the map
// corpus matches either way, and over 20,000 seeds summing in long double
// instead changed 1 Mountain map in 10,000, which bounds how sensitive the maps
// are to it.
void DctI(std::vector<double>& a, int n, bool along_rows) {
  const std::vector<double>& w = DctWeights(n);
  std::vector<double> line(n), sum(n);
  for (int o = 0; o < n; ++o) {
    bool any = false;
    for (int m = 0; m < n; ++m) {
      line[m] = along_rows ? a[m * n + o] : a[o * n + m];
      any = any || line[m] != 0;
    }
    if (!any) {
      for (int k = 0; k < n; ++k)
        (along_rows ? a[k * n + o] : a[o * n + k]) = 0.0;
      continue;
    }
    for (int k = 0; k < n; ++k)
      sum[k] = line[0] + ((k % 2) ? -line[n - 1] : line[n - 1]);
    for (int m = 1; m < n - 1; ++m) {
      const double x = line[m];
      if (x == 0) continue;
      const double* wm = &w[static_cast<size_t>(m) * n];
      for (int k = 0; k < n; ++k) sum[k] += wm[k] * x;
    }
    for (int k = 0; k < n; ++k)
      (along_rows ? a[k * n + o] : a[o * n + k]) = sum[k];
  }
}

std::vector<double> SolvePoisson(const std::vector<double>& f, int n) {
  std::vector<double> dct = f;
  DctI(dct, n, true);
  DctI(dct, n, false);
  std::vector<double> cx(n);
  for (int i = 0; i < n; ++i) cx[i] = std::cos(M_PI * i / (n - 1));
  for (int i = 0; i < n; ++i) {
    for (int j = 0; j < n; ++j) {
      const double div = (cx[i] + cx[j]) - 2;
      double& v = dct[i * n + j];
      v = div != 0 ? v / div : 0;
    }
  }
  DctI(dct, n, true);
  DctI(dct, n, false);
  // idctn(type=1) = dctn(type=1) / (2 (N-1)) per axis; then potential / 2.
  const double scale = 2.0 * (n - 1);
  for (double& v : dct) v = v / scale / scale / 2;
  return dct;
}

struct MountainBands {
  std::pair<double, double> ice_high, ice_mid, ice_low, ore_mid, ore_low;
};

MountainBands MountainConfig(MapDistribution d) {
  MountainBands c{{98.9, 100}, {52.5, 53}, {0, 21}, {84, 85}, {61.4, 62}};
  if (d == MapDistribution::kLowIceHighOre ||
      d == MapDistribution::kLowIceLowOre) {
    c.ice_high = {99.5, 100};
    c.ice_mid = {52.8, 53};
    c.ice_low = {0, 20};
  }
  if (d == MapDistribution::kHighIceLowOre ||
      d == MapDistribution::kLowIceLowOre) {
    c.ore_low = {61.7, 62};
    c.ore_mid = {84.6, 85};
  }
  return c;
}

// numpy's pairwise summation (the reduction behind np.mean) of a contiguous
// float64 array.
double PairwiseSum(const double* a, size_t n) {
  if (n < 8) {
    double res = 0.;
    for (size_t i = 0; i < n; ++i) res += a[i];
    return res;
  }
  if (n <= 128) {
    double r[8];
    for (int j = 0; j < 8; ++j) r[j] = a[j];
    size_t i;
    for (i = 8; i < n - (n % 8); i += 8) {
      for (int j = 0; j < 8; ++j) r[j] += a[i + j];
    }
    double res =
        ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += a[i];
    return res;
  }
  size_t n2 = n / 2;
  n2 -= n2 % 8;
  return PairwiseSum(a, n2) + PairwiseSum(a + n2, n - n2);
}

Layers Mountain(int n, Symmetry symmetry, MapDistribution dist,
                NumpyRandomState& rng) {
  const Grid g{n};
  const int cells = n * n;
  std::vector<double> f(cells, 0.0);
  const int lo = std::max(2, cells / 750);
  const int hi = std::max(4, cells / 375);
  const int64_t peaks = rng.RandInt(lo, hi + 1);
  for (int64_t p = 0; p < peaks; ++p) {
    const int64_t x = rng.RandInt(n);
    const int64_t y = rng.RandInt(n);
    f[g.Index(y, x)] -= 1;
  }
  std::vector<double> mask = SolvePoisson(f, n);
  const std::vector<float>& noise = NoiseField(n, symmetry, 0);
  for (int i = 0; i < cells; ++i)
    mask[i] *= static_cast<double>(5.0f + noise[i]);
  const double mask_min = *std::min_element(mask.begin(), mask.end());
  for (double& v : mask) v -= mask_min;

  // The convolutions (scipy.ndimage.convolve, mode "reflect"): weights in C
  // order of the flipped kernel, zero weights skipped, accumulated from 0 in
  // double.
  auto at = [&](int r, int c) {
    return mask[g.Index(Reflect(r, n), Reflect(c, n))];
  };
  std::vector<double> cond(cells);
  for (int r = 0; r < n; ++r) {
    for (int c = 0; c < n; ++c) {
      double lap = 0;
      for (int dr = -1; dr <= 1; ++dr) {
        for (int dc = -1; dc <= 1; ++dc)
          lap += at(r + dr, c + dc) * (dr == 0 && dc == 0 ? -8 : 1);
      }
      lap /= 3;
      double dxx = 0;
      dxx += at(r - 1, c) * 1;
      dxx += at(r, c) * -2;
      dxx += at(r + 1, c) * 1;
      double dyy = 0;
      dyy += at(r, c - 1) * 1;
      dyy += at(r, c) * -2;
      dyy += at(r, c + 1) * 1;
      double dxy = 0;
      dxy += at(r - 1, c - 1) * 1;
      dxy += at(r - 1, c + 1) * -1;
      dxy += at(r + 1, c - 1) * -1;
      dxy += at(r + 1, c + 1) * 1;
      const double det64 = 16 * dxx * dyy - dxy * dxy;
      const double det =
          static_cast<double>(static_cast<float>(det64));  // complex64
      // Lap * (2 Lap - sqrt(4 Lap^2 - det)) / det - 0.25 in complex128, as
      // numpy computes it: the square root of a real, a real-times-complex
      // product and a division by a real done as a multiplication by its
      // reciprocal.
      const double v = 4 * (lap * lap) - det;
      double t_re, t_im;
      if (v >= 0 || std::isnan(v)) {
        t_re = 2 * lap - std::sqrt(v);
        t_im = 0.0;
      } else {
        t_re = 2 * lap;
        t_im = -std::sqrt(-v);
      }
      const double m_re = lap * t_re - 0.0 * t_im;
      const double m_im = lap * t_im + 0.0 * t_re;
      double q_re, q_im;
      if (det == 0) {
        q_re = m_re / std::fabs(det);
        q_im = m_im / std::fabs(det);
      } else {
        const double rat = 0.0 / det;
        const double scl = 1.0 / (det + 0.0 * rat);
        q_re = (m_re + m_im * rat) * scl;
        q_im = (m_im - m_re * rat) * scl;
      }
      const double a = std::hypot(q_re - 0.25, q_im);
      const double inv = 1 / a;
      cond[g.Index(r, c)] =
          (std::isnan(a) || std::isnan(inv)) ? NAN : std::max(a, inv);
    }
  }
  auto bdry = [&](int x, int y) {
    return std::fabs(cond[g.Index(y, x)]) > 20 && f[g.Index(y, x)] == 0;
  };

  // Flood fill in the reference's scan order (x outer, y inner), by BFS layers.
  std::vector<uint8_t> closed(cells, 0);
  std::vector<std::vector<std::pair<int, int>>> region_cells;
  std::vector<std::vector<std::pair<int, int>>> region_bounds;
  std::vector<std::pair<int, int>> open, next_open;
  std::vector<uint8_t> in_next(cells, 0);
  static constexpr int kDx[4] = {-1, 1, 0, 0};
  static constexpr int kDy[4] = {0, 0, -1, 1};
  for (int x = 0; x < n; ++x) {
    for (int y = 0; y < n; ++y) {
      if (closed[g.Index(y, x)] || bdry(x, y)) continue;
      std::vector<std::pair<int, int>> region, bounds;
      open.assign(1, {x, y});
      while (!open.empty()) {
        for (const auto& [ox, oy] : open) closed[g.Index(oy, ox)] = 1;
        next_open.clear();
        for (const auto& [ox, oy] : open) {
          region.push_back({ox, oy});
          for (int d = 0; d < 4; ++d) {
            const int nx = ox + kDx[d];
            const int ny = oy + kDy[d];
            if (nx < 0 || ny < 0 || nx >= n || ny >= n) continue;
            if (closed[g.Index(ny, nx)]) continue;
            if (bdry(nx, ny)) {
              bounds.push_back({nx, ny});
            } else if (!in_next[g.Index(ny, nx)]) {
              in_next[g.Index(ny, nx)] = 1;
              next_open.push_back({nx, ny});
            }
          }
        }
        for (const auto& [ox, oy] : next_open) in_next[g.Index(oy, ox)] = 0;
        open.swap(next_open);
      }
      if (!region.empty() && !bounds.empty()) {
        region_cells.push_back(std::move(region));
        region_bounds.push_back(std::move(bounds));
      }
    }
  }
  // np.mean(np.take(mask, pairs)): take() indexes the flattened array with each
  // coordinate.
  auto take_mean = [&](const std::vector<std::pair<int, int>>& pairs) {
    std::vector<double> values;
    values.reserve(2 * pairs.size());
    for (const auto& [px, py] : pairs) {
      values.push_back(mask[px]);
      values.push_back(mask[py]);
    }
    return PairwiseSum(values.data(), values.size()) /
           static_cast<double>(values.size());
  };
  for (size_t k = 0; k < region_cells.size(); ++k) {
    if (static_cast<int64_t>(region_cells[k].size()) * 5 > cells) continue;
    if (take_mean(region_cells[k]) < 2 * take_mean(region_bounds[k])) {
      for (const auto& [px, py] : region_cells[k]) mask[g.Index(py, px)] = 0;
    }
  }
  for (int x = 0; x < n; ++x) {
    for (int y = 0; y < n; ++y) {
      if (bdry(x, y)) mask[g.Index(y, x)] = 0;
    }
  }
  double min_positive = INFINITY;
  for (double v : mask) {
    if (v > 0) min_positive = std::min(min_positive, v);
  }
  for (double& v : mask) {
    if (v > 0) v -= min_positive;
  }
  const double lo_all = *std::min_element(mask.begin(), mask.end());
  for (double& v : mask) v -= lo_all;
  const double hi_all = *std::max_element(mask.begin(), mask.end());
  for (double& v : mask) v /= hi_all;

  Layers out;
  out.rubble.resize(cells);
  std::vector<double> scaled(cells);
  for (int i = 0; i < cells; ++i) {
    scaled[i] = 100 * mask[i];
    out.rubble[i] = static_cast<int32_t>(std::nearbyint(scaled[i]));
  }
  const MountainBands b = MountainConfig(dist);
  out.ice = Bands(scaled, {b.ice_low, b.ice_mid, b.ice_high});
  out.ore = Bands(scaled, {b.ore_low, b.ore_mid});
  return out;
}

}  // namespace

std::string_view MapTypeName(MapType type) {
  return type == MapType::kCave ? "Cave" : "Mountain";
}

std::string_view MapDistributionName(MapDistribution dist) {
  switch (dist) {
    case MapDistribution::kHighIceHighOre:
      return "high_ice_high_ore";
    case MapDistribution::kHighIceLowOre:
      return "high_ice_low_ore";
    case MapDistribution::kLowIceHighOre:
      return "low_ice_high_ore";
    case MapDistribution::kLowIceLowOre:
      return "low_ice_low_ore";
  }
  return "?";
}

std::string_view SymmetryName(Symmetry symmetry) {
  return symmetry == Symmetry::kHorizontal ? "horizontal" : "vertical";
}

absl::StatusOr<GeneratedMap> GenerateMap(const EnvConfig& config,
                                         int64_t seed) {
  if (seed < 0 || seed > 0xFFFFFFFFLL) {
    return absl::InvalidArgumentError(
        absl::StrCat("seed ", seed,
                     " is outside [0, 2^32 - 1] (numpy's RandomState range)"));
  }
  if (config.map_size < 5)
    return absl::InvalidArgumentError("map_size must be >= 5");
  GeneratedMap out;
  out.seed = seed;
  NumpyRandomState seed_rng(static_cast<uint32_t>(seed));
  out.board_seed = static_cast<uint32_t>(seed_rng.RandInt(0, 0xFFFFFFFFLL));
  if (out.board_seed == 0) {
    return absl::FailedPreconditionError(absl::StrCat(
        "seed ", seed,
        " gives board seed 0, for which the official generator uses numpy's "
        "unseeded global RandomState: its map cannot be reproduced"));
  }
  NumpyRandomState rng(out.board_seed);
  out.map_type = static_cast<MapType>(rng.Choice(2));
  out.distribution = static_cast<MapDistribution>(rng.Choice(4));
  out.symmetry =
      rng.Choice(2) == 0 ? Symmetry::kHorizontal : Symmetry::kVertical;
  NumpyRandomState generator_rng(out.board_seed);
  const int n = config.map_size;
  Layers layers =
      out.map_type == MapType::kCave
          ? Cave(n, out.symmetry, out.distribution, generator_rng)
          : Mountain(n, out.symmetry, out.distribution, generator_rng);
  const int factories = static_cast<int>(
      rng.RandInt(config.min_factories, config.max_factories + 1));
  Board& b = out.board;
  b = Board::Empty(n, factories);
  b.rubble = std::move(layers.rubble);
  for (int i = 0; i < n * n; ++i) {
    b.ice[i] = layers.ice[i];
    b.ore[i] = layers.ore[i];
  }
  b.ComputeInitialSpawnMask();
  return out;
}

absl::StatusOr<Game> ResetGame(const EnvConfig& config, int64_t seed) {
  absl::StatusOr<GeneratedMap> map = GenerateMap(config, seed);
  if (!map.ok()) return map.status();
  return Game::FromBoard(config, std::move(map->board));
}

}  // namespace luxrl::lux
