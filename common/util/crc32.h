// CRC-32 as zlib, zip, gzip and PNG compute it (the IEEE 802.3 polynomial,
// reflected, initial value and final xor 0xffffffff): a thin wrapper over
// zlib's crc32() that takes any size (zlib's length is a 32-bit uInt).
//
// Crc32Extend(crc, b) continues a CRC: Crc32Extend(Crc32(a), b) ==
// Crc32(a + b). The CRC of nothing is 0. Thread-safe (pure functions).
#ifndef LUXRL_COMMON_UTIL_CRC32_H_
#define LUXRL_COMMON_UTIL_CRC32_H_

#include <cstddef>
#include <cstdint>
#include <string_view>

namespace luxrl::util {

// The CRC of `size` bytes at `data` appended to the data whose CRC is `crc`.
uint32_t Crc32Extend(uint32_t crc, const void* data, size_t size);

inline uint32_t Crc32Extend(uint32_t crc, std::string_view data) {
  return Crc32Extend(crc, data.data(), data.size());
}

inline uint32_t Crc32(std::string_view data) { return Crc32Extend(0, data); }

}  // namespace luxrl::util

#endif  // LUXRL_COMMON_UTIL_CRC32_H_
