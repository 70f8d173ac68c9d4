// The model's pose vector: root translation followed by the 6D rotation of every joint with
// rotation channels, in file order: 3 + 83 * 6 = 501 values for GENEA 2023. And back to BVH
// channel values (Euler angles in each joint's own channel order, degrees).
#pragma once

#include <torch/torch.h>

#include "core/motion/bvh.h"

namespace llanim::motion {

// Layout of the pose vector for one skeleton.
struct PoseLayout {
  int root_joint = 0;                 // the joint whose position channels give root xyz
  std::vector<int> rotation_joints;   // Skeleton::rotation_joints()
  int64_t dim() const { return 3 + 6 * static_cast<int64_t>(rotation_joints.size()); }
  static PoseLayout from(const Skeleton& skeleton);
};

// BVH channel values -> pose vectors (F, dim) float32.
torch::Tensor bvh_to_pose(const BvhMotion& motion);
// pose: (F, dim) -> a BvhMotion on `skeleton`. Position channels of joints other than the root
// are not part of the pose and are written as 0.
BvhMotion pose_to_bvh(const torch::Tensor& pose, const Skeleton& skeleton, double frame_time = 1.0 / 30.0);

// Pose vectors -> local rotations (F, J, 3, 3) and translations (F, J, 3) for
// forward_kinematics (differentiable; end sites get identity rotations).
std::pair<torch::Tensor, torch::Tensor> pose_local_transforms(const torch::Tensor& pose,
                                                              const Skeleton& skeleton);

}  // namespace llanim::motion
