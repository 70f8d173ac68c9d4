// Batched rotation conversions (rotations.h): axis rotations, Euler angles in the six
// Tait-Bryan orders <-> matrices, matrices <-> the 6D representation of Zhou et al. 2019.
// Everything is vectorised over leading dims and keeps the input's floating dtype.
#include "core/motion/rotations.h"

#include <array>
#include <cmath>
#include <limits>

#include "core/util/error.h"

namespace llanim::motion {

namespace {

int axis_index(char axis) {
  switch (axis) {
    case 'X': case 'x': return 0;
    case 'Y': case 'y': return 1;
    case 'Z': case 'z': return 2;
  }
  throw Error(std::string("rotation axis must be X, Y or Z, got '") + axis + "'");
}

// Axis indices (i, j, k) of an order "IJK", all distinct; sign = +1 when (i, j, k) is a cyclic
// permutation of (0, 1, 2), else -1 (the sign of the sine terms in the closed forms below).
struct Order {
  int i, j, k;
  double sign;
};

Order parse_order(const std::string& order) {
  if (order.size() != 3) throw Error("Euler order must have 3 axes (XYZ XZY YXZ YZX ZXY ZYX), got '" + order + "'");
  Order o{axis_index(order[0]), axis_index(order[1]), axis_index(order[2]), 1.0};
  if (o.i == o.j || o.j == o.k || o.i == o.k)
    throw Error("Euler order must name three different axes (XYZ XZY YXZ YZX ZXY ZYX), got '" + order + "'");
  o.sign = ((o.j - o.i + 3) % 3 == 1) ? 1.0 : -1.0;
  return o;
}

void check_float(const torch::Tensor& t, const char* what) {
  if (!t.is_floating_point())
    throw Error(std::string(what) + ": expected a floating-point tensor, got " +
                std::string(c10::toString(t.scalar_type())));
}

void check_matrix(const torch::Tensor& R, const char* what) {
  check_float(R, what);
  if (R.dim() < 2 || R.size(-1) != 3 || R.size(-2) != 3)
    throw Error(std::string(what) + ": expected shape (..., 3, 3), got " + c10::str(R.sizes()));
}

// Entry R[..., r, c].
torch::Tensor at(const torch::Tensor& R, int r, int c) { return R.select(-2, r).select(-1, c); }

}  // namespace

torch::Tensor axis_rotation(char axis, const torch::Tensor& angle) {
  check_float(angle, "axis_rotation");
  const int a = axis_index(axis);
  const auto c = angle.cos(), s = angle.sin();
  const auto one = torch::ones_like(angle), zero = torch::zeros_like(angle);
  std::array<torch::Tensor, 9> m;
  if (a == 0) m = {one, zero, zero, zero, c, -s, zero, s, c};
  else if (a == 1) m = {c, zero, s, zero, one, zero, -s, zero, c};
  else m = {c, -s, zero, s, c, zero, zero, zero, one};
  auto sizes = angle.sizes().vec();
  sizes.push_back(3);
  sizes.push_back(3);
  return torch::stack(std::vector<torch::Tensor>(m.begin(), m.end()), -1).reshape(sizes);
}

// R = R_i(a) R_j(b) R_k(c), kept as nine component tensors of shape (...): right-multiplying
// by an axis rotation only mixes two columns, and small contiguous components keep large
// batches cheap (no (..., 3, 3, 3) temporaries, no strided 3x3 views).
torch::Tensor euler_to_matrix(const torch::Tensor& angles, const std::string& order) {
  check_float(angles, "euler_to_matrix");
  if (angles.dim() < 1 || angles.size(-1) != 3)
    throw Error("euler_to_matrix: expected angles of shape (..., 3), got " + c10::str(angles.sizes()));
  parse_order(order);
  const auto cos = angles.cos(), sin = angles.sin();
  std::array<torch::Tensor, 3> c, s;
  for (int n = 0; n < 3; ++n) {
    c[n] = cos.select(-1, n).contiguous();
    s[n] = sin.select(-1, n).contiguous();
  }
  // Axis a rotation: R_a[a][a] = 1, R_a[p][p] = R_a[q][q] = cos, R_a[q][p] = sin,
  // R_a[p][q] = -sin, with p, q the other two axes in cyclic order.
  std::array<std::array<torch::Tensor, 3>, 3> M;
  {
    const int a = axis_index(order[0]), p = (a + 1) % 3, q = (a + 2) % 3;
    const auto zero = torch::zeros_like(c[0]);
    for (auto& row : M) row.fill(zero);
    M[a][a] = torch::ones_like(c[0]);
    M[p][p] = c[0];
    M[q][q] = c[0];
    M[q][p] = s[0];
    M[p][q] = -s[0];
  }
  for (int n = 1; n < 3; ++n) {
    const int a = axis_index(order[n]), p = (a + 1) % 3, q = (a + 2) % 3;
    for (auto& row : M) {
      auto mp = c[n] * row[p] + s[n] * row[q];
      auto mq = c[n] * row[q] - s[n] * row[p];
      row[p] = std::move(mp);
      row[q] = std::move(mq);
    }
  }
  std::vector<torch::Tensor> entries;
  for (const auto& row : M) entries.insert(entries.end(), row.begin(), row.end());
  auto sizes = angles.sizes().vec();
  sizes.back() = 3;
  sizes.push_back(3);
  return torch::stack(entries, -1).view(sizes);
}

// For R = R_i(a) R_j(b) R_k(c):
//   R[i][k] = sign sin b,  R[j][k] = -sign sin a cos b,  R[k][k] = cos a cos b,
//   R[i][j] = -sign cos b sin c,  R[i][i] = cos b cos c.
// b = atan2(sign R[i][k], hypot(R[i][i], R[i][j])) needs no clamped asin and stays in
// [-pi/2, pi/2] even for slightly non-orthonormal input. a comes from row/column entries that
// all scale with cos b; at gimbal lock (cos b ~ 0) they are noise, so a is then taken from the
// c = 0 closed form (R = R_i(a) R_j(b): a = atan2(sign R[k][j], R[j][j])) and takes the whole
// twist. c is not read from its own cos-b-scaled entries but from R_i(a)^T R = R_j(b) R_k(c),
// whose row j is R_k(c)'s row j: this makes c consistent with whatever a was chosen, so the
// reconstruction is accurate to rounding everywhere, at and near the lock included.
torch::Tensor matrix_to_euler(const torch::Tensor& R, const std::string& order) {
  check_matrix(R, "matrix_to_euler");
  const Order o = parse_order(order);
  const int i = o.i, j = o.j, k = o.k;
  const double sg = o.sign;
  const auto cb = torch::hypot(at(R, i, i), at(R, i, j));
  const auto b = torch::atan2(sg * at(R, i, k), cb);
  // Lock threshold. Away from it a_free is exact up to an error ~eps/cos b that c absorbs, so the
  // reconstruction stays exact; the c = 0 form instead costs ~cos b, so it is used only where
  // cos b is at rounding level (about 100 ulp).
  const double eps = R.scalar_type() == torch::kFloat64 ? 1e-14 : R.scalar_type() == torch::kFloat32 ? 1e-5 : 1e-2;
  const auto a_free = torch::atan2(-sg * at(R, j, k), at(R, k, k));
  const auto a_lock = torch::atan2(sg * at(R, k, j), at(R, j, j));
  const auto a = torch::where(cb > eps, a_free, a_lock);
  const auto ca = a.cos(), sa = a.sin();
  // Row j of R_i(a)^T R = cos a * R[j] + sign sin a * R[k]; R_k(c)[j][j] = cos c,
  // R_k(c)[j][i] = sign sin c.
  const auto rji = ca * at(R, j, i) + sg * sa * at(R, k, i);
  const auto rjj = ca * at(R, j, j) + sg * sa * at(R, k, j);
  const auto c = torch::atan2(sg * rji, rjj);
  return torch::stack({a, b, c}, -1);
}

torch::Tensor matrix_to_6d(const torch::Tensor& R) {
  check_matrix(R, "matrix_to_6d");
  return torch::cat({R.select(-1, 0), R.select(-1, 1)}, -1);
}

torch::Tensor sixd_to_matrix(const torch::Tensor& x) {
  check_float(x, "sixd_to_matrix");
  if (x.dim() < 1 || x.size(-1) != 6)
    throw Error("sixd_to_matrix: expected shape (..., 6), got " + c10::str(x.sizes()));
  // Clamping the squared norm (not the norm) keeps the gradient finite at zero vectors:
  // sqrt' is evaluated at eps^2, and the clamp passes zero gradient below it.
  constexpr double eps = 1e-8;
  const auto normalise = [&](const torch::Tensor& v) {
    return v / (v * v).sum(-1, true).clamp_min(eps * eps).sqrt();
  };
  const auto a1 = x.narrow(-1, 0, 3), a2 = x.narrow(-1, 3, 3);
  const auto b1 = normalise(a1);
  const auto b2 = normalise(a2 - (b1 * a2).sum(-1, true) * b1);
  const auto c = [](const torch::Tensor& v, int n) { return v.select(-1, n); };
  const auto b3 = torch::stack({c(b1, 1) * c(b2, 2) - c(b1, 2) * c(b2, 1),
                                c(b1, 2) * c(b2, 0) - c(b1, 0) * c(b2, 2),
                                c(b1, 0) * c(b2, 1) - c(b1, 1) * c(b2, 0)},
                               -1);
  return torch::stack({b1, b2, b3}, -1);  // columns
}

}  // namespace llanim::motion
