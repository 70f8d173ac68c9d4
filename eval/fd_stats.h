// FD_k and FD_g (Ng et al. 2024): Frechet distances between the distributions of per-frame
// vectors pooled over all frames of all clips, FD_k on joint velocities (frame differences of
// world positions, cm per frame: p[t+1] - p[t], F - 1 vectors per clip), FD_g on poses (world
// positions, cm, F vectors per clip). A vector holds the xyz of every selected joint
// (joint-major). Clips are summarised by exact moment statistics (count, mean, centred scatter)
// that pool without keeping the frames, so bootstrap resampling over clips is cheap.
//
// Joint sets (`evaluate.fd.joint_set`, `evaluate.train_fgd.joint_set`): `fgd` = the 56 joints of
// the official GENEA 2023 FGD (body_world, b_root, hips and knees, spine, shoulders, arms,
// wrists, all finger joints, neck, head); `all` = every joint of the skeleton, end sites
// included; `list` = the names given in `joints`.
#pragma once

#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/motion/skeleton.h"

namespace llanim::eval {

// Joint names of a joint set for `skeleton`. Error for an unknown set, an empty or unknown name
// (naming `what`, e.g. the config key).
std::vector<std::string> resolve_joint_set(const std::string& set, const std::vector<std::string>& listed,
                                           const motion::Skeleton& skeleton, const std::string& what);

// world (F, J, 3) -> (F, 3K) float64 positions of the joints `index` (K of them).
torch::Tensor pose_vectors(const torch::Tensor& world, const std::vector<int64_t>& index);
// world (F, J, 3) -> (F - 1, 3K) float64 frame differences.
torch::Tensor velocity_vectors(const torch::Tensor& world, const std::vector<int64_t>& index);

// Sample moments of (N, D) vectors: N, mean (D), centred scatter sum (x - mean)(x - mean)^T (D, D).
struct Moments {
  int64_t n = 0;
  torch::Tensor mean, scatter;  // float64
  static Moments of(const torch::Tensor& samples);
};
// Exact pooled moments of several sets (Chan et al.'s parallel combination). Error when empty.
Moments pool(const std::vector<const Moments*>& parts);
// Frechet distance of the Gaussians of two moment sets (covariance = scatter / (n - 1)).
// Error when a side has fewer than 2 samples.
double frechet_distance(const Moments& a, const Moments& b);

// The same distance computed faster, for bootstrap resamples: Tr sqrtm(S1 S2) as the sum of the
// square roots of the eigenvalues (eigvalsh, no vectors) of L^T S2 L with S1 = L L^T (Cholesky).
// Rounding moves each small eigenvalue's root by ~sqrt(eps * max eigenvalue), negligible for an
// interval. When S1 is singular, L = V sqrt(w) from its eigendecomposition instead.
double frechet_distance_fast(const torch::Tensor& mu1, const torch::Tensor& sigma1, const torch::Tensor& mu2,
                             const torch::Tensor& sigma2);
double frechet_distance_fast(const Moments& a, const Moments& b);

}  // namespace llanim::eval
