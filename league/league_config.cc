#include "league/league_config.h"

#include <cstdio>
#include <string>
#include <string_view>
#include <vector>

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

namespace {

// 10 significant digits, or all 17 where that is needed to tell `value` from
// `other`.
std::string Number(double value, double other) {
  char text[32], other_text[32];
  std::snprintf(text, sizeof(text), "%.10g", value);
  std::snprintf(other_text, sizeof(other_text), "%.10g", other);
  if (value != other && std::string(text) == other_text) {
    std::snprintf(text, sizeof(text), "%.17g", value);
  }
  return text;
}

}  // namespace

std::vector<ConfigFieldDifference> ConfigDifferences(const LeagueConfig& a,
                                                     const LeagueConfig& b) {
  std::vector<ConfigFieldDifference> out;
  if (a.pool_limit != b.pool_limit) {
    out.push_back({"pool_limit", absl::StrCat(a.pool_limit),
                   absl::StrCat(b.pool_limit)});
  }
  if (a.eviction != b.eviction) {
    out.push_back({"eviction", std::string(EvictionName(a.eviction)),
                   std::string(EvictionName(b.eviction))});
  }
  auto number = [&out](std::string_view field, double x, double y) {
    if (x != y) out.push_back({field, Number(x, y), Number(y, x)});
  };
  number("payoff_decay", a.payoff_decay, b.payoff_decay);
  number("trueskill.mu", a.trueskill.mu, b.trueskill.mu);
  number("trueskill.sigma", a.trueskill.sigma, b.trueskill.sigma);
  number("trueskill.beta", a.trueskill.beta, b.trueskill.beta);
  number("trueskill.tau", a.trueskill.tau, b.trueskill.tau);
  number("trueskill.draw_probability", a.trueskill.draw_probability,
         b.trueskill.draw_probability);
  return out;
}

}  // namespace luxrl::league
