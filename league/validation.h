// Checks of what callers hand the league (and what its index holds): the
// strings and counters of a CheckpointInfo and ratings. Each returns
// InvalidArgument naming the field; the index reader turns them into
// DataLoss.
#ifndef LUXRL_LEAGUE_VALIDATION_H_
#define LUXRL_LEAGUE_VALIDATION_H_

#include <cstddef>
#include <string_view>

#include "absl/status/status.h"
#include "league/records.h"
#include "league/trueskill.h"

namespace luxrl::league {

inline constexpr size_t kMaxPlayerIdBytes = 256;
inline constexpr size_t kMaxConfigHashBytes = 256;

// `text` has min_bytes..max_bytes bytes, all printable ASCII (0x20..0x7e).
absl::Status ValidateText(std::string_view text, const char* what,
                          size_t min_bytes, size_t max_bytes);
// The rules stated at CheckpointInfo.
absl::Status ValidateInfo(const CheckpointInfo& info);
// A finite mu and a finite sigma > 0; `what` names the rating.
absl::Status ValidateRating(const Rating& rating, const char* what);

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_VALIDATION_H_
