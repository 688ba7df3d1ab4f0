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

// Bounds on a rating handed in from outside (an initial or anchor rating, a
// requester's rating), relative to the league's env so that they scale with
// it (the default env: mu 25, sigma 8.33):
//  - |mu - env.mu| <= 30 env.sigma (25 +- 250). Reports do not need more: at
//    that distance a new entry (mu 25) beats it with probability ~1e-30, and
//    the library can no longer rate such an upset much further out (past
//    ~47 env.sigma for a certain rating), so a rating up there could never
//    be updated and would stay on top of the leaderboard;
//  - env.sigma / 1000 <= sigma <= 100 env.sigma. A more certain rating
//    barely moves in a game; a less certain one is no information, and past
//    ~164 env.sigma the library's variance comes out negative against a new
//    entry;
//  - and, exactly (whatever the env's beta, tau and draw probability),
//    Rate1vs1 succeeds for it against env.NewRating() as winner, as loser
//    and drawn, and against a copy of itself: so any report against a new
//    entry updates it.
inline constexpr double kMaxRatingMuOffsetSigmas = 30;
inline constexpr double kMinRatingSigmaRatio = 1e-3;
inline constexpr double kMaxRatingSigmaRatio = 100;
// ValidateRating plus the bounds above; InvalidArgument naming `what`, the
// bound and the env.
absl::Status ValidateNewRating(const TrueSkillEnv& env, const Rating& rating,
                               const char* what);

// A stored rating (index.json): ValidateRating, TrueSkill can hold it
// (sigma^-2 and mu * sigma^-2 are finite and sigma^-2 is a normal double,
// else no report could ever update it), and it is within a million env.sigma
// of env.mu with sigma <= a million env.sigma (no sequence of reports from
// ratings within the bounds above gets anywhere near: a game moves a rating
// by at most about its gap to the opponent). No lower bound on sigma besides
// that: with tau = 0, sigma keeps shrinking with every game.
absl::Status ValidateStoredRating(const TrueSkillEnv& env, const Rating& rating,
                                  const char* what);

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_VALIDATION_H_
