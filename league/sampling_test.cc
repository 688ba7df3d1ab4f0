#include "league/sampling.h"

#include <cmath>
#include <cstdint>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "absl/status/status.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "league/payoff.h"
#include "league/trueskill.h"

namespace luxrl::league {
namespace {

using ::testing::HasSubstr;

constexpr int64_t kRequester = 100;
constexpr int kDraws = 20000;

// Five entries whose ids do not follow their recency. Oldest first:
// 2 (10), 4 (20), 1 (30), 5 (40), 3 (50).
std::vector<PoolEntry> TestPool() {
  return {
      {1, 11, 30, {25.0, 8.0}, false}, {2, 12, 10, {30.0, 4.0}, true},
      {3, 13, 50, {20.0, 2.0}, false}, {4, 14, 20, {35.0, 6.0}, false},
      {5, 15, 40, {26.0, 1.0}, false},
  };
}

// Requester's win rates (decay 1, so exact): vs 1: 0.25, vs 2: 0.5,
// vs 3: 0.75, vs 4: 1.0, vs 5: unplayed (0.5).
PayoffTable TestTable() {
  PayoffTable table = *PayoffTable::Create(1.0);
  auto add = [&](int64_t b, int wins, int losses) {
    for (int i = 0; i < wins; ++i)
      (void)table.Update(kRequester, b, Outcome::kWin);
    for (int i = 0; i < losses; ++i)
      (void)table.Update(b, kRequester, Outcome::kWin);
  };
  add(1, 1, 3);
  add(2, 1, 1);
  add(3, 3, 1);
  add(4, 1, 0);
  return table;
}

SamplerConfig Single(SamplingMode mode, Subset subset = Subset::kAll,
                     double oldest_fraction = 0.5) {
  SamplerConfig config;
  config.mixture = {{1.0, mode, subset, oldest_fraction}};
  return config;
}

// A generous critical value of the chi-square distribution with `df` degrees
// of freedom (Wilson-Hilferty at z = 5, p ~ 3e-7): a correct sampler fails
// essentially never, and with a fixed seed the result is deterministic.
double ChiSquareLimit(int df) {
  const double z = 5.0;
  const double a = 2.0 / (9.0 * df);
  return df * std::pow(1 - a + z * std::sqrt(a), 3);
}

// Chi-square statistic of `counts` against `expected` probabilities; cells of
// probability zero must be empty (else +infinity). Sets *df.
double ChiSquare(const std::vector<int>& counts,
                 const std::vector<double>& expected, int* df) {
  int total = 0;
  for (int c : counts) total += c;
  double chi2 = 0;
  int cells = 0;
  for (size_t i = 0; i < counts.size(); ++i) {
    if (expected[i] <= 0) {
      if (counts[i] != 0) return std::numeric_limits<double>::infinity();
      continue;
    }
    const double e = expected[i] * total;
    chi2 += (counts[i] - e) * (counts[i] - e) / e;
    ++cells;
  }
  *df = cells - 1;
  return chi2;
}

void ExpectChiSquareFits(const std::vector<int>& counts,
                         const std::vector<double>& expected) {
  int df = 0;
  const double chi2 = ChiSquare(counts, expected, &df);
  if (df == 0) {
    EXPECT_EQ(chi2, 0.0);
  } else {
    EXPECT_LT(chi2, ChiSquareLimit(df)) << "df = " << df;
  }
}

// Checks OpponentProbabilities against `expected` exactly (1e-12), then
// draws kDraws opponents with a fixed seed and checks their frequencies
// (chi-square) and the results' consistency.
void ExpectDistribution(const SamplerConfig& config,
                        const std::vector<PoolEntry>& pool,
                        const Requester& requester, const PayoffTable& table,
                        const std::vector<double>& expected,
                        const TrueSkillEnv& env = TrueSkillEnv{}) {
  ASSERT_EQ(expected.size(), pool.size());
  ASSERT_OK_AND_ASSIGN(
      std::vector<double> probs,
      OpponentProbabilities(config, pool, requester, table, env));
  ASSERT_EQ(probs.size(), pool.size());
  double sum = 0;
  for (size_t i = 0; i < pool.size(); ++i) {
    EXPECT_NEAR(probs[i], expected[i], 1e-12) << "candidate " << i;
    sum += probs[i];
  }
  EXPECT_NEAR(sum, 1.0, 1e-12);

  std::mt19937_64 rng(12345);
  std::vector<int> counts(pool.size(), 0);
  for (int i = 0; i < kDraws; ++i) {
    ASSERT_OK_AND_ASSIGN(SampleResult r, SampleOpponent(config, pool, requester,
                                                        table, env, rng));
    ASSERT_LT(r.index, pool.size());
    ASSERT_EQ(r.id, pool[r.index].id);
    ASSERT_LT(r.component, config.mixture.size());
    ++counts[r.index];
  }
  ExpectChiSquareFits(counts, expected);
}

TEST(ChiSquareTest, DetectsAWrongDistribution) {
  // 20000 uniform draws over 5 cells against a skewed hypothesis.
  std::vector<int> counts(5, kDraws / 5);
  int df = 0;
  EXPECT_GT(ChiSquare(counts, {0.3, 0.2, 0.2, 0.15, 0.15}, &df),
            ChiSquareLimit(4));
  EXPECT_EQ(ChiSquare({1, 5}, {0.0, 1.0}, &df),
            std::numeric_limits<double>::infinity());
  EXPECT_LT(ChiSquare(counts, {0.2, 0.2, 0.2, 0.2, 0.2}, &df), 1e-9);
}

TEST(SamplingNamesTest, RoundTripAndErrors) {
  for (SamplingMode m :
       {SamplingMode::kPaper, SamplingMode::kUniform, SamplingMode::kPfspHard,
        SamplingMode::kPfspVariance, SamplingMode::kPfspLinearCapped,
        SamplingMode::kTrueSkillQuality}) {
    ASSERT_OK_AND_ASSIGN(SamplingMode parsed,
                         ParseSamplingMode(SamplingModeName(m)));
    EXPECT_EQ(parsed, m);
  }
  EXPECT_EQ(SamplingModeName(SamplingMode::kPfspLinearCapped),
            "pfsp_linear_capped");
  for (Subset s : {Subset::kAll, Subset::kLatest, Subset::kOldestFraction}) {
    ASSERT_OK_AND_ASSIGN(Subset parsed, ParseSubset(SubsetName(s)));
    EXPECT_EQ(parsed, s);
  }
  EXPECT_THAT(
      ParseSamplingMode("pfsp"),
      StatusIs(absl::StatusCode::kInvalidArgument,
               HasSubstr("unknown opponent sampling mode \"pfsp\"; expected "
                         "one of: paper, uniform, pfsp_hard, pfsp_variance, "
                         "pfsp_linear_capped, trueskill_quality")));
  EXPECT_THAT(ParseSamplingMode("Uniform"),
              StatusIs(absl::StatusCode::kInvalidArgument));
  EXPECT_THAT(ParseSubset("newest"),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("expected one of: all, latest, "
                                 "oldest_fraction")));
}

TEST(PfspWeightTest, AlphaStarWeightings) {
  EXPECT_DOUBLE_EQ(PfspWeight(SamplingMode::kPfspHard, 0.25), 0.5625);
  EXPECT_DOUBLE_EQ(PfspWeight(SamplingMode::kPfspHard, 1.0), 0.0);
  EXPECT_DOUBLE_EQ(PfspWeight(SamplingMode::kPfspHard, 0.0), 1.0);
  EXPECT_DOUBLE_EQ(PfspWeight(SamplingMode::kPfspVariance, 0.25), 0.1875);
  EXPECT_DOUBLE_EQ(PfspWeight(SamplingMode::kPfspVariance, 0.5), 0.25);
  EXPECT_DOUBLE_EQ(PfspWeight(SamplingMode::kPfspVariance, 1.0), 0.0);
  EXPECT_DOUBLE_EQ(PfspWeight(SamplingMode::kPfspLinearCapped, 0.0), 0.5);
  EXPECT_DOUBLE_EQ(PfspWeight(SamplingMode::kPfspLinearCapped, 0.25), 0.5);
  EXPECT_DOUBLE_EQ(PfspWeight(SamplingMode::kPfspLinearCapped, 0.75), 0.25);
  EXPECT_DOUBLE_EQ(PfspWeight(SamplingMode::kPfspLinearCapped, 1.0), 0.0);
  EXPECT_EQ(PfspWeight(SamplingMode::kUniform, 0.25), 0.0);
  EXPECT_TRUE(IsPfsp(SamplingMode::kPfspVariance));
  EXPECT_FALSE(IsPfsp(SamplingMode::kTrueSkillQuality));
}

TEST(SamplingTest, PaperIsNewestHalfTheTime) {
  // Newest = id 3 (index 2).
  ExpectDistribution(Single(SamplingMode::kPaper), TestPool(), {kRequester, {}},
                     TestTable(), {0.125, 0.125, 0.5, 0.125, 0.125});
  // The default config is the paper's.
  ExpectDistribution(SamplerConfig{}, TestPool(), {kRequester, {}}, TestTable(),
                     {0.125, 0.125, 0.5, 0.125, 0.125});
}

TEST(SamplingTest, Uniform) {
  ExpectDistribution(Single(SamplingMode::kUniform), TestPool(),
                     {kRequester, {}}, TestTable(), {0.2, 0.2, 0.2, 0.2, 0.2});
}

TEST(SamplingTest, PfspHard) {
  // Weights 0.5625, 0.25, 0.0625, 0, 0.25 (sum 1.125).
  ExpectDistribution(Single(SamplingMode::kPfspHard), TestPool(),
                     {kRequester, {}}, TestTable(),
                     {0.5, 2.0 / 9, 1.0 / 18, 0.0, 2.0 / 9});
}

TEST(SamplingTest, PfspVariance) {
  // Weights 0.1875, 0.25, 0.1875, 0, 0.25 (sum 0.875).
  ExpectDistribution(Single(SamplingMode::kPfspVariance), TestPool(),
                     {kRequester, {}}, TestTable(),
                     {3.0 / 14, 2.0 / 7, 3.0 / 14, 0.0, 2.0 / 7});
}

TEST(SamplingTest, PfspLinearCapped) {
  // Weights 0.5, 0.5, 0.25, 0, 0.5 (sum 1.75).
  ExpectDistribution(Single(SamplingMode::kPfspLinearCapped), TestPool(),
                     {kRequester, {}}, TestTable(),
                     {2.0 / 7, 2.0 / 7, 1.0 / 7, 0.0, 2.0 / 7});
}

TEST(SamplingTest, TrueSkillQualityIsProportionalToMatchQuality) {
  const std::vector<PoolEntry> pool = TestPool();
  const TrueSkillEnv env;
  const Requester requester{kRequester, {27.0, 3.0}};
  std::vector<double> q;
  double sum = 0;
  for (const PoolEntry& e : pool) {
    q.push_back(Quality1vs1(env, requester.rating, e.rating));
    sum += q.back();
  }
  std::vector<double> expected;
  for (double x : q) expected.push_back(sum > 0 ? x / sum : 1.0 / pool.size());
  ExpectDistribution(Single(SamplingMode::kTrueSkillQuality), pool, requester,
                     TestTable(), expected, env);
  // The ratings differ, so match quality does too: not uniform.
  double lo = 1, hi = 0;
  for (double p : expected) lo = std::min(lo, p), hi = std::max(hi, p);
  EXPECT_GT(hi - lo, 0.01);

  // A different requester rating changes the weights the same way.
  const Requester strong{kRequester, {36.0, 2.0}};
  sum = 0;
  q.clear();
  for (const PoolEntry& e : pool) {
    q.push_back(Quality1vs1(env, strong.rating, e.rating));
    sum += q.back();
  }
  ASSERT_OK_AND_ASSIGN(
      std::vector<double> probs,
      OpponentProbabilities(Single(SamplingMode::kTrueSkillQuality), pool,
                            strong, TestTable(), env));
  for (size_t i = 0; i < pool.size(); ++i) {
    EXPECT_NEAR(probs[i], q[i] / sum, 1e-12);
  }
}

TEST(SamplingTest, IssueMixture) {
  // 35% latest self, 50% pfsp hard over all, 15% pfsp hard over the oldest
  // 50% (ceil(2.5) = 3 entries: ids 2, 4, 1 with weights 0.25, 0, 0.5625).
  ASSERT_OK_AND_ASSIGN(std::vector<MixtureComponent> mixture,
                       ParseMixture("0.35:uniform:latest, 0.5:pfsp_hard:all, "
                                    "0.15:pfsp_hard:oldest_fraction=0.5"));
  SamplerConfig config;
  config.mixture = mixture;
  ASSERT_OK(ValidateSamplerConfig(config));
  const std::vector<double> expected = {
      0.5 * 0.5 + 0.15 * 9.0 / 13,      // id 1
      0.5 * 2.0 / 9 + 0.15 * 4.0 / 13,  // id 2
      0.35 + 0.5 / 18,                  // id 3 (newest)
      0.0,                              // id 4 (beaten every time)
      0.5 * 2.0 / 9,                    // id 5
  };
  ExpectDistribution(config, TestPool(), {kRequester, {}}, TestTable(),
                     expected);

  // The chosen components follow the mixture weights, and each component
  // only returns members of its subset.
  std::mt19937_64 rng(7);
  std::vector<int> component_counts(3, 0);
  const PayoffTable table = TestTable();
  const std::vector<PoolEntry> pool = TestPool();
  for (int i = 0; i < kDraws; ++i) {
    ASSERT_OK_AND_ASSIGN(SampleResult r,
                         SampleOpponent(config, pool, {kRequester, {}}, table,
                                        TrueSkillEnv{}, rng));
    ++component_counts[r.component];
    if (r.component == 0) {
      EXPECT_EQ(r.id, 3);
    } else if (r.component == 2) {
      EXPECT_TRUE(r.id == 1 || r.id == 2) << r.id;
    }
  }
  ExpectChiSquareFits(component_counts, {0.35, 0.5, 0.15});
}

TEST(SamplingTest, ZeroWeightComponentIsNeverChosen) {
  SamplerConfig config;
  config.mixture = {{0.0, SamplingMode::kUniform, Subset::kLatest, 0.5},
                    {2.0, SamplingMode::kUniform, Subset::kAll, 0.5}};
  ExpectDistribution(config, TestPool(), {kRequester, {}}, TestTable(),
                     {0.2, 0.2, 0.2, 0.2, 0.2});
  std::mt19937_64 rng(3);
  for (int i = 0; i < 1000; ++i) {
    ASSERT_OK_AND_ASSIGN(SampleResult r,
                         SampleOpponent(config, TestPool(), {kRequester, {}},
                                        TestTable(), TrueSkillEnv{}, rng));
    ASSERT_EQ(r.component, 1u);
  }
}

TEST(SamplingTest, Subsets) {
  const Requester req{kRequester, {}};
  // latest = the newest entry (id 3), whatever the mode.
  for (SamplingMode m : {SamplingMode::kPaper, SamplingMode::kUniform,
                         SamplingMode::kPfspHard}) {
    ExpectDistribution(Single(m, Subset::kLatest), TestPool(), req, TestTable(),
                       {0, 0, 1, 0, 0});
  }
  // oldest 40% of 5 = 2 entries: ids 2 and 4; paper takes the newer of them
  // (id 4) half the time.
  ExpectDistribution(Single(SamplingMode::kPaper, Subset::kOldestFraction, 0.4),
                     TestPool(), req, TestTable(), {0, 0.5, 0, 0.5, 0});
  // oldest 100% = all.
  ExpectDistribution(
      Single(SamplingMode::kUniform, Subset::kOldestFraction, 1.0), TestPool(),
      req, TestTable(), {0.2, 0.2, 0.2, 0.2, 0.2});

  // Sizes: ceil(f * n), at least 1, with rounding absorbed.
  std::vector<PoolEntry> ten;
  for (int i = 0; i < 10; ++i) ten.push_back({i, 0, 100 - i, {}, false});
  struct Case {
    double fraction;
    int size;
  };
  for (const Case& c : {Case{0.3, 3}, Case{0.1, 1}, Case{0.01, 1}, Case{0.7, 7},
                        Case{0.71, 8}, Case{1.0, 10}}) {
    ASSERT_OK_AND_ASSIGN(
        std::vector<double> p,
        OpponentProbabilities(
            Single(SamplingMode::kUniform, Subset::kOldestFraction, c.fraction),
            ten, req, PayoffTable(), TrueSkillEnv{}));
    int members = 0;
    for (int i = 0; i < 10; ++i) {
      if (p[i] > 0) {
        ++members;
        // created_order = 100 - id: the oldest are the largest ids.
        EXPECT_GE(i, 10 - c.size) << c.fraction;
        EXPECT_NEAR(p[i], 1.0 / c.size, 1e-12);
      }
    }
    EXPECT_EQ(members, c.size) << c.fraction;
  }
}

TEST(SamplingTest, RecencyTiesAreBrokenById) {
  std::vector<PoolEntry> pool = {
      {7, 0, 5, {}, false}, {9, 0, 5, {}, false}, {8, 0, 5, {}, false}};
  ExpectDistribution(Single(SamplingMode::kUniform, Subset::kLatest), pool,
                     {kRequester, {}}, PayoffTable(), {0, 1, 0});
  ExpectDistribution(Single(SamplingMode::kPaper), pool, {kRequester, {}},
                     PayoffTable(), {0.25, 0.5, 0.25});
}

TEST(SamplingTest, RequesterIsExcludedByDefault) {
  const Requester self{3, {}};  // the newest entry
  ExpectDistribution(Single(SamplingMode::kUniform), TestPool(), self,
                     PayoffTable(), {0.25, 0.25, 0, 0.25, 0.25});
  // Paper and latest then use the newest other entry (id 5).
  ExpectDistribution(Single(SamplingMode::kPaper), TestPool(), self,
                     PayoffTable(), {1.0 / 6, 1.0 / 6, 0, 1.0 / 6, 0.5});
  ExpectDistribution(Single(SamplingMode::kUniform, Subset::kLatest),
                     TestPool(), self, PayoffTable(), {0, 0, 0, 0, 1});

  SamplerConfig with_self = Single(SamplingMode::kUniform);
  with_self.exclude_requester = false;
  ExpectDistribution(with_self, TestPool(), self, PayoffTable(),
                     {0.2, 0.2, 0.2, 0.2, 0.2});
  with_self.mixture[0].subset = Subset::kLatest;
  ExpectDistribution(with_self, TestPool(), self, PayoffTable(),
                     {0, 0, 1, 0, 0});
}

TEST(SamplingTest, IncludedRequesterCountsAsEvenForPfsp) {
  // Requester 1 with 1 beating 2 once and losing to 4 once: x = 1 vs 2,
  // 0 vs 4, 0.5 vs itself, 3 and 5.
  PayoffTable table;
  ASSERT_OK(table.Update(1, 2, Outcome::kWin));
  ASSERT_OK(table.Update(4, 1, Outcome::kWin));
  SamplerConfig config = Single(SamplingMode::kPfspHard);
  config.exclude_requester = false;
  // Weights 0.25, 0, 0.25, 1, 0.25 (sum 1.75).
  ExpectDistribution(config, TestPool(), {1, {}}, table,
                     {1.0 / 7, 0, 1.0 / 7, 4.0 / 7, 1.0 / 7});
}

TEST(SamplingTest, RequesterAloneIsItsOwnOpponent) {
  const std::vector<PoolEntry> pool = {{42, 1, 0, {}, false}};
  for (SamplingMode m :
       {SamplingMode::kPaper, SamplingMode::kUniform, SamplingMode::kPfspHard,
        SamplingMode::kPfspVariance, SamplingMode::kPfspLinearCapped,
        SamplingMode::kTrueSkillQuality}) {
    for (Subset s : {Subset::kAll, Subset::kLatest, Subset::kOldestFraction}) {
      std::mt19937_64 rng(1);
      ASSERT_OK_AND_ASSIGN(SampleResult r,
                           SampleOpponent(Single(m, s), pool, {42, {}},
                                          PayoffTable(), TrueSkillEnv{}, rng));
      EXPECT_EQ(r.index, 0u);
      EXPECT_EQ(r.id, 42);
      // Also when the requester is someone else.
      ASSERT_OK_AND_ASSIGN(
          r, SampleOpponent(Single(m, s), pool, {7, {}}, PayoffTable(),
                            TrueSkillEnv{}, rng));
      EXPECT_EQ(r.id, 42);
    }
  }
}

TEST(SamplingTest, VanishingWeightsFallBackToUniform) {
  // The requester beat everyone: hard and linear_capped weights are all 0.
  PayoffTable table;
  for (int64_t id = 1; id <= 5; ++id) {
    ASSERT_OK(table.Update(kRequester, id, Outcome::kWin));
  }
  for (SamplingMode m :
       {SamplingMode::kPfspHard, SamplingMode::kPfspLinearCapped,
        SamplingMode::kPfspVariance}) {
    ExpectDistribution(Single(m), TestPool(), {kRequester, {}}, table,
                       {0.2, 0.2, 0.2, 0.2, 0.2});
  }
  // Variance also vanishes at x = 0: lost to 1 and 2, beat 3, 4, 5.
  PayoffTable mixed;
  for (int64_t id = 1; id <= 5; ++id) {
    ASSERT_OK(
        mixed.Update(kRequester, id, id <= 2 ? Outcome::kLoss : Outcome::kWin));
  }
  ExpectDistribution(Single(SamplingMode::kPfspVariance), TestPool(),
                     {kRequester, {}}, mixed, {0.2, 0.2, 0.2, 0.2, 0.2});
  // Over a subset: uniform over that subset only (oldest 40%: ids 2, 4).
  ExpectDistribution(
      Single(SamplingMode::kPfspHard, Subset::kOldestFraction, 0.4), TestPool(),
      {kRequester, {}}, table, {0, 0.5, 0, 0.5, 0});
}

TEST(SamplingTest, SameSeedSameDraws) {
  ASSERT_OK_AND_ASSIGN(std::vector<MixtureComponent> mixture,
                       ParseMixture("0.35:paper:latest,0.5:pfsp_hard,"
                                    "0.15:pfsp_variance:oldest_fraction"));
  SamplerConfig config;
  config.mixture = mixture;
  const PayoffTable table = TestTable();
  auto run = [&](uint64_t seed) {
    std::mt19937_64 rng(seed);
    std::vector<int64_t> ids;
    for (int i = 0; i < 200; ++i) {
      ids.push_back(SampleOpponent(config, TestPool(), {kRequester, {}}, table,
                                   TrueSkillEnv{}, rng)
                        ->id);
    }
    return ids;
  };
  EXPECT_EQ(run(99), run(99));
  EXPECT_NE(run(99), run(100));
}

TEST(SamplingTest, BadRequests) {
  const Requester req{kRequester, {}};
  std::mt19937_64 rng(1);
  EXPECT_THAT(
      SampleOpponent(SamplerConfig{}, {}, req, PayoffTable(), TrueSkillEnv{},
                     rng),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("no candidates")));
  EXPECT_THAT(
      OpponentProbabilities(SamplerConfig{}, {}, req, PayoffTable(),
                            TrueSkillEnv{}),
      StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("no candidates")));
  std::vector<PoolEntry> dup = TestPool();
  dup[4].id = 2;
  EXPECT_THAT(SampleOpponent(SamplerConfig{}, dup, req, PayoffTable(),
                             TrueSkillEnv{}, rng),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("candidate id 2 appears more than once")));

  // A bad TrueSkill env matters only when trueskill_quality is used.
  TrueSkillEnv bad_env;
  bad_env.beta = -1;
  EXPECT_THAT(SampleOpponent(Single(SamplingMode::kTrueSkillQuality),
                             TestPool(), req, PayoffTable(), bad_env, rng),
              StatusIs(absl::StatusCode::kInvalidArgument,
                       HasSubstr("bad TrueSkill env")));
  EXPECT_OK(SampleOpponent(Single(SamplingMode::kUniform), TestPool(), req,
                           PayoffTable(), bad_env, rng));
  SamplerConfig unused;
  unused.mixture = {{0.0, SamplingMode::kTrueSkillQuality, Subset::kAll, 0.5},
                    {1.0, SamplingMode::kPaper, Subset::kAll, 0.5}};
  EXPECT_OK(
      OpponentProbabilities(unused, TestPool(), req, PayoffTable(), bad_env));
}

TEST(SamplingConfigTest, BadConfigs) {
  const double nan = std::nan("");
  const double inf = std::numeric_limits<double>::infinity();
  struct Case {
    std::vector<MixtureComponent> mixture;
    const char* message;
  };
  const Case cases[] = {
      {{}, "opponent mixture is empty"},
      {{{-0.1, SamplingMode::kUniform, Subset::kAll, 0.5}},
       "mixture component 0: weight must be finite and >= 0"},
      {{{1, SamplingMode::kUniform, Subset::kAll, 0.5},
        {nan, SamplingMode::kUniform, Subset::kAll, 0.5}},
       "mixture component 1: weight must be finite and >= 0"},
      {{{inf, SamplingMode::kUniform, Subset::kAll, 0.5}},
       "weight must be finite"},
      {{{0, SamplingMode::kUniform, Subset::kAll, 0.5},
        {0, SamplingMode::kPaper, Subset::kLatest, 0.5}},
       "weights must have a positive finite sum, got 0"},
      {{{1, SamplingMode::kUniform, Subset::kOldestFraction, 0.0}},
       "mixture component 0: oldest_fraction must be in (0, 1], got 0"},
      {{{1, SamplingMode::kUniform, Subset::kOldestFraction, 1.5}},
       "oldest_fraction must be in (0, 1]"},
      {{{1, SamplingMode::kUniform, Subset::kOldestFraction, nan}},
       "oldest_fraction must be in (0, 1]"},
      {{{1, static_cast<SamplingMode>(17), Subset::kAll, 0.5}},
       "unknown mode value 17"},
      {{{1, SamplingMode::kUniform, static_cast<Subset>(-1), 0.5}},
       "unknown subset value -1"},
  };
  std::mt19937_64 rng(1);
  for (const Case& c : cases) {
    SamplerConfig config;
    config.mixture = c.mixture;
    EXPECT_THAT(
        ValidateSamplerConfig(config),
        StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr(c.message)));
    EXPECT_THAT(
        SampleOpponent(config, TestPool(), {kRequester, {}}, PayoffTable(),
                       TrueSkillEnv{}, rng),
        StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr(c.message)));
    EXPECT_THAT(
        OpponentProbabilities(config, TestPool(), {kRequester, {}},
                              PayoffTable(), TrueSkillEnv{}),
        StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr(c.message)));
  }
  // An unused oldest_fraction is not checked.
  SamplerConfig ok = Single(SamplingMode::kUniform, Subset::kAll, -3);
  EXPECT_OK(ValidateSamplerConfig(ok));
}

TEST(MixtureSpecTest, ParsesAndRoundTrips) {
  ASSERT_OK_AND_ASSIGN(
      std::vector<MixtureComponent> m,
      ParseMixture(" 0.35 : paper : latest ,0.5:pfsp_hard, "
                   "0.15:pfsp_linear_capped:oldest_fraction = 0.25,"
                   "1:trueskill_quality:oldest_fraction"));
  ASSERT_EQ(m.size(), 4u);
  EXPECT_EQ(m[0].weight, 0.35);
  EXPECT_EQ(m[0].mode, SamplingMode::kPaper);
  EXPECT_EQ(m[0].subset, Subset::kLatest);
  EXPECT_EQ(m[1].weight, 0.5);
  EXPECT_EQ(m[1].mode, SamplingMode::kPfspHard);
  EXPECT_EQ(m[1].subset, Subset::kAll);
  EXPECT_EQ(m[2].mode, SamplingMode::kPfspLinearCapped);
  EXPECT_EQ(m[2].subset, Subset::kOldestFraction);
  EXPECT_EQ(m[2].oldest_fraction, 0.25);
  EXPECT_EQ(m[3].mode, SamplingMode::kTrueSkillQuality);
  EXPECT_EQ(m[3].oldest_fraction, 0.5);

  const std::string text = MixtureToString(m);
  EXPECT_EQ(text,
            "0.35:paper:latest,0.5:pfsp_hard:all,"
            "0.15:pfsp_linear_capped:oldest_fraction=0.25,"
            "1:trueskill_quality:oldest_fraction=0.5");
  ASSERT_OK_AND_ASSIGN(std::vector<MixtureComponent> again, ParseMixture(text));
  ASSERT_EQ(again.size(), m.size());
  for (size_t i = 0; i < m.size(); ++i) {
    EXPECT_EQ(again[i].weight, m[i].weight);
    EXPECT_EQ(again[i].mode, m[i].mode);
    EXPECT_EQ(again[i].subset, m[i].subset);
    EXPECT_EQ(again[i].oldest_fraction, m[i].oldest_fraction);
  }
  // Shortest round-trip form of awkward doubles.
  const std::vector<MixtureComponent> third = {
      {1.0 / 3, SamplingMode::kUniform, Subset::kAll, 0.5}};
  ASSERT_OK_AND_ASSIGN(again, ParseMixture(MixtureToString(third)));
  EXPECT_EQ(again[0].weight, 1.0 / 3);
}

TEST(MixtureSpecTest, Errors) {
  struct Case {
    const char* spec;
    const char* message;
  };
  const Case cases[] = {
      {"", "opponent mixture spec is empty"},
      {"   ", "opponent mixture spec is empty"},
      {"0.5", "mixture component 0: \"0.5\" is not WEIGHT:MODE[:SUBSET]"},
      {"1:uniform:all:extra", "is not WEIGHT:MODE[:SUBSET]"},
      {"1:uniform,", "mixture component 1: \"\" is not WEIGHT:MODE[:SUBSET]"},
      {"x:uniform", "mixture component 0: weight \"x\" is not a number"},
      {"1:uniform, 1:pfsp",
       "mixture component 1: unknown opponent sampling "
       "mode \"pfsp\""},
      {"1:uniform:newest",
       "mixture component 0: unknown opponent subset "
       "\"newest\""},
      {"1:uniform:latest=2", "subset \"latest\" takes no value"},
      {"1:uniform:oldest_fraction=half",
       "oldest_fraction \"half\" is not a number"},
  };
  for (const Case& c : cases) {
    EXPECT_THAT(
        ParseMixture(c.spec),
        StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr(c.message)))
        << c.spec;
  }
  // Parsing does not validate values; ValidateSamplerConfig does.
  ASSERT_OK_AND_ASSIGN(std::vector<MixtureComponent> m,
                       ParseMixture("-1:uniform:oldest_fraction=2"));
  SamplerConfig config;
  config.mixture = m;
  EXPECT_THAT(ValidateSamplerConfig(config),
              StatusIs(absl::StatusCode::kInvalidArgument));
}

}  // namespace
}  // namespace luxrl::league
