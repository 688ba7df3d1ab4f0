// The configuration a league keeps for life (stored in its index.json):
// pool limit, eviction rule, TrueSkill environment and payoff decay. Plain
// values with validation; no IO (the run configuration builds one).
#ifndef LUXRL_LEAGUE_LEAGUE_CONFIG_H_
#define LUXRL_LEAGUE_LEAGUE_CONFIG_H_

#include <cstdint>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "league/payoff.h"
#include "league/trueskill.h"

namespace luxrl::league {

enum class Eviction {
  kFifo,          // the oldest non-anchor entry (the paper's queue)
  kLowestRating,  // the lowest Expose() among non-anchors; ties: the oldest
};

// "fifo", "lowest_rating".
std::string_view EvictionName(Eviction eviction);
// The exact names above; InvalidArgument listing them otherwise.
absl::StatusOr<Eviction> ParseEviction(std::string_view name);

// Stored in the index; a league keeps it for life.
struct LeagueConfig {
  // Most non-anchor entries the pool holds (anchors come on top); 0 = no
  // limit. Registering into a full pool first evicts one entry.
  int64_t pool_limit = 0;
  Eviction eviction = Eviction::kFifo;
  TrueSkillEnv trueskill;
  double payoff_decay = PayoffTable::kDefaultDecay;

  // InvalidArgument for pool_limit < 0, an unknown eviction, a bad TrueSkill
  // env (TrueSkillEnv::Validate) or a decay outside (0, 1].
  absl::Status Validate() const;
  bool operator==(const LeagueConfig& other) const;
  bool operator!=(const LeagueConfig& other) const { return !(*this == other); }
};

// One field in which two configs differ, both values as text (numbers with
// 10 significant digits, or all 17 where fewer would print them equal).
struct ConfigFieldDifference {
  std::string_view field;  // "pool_limit", "trueskill.tau", ...
  std::string a, b;
};
// Every field in which `a` and `b` differ, in declaration order.
std::vector<ConfigFieldDifference> ConfigDifferences(const LeagueConfig& a,
                                                     const LeagueConfig& b);

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_LEAGUE_CONFIG_H_
