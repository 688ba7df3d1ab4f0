#include "league/records.h"

namespace luxrl::league {

bool Entry::operator==(const Entry& other) const {
  return id == other.id && player_id == other.player_id &&
         policy_version == other.policy_version &&
         env_steps == other.env_steps && config_hash == other.config_hash &&
         blob_sha256 == other.blob_sha256 && blob_size == other.blob_size &&
         created_order == other.created_order && rating.mu == other.rating.mu &&
         rating.sigma == other.rating.sigma && games == other.games &&
         anchor == other.anchor;
}

}  // namespace luxrl::league
