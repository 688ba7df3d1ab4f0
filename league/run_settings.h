// The league's settings from the run configuration (proto/config.proto), one
// mapping for every process: league_server (its flags override single
// fields) and train_local's in-process pool (common/config/run_config.h).
//   pool limit, eviction, default mixture  <- self_play.pool_size, .eviction,
//                                             .mixture
//   TrueSkill env, payoff decay, endpoint,  <- league.* (defaults = the
//   sampler seed                               library's, pinned by a test)
#ifndef LUXRL_LEAGUE_RUN_SETTINGS_H_
#define LUXRL_LEAGUE_RUN_SETTINGS_H_

#include <cstdint>
#include <string>

#include "absl/status/statusor.h"
#include "league/league_config.h"
#include "league/records.h"
#include "league/sampling.h"
#include "proto/config.pb.h"

namespace luxrl::league {

struct LeagueRunSettings {
  LeagueConfig league;
  SamplerConfig default_sampler;  // mixture of requests that name none
  std::string endpoint;
  uint64_t seed = 0;
};

// The sampler of self_play.mixture (validated); InvalidArgument naming
// "self_play.mixture". exclude_requester keeps its default.
absl::StatusOr<SamplerConfig> DefaultSamplerOf(
    const proto::SelfPlayConfig& self_play);

// InvalidArgument naming the field for a pool size < 1, an unknown eviction
// or mixture, a bad TrueSkill env or decay (LeagueConfig::Validate), an empty
// endpoint.
absl::StatusOr<LeagueRunSettings> LeagueSettingsOf(
    const proto::RunConfig& config);

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_RUN_SETTINGS_H_
