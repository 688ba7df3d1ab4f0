#include "league/validation.h"

#include <cmath>
#include <cstddef>
#include <string_view>

#include "absl/status/status.h"
#include "absl/strings/str_cat.h"
#include "common/util/status_macros.h"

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

}  // namespace luxrl::league
