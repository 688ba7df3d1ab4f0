// Seed derivation: splitmix64 (Steele, Lea, Flood 2014; the finaliser of
// java.util.SplittableRandom) and a mixer of several values into one seed, so
// that generators for (run seed, update, purpose) are independent-looking and
// a resumed run can re-derive what a fresh run would draw at that point.
#ifndef LUXRL_COMMON_UTIL_SEED_H_
#define LUXRL_COMMON_UTIL_SEED_H_

#include <cstdint>

namespace luxrl::util {

inline constexpr uint64_t kGoldenGamma = 0x9e3779b97f4a7c15ULL;

// One splitmix64 step: the output for state z (z advanced by the gamma).
constexpr uint64_t SplitMix64(uint64_t z) {
  z += kGoldenGamma;
  z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9ULL;
  z = (z ^ (z >> 27)) * 0x94d049bb133111ebULL;
  return z ^ (z >> 31);
}

// A seed for (seed, a, b): splitmix64 of a linear combination with odd
// multipliers.
constexpr uint64_t MixSeed(uint64_t seed, uint64_t a, uint64_t b = 0) {
  return SplitMix64(seed + kGoldenGamma * a + 0xbf58476d1ce4e5b9ULL * b);
}

}  // namespace luxrl::util

#endif  // LUXRL_COMMON_UTIL_SEED_H_
