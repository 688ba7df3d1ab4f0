// The 2-D simplex fBm noise of the official map generator (`vec_noise.snoise2`,
// Casey Duncan's `noise` library): float32 arithmetic, Perlin's permutation and
// gradient tables, octaves summed with persistence 0.5 and lacunarity 2,
// divided by the sum of amplitudes. And the generator's `SymmetricNoise.noise`
// field built on it (meshgrid, symmetrize, min/max normalisation in float32).
// Pure functions; thread-safe.
#ifndef LUXRL_COMMON_LUX_SIMPLEX_NOISE_H_
#define LUXRL_COMMON_LUX_SIMPLEX_NOISE_H_

#include <vector>

namespace luxrl::lux {

// One octave of 2-D simplex noise, in [-1, 1].
float SimplexNoise2(float x, float y);

// `snoise2(x, y, octaves)` with persistence 0.5 and lacunarity 2.
float SimplexFbm2(float x, float y, int octaves);

enum class Symmetry { kHorizontal, kVertical };

// `SymmetricNoise(octaves=3, symmetry).noise(linspace(0,1,size),
// linspace(0,1,size) + y_shift)` as a size x size row-major float32 array
// [row][col] (row = the y sample). The result depends on the size, symmetry and
// shift only (never on the seed), so callers may cache it.
std::vector<float> SymmetricNoiseField(int size, Symmetry symmetry,
                                       double y_shift);

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_SIMPLEX_NOISE_H_
