// A message-by-message port of the Python library `trueskill` 0.4.5
// (sublee/trueskill, default backend) for 1 vs 1 games. Every arithmetic
// expression below follows the library's source in its evaluation order;
// comments quote the Python where the correspondence is not obvious.
//
// Python float semantics that matter for bit-identical results:
//   * `x ** 2` and `sigma ** -2` are libm pow() (CPython float_pow), which is
//     not always the correctly rounded x * x. PyPow() hides the exponent from
//     the compiler so that pow(x, 2.0) is not folded into x * x.
//   * Division by zero, sqrt/log of a negative number, and pow/exp overflow
//     raise in Python; PyMath records the first such event (the exception the
//     library would raise) and the port reports it as an error.
//   * No fused multiply-add: the library rounds every product.

#include "league/trueskill.h"

#include <cmath>
#include <limits>
#include <string>
#include <utility>

#include "absl/status/status.h"
#include "absl/status/statusor.h"
#include "absl/strings/str_cat.h"

// Never contract a * b + c into an FMA (the library rounds every product).
#if defined(__clang__)
#pragma clang fp contract(off)
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#endif

namespace luxrl::league {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kPi = 3.141592653589793;  // math.pi

// The library's messages (trueskill/__init__.py `_floating_point_error` for
// the default backend, and CPython's math module).
constexpr char kFloatingPointMessage[] =
    "Cannot calculate correctly, set backend to \"mpmath\"";
constexpr char kMathDomainMessage[] = "math domain error";

// Python float operations that can raise. Each returns the IEEE result (so
// the double-valued public helpers stay total) and records the first
// exception the library would have raised.
class PyMath {
 public:
  bool ok() const { return error_.ok(); }
  const absl::Status& error() const { return error_; }

  void Raise(const char* type, const char* message, const std::string& where) {
    if (!error_.ok()) return;
    error_ = absl::OutOfRangeError(
        absl::StrCat(message, " (", type, " in ", where, ")"));
  }

  // a / b: ZeroDivisionError when b == 0.
  double Div(double a, double b, const char* where) {
    if (b == 0) Raise("ZeroDivisionError", "float division by zero", where);
    return a / b;
  }

  // math.sqrt: ValueError for x < 0 (nan passes through).
  double Sqrt(double x, const char* where) {
    if (x < 0) Raise("ValueError", kMathDomainMessage, where);
    return std::sqrt(x);
  }

  // math.log: ValueError for x <= 0.
  double Log(double x, const char* where) {
    if (x <= 0) Raise("ValueError", kMathDomainMessage, where);
    return std::log(x);
  }

  // math.exp: OverflowError when a finite argument overflows.
  double Exp(double x, const char* where) {
    const double r = std::exp(x);
    if (std::isinf(r) && std::isfinite(x)) {
      Raise("OverflowError", "math range error", where);
    }
    return r;
  }

  // CPython float_pow(x, y) for a finite even integer y (2 or -2 here).
  double Pow(double x, double y, const char* where) {
    if (y == 0) return 1.0;
    if (std::isnan(x)) return x;
    if (std::isinf(x)) return y > 0 ? std::fabs(x) : 0.0;
    if (x == 0) {
      if (y < 0) {
        Raise("ZeroDivisionError", "0.0 cannot be raised to a negative power",
              where);
        return kInf;
      }
      return 0.0;
    }
    if (x < 0) x = -x;  // even integer exponent: no sign change
    if (x == 1.0) return 1.0;
    // A volatile exponent keeps the compiler from folding pow(x, 2.0) into
    // x * x: glibc's pow differs from x * x in the last bit now and then, and
    // the library calls pow.
    volatile double exponent = y;
    const double r = std::pow(x, exponent);
    if (std::isinf(r)) {
      Raise("OverflowError", "(34, 'Numerical result out of range')", where);
    }
    return r;
  }

 private:
  absl::Status error_;
};

// ---------------------------------------------------------------------------
// trueskill/backends.py
// ---------------------------------------------------------------------------

double Erfc(double x) {
  const double z = std::fabs(x);
  const double t = 1. / (1. + z / 2.);
  const double r =
      t *
      std::exp(-z * z - 1.26551223 +
               t * (1.00002368 +
                    t * (0.37409196 +
                         t * (0.09678418 +
                              t * (-0.18628806 +
                                   t * (0.27886807 +
                                        t * (-1.13520398 +
                                             t * (1.48851587 +
                                                  t * (-0.82215223 +
                                                       t * 0.17087277)))))))));
  return x < 0 ? 2. - r : r;
}

// cdf(x, mu=0, sigma=1) = 0.5 * erfc(-(x - mu) / (sigma * math.sqrt(2)))
double Cdf(double x) { return 0.5 * Erfc(-(x - 0.0) / std::sqrt(2.0)); }

// pdf(x, mu=0, sigma=1) = (1 / math.sqrt(2 * math.pi) * abs(sigma) *
//                          math.exp(-(((x - mu) / abs(sigma)) ** 2 / 2)))
double Pdf(PyMath& py, double x) {
  return 1 / std::sqrt(2 * kPi) * 1.0 *
         py.Exp(-(py.Pow(x - 0.0, 2.0, "pdf") / 2), "pdf");
}

double Erfcinv(PyMath& py, double y) {
  if (y >= 2) return -100.;
  if (y <= 0) return 100.;
  const bool zero_point = y < 1;
  if (!zero_point) y = 2 - y;
  const double t = py.Sqrt(-2 * py.Log(y / 2., "erfcinv"), "erfcinv");
  double x = -0.70711 *
             ((2.30753 + t * 0.27061) / (1. + t * (0.99229 + t * 0.04481)) - t);
  for (int i = 0; i < 2; ++i) {
    const double err = Erfc(x) - y;
    x += py.Div(
        err,
        1.12837916709551257 * py.Exp(-(py.Pow(x, 2.0, "erfcinv")), "erfcinv") -
            x * err,
        "erfcinv");
  }
  return zero_point ? x : -x;
}

// ppf(x, mu=0, sigma=1) = mu - sigma * math.sqrt(2) * erfcinv(2 * x)
double Ppf(PyMath& py, double p) {
  return 0.0 - 1.0 * std::sqrt(2.0) * Erfcinv(py, 2 * p);
}

// ---------------------------------------------------------------------------
// TrueSkill.v_win / w_win / v_draw / w_draw (trueskill/__init__.py)
// ---------------------------------------------------------------------------

double VWin(PyMath& py, double diff, double draw_margin) {
  const double x = diff - draw_margin;
  const double denom = Cdf(x);
  return denom != 0 ? py.Div(Pdf(py, x), denom, "v_win") : -x;
}

double WWin(PyMath& py, double diff, double draw_margin) {
  const double x = diff - draw_margin;
  const double v = VWin(py, diff, draw_margin);
  const double w = v * (v + x);
  if (0 < w && w < 1) return w;
  py.Raise("FloatingPointError", kFloatingPointMessage,
           absl::StrCat("w_win: w = ", w, " not in (0, 1); t = ", diff,
                        ", eps = ", draw_margin));
  return kNaN;
}

double VDraw(PyMath& py, double diff, double draw_margin) {
  const double abs_diff = std::fabs(diff);
  const double a = draw_margin - abs_diff;
  const double b = -draw_margin - abs_diff;
  const double denom = Cdf(a) - Cdf(b);
  const double numer = Pdf(py, b) - Pdf(py, a);
  return (denom != 0 ? numer / denom : a) * (diff < 0 ? -1.0 : +1.0);
}

double WDraw(PyMath& py, double diff, double draw_margin) {
  const double abs_diff = std::fabs(diff);
  const double a = draw_margin - abs_diff;
  const double b = -draw_margin - abs_diff;
  const double denom = Cdf(a) - Cdf(b);
  if (denom == 0) {
    py.Raise("FloatingPointError", kFloatingPointMessage,
             absl::StrCat("w_draw: cdf(a) - cdf(b) == 0; t = ", diff,
                          ", eps = ", draw_margin));
    return kNaN;
  }
  const double v = VDraw(py, abs_diff, draw_margin);
  const double v2 = py.Pow(v, 2.0, "w_draw");
  const double pa = a * Pdf(py, a);
  const double pb = b * Pdf(py, b);
  return v2 + (pa - pb) / denom;
}

double CalcDrawMargin(PyMath& py, double draw_probability, double beta) {
  // env.ppf((draw_probability + 1) / 2.) * math.sqrt(size) * env.beta
  return Ppf(py, (draw_probability + 1) / 2.) * std::sqrt(2.0) * beta;
}

// ---------------------------------------------------------------------------
// trueskill/mathematics.py Gaussian and trueskill/factorgraph.py
// ---------------------------------------------------------------------------

struct Gaussian {
  double pi = 0;   // precision 1 / sigma^2
  double tau = 0;  // precision-adjusted mean pi * mu
};

Gaussian operator*(const Gaussian& a, const Gaussian& b) {
  return {a.pi + b.pi, a.tau + b.tau};
}
Gaussian operator/(const Gaussian& a, const Gaussian& b) {
  return {a.pi - b.pi, a.tau - b.tau};
}

// Gaussian.mu: `self.pi and self.tau / self.pi` (pi itself when it is 0).
double MuOf(const Gaussian& g) { return g.pi != 0 ? g.tau / g.pi : g.pi; }

// Gaussian.sigma: `math.sqrt(1 / self.pi) if self.pi else inf`.
double SigmaOf(PyMath& py, const Gaussian& g, const char* where) {
  return g.pi != 0 ? py.Sqrt(1 / g.pi, where) : kInf;
}

// Gaussian(mu, sigma).
Gaussian FromMuSigma(PyMath& py, double mu, double sigma, const char* where) {
  if (sigma == 0) {
    py.Raise("ValueError", "sigma**2 should be greater than 0", where);
  }
  const double pi = py.Pow(sigma, -2.0, where);
  return {pi, pi * mu};
}

// What the library sees for Rating(mu, sigma): its .mu and .sigma are read
// back from (pi, tau) and can differ from the arguments by an ulp.
Rating LibraryView(PyMath& py, const Rating& r) {
  const Gaussian g = FromMuSigma(py, r.mu, r.sigma, "Rating");
  return {MuOf(g), SigmaOf(py, g, "Rating")};
}

struct Variable {
  Gaussian value;

  // Variable.set: returns Variable.delta(val), then takes val.
  double Set(const Gaussian& val) {
    const double pi_delta = std::fabs(value.pi - val.pi);
    double delta = 0.;
    if (pi_delta != kInf) {
      const double a = std::fabs(value.tau - val.tau);
      const double b = std::sqrt(pi_delta);
      delta = b > a ? b : a;  // Python max(a, b)
    }
    value = val;
    return delta;
  }

  // Variable.update_message(factor, pi, tau); `slot` is self[factor].
  double UpdateMessage(Gaussian& slot, const Gaussian& message) {
    const Gaussian old_message = slot;
    slot = message;
    return Set(value / old_message * message);
  }

  // Variable.update_value(factor, pi, tau); `slot` is self[factor].
  double UpdateValue(Gaussian& slot, const Gaussian& val) {
    const Gaussian old_message = slot;
    slot = val * old_message / value;
    return Set(val);
  }
};

// SumFactor.update(var, vals, msgs, coeffs) for two terms or one.
double SumUpdate(PyMath& py, Variable& var, Gaussian& slot, int n,
                 const Gaussian* vals, const Gaussian* msgs,
                 const double* coeffs) {
  double pi_inv = 0;
  double mu = 0;
  for (int k = 0; k < n; ++k) {
    const Gaussian div = vals[k] / msgs[k];
    mu += coeffs[k] * MuOf(div);
    if (pi_inv == kInf) continue;
    if (div.pi == 0) {
      pi_inv = kInf;  // the library catches this ZeroDivisionError
    } else {
      pi_inv += coeffs[k] * coeffs[k] / div.pi;  // coeff ** 2 is exactly 1
    }
  }
  const double pi = py.Div(1., pi_inv, "SumFactor.update");
  const double tau = pi * mu;
  return var.UpdateMessage(slot, {pi, tau});
}

// LikelihoodFactor.down / up: msg = from / from[self];
// a = 1. / (1. + variance * msg.pi); to.update_message(self, a * msg.pi,
// a * msg.tau).
double LikelihoodPass(const Variable& from, const Gaussian& from_slot,
                      Variable& to, Gaussian& to_slot, double variance) {
  const Gaussian msg = from.value / from_slot;
  const double a = 1. / (1. + variance * msg.pi);
  return to.UpdateMessage(to_slot, {a * msg.pi, a * msg.tau});
}

// The whole 1 vs 1 graph: two prior factors (rating variables r), two
// likelihood factors (performance variables p), two one-term team sums
// (team performance variables t), one difference sum (variable d) and one
// truncation factor. Messages are named <variable>_from_<factor>.
absl::StatusOr<std::pair<Rating, Rating>> RunGraph(PyMath& py,
                                                   const TrueSkillEnv& env,
                                                   const Rating& first,
                                                   const Rating& second,
                                                   bool drawn) {
  Variable r[2], p[2], t[2], d;
  Gaussian r_from_prior[2], r_from_lik[2], p_from_lik[2], p_from_team[2],
      t_from_team[2], t_from_diff[2], d_from_diff, d_from_trunc;

  // The Rating objects passed in.
  const Gaussian input[2] = {
      FromMuSigma(py, first.mu, first.sigma, "Rating"),
      FromMuSigma(py, second.mu, second.sigma, "Rating")};
  const double variance = py.Pow(env.beta, 2.0, "beta ** 2");

  // Gray arrows: PriorFactor.down, LikelihoodFactor.down, SumFactor.down.
  for (int i = 0; i < 2; ++i) {
    // sigma = math.sqrt(self.val.sigma ** 2 + self.dynamic ** 2)
    const double val_sigma = SigmaOf(py, input[i], "Rating.sigma");
    const double s2 = py.Pow(val_sigma, 2.0, "PriorFactor.down");
    const double tau2 = py.Pow(env.tau, 2.0, "PriorFactor.down");
    const double sigma = py.Sqrt(s2 + tau2, "PriorFactor.down");
    const Gaussian value =
        FromMuSigma(py, MuOf(input[i]), sigma, "PriorFactor.down");
    r[i].UpdateValue(r_from_prior[i], value);
  }
  for (int i = 0; i < 2; ++i) {
    LikelihoodPass(r[i], r_from_lik[i], p[i], p_from_lik[i], variance);
  }
  for (int i = 0; i < 2; ++i) {
    const double one = 1;
    SumUpdate(py, t[i], t_from_team[i], 1, &p[i].value, &p_from_team[i], &one);
  }
  if (!py.ok()) return py.error();

  const double draw_margin = CalcDrawMargin(py, env.draw_probability, env.beta);
  if (!py.ok()) return py.error();

  // Arrows #1, #2, #3: at most 10 rounds until delta <= min_delta.
  constexpr double kMinDelta = 0.0001;
  for (int round = 0; round < 10; ++round) {
    {
      const Gaussian vals[2] = {t[0].value, t[1].value};
      const Gaussian msgs[2] = {t_from_diff[0], t_from_diff[1]};
      const double coeffs[2] = {+1, -1};
      SumUpdate(py, d, d_from_diff, 2, vals, msgs, coeffs);
    }
    // TruncateFactor.up
    const Gaussian div = d.value / d_from_trunc;
    const double sqrt_pi = py.Sqrt(div.pi, "TruncateFactor.up");
    const double diff = py.Div(div.tau, sqrt_pi, "TruncateFactor.up");
    const double margin = draw_margin * sqrt_pi;
    double v, w;
    if (drawn) {
      v = VDraw(py, diff, margin);
      w = WDraw(py, diff, margin);
    } else {
      v = VWin(py, diff, margin);
      w = WWin(py, diff, margin);
    }
    if (!py.ok()) return py.error();
    const double denom = (1. - w);
    const double pi = py.Div(div.pi, denom, "TruncateFactor.up");
    const double tau =
        py.Div(div.tau + sqrt_pi * v, denom, "TruncateFactor.up");
    if (!py.ok()) return py.error();
    const double delta = d.UpdateValue(d_from_trunc, {pi, tau});
    if (delta <= kMinDelta) break;
  }

  // Up both ends: team_diff_layer[0].up(0), then .up(1).
  {
    const Gaussian vals[2] = {d.value, t[1].value};
    const Gaussian msgs[2] = {d_from_diff, t_from_diff[1]};
    const double coeffs[2] = {1. / 1, -(-1) / 1.};
    SumUpdate(py, t[0], t_from_diff[0], 2, vals, msgs, coeffs);
  }
  {
    const Gaussian vals[2] = {t[0].value, d.value};
    const Gaussian msgs[2] = {t_from_diff[0], d_from_diff};
    const double coeffs[2] = {-(1) / -1., 1. / -1};
    SumUpdate(py, t[1], t_from_diff[1], 2, vals, msgs, coeffs);
  }
  // The remainder of the black arrows: team sums up(0), then likelihoods up.
  for (int i = 0; i < 2; ++i) {
    const double one = 1. / 1;
    SumUpdate(py, p[i], p_from_team[i], 1, &t[i].value, &t_from_team[i], &one);
  }
  for (int i = 0; i < 2; ++i) {
    LikelihoodPass(p[i], p_from_lik[i], r[i], r_from_lik[i], variance);
  }
  if (!py.ok()) return py.error();

  // Rating(float(f.var.mu), float(f.var.sigma)), as the caller reads it.
  Rating out[2];
  for (int i = 0; i < 2; ++i) {
    const double mu = MuOf(r[i].value);
    const double sigma = SigmaOf(py, r[i].value, "Gaussian.sigma");
    if (!py.ok()) {
      return absl::OutOfRangeError(absl::StrCat(
          py.error().message(), "; the ", i == 0 ? "first" : "second",
          " player's variance came out as 1 / ", r[i].value.pi));
    }
    const Gaussian g = FromMuSigma(py, mu, sigma, "Rating");
    out[i] = {MuOf(g), SigmaOf(py, g, "Rating.sigma")};
  }
  if (!py.ok()) return py.error();
  for (int i = 0; i < 2; ++i) {
    if (!std::isfinite(out[i].mu) || !std::isfinite(out[i].sigma)) {
      return absl::OutOfRangeError(absl::StrCat(
          "non-finite result (the library would return mu = ", out[i].mu,
          ", sigma = ", out[i].sigma, " for the ", i == 0 ? "first" : "second",
          " player)"));
    }
  }
  return std::make_pair(out[0], out[1]);
}

absl::Status ValidateRating(const Rating& r, const char* which) {
  if (!std::isfinite(r.mu) || !std::isfinite(r.sigma) || !(r.sigma > 0)) {
    return absl::InvalidArgumentError(absl::StrCat(
        "trueskill: the ", which, " rating (mu = ", r.mu, ", sigma = ", r.sigma,
        ") needs a finite mu and a finite sigma > 0"));
  }
  return absl::OkStatus();
}

bool ValidInputs(const TrueSkillEnv& env, const Rating& a, const Rating& b) {
  return env.Validate().ok() && ValidateRating(a, "first").ok() &&
         ValidateRating(b, "second").ok();
}

}  // namespace

absl::Status TrueSkillEnv::Validate() const {
  const bool finite = std::isfinite(mu) && std::isfinite(sigma) &&
                      std::isfinite(beta) && std::isfinite(tau) &&
                      std::isfinite(draw_probability);
  if (!finite || !(sigma > 0) || !(beta > 0) || !(tau >= 0) ||
      !(draw_probability >= 0) || !(draw_probability < 1)) {
    return absl::InvalidArgumentError(
        absl::StrCat("trueskill: invalid environment (mu = ", mu,
                     ", sigma = ", sigma, ", beta = ", beta, ", tau = ", tau,
                     ", draw_probability = ", draw_probability,
                     "); need all finite, sigma > 0, beta > 0, tau >= 0 and "
                     "0 <= draw_probability < 1"));
  }
  return absl::OkStatus();
}

double LibraryErfc(double x) { return Erfc(x); }
double LibraryCdf(double x) { return Cdf(x); }
double LibraryPdf(double x) {
  PyMath py;
  return Pdf(py, x);
}
double LibraryPpf(double p) {
  PyMath py;
  return Ppf(py, p);
}

double LibraryVWin(double t, double eps) {
  PyMath py;
  return VWin(py, t, eps);
}
absl::StatusOr<double> LibraryWWin(double t, double eps) {
  PyMath py;
  const double w = WWin(py, t, eps);
  if (!py.ok()) return py.error();
  return w;
}
double LibraryVDraw(double t, double eps) {
  PyMath py;
  return VDraw(py, t, eps);
}
absl::StatusOr<double> LibraryWDraw(double t, double eps) {
  PyMath py;
  const double w = WDraw(py, t, eps);
  if (!py.ok()) return py.error();
  return w;
}

double DrawMargin(const TrueSkillEnv& env) {
  PyMath py;
  return CalcDrawMargin(py, env.draw_probability, env.beta);
}

absl::StatusOr<std::pair<Rating, Rating>> Rate1vs1(const TrueSkillEnv& env,
                                                   const Rating& winner,
                                                   const Rating& loser,
                                                   bool drawn) {
  if (absl::Status s = env.Validate(); !s.ok()) return s;
  if (absl::Status s = ValidateRating(winner, drawn ? "first" : "winner's");
      !s.ok()) {
    return s;
  }
  if (absl::Status s = ValidateRating(loser, drawn ? "second" : "loser's");
      !s.ok()) {
    return s;
  }
  PyMath py;
  return RunGraph(py, env, winner, loser, drawn);
}

double Quality1vs1(const TrueSkillEnv& env, const Rating& a, const Rating& b) {
  if (!ValidInputs(env, a, b)) return kNaN;
  PyMath py;
  const Rating ra = LibraryView(py, a);
  const Rating rb = LibraryView(py, b);
  // TrueSkill.quality with A = [[1], [-1]] (rotated: [[1, -1]]) and
  // V = diag(sigma_a ** 2, sigma_b ** 2); each 1x1 matrix product is
  // `0 + sum of products` in index order.
  const double beta2 = py.Pow(env.beta, 2.0, "quality");
  const double sa2 = py.Pow(ra.sigma, 2.0, "quality");
  const double sb2 = py.Pow(rb.sigma, 2.0, "quality");
  const double ata = beta2 * 1 + (-beta2) * -1;  // (beta**2 * A^T) * A
  const double atsa = sa2 * 1 + (-sb2) * -1;     // (A^T * V) * A
  const double start = ra.mu * 1 + rb.mu * -1;   // mean^T * A
  const double middle = ata + atsa;
  const double end = 1 * ra.mu + -1 * rb.mu;  // A^T * mean
  const double inverse = 1. / middle;
  const double e_arg = 1. * ((-0.5 * start) * inverse * end);
  const double s_arg = (1. * ata) / (1. * middle);
  const double q = py.Exp(e_arg, "quality") * py.Sqrt(s_arg, "quality");
  return py.ok() ? q : kNaN;
}

double WinProbability(const TrueSkillEnv& env, const Rating& a,
                      const Rating& b) {
  if (!ValidInputs(env, a, b)) return kNaN;
  PyMath py;
  const Rating ra = LibraryView(py, a);
  const Rating rb = LibraryView(py, b);
  // delta_mu = sum(r.mu for r in team1) - sum(r.mu for r in team2)
  const double delta_mu = (0. + ra.mu) - (0. + rb.mu);
  // sum_sigma = sum(r.sigma ** 2 for r in chain(team1, team2))
  const double sum_sigma = (0. + py.Pow(ra.sigma, 2.0, "win_probability")) +
                           py.Pow(rb.sigma, 2.0, "win_probability");
  const double denom =
      py.Sqrt(2 * (env.beta * env.beta) + sum_sigma, "win_probability");
  const double p = Cdf(py.Div(delta_mu - 0, denom, "win_probability"));
  return py.ok() ? p : kNaN;
}

double Expose(const TrueSkillEnv& env, const Rating& rating) {
  Rating r = rating;
  if (std::isfinite(rating.sigma) && rating.sigma > 0) {
    PyMath py;
    const Rating view = LibraryView(py, rating);
    if (py.ok()) r = view;
  }
  const double k = env.mu / env.sigma;
  return r.mu - k * r.sigma;
}

}  // namespace luxrl::league
