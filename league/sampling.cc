#include "league/sampling.h"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <random>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/numbers.h"
#include "absl/strings/str_cat.h"
#include "absl/strings/str_split.h"
#include "absl/strings/string_view.h"
#include "absl/strings/strip.h"
#include "common/util/strings.h"
#include "league/payoff.h"
#include "league/trueskill.h"

namespace luxrl::league {
namespace {

using ::luxrl::util::Sv;

constexpr SamplingMode kAllModes[] = {
    SamplingMode::kPaper,
    SamplingMode::kUniform,
    SamplingMode::kPfspHard,
    SamplingMode::kPfspVariance,
    SamplingMode::kPfspLinearCapped,
    SamplingMode::kTrueSkillQuality,
};
constexpr Subset kAllSubsets[] = {Subset::kAll, Subset::kLatest,
                                  Subset::kOldestFraction};

bool IsKnownMode(SamplingMode mode) {
  return std::find(std::begin(kAllModes), std::end(kAllModes), mode) !=
         std::end(kAllModes);
}
bool IsKnownSubset(Subset subset) {
  return std::find(std::begin(kAllSubsets), std::end(kAllSubsets), subset) !=
         std::end(kAllSubsets);
}

// Uniform in [0, 1) from the top 53 bits of one draw.
double Uniform01(std::mt19937_64& rng) {
  return static_cast<double>(rng() >> 11) * 0x1.0p-53;
}

// Uniform in {0, ..., n - 1}; n > 0. (The bias of scaling a 53-bit uniform
// is below 2^-40 for any pool size we will see.)
size_t UniformIndex(size_t n, std::mt19937_64& rng) {
  const size_t i = static_cast<size_t>(Uniform01(rng) * static_cast<double>(n));
  return i < n ? i : n - 1;
}

// Index i with probability weights[i] / total; weights >= 0, total = their
// sum > 0. Zero weights are never returned.
size_t DrawWeighted(const std::vector<double>& weights, double total,
                    std::mt19937_64& rng) {
  const double r = Uniform01(rng) * total;
  double cumulative = 0;
  size_t last_positive = 0;
  for (size_t i = 0; i < weights.size(); ++i) {
    if (!(weights[i] > 0)) continue;
    last_positive = i;
    cumulative += weights[i];
    if (r < cumulative) return i;
  }
  return last_positive;  // rounding at the top end
}

double Sanitize(double weight) {
  return std::isfinite(weight) && weight > 0 ? weight : 0.0;
}

bool UsesTrueSkill(const SamplerConfig& config) {
  for (const MixtureComponent& c : config.mixture) {
    if (c.weight > 0 && c.mode == SamplingMode::kTrueSkillQuality) return true;
  }
  return false;
}

// Validates the request and returns the eligible candidate indices, oldest
// first.
absl::StatusOr<std::vector<size_t>> EligibleInRecencyOrder(
    const SamplerConfig& config, const std::vector<PoolEntry>& candidates,
    const Requester& requester, const TrueSkillEnv& env) {
  if (absl::Status s = ValidateSamplerConfig(config); !s.ok()) return s;
  if (candidates.empty()) {
    return absl::InvalidArgumentError(
        "no candidates to sample an opponent from");
  }
  if (UsesTrueSkill(config)) {
    if (absl::Status s = env.Validate(); !s.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("trueskill_quality: bad TrueSkill env: ", s.message()));
    }
  }
  std::vector<int64_t> ids;
  ids.reserve(candidates.size());
  for (const PoolEntry& e : candidates) ids.push_back(e.id);
  std::sort(ids.begin(), ids.end());
  if (auto dup = std::adjacent_find(ids.begin(), ids.end()); dup != ids.end()) {
    return absl::InvalidArgumentError(
        absl::StrCat("candidate id ", *dup, " appears more than once"));
  }

  std::vector<size_t> eligible;
  eligible.reserve(candidates.size());
  for (size_t i = 0; i < candidates.size(); ++i) {
    if (config.exclude_requester && candidates.size() > 1 &&
        candidates[i].id == requester.id) {
      continue;
    }
    eligible.push_back(i);
  }
  std::sort(eligible.begin(), eligible.end(), [&](size_t a, size_t b) {
    const PoolEntry& x = candidates[a];
    const PoolEntry& y = candidates[b];
    return x.created_order != y.created_order
               ? x.created_order < y.created_order
               : x.id < y.id;
  });
  return eligible;
}

// The component's subset as a range [first, last) of the recency-ordered
// eligible list (every subset is contiguous in that order); never empty.
std::pair<size_t, size_t> SubsetRange(const MixtureComponent& c, size_t n) {
  switch (c.subset) {
    case Subset::kAll:
      return {0, n};
    case Subset::kLatest:
      return {n - 1, n};
    case Subset::kOldestFraction: {
      const double k =
          std::ceil(c.oldest_fraction * static_cast<double>(n) - 1e-9);
      const size_t count = k < 1 ? 1 : std::min(n, static_cast<size_t>(k));
      return {0, count};
    }
  }
  return {0, n};
}

// Raw weights of a weighted mode (PFSP or TrueSkill) over `members`
// (candidate indices); sanitized (>= 0, finite).
std::vector<double> ModeWeights(SamplingMode mode,
                                const std::vector<PoolEntry>& candidates,
                                const std::vector<size_t>& members,
                                const Requester& requester,
                                const PayoffTable& payoff,
                                const TrueSkillEnv& env) {
  std::vector<double> weights;
  weights.reserve(members.size());
  for (size_t i : members) {
    const PoolEntry& e = candidates[i];
    double w = 0;
    if (IsPfsp(mode)) {
      w = PfspWeight(mode, payoff.WinRate(requester.id, e.id));
    } else if (mode == SamplingMode::kTrueSkillQuality) {
      w = Quality1vs1(env, requester.rating, e.rating);
    }
    weights.push_back(Sanitize(w));
  }
  return weights;
}

double Sum(const std::vector<double>& v) {
  double total = 0;
  for (double x : v) total += x;
  return total;
}

absl::StatusOr<double> ParseNumber(std::string_view text, size_t component,
                                   std::string_view what) {
  double value = 0;
  if (!absl::SimpleAtod(Sv(text), &value)) {
    return absl::InvalidArgumentError(
        absl::StrCat("mixture component ", component, ": ", Sv(what), " \"",
                     Sv(text), "\" is not a number"));
  }
  return value;
}

std::string ShortestDouble(double value) {
  char buf[64];
  const auto result = std::to_chars(buf, buf + sizeof(buf), value);
  return std::string(buf, result.ptr);
}

}  // namespace

std::string_view SamplingModeName(SamplingMode mode) {
  switch (mode) {
    case SamplingMode::kPaper:
      return "paper";
    case SamplingMode::kUniform:
      return "uniform";
    case SamplingMode::kPfspHard:
      return "pfsp_hard";
    case SamplingMode::kPfspVariance:
      return "pfsp_variance";
    case SamplingMode::kPfspLinearCapped:
      return "pfsp_linear_capped";
    case SamplingMode::kTrueSkillQuality:
      return "trueskill_quality";
  }
  return "unknown";
}

absl::StatusOr<SamplingMode> ParseSamplingMode(std::string_view name) {
  std::string known;
  for (SamplingMode mode : kAllModes) {
    if (name == SamplingModeName(mode)) return mode;
    absl::StrAppend(&known, known.empty() ? "" : ", ",
                    Sv(SamplingModeName(mode)));
  }
  return absl::InvalidArgumentError(
      absl::StrCat("unknown opponent sampling mode \"", Sv(name),
                   "\"; expected one of: ", known));
}

bool IsPfsp(SamplingMode mode) {
  return mode == SamplingMode::kPfspHard ||
         mode == SamplingMode::kPfspVariance ||
         mode == SamplingMode::kPfspLinearCapped;
}

double PfspWeight(SamplingMode mode, double x) {
  switch (mode) {
    case SamplingMode::kPfspHard:
      return (1 - x) * (1 - x);
    case SamplingMode::kPfspVariance:
      return x * (1 - x);
    case SamplingMode::kPfspLinearCapped:
      return std::min(0.5, 1 - x);
    default:
      return 0;
  }
}

std::string_view SubsetName(Subset subset) {
  switch (subset) {
    case Subset::kAll:
      return "all";
    case Subset::kLatest:
      return "latest";
    case Subset::kOldestFraction:
      return "oldest_fraction";
  }
  return "unknown";
}

absl::StatusOr<Subset> ParseSubset(std::string_view name) {
  std::string known;
  for (Subset subset : kAllSubsets) {
    if (name == SubsetName(subset)) return subset;
    absl::StrAppend(&known, known.empty() ? "" : ", ", Sv(SubsetName(subset)));
  }
  return absl::InvalidArgumentError(absl::StrCat(
      "unknown opponent subset \"", Sv(name), "\"; expected one of: ", known));
}

absl::Status ValidateSamplerConfig(const SamplerConfig& config) {
  if (config.mixture.empty()) {
    return absl::InvalidArgumentError("opponent mixture is empty");
  }
  double total = 0;
  for (size_t i = 0; i < config.mixture.size(); ++i) {
    const MixtureComponent& c = config.mixture[i];
    if (!(std::isfinite(c.weight) && c.weight >= 0)) {
      return absl::InvalidArgumentError(
          absl::StrCat("mixture component ", i,
                       ": weight must be finite and >= 0, got ", c.weight));
    }
    if (!IsKnownMode(c.mode)) {
      return absl::InvalidArgumentError(absl::StrCat("mixture component ", i,
                                                     ": unknown mode value ",
                                                     static_cast<int>(c.mode)));
    }
    if (!IsKnownSubset(c.subset)) {
      return absl::InvalidArgumentError(
          absl::StrCat("mixture component ", i, ": unknown subset value ",
                       static_cast<int>(c.subset)));
    }
    if (c.subset == Subset::kOldestFraction &&
        !(std::isfinite(c.oldest_fraction) && c.oldest_fraction > 0 &&
          c.oldest_fraction <= 1)) {
      return absl::InvalidArgumentError(absl::StrCat(
          "mixture component ", i, ": oldest_fraction must be in (0, 1], got ",
          c.oldest_fraction));
    }
    total += c.weight;
  }
  if (!(total > 0) || !std::isfinite(total)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "opponent mixture weights must have a positive finite sum, got ",
        total));
  }
  return absl::OkStatus();
}

absl::StatusOr<std::vector<MixtureComponent>> ParseMixture(
    std::string_view spec) {
  std::vector<MixtureComponent> mixture;
  if (absl::StripAsciiWhitespace(Sv(spec)).empty()) {
    return absl::InvalidArgumentError("opponent mixture spec is empty");
  }
  const std::vector<absl::string_view> parts = absl::StrSplit(Sv(spec), ',');
  for (size_t i = 0; i < parts.size(); ++i) {
    std::vector<absl::string_view> fields = absl::StrSplit(parts[i], ':');
    for (absl::string_view& f : fields) f = absl::StripAsciiWhitespace(f);
    if (fields.size() < 2 || fields.size() > 3) {
      return absl::InvalidArgumentError(absl::StrCat(
          "mixture component ", i, ": \"", absl::StripAsciiWhitespace(parts[i]),
          "\" is not WEIGHT:MODE[:SUBSET]"));
    }
    MixtureComponent c;
    const std::string_view weight_text(fields[0].data(), fields[0].size());
    absl::StatusOr<double> weight = ParseNumber(weight_text, i, "weight");
    if (!weight.ok()) return weight.status();
    c.weight = *weight;
    absl::StatusOr<SamplingMode> mode =
        ParseSamplingMode(std::string_view(fields[1].data(), fields[1].size()));
    if (!mode.ok()) {
      return absl::InvalidArgumentError(
          absl::StrCat("mixture component ", i, ": ", mode.status().message()));
    }
    c.mode = *mode;
    if (fields.size() == 3) {
      absl::string_view subset_text = fields[2];
      absl::string_view fraction_text;
      bool has_fraction = false;
      if (const size_t eq = subset_text.find('='); eq != subset_text.npos) {
        fraction_text = absl::StripAsciiWhitespace(subset_text.substr(eq + 1));
        subset_text = absl::StripAsciiWhitespace(subset_text.substr(0, eq));
        has_fraction = true;
      }
      absl::StatusOr<Subset> subset =
          ParseSubset(std::string_view(subset_text.data(), subset_text.size()));
      if (!subset.ok()) {
        return absl::InvalidArgumentError(absl::StrCat(
            "mixture component ", i, ": ", subset.status().message()));
      }
      c.subset = *subset;
      if (has_fraction) {
        if (c.subset != Subset::kOldestFraction) {
          return absl::InvalidArgumentError(
              absl::StrCat("mixture component ", i, ": subset \"", subset_text,
                           "\" takes no value"));
        }
        absl::StatusOr<double> fraction = ParseNumber(
            std::string_view(fraction_text.data(), fraction_text.size()), i,
            "oldest_fraction");
        if (!fraction.ok()) return fraction.status();
        c.oldest_fraction = *fraction;
      }
    }
    mixture.push_back(c);
  }
  return mixture;
}

std::string MixtureToString(const std::vector<MixtureComponent>& mixture) {
  std::string out;
  for (const MixtureComponent& c : mixture) {
    absl::StrAppend(&out, out.empty() ? "" : ",", ShortestDouble(c.weight), ":",
                    Sv(SamplingModeName(c.mode)), ":",
                    Sv(SubsetName(c.subset)));
    if (c.subset == Subset::kOldestFraction) {
      absl::StrAppend(&out, "=", ShortestDouble(c.oldest_fraction));
    }
  }
  return out;
}

absl::StatusOr<SampleResult> SampleOpponent(
    const SamplerConfig& config, const std::vector<PoolEntry>& candidates,
    const Requester& requester, const PayoffTable& payoff,
    const TrueSkillEnv& env, std::mt19937_64& rng) {
  absl::StatusOr<std::vector<size_t>> eligible =
      EligibleInRecencyOrder(config, candidates, requester, env);
  if (!eligible.ok()) return eligible.status();

  std::vector<double> component_weights;
  component_weights.reserve(config.mixture.size());
  for (const MixtureComponent& c : config.mixture) {
    component_weights.push_back(c.weight);
  }
  const size_t component =
      DrawWeighted(component_weights, Sum(component_weights), rng);
  const MixtureComponent& c = config.mixture[component];

  const auto [first, last] = SubsetRange(c, eligible->size());
  const std::vector<size_t> members(eligible->begin() + first,
                                    eligible->begin() + last);
  const size_t n = members.size();
  size_t pick = 0;  // into members
  switch (c.mode) {
    case SamplingMode::kPaper:
      // Newest = the last member; otherwise uniform over the n - 1 others.
      if (n > 1) pick = Uniform01(rng) < 0.5 ? n - 1 : UniformIndex(n - 1, rng);
      break;
    case SamplingMode::kUniform:
      pick = UniformIndex(n, rng);
      break;
    default: {
      const std::vector<double> weights =
          ModeWeights(c.mode, candidates, members, requester, payoff, env);
      const double total = Sum(weights);
      pick =
          total > 0 ? DrawWeighted(weights, total, rng) : UniformIndex(n, rng);
      break;
    }
  }
  const size_t index = members[pick];
  return SampleResult{index, candidates[index].id, component};
}

absl::StatusOr<std::vector<double>> OpponentProbabilities(
    const SamplerConfig& config, const std::vector<PoolEntry>& candidates,
    const Requester& requester, const PayoffTable& payoff,
    const TrueSkillEnv& env) {
  absl::StatusOr<std::vector<size_t>> eligible =
      EligibleInRecencyOrder(config, candidates, requester, env);
  if (!eligible.ok()) return eligible.status();

  double total_weight = 0;
  for (const MixtureComponent& c : config.mixture) total_weight += c.weight;

  std::vector<double> probabilities(candidates.size(), 0.0);
  for (const MixtureComponent& c : config.mixture) {
    if (!(c.weight > 0)) continue;
    const double pc = c.weight / total_weight;
    const auto [first, last] = SubsetRange(c, eligible->size());
    const std::vector<size_t> members(eligible->begin() + first,
                                      eligible->begin() + last);
    const size_t n = members.size();
    std::vector<double> p(n, 1.0 / static_cast<double>(n));
    if (c.mode == SamplingMode::kPaper && n > 1) {
      std::fill(p.begin(), p.end(), 0.5 / static_cast<double>(n - 1));
      p[n - 1] = 0.5;
    } else if (c.mode != SamplingMode::kPaper &&
               c.mode != SamplingMode::kUniform) {
      const std::vector<double> weights =
          ModeWeights(c.mode, candidates, members, requester, payoff, env);
      const double total = Sum(weights);
      if (total > 0) {
        for (size_t i = 0; i < n; ++i) p[i] = weights[i] / total;
      }
    }
    for (size_t i = 0; i < n; ++i) probabilities[members[i]] += pc * p[i];
  }
  return probabilities;
}

}  // namespace luxrl::league
