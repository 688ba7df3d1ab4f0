// CHECK-style invariant assertions (the installed Abseil predates absl/log).
//
// LUXRL_CHECK(cond) aborts with file, line and the condition text when `cond`
// is false; it is always on (also in Release builds). Use it for programming
// errors only, never for input validation: bad input gets an absl::Status.
#ifndef LUXRL_COMMON_UTIL_CHECK_H_
#define LUXRL_COMMON_UTIL_CHECK_H_

#include <cstdio>
#include <cstdlib>

#define LUXRL_CHECK(cond)                                                   \
  do {                                                                      \
    if (!(cond)) {                                                          \
      std::fprintf(stderr, "%s:%d: check failed: %s\n", __FILE__, __LINE__, \
                   #cond);                                                  \
      std::abort();                                                         \
    }                                                                       \
  } while (false)

#endif  // LUXRL_COMMON_UTIL_CHECK_H_
