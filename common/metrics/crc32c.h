// CRC-32C (Castagnoli: polynomial 0x1EDC6F41, reflected, initial value and
// final xor 0xffffffff), the checksum of TFRecord files, and TFRecord's
// "masked" form of it. Table-driven software code: the records it checks
// are small. Thread-safe (pure functions).
#ifndef LUXRL_COMMON_METRICS_CRC32C_H_
#define LUXRL_COMMON_METRICS_CRC32C_H_

#include <cstdint>
#include <string_view>

namespace luxrl::metrics {

// Crc32cExtend(Crc32c(a), b) == Crc32c(a + b); the CRC of nothing is 0.
uint32_t Crc32cExtend(uint32_t crc, std::string_view data);
inline uint32_t Crc32c(std::string_view data) { return Crc32cExtend(0, data); }

// TFRecord stores ((crc >> 15) | (crc << 17)) + 0xa282ead8, so that a CRC of
// data holding CRCs is not trivially related to them.
inline uint32_t MaskCrc32c(uint32_t crc) {
  return ((crc >> 15) | (crc << 17)) + 0xa282ead8u;
}

}  // namespace luxrl::metrics

#endif  // LUXRL_COMMON_METRICS_CRC32C_H_
