// The model's pose vector (pose.h): BVH channel values <-> root xyz + 6D rotation per joint with
// rotation channels, and pose -> local transforms for forward kinematics in training losses.
#include "core/motion/pose.h"

#include <cmath>
#include <map>

#include "core/motion/forward_kinematics.h"
#include "core/motion/rotations.h"
#include "core/util/error.h"

namespace llanim::motion {

namespace {

int position_axis(Channel c) {
  switch (c) {
    case Channel::Xposition: return 0;
    case Channel::Yposition: return 1;
    case Channel::Zposition: return 2;
    default: return -1;
  }
}

// Rotation joints grouped by Euler order: positions in layout.rotation_joints, and the joints'
// rotation channel indices (3 per joint, in channel order) for writing BVH values.
struct OrderGroup {
  std::vector<int64_t> slots, channels;
};

std::map<std::string, OrderGroup> group_by_order(const Skeleton& sk, const PoseLayout& layout) {
  std::map<std::string, OrderGroup> groups;
  for (size_t r = 0; r < layout.rotation_joints.size(); ++r) {
    const int j = layout.rotation_joints[r];
    OrderGroup& g = groups[sk.euler_order(j)];
    g.slots.push_back(static_cast<int64_t>(r));
    const Joint& jt = sk.joints[j];
    for (size_t n = 0; n < jt.channels.size(); ++n)
      if (is_rotation(jt.channels[n])) g.channels.push_back(jt.first_channel + static_cast<int64_t>(n));
  }
  return groups;
}

void check_pose(const torch::Tensor& pose, const PoseLayout& layout, const char* what) {
  if (!pose.is_floating_point() || pose.dim() < 1 || pose.size(-1) != layout.dim())
    throw Error(std::string(what) + ": expected a floating-point pose of shape (..., " +
                std::to_string(layout.dim()) + ") for this skeleton (3 + 6 x " +
                std::to_string(layout.rotation_joints.size()) + " rotation joints), got " +
                c10::str(pose.sizes()));
}

}  // namespace

PoseLayout PoseLayout::from(const Skeleton& skeleton) {
  if (skeleton.num_joints() == 0) throw Error("pose layout: the skeleton has no joints");
  PoseLayout layout;
  layout.root_joint = 0;  // file order: the ROOT comes first
  layout.rotation_joints = skeleton.rotation_joints();
  return layout;
}

torch::Tensor bvh_to_pose(const BvhMotion& motion) {
  const Skeleton& sk = motion.skeleton;
  const PoseLayout layout = PoseLayout::from(sk);
  const int64_t F = motion.num_frames, R = static_cast<int64_t>(layout.rotation_joints.size());
  const auto local_rot = bvh_local_transforms(motion).first;  // (F, J, 3, 3) float64
  const auto rot = local_rot.index_select(
      1, torch::tensor(std::vector<int64_t>(layout.rotation_joints.begin(), layout.rotation_joints.end())));
  // Root xyz: the root's position channel values (the offset is added back by the FK).
  auto root = torch::zeros({F, 3}, torch::kFloat64);
  const Joint& rj = sk.joints[layout.root_joint];
  auto acc = root.accessor<double, 2>();
  for (size_t n = 0; n < rj.channels.size(); ++n) {
    const int axis = position_axis(rj.channels[n]);
    if (axis < 0) continue;
    for (int64_t f = 0; f < F; ++f) acc[f][axis] = motion.frame(f)[rj.first_channel + n];
  }
  return torch::cat({root, matrix_to_6d(rot).reshape({F, 6 * R})}, 1).to(torch::kFloat32);
}

BvhMotion pose_to_bvh(const torch::Tensor& pose, const Skeleton& skeleton, double frame_time) {
  const PoseLayout layout = PoseLayout::from(skeleton);
  check_pose(pose, layout, "pose_to_bvh");
  if (pose.dim() != 2) throw Error("pose_to_bvh: expected pose (F, D), got " + c10::str(pose.sizes()));
  torch::NoGradGuard no_grad;
  const auto p = pose.detach().to(torch::kFloat64).contiguous();
  const int64_t F = p.size(0), R = static_cast<int64_t>(layout.rotation_joints.size());
  const int64_t C = skeleton.num_channels;
  const auto rot = sixd_to_matrix(p.narrow(1, 3, 6 * R).view({F, R, 6}));  // (F, R, 3, 3)
  auto values = torch::zeros({F, C}, torch::kFloat64);
  for (const auto& [order, g] : group_by_order(skeleton, layout)) {
    const int64_t n = static_cast<int64_t>(g.slots.size());
    const auto ang = matrix_to_euler(rot.index_select(1, torch::tensor(g.slots)), order) * (180.0 / M_PI);
    values.index_copy_(1, torch::tensor(g.channels), ang.reshape({F, n * 3}));
  }
  const Joint& rj = skeleton.joints[layout.root_joint];
  for (size_t n = 0; n < rj.channels.size(); ++n) {
    const int axis = position_axis(rj.channels[n]);
    if (axis >= 0) values.select(1, rj.first_channel + static_cast<int64_t>(n)).copy_(p.select(1, axis));
  }
  BvhMotion out;
  out.skeleton = skeleton;
  out.frame_time = frame_time;
  out.num_frames = F;
  out.values.assign(values.data_ptr<double>(), values.data_ptr<double>() + F * C);
  return out;
}

std::pair<torch::Tensor, torch::Tensor> pose_local_transforms(const torch::Tensor& pose,
                                                              const Skeleton& skeleton) {
  const PoseLayout layout = PoseLayout::from(skeleton);
  check_pose(pose, layout, "pose_local_transforms");
  const int64_t J = skeleton.num_joints(), R = static_cast<int64_t>(layout.rotation_joints.size());
  auto lead = pose.sizes().vec();
  lead.pop_back();
  auto six_shape = lead;
  six_shape.push_back(R);
  six_shape.push_back(6);
  const auto rot = sixd_to_matrix(pose.narrow(-1, 3, 6 * R).reshape(six_shape));  // (..., R, 3, 3)
  // Joints without rotation channels (end sites) read the identity appended at slot R; one
  // index_select keeps this a single differentiable op.
  auto eye_shape = lead;
  eye_shape.insert(eye_shape.end(), {1, 3, 3});
  const auto with_eye = torch::cat({rot, torch::eye(3, pose.options()).expand(eye_shape)}, -3);
  std::vector<int64_t> slot(J, R);
  for (int64_t r = 0; r < R; ++r) slot[layout.rotation_joints[r]] = r;
  const auto local_rot = with_eye.index_select(-3, torch::tensor(slot));
  // Translation: offsets, plus the pose's root xyz on the axes the root has position channels for
  // (the axes a BVH written from this pose can carry).
  const auto offsets = KinematicTree::from(skeleton).offsets.to(pose.scalar_type());
  auto mask = torch::zeros({J, 3}, pose.options());
  for (Channel c : skeleton.joints[layout.root_joint].channels)
    if (position_axis(c) >= 0) mask[layout.root_joint][position_axis(c)] = 1.0;
  const auto translation = offsets + mask * pose.narrow(-1, 0, 3).unsqueeze(-2);
  return {local_rot, translation};
}

}  // namespace llanim::motion
