#include "common/lux/simplex_noise.h"

#include <algorithm>
#include <cmath>

namespace luxrl::lux {
namespace {

// Ken Perlin's reference permutation (repeated once so that index + 1 never
// wraps).
constexpr unsigned char kPerm[512] = {
    151, 160, 137, 91,  90,  15,  131, 13,  201, 95,  96,  53,  194, 233, 7,
    225, 140, 36,  103, 30,  69,  142, 8,   99,  37,  240, 21,  10,  23,  190,
    6,   148, 247, 120, 234, 75,  0,   26,  197, 62,  94,  252, 219, 203, 117,
    35,  11,  32,  57,  177, 33,  88,  237, 149, 56,  87,  174, 20,  125, 136,
    171, 168, 68,  175, 74,  165, 71,  134, 139, 48,  27,  166, 77,  146, 158,
    231, 83,  111, 229, 122, 60,  211, 133, 230, 220, 105, 92,  41,  55,  46,
    245, 40,  244, 102, 143, 54,  65,  25,  63,  161, 1,   216, 80,  73,  209,
    76,  132, 187, 208, 89,  18,  169, 200, 196, 135, 130, 116, 188, 159, 86,
    164, 100, 109, 198, 173, 186, 3,   64,  52,  217, 226, 250, 124, 123, 5,
    202, 38,  147, 118, 126, 255, 82,  85,  212, 207, 206, 59,  227, 47,  16,
    58,  17,  182, 189, 28,  42,  223, 183, 170, 213, 119, 248, 152, 2,   44,
    154, 163, 70,  221, 153, 101, 155, 167, 43,  172, 9,   129, 22,  39,  253,
    19,  98,  108, 110, 79,  113, 224, 232, 178, 185, 112, 104, 218, 246, 97,
    228, 251, 34,  242, 193, 238, 210, 144, 12,  191, 179, 162, 241, 81,  51,
    145, 235, 249, 14,  239, 107, 49,  192, 214, 31,  181, 199, 106, 157, 184,
    84,  204, 176, 115, 121, 50,  45,  127, 4,   150, 254, 138, 236, 205, 93,
    222, 114, 67,  29,  24,  72,  243, 141, 128, 195, 78,  66,  215, 61,  156,
    180, 151, 160, 137, 91,  90,  15,  131, 13,  201, 95,  96,  53,  194, 233,
    7,   225, 140, 36,  103, 30,  69,  142, 8,   99,  37,  240, 21,  10,  23,
    190, 6,   148, 247, 120, 234, 75,  0,   26,  197, 62,  94,  252, 219, 203,
    117, 35,  11,  32,  57,  177, 33,  88,  237, 149, 56,  87,  174, 20,  125,
    136, 171, 168, 68,  175, 74,  165, 71,  134, 139, 48,  27,  166, 77,  146,
    158, 231, 83,  111, 229, 122, 60,  211, 133, 230, 220, 105, 92,  41,  55,
    46,  245, 40,  244, 102, 143, 54,  65,  25,  63,  161, 1,   216, 80,  73,
    209, 76,  132, 187, 208, 89,  18,  169, 200, 196, 135, 130, 116, 188, 159,
    86,  164, 100, 109, 198, 173, 186, 3,   64,  52,  217, 226, 250, 124, 123,
    5,   202, 38,  147, 118, 126, 255, 82,  85,  212, 207, 206, 59,  227, 47,
    16,  58,  17,  182, 189, 28,  42,  223, 183, 170, 213, 119, 248, 152, 2,
    44,  154, 163, 70,  221, 153, 101, 155, 167, 43,  172, 9,   129, 22,  39,
    253, 19,  98,  108, 110, 79,  113, 224, 232, 178, 185, 112, 104, 218, 246,
    97,  228, 251, 34,  242, 193, 238, 210, 144, 12,  191, 179, 162, 241, 81,
    51,  145, 235, 249, 14,  239, 107, 49,  192, 214, 31,  181, 199, 106, 157,
    184, 84,  204, 176, 115, 121, 50,  45,  127, 4,   150, 254, 138, 236, 205,
    93,  222, 114, 67,  29,  24,  72,  243, 141, 128, 195, 78,  66,  215, 61,
    156, 180};

// The 12 edge gradients of a cube (the 2-D noise uses their x and y
// components).
constexpr float kGrad[12][2] = {{1, 1}, {-1, 1}, {1, -1}, {-1, -1},
                                {1, 0}, {-1, 0}, {1, 0},  {-1, 0},
                                {0, 1}, {0, -1}, {0, 1},  {0, -1}};

constexpr float kF2 = 0.3660254037844386f;   // (sqrt(3) - 1) / 2
constexpr float kG2 = 0.21132486540518713f;  // (3 - sqrt(3)) / 6

}  // namespace

float SimplexNoise2(float x, float y) {
  // Every operation stays in float: the reference is C float code, and the map
  // corpus is bit-exact only with float rounding at each step.
  const float s = (x + y) * kF2;
  const float i = std::floor(x + s);
  const float j = std::floor(y + s);
  const float t = (i + j) * kG2;
  float xx[3], yy[3];
  xx[0] = x - (i - t);
  yy[0] = y - (j - t);
  const int i1 = xx[0] > yy[0];
  const int j1 = xx[0] <= yy[0];
  xx[2] = xx[0] + kG2 * 2.0f - 1.0f;
  yy[2] = yy[0] + kG2 * 2.0f - 1.0f;
  xx[1] = xx[0] - i1 + kG2;
  yy[1] = yy[0] - j1 + kG2;
  const int ii = static_cast<int>(i) & 255;
  const int jj = static_cast<int>(j) & 255;
  int g[3];
  g[0] = kPerm[ii + kPerm[jj]] % 12;
  g[1] = kPerm[ii + i1 + kPerm[jj + j1]] % 12;
  g[2] = kPerm[ii + 1 + kPerm[jj + 1]] % 12;
  float noise[3] = {0.0f, 0.0f, 0.0f};
  for (int c = 0; c < 3; ++c) {
    const float f = 0.5f - xx[c] * xx[c] - yy[c] * yy[c];
    if (f > 0)
      noise[c] =
          f * f * f * f * (kGrad[g[c]][0] * xx[c] + kGrad[g[c]][1] * yy[c]);
  }
  return (noise[0] + noise[1] + noise[2]) * 70.0f;
}

float SimplexFbm2(float x, float y, int octaves) {
  if (octaves == 1) return SimplexNoise2(x, y);
  float freq = 1.0f;
  float amp = 1.0f;
  float max = 0.0f;
  float total = 0.0f;
  for (int i = 0; i < octaves; ++i) {
    total += SimplexNoise2(x * freq, y * freq) * amp;
    max += amp;
    freq *= 2.0f;
    amp *= 0.5f;
  }
  return total / max;
}

std::vector<float> SymmetricNoiseField(int size, Symmetry symmetry,
                                       double y_shift) {
  // numpy.linspace(0, 1, size): i * (1 / (size - 1)), the last sample
  // exactly 1.
  std::vector<double> axis(size);
  const double step = 1.0 / (size - 1);
  for (int i = 0; i < size; ++i) axis[i] = i * step;
  if (size > 1) axis[size - 1] = 1.0;
  std::vector<float> field(static_cast<size_t>(size) * size);
  for (int r = 0; r < size; ++r) {
    const float y = static_cast<float>(axis[r] + y_shift);
    for (int c = 0; c < size; ++c) {
      field[r * size + c] = SimplexFbm2(static_cast<float>(axis[c]), y, 3);
    }
  }
  // symmetrize(): x[h//2:] += x[(h-1)//2::-1]; x[(h-1)//2::-1] = x[h//2:]; x
  // /= 2.
  const int half = size / 2;
  for (int k = 0; k < size - half; ++k) {
    const int dst = half + k;
    const int src = (size - 1) / 2 - k;
    for (int o = 0; o < size; ++o) {
      float& a = symmetry == Symmetry::kHorizontal ? field[dst * size + o]
                                                   : field[o * size + dst];
      float& b = symmetry == Symmetry::kHorizontal ? field[src * size + o]
                                                   : field[o * size + src];
      a += b;
      b = a;
    }
  }
  for (float& v : field) v /= 2;
  const float lo = *std::min_element(field.begin(), field.end());
  for (float& v : field) v -= lo;
  const float hi = *std::max_element(field.begin(), field.end());
  for (float& v : field) v /= hi;
  return field;
}

}  // namespace luxrl::lux
