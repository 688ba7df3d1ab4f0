#include "league/trueskill.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <map>
#include <random>
#include <string>
#include <utility>
#include <vector>

#include "absl/status/status.h"
#include "common/util/status_matchers.h"
#include "gmock/gmock.h"
#include "gtest/gtest.h"
#include "league/testing/league_test_util.h"
#include "nlohmann/json.hpp"

namespace luxrl::league {
namespace {

using ::luxrl::league::testing::EnvOf;
using ::luxrl::league::testing::RatingOf;
using ::luxrl::league::testing::TrueSkillCases;
using ::luxrl::league::testing::TrueSkillCasesOfKind;
using ::testing::AllOf;
using ::testing::HasSubstr;

constexpr double kRtol = 1e-9;        // README, Mode A
constexpr double kRtolP0Draw = 1e-5;  // README: delicate p = 0 draws
constexpr double kAbsFloor = 1e-300;  // probabilities that underflow to 0

// ---------------------------------------------------------------------------
// Reference vectors (league/testing/league_test_util.h)
// ---------------------------------------------------------------------------

bool SameDouble(double a, double b) {
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  return a == b && std::signbit(a) == std::signbit(b);
}

// The README's metric: mu relative to max(|mu_ref|, env.sigma), sigma
// relative to sigma_ref.
double MuError(double got, double ref, const TrueSkillEnv& env) {
  return std::fabs(got - ref) / std::max(std::fabs(ref), env.sigma);
}
double SigmaError(double got, double ref) { return std::fabs(got - ref) / ref; }
double RatingError(const Rating& got, const nlohmann::json& ref,
                   const TrueSkillEnv& env) {
  const Rating r = RatingOf(ref);
  return std::max(MuError(got.mu, r.mu, env), SigmaError(got.sigma, r.sigma));
}
bool SameRating(const Rating& got, const nlohmann::json& ref) {
  const Rating r = RatingOf(ref);
  return SameDouble(got.mu, r.mu) && SameDouble(got.sigma, r.sigma);
}
// Probabilities: |got - ref| <= rtol |ref| + 1e-300; returns the relative
// error (0 when both are within the floor).
double ProbabilityError(double got, double ref) {
  const double diff = std::fabs(got - ref);
  if (diff <= kAbsFloor) return 0;
  return diff / std::fabs(ref);
}

struct Tally {
  std::string kind;
  int checked = 0;
  int bit_exact = 0;
  int skipped = 0;
  double max_error = 0;

  void Add(double error, bool exact) {
    ++checked;
    if (exact) ++bit_exact;
    max_error = std::max(max_error, error);
  }
  void Print() const {
    std::printf(
        "[trueskill vectors] %-18s checked %3d (bit-identical %3d), skipped "
        "%d, max relative error %.3g\n",
        kind.c_str(), checked, bit_exact, skipped, max_error);
    ::testing::Test::RecordProperty(kind + "_checked", checked);
    ::testing::Test::RecordProperty(kind + "_skipped", skipped);
  }
};

std::string RaiseType(const nlohmann::json& c) {
  return c.at("raises").get<std::string>();
}

// ---------------------------------------------------------------------------
// Vector tests, one per kind
// ---------------------------------------------------------------------------

TEST(TrueSkillVectors, FileHasEveryKind) {
  LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS();
  std::map<std::string, int> counts;
  for (const auto& c : TrueSkillCases())
    ++counts[c.at("kind").get<std::string>()];
  for (const char* kind :
       {"rate_1vs1", "rate_1vs1_raises", "sequence_1vs1", "quality_1vs1",
        "win_probability", "expose", "draw_margin", "vw", "backend_fn"}) {
    EXPECT_GT(counts[kind], 0) << kind;
  }
  EXPECT_EQ(TrueSkillCases().size(), 326u);
}

// backend_fn: the library's cdf / pdf / ppf, bit for bit.
TEST(TrueSkillVectors, BackendFunctionsAreBitIdentical) {
  LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS();
  Tally tally{"backend_fn"};
  for (const auto* c : TrueSkillCasesOfKind("backend_fn")) {
    const std::string fn = c->at("fn").get<std::string>();
    const double x = c->at("x").get<double>();
    const double want = c->at("out").get<double>();
    double got;
    if (fn == "cdf") {
      got = LibraryCdf(x);
    } else if (fn == "pdf") {
      got = LibraryPdf(x);
    } else if (fn == "ppf") {
      got = LibraryPpf(x);
    } else {
      ADD_FAILURE() << "unknown fn " << fn;
      continue;
    }
    const bool exact = SameDouble(got, want);
    tally.Add(exact ? 0 : ProbabilityError(got, want), exact);
    EXPECT_TRUE(exact) << c->at("id") << ": " << fn << "(" << x << ") = " << got
                       << ", want " << want;
  }
  tally.Print();
  EXPECT_GT(tally.checked, 0);
}

// draw_margin: calc_draw_margin(p, size=2), bit for bit.
TEST(TrueSkillVectors, DrawMarginsAreBitIdentical) {
  LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS();
  Tally tally{"draw_margin"};
  for (const auto* c : TrueSkillCasesOfKind("draw_margin")) {
    ASSERT_EQ(c->at("size").get<int>(), 2) << c->at("id");
    const TrueSkillEnv env = EnvOf(c->at("env"));
    const double want = c->at("out").get<double>();
    const double got = DrawMargin(env);
    const bool exact = SameDouble(got, want);
    tally.Add(exact ? 0 : ProbabilityError(got, want), exact);
    EXPECT_TRUE(exact) << c->at("id") << ": " << got << ", want " << want;
  }
  tally.Print();
  EXPECT_GT(tally.checked, 0);
}

// vw: v_win, w_win, v_draw, w_draw bit for bit, or the library's raise.
TEST(TrueSkillVectors, VAndWAreBitIdenticalOrRaise) {
  LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS();
  Tally tally{"vw"};
  int raises = 0;
  for (const auto* c : TrueSkillCasesOfKind("vw")) {
    const double t = c->at("t").get<double>();
    const double eps = c->at("eps").get<double>();
    const std::string id = c->at("id").get<std::string>();
    bool all_exact = true;
    double worst = 0;
    auto check_value = [&](const char* name, double got) {
      const double want = c->at(name).get<double>();
      const bool exact = SameDouble(got, want);
      all_exact = all_exact && exact;
      if (!exact) worst = std::max(worst, ProbabilityError(got, want));
      EXPECT_TRUE(exact) << id << " " << name << "(" << t << ", " << eps
                         << ") = " << got << ", want " << want;
    };
    auto check_w = [&](const char* name, const absl::StatusOr<double>& got) {
      if (c->at(name).is_null()) {
        ++raises;
        const std::string raise_key = std::string(name) + "_raises";
        const std::string type = c->at(raise_key).get<std::string>();
        EXPECT_THAT(
            got, StatusIs(absl::StatusCode::kOutOfRange,
                          AllOf(HasSubstr(type), HasSubstr("set backend to"))))
            << id << " " << name;
        return;
      }
      ASSERT_TRUE(got.ok()) << id << " " << name << ": " << got.status();
      check_value(name, *got);
    };
    check_value("v_win", LibraryVWin(t, eps));
    check_w("w_win", LibraryWWin(t, eps));
    check_value("v_draw", LibraryVDraw(t, eps));
    check_w("w_draw", LibraryWDraw(t, eps));
    tally.Add(worst, all_exact);
  }
  tally.Print();
  std::printf("[trueskill vectors] vw: %d raising W evaluations reproduced\n",
              raises);
  EXPECT_GT(tally.checked, 0);
}

// rate_1vs1: non-delicate cases at rtol 1e-9 (README metric); delicate cases
// (p = 0 draws at 1e-5, as the README recommends; subnormal-zone and
// ill-conditioned ones at 1e-9 since this port replays the library's graph).
TEST(TrueSkillVectors, Rate1vs1MatchesTheLibrary) {
  LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS();
  Tally plain{"rate_1vs1"};
  Tally delicate{"rate_1vs1/delicate"};
  for (const auto* c : TrueSkillCasesOfKind("rate_1vs1")) {
    const std::string id = c->at("id").get<std::string>();
    const TrueSkillEnv env = EnvOf(c->at("env"));
    const bool drawn = c->at("drawn").get<bool>();
    const bool is_delicate = c->value("delicate", false);
    const std::string reason = c->value("delicate_reason", std::string());
    const bool p0_draw =
        reason.find("draw_with_draw_probability_0") != std::string::npos;
    const double rtol = (is_delicate && p0_draw) ? kRtolP0Draw : kRtol;
    Tally& tally = is_delicate ? delicate : plain;

    EXPECT_TRUE(SameDouble(DrawMargin(env), c->at("draw_margin").get<double>()))
        << id << ": draw margin " << DrawMargin(env);
    const auto got = Rate1vs1(env, RatingOf(c->at("winner")),
                              RatingOf(c->at("loser")), drawn);
    ASSERT_TRUE(got.ok()) << id << ": " << got.status();
    const double err =
        std::max(RatingError(got->first, c->at("out_winner"), env),
                 RatingError(got->second, c->at("out_loser"), env));
    const bool exact = SameRating(got->first, c->at("out_winner")) &&
                       SameRating(got->second, c->at("out_loser"));
    tally.Add(err, exact);
    EXPECT_LE(err, rtol) << id
                         << (is_delicate ? " (delicate: " + reason + ")"
                                         : std::string())
                         << ": got (" << got->first.mu << ", "
                         << got->first.sigma << "), (" << got->second.mu << ", "
                         << got->second.sigma << ")";
  }
  plain.Print();
  delicate.Print();
  EXPECT_GT(plain.checked, 0);
}

// rate_1vs1_raises: an error exactly where the library raises, naming the
// same exception.
TEST(TrueSkillVectors, Rate1vs1RaisesWhereTheLibraryRaises) {
  LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS();
  Tally tally{"rate_1vs1_raises"};
  for (const auto* c : TrueSkillCasesOfKind("rate_1vs1_raises")) {
    const std::string id = c->at("id").get<std::string>();
    const TrueSkillEnv env = EnvOf(c->at("env"));
    const auto got =
        Rate1vs1(env, RatingOf(c->at("winner")), RatingOf(c->at("loser")),
                 c->at("drawn").get<bool>());
    const std::string message = c->at("message").get<std::string>();
    EXPECT_THAT(got,
                StatusIs(absl::StatusCode::kOutOfRange,
                         AllOf(HasSubstr(RaiseType(*c)), HasSubstr(message))))
        << id << " (" << c->at("raised_in").get<std::string>() << ")";
    tally.Add(0, !got.ok());
  }
  tally.Print();
  EXPECT_GT(tally.checked, 0);
}

// sequence_1vs1: 50 games in order; every intermediate rating and the final
// ones at rtol 1e-9.
TEST(TrueSkillVectors, SequencesMatchTheLibrary) {
  LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS();
  Tally tally{"sequence_1vs1"};
  for (const auto* c : TrueSkillCasesOfKind("sequence_1vs1")) {
    const std::string id = c->at("id").get<std::string>();
    const TrueSkillEnv env = EnvOf(c->at("env"));
    std::vector<Rating> players;
    for (const auto& p : c->at("players")) players.push_back(RatingOf(p));
    const auto& games = c->at("games");
    const auto& trace = c->at("trace");
    ASSERT_EQ(games.size(), trace.size()) << id;
    double worst = 0;
    bool all_exact = true;
    for (size_t k = 0; k < games.size(); ++k) {
      const int p1 = games[k].at("p1").get<int>();
      const int p2 = games[k].at("p2").get<int>();
      const auto got = Rate1vs1(env, players[p1], players[p2],
                                games[k].at("drawn").get<bool>());
      ASSERT_TRUE(got.ok()) << id << " game " << k << ": " << got.status();
      players[p1] = got->first;
      players[p2] = got->second;
      const double err =
          std::max(RatingError(got->first, trace[k].at("p1"), env),
                   RatingError(got->second, trace[k].at("p2"), env));
      all_exact = all_exact && SameRating(got->first, trace[k].at("p1")) &&
                  SameRating(got->second, trace[k].at("p2"));
      worst = std::max(worst, err);
      EXPECT_LE(err, kRtol) << id << " game " << k;
    }
    const auto& final_ratings = c->at("final");
    ASSERT_EQ(final_ratings.size(), players.size()) << id;
    for (size_t i = 0; i < players.size(); ++i) {
      const double err = RatingError(players[i], final_ratings[i], env);
      worst = std::max(worst, err);
      EXPECT_LE(err, kRtol) << id << " final player " << i;
    }
    tally.Add(worst, all_exact);
  }
  tally.Print();
  EXPECT_GT(tally.checked, 0);
}

TEST(TrueSkillVectors, QualityMatchesTheLibrary) {
  LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS();
  Tally tally{"quality_1vs1"};
  for (const auto* c : TrueSkillCasesOfKind("quality_1vs1")) {
    const TrueSkillEnv env = EnvOf(c->at("env"));
    const double want = c->at("out").get<double>();
    const double got =
        Quality1vs1(env, RatingOf(c->at("a")), RatingOf(c->at("b")));
    const double err = ProbabilityError(got, want);
    tally.Add(err, SameDouble(got, want));
    EXPECT_LE(err, kRtol) << c->at("id") << ": " << got << ", want " << want;
  }
  tally.Print();
  EXPECT_GT(tally.checked, 0);
}

TEST(TrueSkillVectors, WinProbabilityMatchesTheDocumentation) {
  LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS();
  Tally tally{"win_probability"};
  for (const auto* c : TrueSkillCasesOfKind("win_probability")) {
    const TrueSkillEnv env = EnvOf(c->at("env"));
    const double want = c->at("out").get<double>();
    const double got =
        WinProbability(env, RatingOf(c->at("a")), RatingOf(c->at("b")));
    const double err = ProbabilityError(got, want);
    tally.Add(err, SameDouble(got, want));
    EXPECT_LE(err, kRtol) << c->at("id") << ": " << got << ", want " << want;
  }
  tally.Print();
  EXPECT_GT(tally.checked, 0);
}

TEST(TrueSkillVectors, ExposeMatchesTheLibrary) {
  LEAGUE_SKIP_IF_NO_TRUESKILL_VECTORS();
  Tally tally{"expose"};
  for (const auto* c : TrueSkillCasesOfKind("expose")) {
    const TrueSkillEnv env = EnvOf(c->at("env"));
    EXPECT_EQ(env.mu / env.sigma, c->at("k").get<double>()) << c->at("id");
    const double want = c->at("out").get<double>();
    const double got = Expose(env, RatingOf(c->at("rating")));
    const double err = MuError(got, want, env);
    tally.Add(err, SameDouble(got, want));
    EXPECT_LE(err, kRtol) << c->at("id") << ": " << got << ", want " << want;
  }
  tally.Print();
  EXPECT_GT(tally.checked, 0);
}

// ---------------------------------------------------------------------------
// Unit tests (no vector file needed)
// ---------------------------------------------------------------------------

TEST(TrueSkill, DefaultsAreTheLibraryConstants) {
  const TrueSkillEnv env;
  EXPECT_EQ(env.mu, 25.0);
  EXPECT_EQ(env.sigma, 8.333333333333334);
  EXPECT_EQ(env.beta, 4.166666666666667);
  EXPECT_EQ(env.tau, 0.08333333333333334);
  EXPECT_NE(env.tau, 25.0 / 300.0);  // SIGMA / 100 is a different double
  EXPECT_EQ(env.draw_probability, 0.1);
  EXPECT_OK(env.Validate());
  const Rating r = env.NewRating();
  EXPECT_EQ(r.mu, 25.0);
  EXPECT_EQ(r.sigma, 8.333333333333334);
  const Rating d;
  EXPECT_EQ(d.mu, r.mu);
  EXPECT_EQ(d.sigma, r.sigma);
}

TEST(TrueSkill, BackendQuirks) {
  EXPECT_EQ(LibraryErfc(0.0), 1.0000000300000005);
  EXPECT_EQ(LibraryCdf(0.0), 0.5000000150000002);
  EXPECT_EQ(LibraryCdf(-1e-9), 0.5000000146010555);
  EXPECT_EQ(LibraryCdf(1e-9), 0.4999999853989445);  // not monotone at 0
  EXPECT_EQ(LibraryPpf(0.5), 3.7599186848597124e-08);
  EXPECT_EQ(LibraryPdf(0.0), 0.3989422804014327);
  EXPECT_EQ(LibraryCdf(-40.0), 0.0);
  EXPECT_EQ(LibraryCdf(10.0), 1.0);
  TrueSkillEnv env;
  EXPECT_EQ(DrawMargin(env), 0.7404663754266132);
  env.draw_probability = 0;
  EXPECT_EQ(DrawMargin(env), 2.2155533323119237e-07);
}

TEST(TrueSkill, DocumentationExample) {
  const TrueSkillEnv env;
  ASSERT_OK_AND_ASSIGN(auto r,
                       Rate1vs1(env, env.NewRating(), env.NewRating(), false));
  EXPECT_EQ(r.first.mu, 29.39583201999916);
  EXPECT_EQ(r.first.sigma, 7.171475587326195);
  EXPECT_EQ(r.second.mu, 20.604167980000835);
  EXPECT_EQ(r.second.sigma, 7.171475587326195);
  EXPECT_NEAR(r.first.mu, 29.396, 5e-4);
  EXPECT_NEAR(r.first.sigma, 7.171, 5e-4);
  EXPECT_NEAR(r.second.mu, 20.604, 5e-4);
}

TEST(TrueSkill, FreshDraw) {
  const TrueSkillEnv env;
  ASSERT_OK_AND_ASSIGN(auto r,
                       Rate1vs1(env, env.NewRating(), env.NewRating(), true));
  EXPECT_NEAR(r.first.mu, 25.000, 5e-4);
  EXPECT_NEAR(r.first.sigma, 6.458, 5e-4);
  EXPECT_NEAR(r.second.mu, 25.000, 5e-4);
  EXPECT_NEAR(r.second.sigma, 6.458, 5e-4);
  EXPECT_EQ(r.first.mu, 25.000000000000004);
  EXPECT_EQ(r.first.sigma, 6.457519662317322);
}

TEST(TrueSkill, UpsetMovesMoreThanExpectedWin) {
  const TrueSkillEnv env;
  const Rating strong{30, 2};
  const Rating weak{20, 2};
  ASSERT_OK_AND_ASSIGN(auto expected, Rate1vs1(env, strong, weak, false));
  ASSERT_OK_AND_ASSIGN(auto upset, Rate1vs1(env, weak, strong, false));
  EXPECT_GT(expected.first.mu, strong.mu);
  EXPECT_LT(expected.second.mu, weak.mu);
  EXPECT_GT(upset.first.mu - weak.mu, expected.first.mu - strong.mu);
}

TEST(TrueSkill, InvalidEnvironmentsAreRejected) {
  const Rating r;
  auto bad = [&](TrueSkillEnv env) {
    EXPECT_THAT(env.Validate(), StatusIs(absl::StatusCode::kInvalidArgument));
    EXPECT_THAT(Rate1vs1(env, r, r, false),
                StatusIs(absl::StatusCode::kInvalidArgument));
    EXPECT_TRUE(std::isnan(Quality1vs1(env, r, r)));
    EXPECT_TRUE(std::isnan(WinProbability(env, r, r)));
  };
  TrueSkillEnv env;
  env.sigma = 0;
  bad(env);
  env = {};
  env.beta = 0;
  bad(env);
  env = {};
  env.beta = -1;
  bad(env);
  env = {};
  env.tau = -0.1;
  bad(env);
  env = {};
  env.draw_probability = 1;
  bad(env);
  env = {};
  env.draw_probability = -0.1;
  bad(env);
  env = {};
  env.mu = std::nan("");
  bad(env);
  env = {};
  env.beta = std::numeric_limits<double>::infinity();
  bad(env);
  env = {};
  env.tau = 0;  // allowed
  EXPECT_OK(env.Validate());
  env.draw_probability = 0;  // allowed, as by the library
  EXPECT_OK(env.Validate());
}

TEST(TrueSkill, InvalidRatingsAreRejected) {
  const TrueSkillEnv env;
  const Rating ok;
  for (const Rating bad :
       {Rating{25, 0}, Rating{25, -1}, Rating{std::nan(""), 1},
        Rating{25, std::numeric_limits<double>::infinity()},
        Rating{std::numeric_limits<double>::infinity(), 1}}) {
    EXPECT_THAT(
        Rate1vs1(env, bad, ok, false),
        StatusIs(absl::StatusCode::kInvalidArgument, HasSubstr("sigma > 0")));
    EXPECT_THAT(Rate1vs1(env, ok, bad, true),
                StatusIs(absl::StatusCode::kInvalidArgument));
    EXPECT_TRUE(std::isnan(Quality1vs1(env, ok, bad)));
  }
}

TEST(TrueSkill, ExtremeGapsRaiseLikeTheLibrary) {
  const TrueSkillEnv env;
  // The library's test suite: Rating(25) beats Rating(1000).
  EXPECT_THAT(
      Rate1vs1(env, Rating{25, env.sigma}, Rating{1000, env.sigma}, false),
      StatusIs(absl::StatusCode::kOutOfRange,
               AllOf(HasSubstr("FloatingPointError"),
                     HasSubstr("set backend to \"mpmath\""))));
  // Issue #5 of the library: -323.263 beats -48.441.
  EXPECT_THAT(
      Rate1vs1(env, Rating{-323.263, 2.965}, Rating{-48.441, 2.19}, false),
      StatusIs(absl::StatusCode::kOutOfRange));
  // The favourite winning by far also raises (W underflows to 0).
  EXPECT_THAT(Rate1vs1(env, Rating{325, 1}, Rating{25, 1}, false),
              StatusIs(absl::StatusCode::kOutOfRange));
  // A draw between far-apart ratings: the draw mass underflows.
  EXPECT_THAT(
      Rate1vs1(env, Rating{1000, env.sigma}, Rating{25, env.sigma}, true),
      StatusIs(absl::StatusCode::kOutOfRange, HasSubstr("w_draw")));
  // Garbage W from subnormal cdf values: negative variance, ValueError.
  EXPECT_THAT(
      Rate1vs1(env, Rating{531.75, env.sigma}, Rating{25, env.sigma}, true),
      StatusIs(absl::StatusCode::kOutOfRange,
               AllOf(HasSubstr("ValueError"), HasSubstr("math domain error"))));
}

// Whatever the inputs, the result is finite or an error: never NaN or inf.
TEST(TrueSkill, NeverReturnsNonFinite) {
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> mu_dist(-2000, 2000);
  std::uniform_real_distribution<double> log_sigma(-8, 4);
  std::uniform_real_distribution<double> unit(0, 1);
  int ok = 0;
  int errors = 0;
  for (int i = 0; i < 20000; ++i) {
    TrueSkillEnv env;
    if (i % 3 == 1) env.tau = 0;
    if (i % 5 == 2) env.draw_probability = 0;
    if (i % 7 == 3) env.beta = std::pow(10.0, log_sigma(rng));
    const Rating a{mu_dist(rng), std::pow(10.0, log_sigma(rng))};
    const Rating b{
        unit(rng) < 0.5 ? a.mu + mu_dist(rng) * unit(rng) * 1e-2 : mu_dist(rng),
        std::pow(10.0, log_sigma(rng))};
    const auto got = Rate1vs1(env, a, b, unit(rng) < 0.3);
    if (got.ok()) {
      ++ok;
      EXPECT_TRUE(
          std::isfinite(got->first.mu) && std::isfinite(got->first.sigma) &&
          std::isfinite(got->second.mu) && std::isfinite(got->second.sigma))
          << i;
    } else {
      ++errors;
      EXPECT_EQ(got.status().code(), absl::StatusCode::kOutOfRange)
          << got.status();
    }
    const double q = Quality1vs1(env, a, b);
    EXPECT_TRUE(q >= 0 && q <= 1) << q;
    const double p = WinProbability(env, a, b);
    EXPECT_TRUE(p >= 0 && p <= 1) << p;
  }
  EXPECT_GT(ok, 0);
  EXPECT_GT(errors, 0);
}

TEST(TrueSkill, QualityAndWinProbability) {
  const TrueSkillEnv env;
  const Rating r;
  // sqrt(2 beta^2 / (2 beta^2 + 2 sigma^2)) = sqrt(1 / 5) for fresh ratings.
  EXPECT_NEAR(Quality1vs1(env, r, r), std::sqrt(0.2), 1e-14);
  EXPECT_EQ(WinProbability(env, r, r), 0.5000000150000002);
  EXPECT_GT(WinProbability(env, Rating{30, 1}, Rating{20, 1}), 0.9);
  EXPECT_LT(Quality1vs1(env, Rating{30, 1}, Rating{20, 1}),
            Quality1vs1(env, Rating{21, 1}, Rating{20, 1}));
  EXPECT_EQ(Quality1vs1(env, Rating{2000, 1}, Rating{0, 1}), 0.0);
}

TEST(TrueSkill, Expose) {
  TrueSkillEnv env;
  EXPECT_EQ(env.mu / env.sigma, 3.0);
  EXPECT_DOUBLE_EQ(Expose(env, Rating{30, 2}), 24.0);
  EXPECT_EQ(Expose(env, env.NewRating()), 0.0);
  env.mu = 0;
  env.sigma = 1;
  EXPECT_DOUBLE_EQ(Expose(env, Rating{1.5, 0.5}), 1.5);  // k = 0
}

}  // namespace
}  // namespace luxrl::league
