// Incomplete beta / F distribution, studentized range distribution, one-way ANOVA and Tukey HSD
// (see statistics.h). Tolerances were chosen against scipy 1.10 (tests/test_study.cpp).
#include "eval/statistics.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>

namespace llanim::eval::stats {

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kInf = std::numeric_limits<double>::infinity();

// Continued fraction of I_x(a, b) (Numerical Recipes' betacf, modified Lentz). It converges in
// O(sqrt(max(a, b))) terms for x < (a + 1) / (a + b + 2).
double beta_continued_fraction(double a, double b, double x) {
  constexpr int kMaxIter = 1000000;
  constexpr double kEps = 1e-16;
  constexpr double kTiny = 1e-300;
  const double qab = a + b, qap = a + 1.0, qam = a - 1.0;
  double c = 1.0;
  double d = 1.0 - qab * x / qap;
  if (std::fabs(d) < kTiny) d = kTiny;
  d = 1.0 / d;
  double h = d;
  for (int m = 1; m <= kMaxIter; ++m) {
    const double m2 = 2.0 * m;
    double aa = m * (b - m) * x / ((qam + m2) * (a + m2));  // even step
    d = 1.0 + aa * d;
    if (std::fabs(d) < kTiny) d = kTiny;
    c = 1.0 + aa / c;
    if (std::fabs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    h *= d * c;
    aa = -(a + m) * (qab + m) * x / ((a + m2) * (qap + m2));  // odd step
    d = 1.0 + aa * d;
    if (std::fabs(d) < kTiny) d = kTiny;
    c = 1.0 + aa / c;
    if (std::fabs(c) < kTiny) c = kTiny;
    d = 1.0 / d;
    const double del = d * c;
    h *= del;
    if (std::fabs(del - 1.0) < kEps) return h;
  }
  throw std::runtime_error("betainc: continued fraction did not converge (a=" + std::to_string(a) +
                           ", b=" + std::to_string(b) + ", x=" + std::to_string(x) + ")");
}

// Gauss-Legendre nodes and weights on [-1, 1] (Newton iteration on P_n, as NR's gauleg).
constexpr int kGaussPoints = 20;
struct GaussLegendre {
  std::array<double, kGaussPoints> x{}, w{};
  GaussLegendre() {
    const int n = kGaussPoints;
    for (int i = 0; i < (n + 1) / 2; ++i) {
      double z = std::cos(M_PI * (i + 0.75) / (n + 0.5));
      double pp = 0.0;
      for (int it = 0; it < 100; ++it) {
        double p1 = 1.0, p2 = 0.0;
        for (int j = 1; j <= n; ++j) {
          const double p3 = p2;
          p2 = p1;
          p1 = ((2.0 * j - 1.0) * z * p2 - (j - 1.0) * p3) / j;
        }
        pp = n * (z * p1 - p2) / (z * z - 1.0);
        const double z1 = z;
        z = z1 - p1 / pp;
        if (std::fabs(z - z1) < 1e-15) break;
      }
      x[i] = -z;
      x[n - 1 - i] = z;
      w[i] = w[n - 1 - i] = 2.0 / ((1.0 - z * z) * pp * pp);
    }
  }
};
const GaussLegendre& gauss_legendre() {
  static const GaussLegendre gl;
  return gl;
}

// The inner integral runs over z (the minimum of the k normals) in [kZLow, kZHigh]: outside,
// k phi(z) Q(z)^(k-1) is below 1e-19 for any k up to 10^6.
constexpr double kZLow = -10.0, kZHigh = 8.0;
constexpr int kZPanels = 12;

// phi(z), Q(z) and log Q(z) at the fixed inner nodes: they do not depend on r or k.
struct InnerNodes {
  std::array<double, kZPanels * kGaussPoints> z{}, weight_phi{}, q{}, log_q{};
  InnerNodes() {
    const auto& gl = gauss_legendre();
    const double h = (kZHigh - kZLow) / kZPanels;
    for (int p = 0; p < kZPanels; ++p) {
      const double mid = kZLow + (p + 0.5) * h;
      for (int i = 0; i < kGaussPoints; ++i) {
        const int n = p * kGaussPoints + i;
        z[n] = mid + 0.5 * h * gl.x[i];
        const double phi = std::exp(-0.5 * z[n] * z[n]) / std::sqrt(2.0 * M_PI);
        weight_phi[n] = 0.5 * h * gl.w[i] * phi;
        q[n] = 0.5 * std::erfc(z[n] / std::sqrt(2.0));
        log_q[n] = std::log(q[n]);
      }
    }
  }
};
const InnerNodes& inner_nodes() {
  static const InnerNodes nodes;
  return nodes;
}

// P(range of k standard normals > r).
double range_sf(double r, double k) {
  if (!(r > 0.0)) return 1.0;
  const auto& nd = inner_nodes();
  const double m = k - 1.0;
  double sum = 0.0;
  for (size_t n = 0; n < nd.z.size(); ++n) {
    // Q(z)^m - (Q(z) - Q(z + r))^m = Q(z)^m (1 - (1 - t)^m), t = Q(z + r) / Q(z).
    const double q_zr = 0.5 * std::erfc((nd.z[n] + r) / std::sqrt(2.0));
    const double t = std::min(1.0, q_zr / nd.q[n]);
    const double bracket = -std::expm1(m * std::log1p(-t));
    sum += nd.weight_phi[n] * std::exp(m * nd.log_q[n]) * bracket;
  }
  return std::clamp(k * sum, 0.0, 1.0);
}

// log of the density of S = sqrt(chi2_df / df) at s > 0.
double log_chi_density(double s, double df, double log_const) {
  return log_const + (df - 1.0) * std::log(s) - 0.5 * df * s * s;
}

template <class F>
double bisect(F f, double lo, double hi, int iters = 200) {
  for (int i = 0; i < iters && hi - lo > 1e-15 * std::max(1.0, hi); ++i) {
    const double mid = 0.5 * (lo + hi);
    (f(mid) ? hi : lo) = mid;
  }
  return 0.5 * (lo + hi);
}

void check_k_df(double k, double df, const char* fn) {
  if (!(k >= 2.0) || !(df >= 1.0) || !std::isfinite(k))
    throw std::invalid_argument(std::string(fn) + ": need k >= 2 and df >= 1, got k=" +
                                std::to_string(k) + ", df=" + std::to_string(df));
}

// Brent's method (zeroin) for a root of f in [a, b], f(a) f(b) <= 0.
template <class F>
double brent_root(F f, double a, double b, double tol) {
  double fa = f(a), fb = f(b);
  if (fa == 0.0) return a;
  if (fb == 0.0) return b;
  double c = a, fc = fa, d = b - a, e = d;
  for (int iter = 0; iter < 200; ++iter) {
    if ((fb > 0) == (fc > 0)) {
      c = a;
      fc = fa;
      d = e = b - a;
    }
    if (std::fabs(fc) < std::fabs(fb)) {
      a = b;
      b = c;
      c = a;
      fa = fb;
      fb = fc;
      fc = fa;
    }
    const double tol1 = 2.0 * std::numeric_limits<double>::epsilon() * std::fabs(b) + 0.5 * tol;
    const double xm = 0.5 * (c - b);
    if (std::fabs(xm) <= tol1 || fb == 0.0) return b;
    if (std::fabs(e) >= tol1 && std::fabs(fa) > std::fabs(fb)) {
      const double s = fb / fa;
      double p, q;
      if (a == c) {
        p = 2.0 * xm * s;
        q = 1.0 - s;
      } else {
        const double qq = fa / fc, r = fb / fc;
        p = s * (2.0 * xm * qq * (qq - r) - (b - a) * (r - 1.0));
        q = (qq - 1.0) * (r - 1.0) * (s - 1.0);
      }
      if (p > 0) q = -q;
      p = std::fabs(p);
      if (2.0 * p < std::min(3.0 * xm * q - std::fabs(tol1 * q), std::fabs(e * q))) {
        e = d;
        d = p / q;
      } else {
        d = xm;
        e = d;
      }
    } else {
      d = xm;
      e = d;
    }
    a = b;
    fa = fb;
    b += std::fabs(d) > tol1 ? d : (xm > 0 ? tol1 : -tol1);
    fb = f(b);
  }
  return b;
}

}  // namespace

double numpy_sum(const double* x, size_t n) {
  if (n < 8) {
    double r = 0.0;
    for (size_t i = 0; i < n; ++i) r += x[i];
    return r;
  }
  if (n <= 128) {
    double r[8];
    for (int j = 0; j < 8; ++j) r[j] = x[j];
    size_t i = 8;
    for (; i < n - n % 8; i += 8)
      for (int j = 0; j < 8; ++j) r[j] += x[i + j];
    double res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]));
    for (; i < n; ++i) res += x[i];
    return res;
  }
  size_t n2 = n / 2;
  n2 -= n2 % 8;
  return numpy_sum(x, n2) + numpy_sum(x + n2, n - n2);
}

double numpy_sum(const std::vector<double>& x) { return numpy_sum(x.data(), x.size()); }

double numpy_mean(const std::vector<double>& x) { return numpy_sum(x) / static_cast<double>(x.size()); }

double betainc(double a, double b, double x, double y) {
  if (!(a > 0.0) || !(b > 0.0) || !(x >= 0.0) || !(x <= 1.0))
    throw std::invalid_argument("betainc: need a, b > 0 and 0 <= x <= 1");
  if (y < 0.0) y = 1.0 - x;
  if (x == 0.0) return 0.0;
  if (y == 0.0) return 1.0;
  const double log_front =
      std::lgamma(a + b) - std::lgamma(a) - std::lgamma(b) + a * std::log(x) + b * std::log(y);
  const double front = std::exp(log_front);
  if (x < (a + 1.0) / (a + b + 2.0)) return front * beta_continued_fraction(a, b, x) / a;
  return 1.0 - front * beta_continued_fraction(b, a, y) / b;
}

double f_sf(double f, double d1, double d2) {
  if (!(d1 > 0.0) || !(d2 > 0.0)) throw std::invalid_argument("f_sf: degrees of freedom must be > 0");
  if (std::isnan(f)) return kNaN;
  if (f <= 0.0) return 1.0;
  if (std::isinf(f)) return 0.0;
  // P(F > f) = I_x(d2/2, d1/2), x = d2 / (d2 + d1 f); 1 - x is formed directly.
  const double den = d2 + d1 * f;
  return betainc(0.5 * d2, 0.5 * d1, d2 / den, d1 * f / den);
}

double studentized_range_sf(double q, double k, double df) {
  check_k_df(k, df, "studentized_range_sf");
  if (std::isnan(q)) return kNaN;
  if (q <= 0.0) return 1.0;
  if (std::isinf(q)) return 0.0;
  if (df >= 100000.0) return range_sf(q, k);

  // Integration range of s: where the chi density is within e^-45 of its peak ...
  const double log_const =
      0.5 * df * std::log(df) - std::lgamma(0.5 * df) - (0.5 * df - 1.0) * std::log(2.0);
  const double s_peak = df > 1.0 ? std::sqrt((df - 1.0) / df) : 0.0;
  const double log_floor =
      (df > 1.0 ? log_chi_density(s_peak, df, log_const) : log_const) - 45.0;
  const auto below = [&](double s) { return log_chi_density(s, df, log_const) < log_floor; };
  double s_hi = s_peak + 1.0;
  while (!below(s_hi)) s_hi *= 2.0;
  s_hi = bisect([&](double s) { return below(s); }, s_peak, s_hi);
  double s_lo = df > 1.0 ? bisect([&](double s) { return !below(s); }, 0.0, s_peak) : 0.0;
  // ... and, for large q, where P(R > q s) is not negligible: P(R > r) <= C(k,2) 2 Q(r/sqrt2)
  // is below 1e-30 beyond r_max.
  const double r_max = 2.0 * std::sqrt(70.0 + 2.0 * std::log(k)) + 1.0;
  s_hi = std::min(s_hi, r_max / q);
  if (s_hi <= s_lo) s_lo = 0.0;  // the whole tail lies below the bulk of the chi density

  // Panels of at most ~1.2 sd of the chi density and ~1 unit of r = q s (20 nodes each): the
  // quadrature error against scipy is below 1e-12 with this.
  const int panels = std::clamp(static_cast<int>(std::ceil((s_hi - s_lo) * q)), 16, 4000);
  const auto& gl = gauss_legendre();
  const double h = (s_hi - s_lo) / panels;
  double sum = 0.0;
  for (int p = 0; p < panels; ++p) {
    const double mid = s_lo + (p + 0.5) * h;
    for (int i = 0; i < kGaussPoints; ++i) {
      const double s = mid + 0.5 * h * gl.x[i];
      if (s <= 0.0) continue;
      sum += gl.w[i] * std::exp(log_chi_density(s, df, log_const)) * range_sf(q * s, k);
    }
  }
  return std::clamp(0.5 * h * sum, 0.0, 1.0);
}

double studentized_range_cdf(double q, double k, double df) {
  const double sf = studentized_range_sf(q, k, df);
  return std::isnan(sf) ? sf : 1.0 - sf;
}

double studentized_range_ppf(double p, double k, double df) {
  check_k_df(k, df, "studentized_range_ppf");
  if (!(p > 0.0) || !(p < 1.0)) throw std::invalid_argument("studentized_range_ppf: need 0 < p < 1");
  const double tail = 1.0 - p;
  const auto g = [&](double q) { return studentized_range_sf(q, k, df) - tail; };
  double hi = 4.0;
  while (g(hi) > 0.0) {
    hi *= 2.0;
    if (hi > 1e6) throw std::runtime_error("studentized_range_ppf: quantile out of range");
  }
  return brent_root(g, 0.0, hi, 1e-12);
}

AnovaResult one_way_anova(const std::vector<std::vector<double>>& groups) {
  const size_t k = groups.size();
  if (k < 2) throw std::invalid_argument("one-way ANOVA needs at least 2 groups");
  size_t n = 0;
  for (const auto& g : groups) {
    if (g.empty()) throw std::invalid_argument("one-way ANOVA: empty group");
    n += g.size();
  }
  if (n <= k) throw std::invalid_argument("one-way ANOVA needs more observations than groups");
  // The same sums, in the same order, as f_oneway: everything centred on the grand mean.
  std::vector<double> all;
  all.reserve(n);
  for (const auto& g : groups) all.insert(all.end(), g.begin(), g.end());
  const double offset = numpy_mean(all);
  bool all_const = true, all_same = true;
  for (const auto& g : groups)
    for (double x : g) {
      if (x != g[0]) all_const = false;
      if (x != all[0]) all_same = false;
    }
  std::vector<double> centred(n), squares(n);
  for (size_t i = 0; i < n; ++i) {
    centred[i] = all[i] - offset;
    squares[i] = centred[i] * centred[i];
  }
  const double sum_c = numpy_sum(centred);
  const double normalized_ss = sum_c * sum_c / static_cast<double>(n);
  const double ss_total = numpy_sum(squares) - normalized_ss;
  double ss_between = 0.0;
  size_t at = 0;
  for (const auto& g : groups) {
    const double s = numpy_sum(centred.data() + at, g.size());
    ss_between += s * s / static_cast<double>(g.size());
    at += g.size();
  }
  ss_between -= normalized_ss;
  const double ss_within = ss_total - ss_between;
  AnovaResult r;
  r.df_between = static_cast<int64_t>(k) - 1;
  r.df_within = static_cast<int64_t>(n - k);
  if (all_same) {
    r.f = r.p = kNaN;
  } else if (all_const) {
    r.f = kInf;
    r.p = 0.0;
  } else {
    r.f = (ss_between / r.df_between) / (ss_within / r.df_within);
    r.p = f_sf(r.f, static_cast<double>(r.df_between), static_cast<double>(r.df_within));
  }
  return r;
}

std::vector<TukeyPair> tukey_hsd(const std::vector<std::vector<double>>& groups, double confidence) {
  const size_t k = groups.size();
  if (k < 2) throw std::invalid_argument("Tukey HSD needs at least 2 groups");
  if (!(confidence > 0.0 && confidence < 1.0))
    throw std::invalid_argument("Tukey HSD: confidence must be in (0, 1)");
  // As tukey_hsd: np.mean per group, mse from np.var(ddof=1), Tukey-Kramer only when sizes differ.
  std::vector<double> means(k);
  size_t n = 0;
  double ss_within = 0.0;
  bool equal_sizes = true;
  for (size_t g = 0; g < k; ++g) {
    const auto& x = groups[g];
    if (x.size() < 2) throw std::invalid_argument("Tukey HSD needs at least 2 observations per group");
    if (x.size() != groups[0].size()) equal_sizes = false;
    means[g] = numpy_mean(x);
    std::vector<double> sq(x.size());
    for (size_t i = 0; i < x.size(); ++i) sq[i] = (x[i] - means[g]) * (x[i] - means[g]);
    const double var = numpy_sum(sq) / static_cast<double>(x.size() - 1);
    ss_within += var * static_cast<double>(x.size() - 1);
    n += x.size();
  }
  const double df = static_cast<double>(n - k);
  const double mse = ss_within / df;
  const double q_crit = studentized_range_ppf(confidence, static_cast<double>(k), df);
  std::vector<TukeyPair> out;
  for (size_t i = 0; i < k; ++i)
    for (size_t j = i + 1; j < k; ++j) {
      TukeyPair t;
      t.i = static_cast<int>(i);
      t.j = static_cast<int>(j);
      t.diff = means[i] - means[j];
      const double normalize = equal_sizes ? 2.0 / static_cast<double>(groups[0].size())
                                           : 1.0 / static_cast<double>(groups[j].size()) +
                                                 1.0 / static_cast<double>(groups[i].size());
      const double se = std::sqrt(normalize * mse / 2.0);
      t.p = studentized_range_sf(std::fabs(t.diff) / se, static_cast<double>(k), df);
      t.ci_low = t.diff - q_crit * se;
      t.ci_high = t.diff + q_crit * se;
      out.push_back(t);
    }
  return out;
}

}  // namespace llanim::eval::stats
