#include "league/protocol.h"

#include <cstdint>
#include <string>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"
#include "league/trueskill.h"

namespace luxrl::league {

proto::EntryMsg EntryToProto(const Entry& entry, const TrueSkillEnv& env) {
  proto::EntryMsg msg;
  msg.set_id(entry.id);
  msg.set_player_id(entry.player_id);
  msg.set_policy_version(entry.policy_version);
  msg.set_env_steps(entry.env_steps);
  msg.set_config_hash(entry.config_hash);
  msg.set_blob_sha256(entry.blob_sha256);
  msg.set_blob_size(entry.blob_size);
  msg.set_created_order(entry.created_order);
  msg.mutable_rating()->set_mu(entry.rating.mu);
  msg.mutable_rating()->set_sigma(entry.rating.sigma);
  msg.set_games(entry.games);
  msg.set_anchor(entry.anchor);
  msg.set_expose(Expose(env, entry.rating));
  return msg;
}

proto::ErrorMsg StatusToProto(const absl::Status& status) {
  proto::ErrorMsg msg;
  msg.set_code(static_cast<int32_t>(status.code()));
  msg.set_message(std::string(status.message()));
  return msg;
}

absl::Status StatusFromProto(const proto::ErrorMsg& error) {
  const int code = error.code();
  // Codes outside absl's range are reported as UNKNOWN rather than trusted.
  if (code < 0 || code > static_cast<int>(absl::StatusCode::kUnauthenticated)) {
    return absl::UnknownError(
        absl::StrCat("(code ", code, ") ", error.message()));
  }
  return absl::Status(static_cast<absl::StatusCode>(code), error.message());
}

absl::StatusOr<Outcome> OutcomeFromProto(int outcome) {
  switch (outcome) {
    case proto::GAME_OUTCOME_WIN:
      return Outcome::kWin;
    case proto::GAME_OUTCOME_DRAW:
      return Outcome::kDraw;
    case proto::GAME_OUTCOME_LOSS:
      return Outcome::kLoss;
    default:
      return absl::InvalidArgumentError(absl::StrCat(
          "game outcome ", outcome, " is not WIN (1), DRAW (2) or LOSS (3)"));
  }
}

proto::GameOutcome OutcomeToProto(Outcome outcome) {
  switch (outcome) {
    case Outcome::kWin:
      return proto::GAME_OUTCOME_WIN;
    case Outcome::kDraw:
      return proto::GAME_OUTCOME_DRAW;
    case Outcome::kLoss:
      return proto::GAME_OUTCOME_LOSS;
  }
  return proto::GAME_OUTCOME_UNSPECIFIED;
}

}  // namespace luxrl::league
