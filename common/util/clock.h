// The monotonic clock as numbers, for durations and rates (never for
// synchronisation).
#ifndef LUXRL_COMMON_UTIL_CLOCK_H_
#define LUXRL_COMMON_UTIL_CLOCK_H_

#include <chrono>
#include <cstdint>

namespace luxrl::util {

inline double MonotonicSeconds() {
  return std::chrono::duration<double>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

inline int64_t MonotonicMicros() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace luxrl::util

#endif  // LUXRL_COMMON_UTIL_CLOCK_H_
