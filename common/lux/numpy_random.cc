#include "common/lux/numpy_random.h"

#include "common/util/check.h"

namespace luxrl::lux {
namespace {

// The smallest 2^k - 1 >= v.
uint64_t MaskFor(uint64_t v) {
  for (int shift = 1; shift < 64; shift <<= 1) v |= v >> shift;
  return v;
}

}  // namespace

int64_t NumpyRandomState::RandInt(int64_t low, int64_t high) {
  LUXRL_CHECK(low < high);
  // numpy: rng = high - 1 - low as uint64; ranges that fit in 32 bits draw
  // 32-bit numbers, masked to the next power of two minus one and rejected
  // while above rng.
  const uint64_t rng =
      static_cast<uint64_t>(high) - 1 - static_cast<uint64_t>(low);
  if (rng == 0) return low;
  if (rng <= 0xFFFFFFFFULL) {
    if (rng == 0xFFFFFFFFULL) return low + static_cast<int64_t>(NextUint32());
    const uint32_t mask = static_cast<uint32_t>(MaskFor(rng));
    uint32_t value;
    do {
      value = NextUint32() & mask;
    } while (value > rng);
    return low + static_cast<int64_t>(value);
  }
  // 64-bit ranges: two 32-bit draws per 64-bit value (high word first), masked
  // rejection.
  const uint64_t mask = MaskFor(rng);
  uint64_t value;
  do {
    const uint64_t hi = NextUint32();
    const uint64_t lo = NextUint32();
    value = ((hi << 32) | lo) & mask;
  } while (value > rng);
  return static_cast<int64_t>(static_cast<uint64_t>(low) + value);
}

}  // namespace luxrl::lux
