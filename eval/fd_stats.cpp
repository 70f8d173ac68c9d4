// Per-frame motion vectors and pooled moment statistics for FD_k / FD_g (see fd_stats.h).
#include "eval/fd_stats.h"

#include <algorithm>
#include <limits>

#include "core/util/error.h"
#include "eval/fgd.h"
#include "eval/frechet.h"

namespace llanim::eval {

std::vector<std::string> resolve_joint_set(const std::string& set, const std::vector<std::string>& listed,
                                           const motion::Skeleton& skeleton, const std::string& what) {
  std::vector<std::string> names;
  if (set == "fgd") {
    for (const auto& j : genea2023_fgd_joints()) names.emplace_back(j.name);
  } else if (set == "all") {
    for (const auto& j : skeleton.joints) names.push_back(j.name);
  } else if (set == "list") {
    if (listed.empty()) throw Error(what + ": joint_set is 'list' but no joints are listed");
    names = listed;
  } else {
    throw Error(what + ": joint_set must be fgd, all or list, got '" + set + "'");
  }
  for (const auto& n : names)
    if (skeleton.find(n) < 0)
      throw Error(what + ": the skeleton (" + std::to_string(skeleton.num_joints()) + " joints) has no joint '" +
                  n + "'" + (set == "fgd" ? " (joint_set 'fgd' needs the GENEA 2023 skeleton; use 'all' or 'list')" : ""));
  return names;
}

torch::Tensor pose_vectors(const torch::Tensor& world, const std::vector<int64_t>& index) {
  if (world.dim() != 3 || world.size(2) != 3) throw Error("pose vectors: positions must be (F, J, 3)");
  const auto idx = torch::tensor(index, torch::kLong);
  return world.to(torch::kFloat64).index_select(1, idx).reshape({world.size(0), -1});
}

torch::Tensor velocity_vectors(const torch::Tensor& world, const std::vector<int64_t>& index) {
  const auto p = pose_vectors(world, index);
  if (p.size(0) < 2) return torch::empty({0, p.size(1)}, torch::kFloat64);
  return p.slice(0, 1) - p.slice(0, 0, p.size(0) - 1);
}

Moments Moments::of(const torch::Tensor& samples) {
  if (samples.dim() != 2) throw Error("moments: samples must be (N, D)");
  Moments m;
  const auto x = samples.to(torch::kFloat64);
  m.n = x.size(0);
  if (m.n == 0) {
    m.mean = torch::zeros({x.size(1)}, torch::kFloat64);
    m.scatter = torch::zeros({x.size(1), x.size(1)}, torch::kFloat64);
    return m;
  }
  m.mean = x.mean(0);
  const auto c = x - m.mean;
  m.scatter = torch::mm(c.transpose(0, 1), c);
  return m;
}

Moments pool(const std::vector<const Moments*>& parts) {
  if (parts.empty()) throw Error("moments: nothing to pool");
  Moments out;
  int64_t n = 0;
  torch::Tensor sum;
  for (const Moments* p : parts) {
    n += p->n;
    const auto s = p->mean * double(p->n);
    sum = sum.defined() ? sum + s : s;
  }
  out.n = n;
  out.mean = n > 0 ? sum / double(n) : torch::zeros_like(parts[0]->mean);
  out.scatter = torch::zeros_like(parts[0]->scatter);
  for (const Moments* p : parts) {
    if (p->n == 0) continue;
    const auto d = (p->mean - out.mean).unsqueeze(1);
    out.scatter += p->scatter + double(p->n) * torch::mm(d, d.transpose(0, 1));
  }
  return out;
}

double frechet_distance(const Moments& a, const Moments& b) {
  if (a.n < 2 || b.n < 2)
    throw Error("Frechet distance: need at least 2 samples per side, got " + std::to_string(a.n) + " and " +
                std::to_string(b.n));
  return frechet_distance(a.mean, a.scatter / double(a.n - 1), b.mean, b.scatter / double(b.n - 1));
}

double frechet_distance_fast(const torch::Tensor& mu1, const torch::Tensor& sigma1, const torch::Tensor& mu2,
                             const torch::Tensor& sigma2) {
  const auto s1 = 0.5 * (sigma1 + sigma1.transpose(0, 1)), s2 = 0.5 * (sigma2 + sigma2.transpose(0, 1));
  auto [L, info] = torch::linalg_cholesky_ex(s1);
  if (info.item<int64_t>() != 0) {
    // Singular S1 (e.g. two joints at one position): a factor L = V sqrt(w) from its eigenvectors,
    // eigenvalues within rounding of 0 (or negative) set to 0, as sqrtm_psd does.
    auto [w, v] = torch::linalg_eigh(s1);
    const double tol = double(w.numel()) * std::numeric_limits<double>::epsilon() * w.abs().max().item<double>();
    w = torch::where(w > tol, w, torch::zeros_like(w));
    L = v * w.sqrt().unsqueeze(0);
  }
  const auto m = torch::mm(torch::mm(L.transpose(0, 1), s2), L);
  const auto w = torch::linalg_eigvalsh(0.5 * (m + m.transpose(0, 1))).clamp_min(0.0);
  const auto diff = mu1 - mu2;
  const double fd = diff.dot(diff).item<double>() + s1.trace().item<double>() + s2.trace().item<double>() -
                    2.0 * w.sqrt().sum().item<double>();
  return std::max(fd, 0.0);
}

double frechet_distance_fast(const Moments& a, const Moments& b) {
  if (a.n < 2 || b.n < 2) throw Error("Frechet distance: need at least 2 samples per side");
  return frechet_distance_fast(a.mean, a.scatter / double(a.n - 1), b.mean, b.scatter / double(b.n - 1));
}

}  // namespace llanim::eval
