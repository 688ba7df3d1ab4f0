// 64-bit FNV-1a (Fowler, Noll, Vo): a fast non-cryptographic hash for
// fingerprints and equality checks of byte strings. Thread-safe (pure).
#ifndef LUXRL_COMMON_UTIL_FNV_H_
#define LUXRL_COMMON_UTIL_FNV_H_

#include <cstdint>
#include <string_view>

namespace luxrl::util {

inline constexpr uint64_t kFnv64OffsetBasis = 14695981039346656037ull;
inline constexpr uint64_t kFnv64Prime = 1099511628211ull;

// The hash of `bytes` continuing from `hash` (the offset basis to start).
constexpr uint64_t Fnv1a64(std::string_view bytes,
                           uint64_t hash = kFnv64OffsetBasis) {
  for (char c : bytes) {
    hash ^= static_cast<unsigned char>(c);
    hash *= kFnv64Prime;
  }
  return hash;
}

}  // namespace luxrl::util

#endif  // LUXRL_COMMON_UTIL_FNV_H_
