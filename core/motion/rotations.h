// Batched rotation conversions on tensors: Euler angles in any of the six axis orders <->
// rotation matrices <-> the 6D representation of Zhou et al. 2019.
//
// Conventions (column vectors, v_parent = R v_child, as BVH): for Euler order "ZXY" with
// angles (a, b, c) given in that order, R = Rz(a) * Rx(b) * Ry(c). Angles are radians.
// 6D = the first two columns of R, concatenated: (R[:,0], R[:,1]) -> 6 numbers.
#pragma once

#include <string>

#include <torch/torch.h>

namespace llanim::motion {

// Rx, Ry, Rz about one axis. angle: (...) -> (..., 3, 3).
torch::Tensor axis_rotation(char axis, const torch::Tensor& angle);

// angles: (..., 3) in the order named by `order` (one of XYZ XZY YXZ YZX ZXY ZYX)
// -> (..., 3, 3).
torch::Tensor euler_to_matrix(const torch::Tensor& angles, const std::string& order);

// R: (..., 3, 3) -> angles (..., 3) in `order`, such that euler_to_matrix(result, order) == R.
// The middle angle lies in [-pi/2, pi/2]; at gimbal lock the first angle takes the whole twist.
torch::Tensor matrix_to_euler(const torch::Tensor& R, const std::string& order);

// R: (..., 3, 3) -> (..., 6).
torch::Tensor matrix_to_6d(const torch::Tensor& R);
// x: (..., 6) -> (..., 3, 3) by Gram-Schmidt: b1 = a1/|a1|, b2 = normalised (a2 - (b1.a2) b1),
// b3 = b1 x b2. Differentiable; exact inverse of matrix_to_6d on rotation matrices.
torch::Tensor sixd_to_matrix(const torch::Tensor& x);

}  // namespace llanim::motion
