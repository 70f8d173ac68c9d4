// Statistics behind the user-study analysis (eval/study.h), written to match scipy 1.10:
// the regularised incomplete beta function and the F distribution's survival function
// (scipy.stats.f.sf), the studentized range distribution (scipy.stats.studentized_range),
// one-way ANOVA (scipy.stats.f_oneway) and Tukey's HSD with the Tukey-Kramer standard error for
// unequal group sizes (scipy.stats.tukey_hsd). No dependency on torch: plain doubles.
#pragma once

#include <cstddef>
#include <cstdint>
#include <vector>

namespace llanim::eval::stats {

// Regularised incomplete beta I_x(a, b), a, b > 0, 0 <= x <= 1, by the continued fraction of
// Numerical Recipes (modified Lentz), evaluated on the side of the symmetry
// I_x(a, b) = 1 - I_{1-x}(b, a) where it converges fast. `y` is 1 - x, passed separately so a
// caller that knows it exactly (e.g. the F distribution) loses nothing to the subtraction;
// y < 0 means "compute 1 - x". Throws std::invalid_argument on bad arguments and
// std::runtime_error if the fraction does not converge.
double betainc(double a, double b, double x, double y = -1.0);

// Survival function P(F > f) of the F distribution with (d1, d2) degrees of freedom, as
// scipy.stats.f.sf. Relative accuracy is kept for tiny p-values (no 1 - cdf cancellation).
double f_sf(double f, double d1, double d2);

// Studentized range distribution of k groups and df degrees of freedom (k >= 2, df >= 1):
// q = range of k standard normals / sqrt(chi2_df / df).
//   sf(q) = int_0^inf f_S(s) P(R_k > q s) ds,  f_S the density of S = sqrt(chi2_df / df),
//   P(R_k > r) = k int phi(z) [Q(z)^(k-1) - (Q(z) - Q(z + r))^(k-1)] dz  (Q = 1 - Phi),
// both by composite Gauss-Legendre quadrature; the bracket is rewritten as
// -Q(z)^(k-1) expm1((k-1) log1p(-Q(z+r)/Q(z))) so the tail is computed directly, not as 1 - cdf.
// For df >= 100000 the chi factor is dropped (infinite df), as scipy does.
double studentized_range_sf(double q, double k, double df);
double studentized_range_cdf(double q, double k, double df);
// Quantile: the q with cdf(q) = p, 0 < p < 1, by Brent's method on the cdf (to ~1e-12).
double studentized_range_ppf(double p, double k, double df);

// Sum and mean with numpy's pairwise summation (np.sum / np.mean on a contiguous float64 array:
// blocks of 8 accumulators up to 128 values, halves beyond), so means, and hence Tukey
// differences, are bit-identical to scipy's.
double numpy_sum(const double* x, std::size_t n);
double numpy_sum(const std::vector<double>& x);
double numpy_mean(const std::vector<double>& x);

struct AnovaResult {
  double f = 0.0;  // F statistic (inf when every group is constant but means differ; NaN when
                   // all observations are equal, as f_oneway)
  double p = 0.0;  // P(F_{df_between, df_within} > f)
  int64_t df_between = 0, df_within = 0;
};

// One-way ANOVA of groups (>= 2 groups, N - k >= 1), as scipy.stats.f_oneway.
// Throws std::invalid_argument otherwise.
AnovaResult one_way_anova(const std::vector<std::vector<double>>& groups);

struct TukeyPair {
  int i = 0, j = 0;   // group indices, i < j
  double diff = 0.0;  // mean(group i) - mean(group j)
  double p = 0.0;     // studentized_range_sf(|diff| / se, k, N - k)
  double ci_low = 0.0, ci_high = 0.0;  // diff -/+ ppf(confidence, k, N - k) * se
};

// Tukey HSD for every pair i < j, as scipy.stats.tukey_hsd (+ confidence_interval):
// mse = sum_g (n_g - 1) var_g / (N - k), se = sqrt(mse (1/n_i + 1/n_j) / 2) (Tukey-Kramer).
// Needs >= 2 groups of >= 2 observations each; throws std::invalid_argument otherwise.
std::vector<TukeyPair> tukey_hsd(const std::vector<std::vector<double>>& groups,
                                 double confidence = 0.95);

}  // namespace llanim::eval::stats
