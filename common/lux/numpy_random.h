// numpy's legacy `numpy.random.RandomState`, the generator the official map
// generator uses: MT19937 seeded with `init_genrand(seed)` and the
// bounded-integer path of `randint` / `choice` for int64 results (32-bit draws,
// masked rejection). Same seed, same numbers as numpy. A value type; not
// thread-safe.
#ifndef LUXRL_COMMON_LUX_NUMPY_RANDOM_H_
#define LUXRL_COMMON_LUX_NUMPY_RANDOM_H_

#include <cstdint>
#include <random>

namespace luxrl::lux {

class NumpyRandomState {
 public:
  // `RandomState(seed)` for a scalar seed in [0, 2^32 - 1].
  explicit NumpyRandomState(uint32_t seed) : mt_(seed) {}

  // `randint(low, high)` (dtype int64): uniform in [low, high). Requires low <
  // high.
  int64_t RandInt(int64_t low, int64_t high);
  // `randint(high)`.
  int64_t RandInt(int64_t high) { return RandInt(0, high); }
  // `choice(list_of_n)`: an index in [0, n).
  int64_t Choice(int64_t n) { return RandInt(0, n); }

  uint32_t NextUint32() { return static_cast<uint32_t>(mt_()); }

 private:
  // std::mt19937 seeded with one integer is exactly MT19937's init_genrand,
  // with the same tempered output.
  std::mt19937 mt_;
};

}  // namespace luxrl::lux

#endif  // LUXRL_COMMON_LUX_NUMPY_RANDOM_H_
