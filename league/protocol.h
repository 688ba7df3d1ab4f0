// The league protocol's version and the conversions between the league's
// records and proto/league.proto messages, shared by the service, the client
// and the tools (no pool, no transport).
#ifndef LUXRL_LEAGUE_PROTOCOL_H_
#define LUXRL_LEAGUE_PROTOCOL_H_

#include <cstdint>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "league/payoff.h"
#include "league/records.h"
#include "league/trueskill.h"
#include "proto/league.pb.h"

namespace luxrl::league {

// The protocol version this build speaks (LeagueRequest.version).
inline constexpr uint32_t kLeagueProtocolVersion = 1;

// The entry with its expose under `env`.
proto::EntryMsg EntryToProto(const Entry& entry, const TrueSkillEnv& env);
proto::ErrorMsg StatusToProto(const absl::Status& status);
// Codes outside absl's range become UNKNOWN (the code kept in the message).
absl::Status StatusFromProto(const proto::ErrorMsg& error);
// kWin/kDraw/kLoss <-> GAME_OUTCOME_*; InvalidArgument for UNSPECIFIED or an
// unknown number.
absl::StatusOr<Outcome> OutcomeFromProto(int outcome);
proto::GameOutcome OutcomeToProto(Outcome outcome);

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_PROTOCOL_H_
