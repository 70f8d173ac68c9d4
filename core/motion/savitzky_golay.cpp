// Savitzky-Golay smoothing along time (savitzky_golay.h), equal to
// scipy.signal.savgol_filter(x, window, order, axis=0) with its default mode='interp'.
//
// Every output sample is a fixed linear combination of `window` input samples: the value at
// offset u (-h..h, h = window/2) of the least-squares polynomial through that window. Interior
// samples use u = 0 (the convolution coefficients); the first h samples use the first window
// with u = -h..-1 and the last h the last window with u = 1..h, which is what scipy's
// _fit_edges_polyfit does. The weights are computed once per call in long double on centred
// abscissae, so they agree with scipy's to ~1e-15.
#include "core/motion/savitzky_golay.h"

#include <cmath>
#include <vector>

#include "core/util/error.h"

namespace llanim::motion {

namespace {

// Weights W (n_eval x n) such that W y gives the order-`order` least-squares polynomial through
// samples y at abscissae t_m = m - (n-1)/2 (m = 0..n-1), evaluated at the abscissae `eval`.
torch::Tensor fit_weights(int n, int order, const std::vector<long double>& eval) {
  const int P = order + 1;
  std::vector<long double> t(n);
  for (int m = 0; m < n; ++m) t[m] = m - (n - 1) / 2.0L;
  // Normal equations (A^T A) X = A^T with A[m][p] = t_m^p, solved by Gauss-Jordan elimination
  // with partial pivoting; centred abscissae keep A^T A well conditioned for small windows.
  std::vector<std::vector<long double>> M(P, std::vector<long double>(P + n, 0.0L));
  for (int p = 0; p < P; ++p) {
    for (int q = 0; q < P; ++q) {
      long double s = 0;
      for (int m = 0; m < n; ++m) s += std::pow(t[m], p + q);
      M[p][q] = s;
    }
    for (int m = 0; m < n; ++m) M[p][P + m] = std::pow(t[m], p);
  }
  for (int c = 0; c < P; ++c) {
    int piv = c;
    for (int r = c + 1; r < P; ++r)
      if (std::fabs(M[r][c]) > std::fabs(M[piv][c])) piv = r;
    std::swap(M[c], M[piv]);
    const long double d = M[c][c];
    for (auto& v : M[c]) v /= d;
    for (int r = 0; r < P; ++r) {
      if (r == c || M[r][c] == 0) continue;
      const long double f = M[r][c];
      for (int k = 0; k < P + n; ++k) M[r][k] -= f * M[c][k];
    }
  }
  auto W = torch::zeros({static_cast<int64_t>(eval.size()), n}, torch::kFloat64);
  auto w = W.accessor<double, 2>();
  for (size_t e = 0; e < eval.size(); ++e)
    for (int m = 0; m < n; ++m) {
      long double s = 0, u = 1;
      for (int p = 0; p < P; ++p, u *= eval[e]) s += u * M[p][P + m];
      w[e][m] = static_cast<double>(s);
    }
  return W;
}

}  // namespace

SavitzkyGolay::SavitzkyGolay(int window, int order) : window_(window), order_(order) {
  if (window < 1 || window % 2 == 0)
    throw Error("Savitzky-Golay: window must be a positive odd number, got " + std::to_string(window));
  if (order < 0 || order >= window)
    throw Error("Savitzky-Golay: order must be >= 0 and less than the window (" +
                std::to_string(window) + "), got " + std::to_string(order));
}

torch::Tensor SavitzkyGolay::operator()(const torch::Tensor& x) const {
  if (!x.is_floating_point() || x.dim() < 1)
    throw Error("Savitzky-Golay: expected a floating-point tensor (T, D), got " + c10::str(x.sizes()));
  const int64_t T = x.size(0);
  if (x.numel() == 0) return x.clone();
  const auto x2 = x.to(torch::kFloat64).reshape({T, -1});  // (T, D)
  torch::Tensor y;
  if (T < window_) {
    // Deviation from scipy (which raises): one polynomial through the whole sequence.
    const int n = static_cast<int>(T), order = std::min<int>(order_, n - 1);
    std::vector<long double> eval(n);
    for (int m = 0; m < n; ++m) eval[m] = m - (n - 1) / 2.0L;
    y = torch::matmul(fit_weights(n, order, eval), x2);
  } else {
    const int h = window_ / 2;
    std::vector<long double> eval;
    for (int u = -h; u <= h; ++u) eval.push_back(u);
    const auto W = fit_weights(window_, order_, eval);  // (window, window): rows u = -h..h
    // Interior: y[t] = sum_m W[h][m] x[t - h + m]; unfold gives (T - window + 1, D, window).
    const auto interior = torch::matmul(x2.unfold(0, window_, 1), W[h]);
    const auto head = torch::matmul(W.narrow(0, 0, h), x2.narrow(0, 0, window_));
    const auto tail = torch::matmul(W.narrow(0, h + 1, h), x2.narrow(0, T - window_, window_));
    y = torch::cat({head, interior, tail}, 0);
  }
  return y.reshape(x.sizes()).to(x.scalar_type());
}

}  // namespace llanim::motion
