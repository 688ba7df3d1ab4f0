#include "common/util/crc32.h"

#include <algorithm>
#include <cstddef>
#include <cstdint>

#include "zlib.h"

namespace luxrl::util {

uint32_t Crc32Extend(uint32_t crc, const void* data, size_t size) {
  const auto* bytes = static_cast<const Bytef*>(data);
  uLong value = crc;
  // zlib takes at most a uInt per call.
  while (size > 0) {
    const uInt chunk = static_cast<uInt>(std::min<size_t>(size, 1u << 30));
    value = crc32(value, bytes, chunk);
    bytes += chunk;
    size -= chunk;
  }
  return static_cast<uint32_t>(value);
}

}  // namespace luxrl::util
