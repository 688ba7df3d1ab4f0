// Access to the shared conformance data folder from tests.
//
// The folder is $LUXRL_SHARED_DIR when that is set and not empty, else the
// folder configured at build time (-DLUXRL_SHARED_DIR, default ../shared next
// to the repository). A user's clone may not have it, so tests that need it
// skip with a message; with LUXRL_REQUIRE_SHARED=1 (CI) they fail instead, so
// that missing or incomplete data cannot pass as a green run.
#ifndef LUXRL_COMMON_UTIL_TESTING_SHARED_DATA_H_
#define LUXRL_COMMON_UTIL_TESTING_SHARED_DATA_H_

#include <string>

#include "gtest/gtest.h"

namespace luxrl::shared_data {

// The shared data folder (see above), without a trailing slash.
std::string SharedDir();

// SharedDir() + "/" + relative.
std::string SharedPath(const std::string& relative);

// True when LUXRL_REQUIRE_SHARED is set to anything but "" or "0".
bool SharedDataRequired();

// Whether `path` exists (file or folder); false on any error.
bool SharedPathExists(const std::string& path);

// "<what> (shared data absent; set LUXRL_SHARED_DIR to the shared folder)",
// plus a note on LUXRL_REQUIRE_SHARED when it is set.
std::string MissingSharedDataMessage(const std::string& what);

}  // namespace luxrl::shared_data

// In a test body: when `missing` is true, skips the test with a message built
// from `what` (a std::string), or fails it with the same message when
// LUXRL_REQUIRE_SHARED=1. Either way the test body returns.
#define LUXRL_SKIP_OR_FAIL_IF(missing, what)                                  \
  do {                                                                        \
    if (missing) {                                                            \
      if (::luxrl::shared_data::SharedDataRequired()) {                       \
        GTEST_FAIL() << ::luxrl::shared_data::MissingSharedDataMessage(what); \
      } else {                                                                \
        GTEST_SKIP() << ::luxrl::shared_data::MissingSharedDataMessage(what); \
      }                                                                       \
    }                                                                         \
  } while (0)

// As LUXRL_SKIP_OR_FAIL_IF, for a file or folder `path` that does not exist.
#define LUXRL_SKIP_OR_FAIL_IF_MISSING(path, what)                    \
  do {                                                               \
    const std::string luxrl_shared_path_ = (path);                   \
    LUXRL_SKIP_OR_FAIL_IF(                                           \
        !::luxrl::shared_data::SharedPathExists(luxrl_shared_path_), \
        std::string(what) + " not found at " + luxrl_shared_path_);  \
  } while (0)

#endif  // LUXRL_COMMON_UTIL_TESTING_SHARED_DATA_H_
