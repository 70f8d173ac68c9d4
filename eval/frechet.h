// Frechet distance between two Gaussians, the distance behind FGD, FD_k and FD_g:
//   |mu1 - mu2|^2 + Tr(S1 + S2 - 2 sqrtm(S1 S2)),
// computed in float64 without a non-symmetric matrix square root: Tr sqrtm(S1 S2) equals
// Tr sqrtm(sqrt(S1) S2 sqrt(S1)), the sum of the singular values of sqrt(S1) sqrt(S2), so only
// symmetric eigendecompositions (torch::linalg_eigh; eigenvalues within rounding of 0, or
// negative, set to 0) and an SVD are needed. This stays finite and accurate for singular
// covariances (fewer samples than dimensions), where scipy's sqrtm may warn or lose accuracy.
#pragma once

#include <torch/torch.h>

namespace llanim::eval {

struct GaussianStats {
  torch::Tensor mean;        // (D) float64
  torch::Tensor covariance;  // (D, D) float64, normalised by N-1 (numpy.cov's default)
};

// samples: (N, D), N >= 2 -> mean and covariance.
GaussianStats gaussian_stats(const torch::Tensor& samples);

// Symmetric PSD square root V diag(sqrt(w')) V^T of a symmetric matrix (D, D), where w' is w
// with eigenvalues <= D eps max|w| (rounding noise, negatives included) set to 0.
torch::Tensor sqrtm_psd(const torch::Tensor& symmetric);

// mu: (D), sigma: (D, D) symmetric PSD. The result is clamped at 0 (it is a squared
// Wasserstein-2 distance; rounding can make an exact 0 come out as -1e-13).
double frechet_distance(const torch::Tensor& mu1, const torch::Tensor& sigma1,
                        const torch::Tensor& mu2, const torch::Tensor& sigma2);

// Frechet distance of the Gaussians fitted to two sample sets x (N, D) and y (M, D), N, M >= 2.
// When a set has fewer samples than dimensions, it works on the centred samples instead of
// D x D covariances (exact, and cheap for e.g. 36 chunks of 5040 values): with
// S1 = A^T A / (N-1), S2 = B^T B / (M-1), Tr sqrtm(S1 S2) is the nuclear norm of
// B A^T / sqrt((N-1)(M-1)).
double frechet_distance(const torch::Tensor& x, const torch::Tensor& y);

}  // namespace llanim::eval
