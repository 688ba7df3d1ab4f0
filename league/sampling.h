// Opponent sampling for the league: given the pool's candidate entries and
// the requester, pick an opponent by a configured mixture of modes (paper,
// uniform, PFSP with the AlphaStar weightings, TrueSkill match quality), each
// over a subset of the pool (all, the newest entry, the oldest fraction).
//
// Procedure of one draw (SampleOpponent), and the exact distribution it
// follows (OpponentProbabilities):
//   1. Eligible entries: the candidates, minus the entry whose id is the
//      requester's id when `exclude_requester` is set and another entry is
//      left (the requester alone is returned as its own opponent). The
//      requester need not be in the list at all.
//   2. A mixture component is chosen with probability weight / sum(weights).
//   3. Its subset of the eligible entries, in recency order (created_order,
//      ties broken by id: the larger is newer): `all`; `latest` = the newest
//      entry only ("latest self"); `oldest_fraction` = the oldest
//      ceil(f * n) entries, at least one (a 1e-9 tolerance absorbs rounding:
//      0.3 of 10 entries is 3).
//   4. Its mode picks one entry of that subset:
//      paper              the newest entry with p = 0.5, else uniform over
//                         the others (the only entry if there is one);
//      uniform            uniform;
//      pfsp_hard          weights (1 - x)^2,
//      pfsp_variance      x (1 - x),
//      pfsp_linear_capped min(0.5, 1 - x), where x = payoff.WinRate(requester
//                         id, entry id) (0.5 for unplayed pairs and for the
//                         requester itself);
//      trueskill_quality  weights Quality1vs1(env, requester rating, entry
//                         rating).
//      Weighted modes fall back to uniform over the subset when all weights
//      are zero; a weight that is negative or not finite counts as zero.
// Anchors are ordinary candidates here (their flag is carried for the pool);
// the caller filters the list if some entries must not be sampled.
//
// Randomness comes only from the caller's std::mt19937_64, through our own
// uniform helpers (not <random>'s distributions), so a seed gives the same
// draws with every standard library.
//
// Thread-safety: not thread-safe. The functions keep no state of their own,
// but they advance the caller's RNG and read the caller's PayoffTable; the
// server calls them from one thread at a time and callers hold the lock that
// guards both.
#ifndef LUXRL_LEAGUE_SAMPLING_H_
#define LUXRL_LEAGUE_SAMPLING_H_

#include <cstddef>
#include <cstdint>
#include <random>
#include <string>
#include <string_view>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "league/payoff.h"
#include "league/trueskill.h"

namespace luxrl::league {

// One pool entry as the sampler sees it.
struct PoolEntry {
  int64_t id = 0;       // the player id (the PayoffTable's); unique in a list
  int64_t version = 0;  // policy version (informational)
  int64_t created_order = 0;  // larger = registered later (newer)
  Rating rating;
  bool anchor = false;  // fixed-rating entry (informational here)
};

enum class SamplingMode {
  kPaper,
  kUniform,
  kPfspHard,
  kPfspVariance,
  kPfspLinearCapped,
  kTrueSkillQuality,
};

// Config names: "paper", "uniform", "pfsp_hard", "pfsp_variance",
// "pfsp_linear_capped", "trueskill_quality".
std::string_view SamplingModeName(SamplingMode mode);
// Exact, lower-case names above; InvalidArgument listing them otherwise.
absl::StatusOr<SamplingMode> ParseSamplingMode(std::string_view name);
// True for the three PFSP modes.
bool IsPfsp(SamplingMode mode);
// The PFSP weighting f(x) of a PFSP mode for win rate x in [0, 1]; 0 for a
// mode that is not PFSP.
double PfspWeight(SamplingMode mode, double win_rate);

enum class Subset { kAll, kLatest, kOldestFraction };

// Config names: "all", "latest", "oldest_fraction".
std::string_view SubsetName(Subset subset);
absl::StatusOr<Subset> ParseSubset(std::string_view name);

struct MixtureComponent {
  double weight = 1.0;  // relative; finite and >= 0
  SamplingMode mode = SamplingMode::kPaper;
  Subset subset = Subset::kAll;
  double oldest_fraction = 0.5;  // for kOldestFraction only; in (0, 1]
};

struct SamplerConfig {
  // Default: the paper's sampling over the whole pool.
  std::vector<MixtureComponent> mixture = {MixtureComponent{}};
  // Leave the requester's own entry out unless it is the only one.
  bool exclude_requester = true;
};

// InvalidArgument, naming the component, for: an empty mixture, a weight that
// is negative or not finite, weights that sum to zero, an oldest_fraction
// outside (0, 1] for an oldest_fraction component, an unknown enum value.
absl::Status ValidateSamplerConfig(const SamplerConfig& config);

// Compact text form of a mixture for flags and logs: comma-separated
// components "WEIGHT:MODE[:SUBSET]", SUBSET one of all (the default),
// latest, oldest_fraction (= 0.5) or oldest_fraction=F; spaces around the
// parts are ignored. Example (the issue's):
//   "0.35:uniform:latest, 0.5:pfsp_hard, 0.15:pfsp_hard:oldest_fraction=0.5"
// InvalidArgument naming the bad component; the result is not validated
// beyond parsing (ValidateSamplerConfig does that).
absl::StatusOr<std::vector<MixtureComponent>> ParseMixture(
    std::string_view spec);
// The inverse: always writes the subset; numbers in the shortest form that
// parses back to the same double.
std::string MixtureToString(const std::vector<MixtureComponent>& mixture);

struct Requester {
  int64_t id = 0;  // may or may not be among the candidates
  Rating rating;   // used by trueskill_quality
};

struct SampleResult {
  size_t index = 0;      // into the candidate list
  int64_t id = 0;        // candidates[index].id
  size_t component = 0;  // index of the mixture component that chose it
};

// Draws one opponent (procedure above). InvalidArgument for: a bad config,
// an empty candidate list, duplicate candidate ids, or a bad `env` when a
// trueskill_quality component has a positive weight. `env` is read only by
// trueskill_quality, `payoff` only by the PFSP modes.
absl::StatusOr<SampleResult> SampleOpponent(
    const SamplerConfig& config, const std::vector<PoolEntry>& candidates,
    const Requester& requester, const PayoffTable& payoff,
    const TrueSkillEnv& env, std::mt19937_64& rng);

// The exact probability of each candidate (aligned with `candidates`, sums to
// 1) under SampleOpponent, for tests, logs and league_ctl. Same errors.
absl::StatusOr<std::vector<double>> OpponentProbabilities(
    const SamplerConfig& config, const std::vector<PoolEntry>& candidates,
    const Requester& requester, const PayoffTable& payoff,
    const TrueSkillEnv& env);

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_SAMPLING_H_
