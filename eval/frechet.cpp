// Frechet distance of Gaussians with symmetric-only matrix square roots (see frechet.h).
#include "eval/frechet.h"

#include <algorithm>
#include <limits>
#include <sstream>

#include "core/util/error.h"

namespace llanim::eval {

namespace {

void check_samples(const torch::Tensor& x, const char* name) {
  if (x.dim() != 2 || x.size(0) < 2) {
    std::ostringstream os;
    os << "frechet_distance: " << name << " must be (N, D) with N >= 2 samples, got " << x.sizes();
    throw Error(os.str());
  }
}

torch::Tensor symmetrize(const torch::Tensor& m) { return 0.5 * (m + m.transpose(0, 1)); }

}  // namespace

GaussianStats gaussian_stats(const torch::Tensor& samples) {
  check_samples(samples, "samples");
  const auto x = samples.to(torch::kFloat64);
  const auto mean = x.mean(0);
  const auto centred = x - mean;
  const auto cov = torch::mm(centred.transpose(0, 1), centred) / double(x.size(0) - 1);
  return {mean, symmetrize(cov)};
}

torch::Tensor sqrtm_psd(const torch::Tensor& symmetric) {
  auto [w, v] = torch::linalg_eigh(symmetrize(symmetric.to(torch::kFloat64)));
  // Eigenvalues within rounding of 0 (|w| <= D eps max|w|) are 0: their square roots (of order
  // sqrt(eps)) would otherwise add noise to every rank-deficient covariance.
  const double tol = double(w.numel()) * std::numeric_limits<double>::epsilon() *
                     (w.numel() ? w.abs().max().item<double>() : 0.0);
  w = torch::where(w > tol, w, torch::zeros_like(w));
  return torch::mm(v * w.sqrt().unsqueeze(0), v.transpose(0, 1));
}

double frechet_distance(const torch::Tensor& mu1, const torch::Tensor& sigma1,
                        const torch::Tensor& mu2, const torch::Tensor& sigma2) {
  const int64_t d = mu1.numel();
  if (mu1.dim() != 1 || mu2.sizes() != mu1.sizes() || sigma1.sizes() != torch::IntArrayRef{d, d} ||
      sigma2.sizes() != sigma1.sizes()) {
    std::ostringstream os;
    os << "frechet_distance: shapes mu1 " << mu1.sizes() << ", sigma1 " << sigma1.sizes()
       << ", mu2 " << mu2.sizes() << ", sigma2 " << sigma2.sizes() << " do not agree";
    throw Error(os.str());
  }
  const auto s1 = symmetrize(sigma1.to(torch::kFloat64));
  const auto s2 = symmetrize(sigma2.to(torch::kFloat64));
  const auto diff = mu1.to(torch::kFloat64) - mu2.to(torch::kFloat64);
  // Tr sqrtm(S1 S2) = Tr sqrtm(R1 S2 R1) with R = sqrtm(S): the eigenvalues of R1 S2 R1 =
  // (R1 R2)(R1 R2)^T are the squared singular values of R1 R2, so the trace is the nuclear norm
  // of R1 R2. Taking singular values rather than eigenvalues of R1 S2 R1 avoids squaring the
  // condition number (whose rounding would add sqrt(eps) noise per dimension).
  const auto r1 = sqrtm_psd(s1), r2 = sqrtm_psd(s2);
  const double tr_covmean = torch::linalg_svdvals(torch::mm(r1, r2)).sum().item<double>();
  const double fd = diff.dot(diff).item<double>() + s1.trace().item<double>() +
                    s2.trace().item<double>() - 2.0 * tr_covmean;
  return std::max(fd, 0.0);
}

double frechet_distance(const torch::Tensor& x, const torch::Tensor& y) {
  check_samples(x, "x");
  check_samples(y, "y");
  if (x.size(1) != y.size(1)) {
    std::ostringstream os;
    os << "frechet_distance: sample sets of " << x.size(1) << " and " << y.size(1)
       << " dimensions";
    throw Error(os.str());
  }
  const int64_t n = x.size(0), m = y.size(0), d = x.size(1);
  if (std::min(n, m) >= d) {
    const auto a = gaussian_stats(x), b = gaussian_stats(y);
    return frechet_distance(a.mean, a.covariance, b.mean, b.covariance);
  }
  // Low-rank path on the centred samples A (N, D), B (M, D).
  const auto xd = x.to(torch::kFloat64), yd = y.to(torch::kFloat64);
  const auto mu1 = xd.mean(0), mu2 = yd.mean(0);
  const auto a = xd - mu1, b = yd - mu2;
  const auto diff = mu1 - mu2;
  const double tr1 = (a * a).sum().item<double>() / double(n - 1);
  const double tr2 = (b * b).sum().item<double>() / double(m - 1);
  const auto c = torch::mm(b, a.transpose(0, 1)) / std::sqrt(double(n - 1) * double(m - 1));
  const double tr_covmean = torch::linalg_svdvals(c).sum().item<double>();
  const double fd = diff.dot(diff).item<double>() + tr1 + tr2 - 2.0 * tr_covmean;
  return std::max(fd, 0.0);
}

}  // namespace llanim::eval
