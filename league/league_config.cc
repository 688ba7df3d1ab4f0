#include "league/league_config.h"

#include <string_view>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/string_view.h"
#include "league/payoff.h"

namespace luxrl::league {

std::string_view EvictionName(Eviction eviction) {
  switch (eviction) {
    case Eviction::kFifo:
      return "fifo";
    case Eviction::kLowestRating:
      return "lowest_rating";
  }
  return "unknown";
}

absl::StatusOr<Eviction> ParseEviction(std::string_view name) {
  if (name == "fifo") return Eviction::kFifo;
  if (name == "lowest_rating") return Eviction::kLowestRating;
  return absl::InvalidArgumentError(absl::StrCat(
      "unknown eviction \"", absl::string_view(name.data(), name.size()),
      "\"; expected one of: fifo, lowest_rating"));
}

absl::Status LeagueConfig::Validate() const {
  if (pool_limit < 0) {
    return absl::InvalidArgumentError(absl::StrCat(
        "pool_limit must be >= 0 (0 = no limit), got ", pool_limit));
  }
  if (eviction != Eviction::kFifo && eviction != Eviction::kLowestRating) {
    return absl::InvalidArgumentError(
        absl::StrCat("unknown eviction value ", static_cast<int>(eviction)));
  }
  if (absl::Status s = trueskill.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("bad TrueSkill env: ", s.message()));
  }
  if (absl::StatusOr<PayoffTable> t = PayoffTable::Create(payoff_decay);
      !t.ok()) {
    return t.status();
  }
  return absl::OkStatus();
}

bool LeagueConfig::operator==(const LeagueConfig& other) const {
  return pool_limit == other.pool_limit && eviction == other.eviction &&
         payoff_decay == other.payoff_decay &&
         trueskill.mu == other.trueskill.mu &&
         trueskill.sigma == other.trueskill.sigma &&
         trueskill.beta == other.trueskill.beta &&
         trueskill.tau == other.trueskill.tau &&
         trueskill.draw_probability == other.trueskill.draw_probability;
}

}  // namespace luxrl::league
