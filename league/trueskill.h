// TrueSkill for 1 vs 1 games with draws, identical to the Python library
// `trueskill` 0.4.5 with its default backend (its own erfc/erfcinv
// approximations, ported with their evaluation order; see
// shared/conformance/trueskill/README.md).
//
// Rate1vs1 replays the library's factor graph message by message (ratings held
// as precision pi = 1/sigma^2 and precision-mean tau = mu * pi, prior with
// tau^2 added, likelihood, team sums, difference, truncation repeated until the
// delta is <= 1e-4), with Python's float semantics: `x ** 2` is libm pow, not
// x * x (they differ in the last bit for about 0.1% of inputs). Where the
// library raises (extreme rating gaps, a draw whose probability mass
// underflows, a variance that comes out negative), these functions return an
// error instead of a NaN. Requires IEEE doubles with gradual underflow (no
// -ffast-math / FTZ / DAZ). Value types and pure functions; thread-safe.
//
// Error codes of Rate1vs1:
//   InvalidArgument  the env fails Validate(), or a rating has a non-finite mu
//                    or a sigma that is not finite and > 0.
//   OutOfRange       the library would raise. The message starts with the
//                    library's text and names the Python exception, e.g.
//                    `Cannot calculate correctly, set backend to "mpmath"
//                    (FloatingPointError in w_win: ...)` or `math domain error
//                    (ValueError in Gaussian.sigma: ...)`. Also used for a
//                    non-finite result (where the library would return inf or
//                    nan), so no caller ever sees a NaN.
#ifndef LUXRL_LEAGUE_TRUESKILL_H_
#define LUXRL_LEAGUE_TRUESKILL_H_

#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"

namespace luxrl::league {

// A player's skill belief N(mu, sigma^2). Every function treats it exactly as
// the library treats `Rating(mu, sigma)`: stored as pi = sigma ** -2 and
// tau = pi * mu, and read back as tau / pi and sqrt(1 / pi) (which can differ
// from mu and sigma by an ulp). Rate1vs1 returns what the library's result
// objects report. Feeding such a result back in (a chain of games) can
// therefore differ from the library's chain by an ulp now and then (the
// read-back is not always idempotent; 6e-16 relative over the 50-game
// reference chains).
struct Rating {
  double mu = 25.0;
  double sigma = 25.0 / 3.0;
};

struct TrueSkillEnv {
  double mu = 25.0;
  double sigma = 25.0 / 3.0;        // MU / 3
  double beta = 25.0 / 3.0 / 2.0;   // SIGMA / 2
  double tau = 25.0 / 3.0 / 100.0;  // SIGMA / 100 (not 25 / 300)
  double draw_probability = 0.1;

  // Validates: sigma, beta > 0; tau >= 0; 0 <= draw_probability < 1; all
  // finite. (draw_probability = 0 is accepted, as by the library; the library
  // then still computes a tiny nonzero margin, see DrawMargin.)
  absl::Status Validate() const;
  Rating NewRating() const { return {mu, sigma}; }
};

// The library's Gaussian helpers (trueskill/backends.py), bit for bit:
// erfc is the Numerical Recipes Chebyshev fit (fractional error ~1.2e-7;
// erfc(0) = 1.0000000300000005), cdf(x) = 0.5 * erfc(-x / sqrt(2)),
// pdf(x) = exp(-(x ** 2) / 2) / sqrt(2 pi), ppf(p) = -sqrt(2) * erfcinv(2 p)
// with erfcinv's rational guess and two Halley steps (ppf(0.5) = 3.76e-8).
double LibraryErfc(double x);
double LibraryCdf(double x);
double LibraryPdf(double x);
double LibraryPpf(double p);

// The library's V and W functions (TrueSkill.v_win, w_win, v_draw, w_draw)
// for the normalised mean difference t and normalised draw margin eps. The W
// functions return OutOfRange where the library raises FloatingPointError:
// w_win when W is not strictly inside (0, 1), w_draw when
// cdf(eps - |t|) - cdf(-eps - |t|) == 0. There is no range check on w_draw.
double LibraryVWin(double t, double eps);
absl::StatusOr<double> LibraryWWin(double t, double eps);
double LibraryVDraw(double t, double eps);
absl::StatusOr<double> LibraryWDraw(double t, double eps);

// calc_draw_margin(draw_probability, size=2): ppf((p + 1) / 2) * sqrt(2) *
// beta. Not 0 for p = 0 (2.2155533323119237e-07 at the default beta).
double DrawMargin(const TrueSkillEnv& env);

// rate_1vs1(winner, loser, drawn): the new (first, second) ratings. With
// drawn, "winner" is simply the first player. Errors where the library raises
// (FloatingPointError / math domain error), with the reason; InvalidArgument
// for a bad env or a rating with sigma <= 0. See the error codes above.
absl::StatusOr<std::pair<Rating, Rating>> Rate1vs1(const TrueSkillEnv& env,
                                                   const Rating& winner,
                                                   const Rating& loser,
                                                   bool drawn);

// quality_1vs1(a, b): the draw probability-based match quality (no tau):
// sqrt(2 beta^2 / C) * exp(-(mu_a - mu_b)^2 / (2 C)), C = 2 beta^2 + sigma_a^2
// + sigma_b^2, in the library's matrix arithmetic. Underflows to 0 for
// lopsided pairs. NaN if the env or a rating is invalid (see Rate1vs1).
double Quality1vs1(const TrueSkillEnv& env, const Rating& a, const Rating& b);

// The documentation's win probability of a over b (not a library function):
// cdf((mu_a - mu_b) / sqrt(2 * (beta * beta) + (sigma_a ** 2 + sigma_b ** 2)))
// with the backend cdf, so two equal ratings give 0.5000000150000002. No tau.
// NaN if the env or a rating is invalid.
double WinProbability(const TrueSkillEnv& env, const Rating& a,
                      const Rating& b);

// env.expose(rating) = mu - (env.mu / env.sigma) * sigma (mu - 3 sigma by
// default; with env.mu = 0 there is no sigma penalty at all).
double Expose(const TrueSkillEnv& env, const Rating& rating);

}  // namespace luxrl::league

#endif  // LUXRL_LEAGUE_TRUESKILL_H_
