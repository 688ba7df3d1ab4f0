// Small string helpers shared by the modules.
#ifndef LUXRL_COMMON_UTIL_STRINGS_H_
#define LUXRL_COMMON_UTIL_STRINGS_H_

#include <string_view>

#include "absl/strings/string_view.h"

namespace luxrl::util {

// Debian's Abseil has its own string_view type, so absl::StrCat, StrSplit
// and friends do not take a std::string_view: this converts one.
inline absl::string_view Sv(std::string_view s) { return {s.data(), s.size()}; }

inline bool EndsWith(std::string_view s, std::string_view suffix) {
  return s.size() >= suffix.size() &&
         s.compare(s.size() - suffix.size(), suffix.size(), suffix) == 0;
}

}  // namespace luxrl::util

#endif  // LUXRL_COMMON_UTIL_STRINGS_H_
