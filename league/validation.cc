#include "league/validation.h"

#include <cmath>
#include <cstddef>
#include <string>
#include <string_view>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"
#include "league/trueskill.h"

namespace luxrl::league {

absl::Status ValidateText(std::string_view text, const char* what,
                          size_t min_bytes, size_t max_bytes) {
  if (text.size() < min_bytes || text.size() > max_bytes) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " must have ", min_bytes, "..", max_bytes,
                     " bytes, got ", text.size()));
  }
  for (size_t i = 0; i < text.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(text[i]);
    if (c < 0x20 || c > 0x7e) {
      return absl::InvalidArgumentError(
          absl::StrCat(what, " must be printable ASCII; byte ", i, " is ",
                       static_cast<int>(c)));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateInfo(const CheckpointInfo& info) {
  RETURN_IF_ERROR(
      ValidateText(info.player_id, "player_id", 1, kMaxPlayerIdBytes));
  RETURN_IF_ERROR(
      ValidateText(info.config_hash, "config_hash", 0, kMaxConfigHashBytes));
  if (info.policy_version < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("policy_version must be >= 0, got ", info.policy_version));
  }
  if (info.env_steps < 0) {
    return absl::InvalidArgumentError(
        absl::StrCat("env_steps must be >= 0, got ", info.env_steps));
  }
  return absl::OkStatus();
}

absl::Status ValidateRating(const Rating& rating, const char* what) {
  if (!std::isfinite(rating.mu) ||
      !(std::isfinite(rating.sigma) && rating.sigma > 0)) {
    return absl::InvalidArgumentError(
        absl::StrCat(what, " needs a finite mu and a finite sigma > 0, got (",
                     rating.mu, ", ", rating.sigma, ")"));
  }
  return absl::OkStatus();
}

absl::Status ValidateNewRating(const TrueSkillEnv& env, const Rating& rating,
                               const char* what) {
  RETURN_IF_ERROR(ValidateRating(rating, what));
  auto out_of_bounds = [&](const std::string& why) {
    return absl::InvalidArgumentError(absl::StrCat(
        what, " (", rating.mu, ", ", rating.sigma, ") is out of bounds: ", why,
        " (the league's TrueSkill mu is ", env.mu, ", sigma ", env.sigma,
        "; see league/validation.h)"));
  };
  const double max_offset = kMaxRatingMuOffsetSigmas * env.sigma;
  if (!(std::fabs(rating.mu - env.mu) <= max_offset)) {
    return out_of_bounds(
        absl::StrCat("mu must be within ", max_offset, " of ", env.mu));
  }
  const double min_sigma = kMinRatingSigmaRatio * env.sigma;
  const double max_sigma = kMaxRatingSigmaRatio * env.sigma;
  if (!(rating.sigma >= min_sigma && rating.sigma <= max_sigma)) {
    return out_of_bounds(
        absl::StrCat("sigma must be in [", min_sigma, ", ", max_sigma, "]"));
  }
  const Rating fresh = env.NewRating();
  const struct {
    const char* game;
    Rating first;
    Rating second;
    bool drawn;
  } games[] = {{"beating a new entry", rating, fresh, false},
               {"losing to a new entry", fresh, rating, false},
               {"drawing a new entry", rating, fresh, true},
               {"beating a copy of itself", rating, rating, false}};
  for (const auto& game : games) {
    absl::Status rated =
        Rate1vs1(env, game.first, game.second, game.drawn).status();
    if (!rated.ok()) {
      return out_of_bounds(absl::StrCat("TrueSkill cannot rate it ", game.game,
                                        ": ", std::string(rated.message())));
    }
  }
  return absl::OkStatus();
}

absl::Status ValidateStoredRating(const TrueSkillEnv& env, const Rating& rating,
                                  const char* what) {
  RETURN_IF_ERROR(ValidateRating(rating, what));
  // How the library holds it: precision and precision-adjusted mean.
  const double pi = 1.0 / (rating.sigma * rating.sigma);
  const double tau = rating.mu * pi;
  const double limit = 1e6 * env.sigma;
  if (!std::isnormal(pi) || !std::isfinite(tau) ||
      !(std::fabs(rating.mu - env.mu) <= limit) || !(rating.sigma <= limit)) {
    return absl::InvalidArgumentError(absl::StrCat(
        what, " (", rating.mu, ", ", rating.sigma,
        ") is outside what TrueSkill can rate (no report could update it)"));
  }
  return absl::OkStatus();
}

}  // namespace luxrl::league
