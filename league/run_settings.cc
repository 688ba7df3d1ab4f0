#include "league/run_settings.h"

#include <utility>
#include <vector>

#include "absl/strings/str_cat.h"

namespace luxrl::league {

absl::StatusOr<SamplerConfig> DefaultSamplerOf(
    const proto::SelfPlayConfig& self_play) {
  absl::StatusOr<std::vector<MixtureComponent>> mixture =
      ParseMixture(self_play.mixture());
  if (!mixture.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("self_play.mixture: ", mixture.status().message()));
  }
  SamplerConfig sampler;
  sampler.mixture = *std::move(mixture);
  if (absl::Status s = ValidateSamplerConfig(sampler); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("self_play.mixture: ", s.message()));
  }
  return sampler;
}

absl::StatusOr<LeagueRunSettings> LeagueSettingsOf(
    const proto::RunConfig& config) {
  const proto::SelfPlayConfig& self_play = config.self_play();
  const proto::LeagueServiceConfig& service = config.league();
  LeagueRunSettings out;
  if (self_play.pool_size() < 1) {
    return absl::InvalidArgumentError(absl::StrCat(
        "self_play.pool_size must be >= 1, got ", self_play.pool_size()));
  }
  out.league.pool_limit = self_play.pool_size();
  absl::StatusOr<Eviction> eviction = ParseEviction(self_play.eviction());
  if (!eviction.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("self_play.eviction: ", eviction.status().message()));
  }
  out.league.eviction = *eviction;
  out.league.payoff_decay = service.payoff_decay();
  out.league.trueskill.mu = service.trueskill_mu();
  out.league.trueskill.sigma = service.trueskill_sigma();
  out.league.trueskill.beta = service.trueskill_beta();
  out.league.trueskill.tau = service.trueskill_tau();
  out.league.trueskill.draw_probability = service.trueskill_draw_probability();
  if (absl::Status s = out.league.Validate(); !s.ok()) {
    return absl::InvalidArgumentError(
        absl::StrCat("league / self_play: ", s.message()));
  }
  absl::StatusOr<SamplerConfig> sampler = DefaultSamplerOf(self_play);
  if (!sampler.ok()) return sampler.status();
  out.default_sampler = *std::move(sampler);
  out.endpoint = service.endpoint();
  if (out.endpoint.empty()) {
    return absl::InvalidArgumentError("league.endpoint is empty");
  }
  out.seed = service.seed();
  return out;
}

}  // namespace luxrl::league
