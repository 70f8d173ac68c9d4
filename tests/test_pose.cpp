// The pose vector (core/motion/pose.h): layout, BVH -> pose -> BVH up to Euler equivalence,
// and forward kinematics from pose_local_transforms against the BVH's own world positions.
#include <cmath>

#include "core/motion/bvh.h"
#include "core/motion/forward_kinematics.h"
#include "core/motion/pose.h"
#include "core/motion/rotations.h"
#include "core/util/error.h"
#include "tests/test_motion.h"
#include "tests/test_util.h"

namespace llanim::motion {
namespace {

using C = Channel;

using testing::joint;

// Mixed Euler orders, an end site in the middle of the file, a non-root position channel.
Skeleton test_skeleton() {
  Skeleton s;
  s.joints = {
      joint("hips", -1, {0, 90, 0}, {C::Xposition, C::Yposition, C::Zposition, C::Zrotation, C::Xrotation, C::Yrotation}),
      joint("spine", 0, {0, 10, -2}, {C::Zrotation, C::Xrotation, C::Yrotation}),
      joint("spine_End", 1, {0, 5, 0}, {}),
      joint("leg", 0, {8, -3, 0}, {C::Yrotation, C::Xrotation, C::Zrotation}),
      joint("knee", 3, {0, -40, 1}, {C::Xrotation, C::Zposition, C::Zrotation, C::Yrotation}),
      joint("foot", 4, {0, -40, 0}, {C::Xrotation, C::Yrotation, C::Zrotation}),
      joint("foot_End", 5, {0, 0, 10}, {}),
  };
  s.index_channels();
  return s;
}

BvhMotion random_motion(const Skeleton& s, int64_t frames, uint64_t seed, bool zero_non_root_positions) {
  return testing::uniform_random_motion(s, frames, seed, zero_non_root_positions);
}

TEST(Pose, Layout) {
  const Skeleton s = test_skeleton();
  const auto layout = PoseLayout::from(s);
  EXPECT_EQ(layout.root_joint, 0);
  EXPECT_EQ(layout.rotation_joints, (std::vector<int>{0, 1, 3, 4, 5}));
  EXPECT_EQ(layout.dim(), 3 + 6 * 5);
  const auto pose = bvh_to_pose(random_motion(s, 7, 1, false));
  EXPECT_EQ(pose.sizes(), (std::vector<int64_t>{7, 33}));
  EXPECT_EQ(pose.scalar_type(), torch::kFloat32);
}

TEST(Pose, ValuesFollowTheLayout) {
  const Skeleton s = test_skeleton();
  const BvhMotion m = random_motion(s, 4, 2, false);
  const auto pose = bvh_to_pose(m);
  const auto rot = bvh_local_transforms(m).first;
  for (int64_t f = 0; f < 4; ++f) {
    // Root xyz: the root's position channel values (not offset-added).
    EXPECT_TENSOR_NEAR(pose[f].narrow(0, 0, 3), torch::tensor({m.frame(f)[0], m.frame(f)[1], m.frame(f)[2]}), 1e-4);
    // Slot 2 is the third rotation joint (leg, index 3): its 6D.
    EXPECT_TENSOR_NEAR(pose[f].narrow(0, 3 + 6 * 2, 6), matrix_to_6d(rot[f][3]), 1e-6);
  }
}

TEST(Pose, BvhPoseBvhRoundTrip) {
  const Skeleton s = test_skeleton();
  const BvhMotion m = random_motion(s, 50, 3, true);
  const BvhMotion back = pose_to_bvh(bvh_to_pose(m), s, 0.05);
  EXPECT_EQ(back.num_frames, 50);
  EXPECT_DOUBLE_EQ(back.frame_time, 0.05);
  EXPECT_TRUE(back.skeleton.same_as(s));
  ASSERT_EQ(back.values.size(), m.values.size());
  // Euler angles may differ (equivalent triples), the rotations may not; the float32 pose
  // limits the agreement.
  const auto [r0, t0] = bvh_local_transforms(m);
  const auto [r1, t1] = bvh_local_transforms(back);
  EXPECT_TENSOR_NEAR(r1, r0, 1e-6);
  EXPECT_TENSOR_NEAR(t1, t0, 1e-4);  // root position (float32 of values up to 180)
  // Written angles are in degrees, within the principal range.
  for (double v : back.values) EXPECT_LE(std::abs(v), 180.0 + 1e-9);
  // A second round trip from the written values is stable.
  const auto pose1 = bvh_to_pose(back);
  EXPECT_TENSOR_NEAR(bvh_to_pose(pose_to_bvh(pose1, s)), pose1, 1e-6);
}

TEST(Pose, NonRootPositionsAreWrittenAsZero) {
  const Skeleton s = test_skeleton();
  const BvhMotion back = pose_to_bvh(bvh_to_pose(random_motion(s, 3, 4, false)), s);
  const int zpos = s.joints[4].first_channel + 1;  // knee's Zposition
  for (int64_t f = 0; f < 3; ++f) EXPECT_EQ(back.frame(f)[zpos], 0.0);
}

TEST(Pose, ForwardKinematicsFromPoseEqualsBvh) {
  const Skeleton s = test_skeleton();
  const BvhMotion m = random_motion(s, 30, 5, true);
  const auto [rot, trans] = pose_local_transforms(bvh_to_pose(m).to(torch::kFloat64), s);
  ASSERT_EQ(rot.sizes(), (std::vector<int64_t>{30, 7, 3, 3}));
  ASSERT_EQ(trans.sizes(), (std::vector<int64_t>{30, 7, 3}));
  const auto p = forward_kinematics(KinematicTree::from(s), rot, trans);
  // float32 pose of ~100 cm limbs: ~1e-5 relative.
  EXPECT_TENSOR_NEAR(p, world_positions(m), 1e-3);
  EXPECT_TENSOR_NEAR(rot.select(1, 2), torch::eye(3, torch::kFloat64).expand({30, 3, 3}), 0.0);
}

TEST(Pose, LocalTransformsAreDifferentiableAndBatched) {
  const Skeleton s = test_skeleton();
  auto pose = bvh_to_pose(random_motion(s, 8, 6, true)).view({2, 4, 33}).clone().requires_grad_(true);
  const auto [rot, trans] = pose_local_transforms(pose, s);
  EXPECT_EQ(rot.sizes(), (std::vector<int64_t>{2, 4, 7, 3, 3}));
  EXPECT_EQ(rot.scalar_type(), torch::kFloat32);
  const auto p = forward_kinematics(KinematicTree::from(s), rot, trans);
  p.square().sum().backward();
  ASSERT_TRUE(pose.grad().defined());
  EXPECT_TRUE(torch::isfinite(pose.grad()).all().item<bool>());
  EXPECT_GT(pose.grad().narrow(-1, 0, 3).abs().min().item<double>(), 0.0);  // root xyz moves everything
  EXPECT_GT(pose.grad().narrow(-1, 3, 30).abs().sum().item<double>(), 0.0);
}

TEST(Pose, GeneaSkeletonHas501Dims) {
  LLANIM_ASSET_OR_SKIP(header, "genea2023/skeleton_header.bvh");
  const Skeleton s = read_bvh_skeleton(header);
  const auto layout = PoseLayout::from(s);
  EXPECT_EQ(layout.rotation_joints.size(), 83u);
  EXPECT_EQ(layout.dim(), 501);
  EXPECT_EQ(s.joints[layout.root_joint].name, "body_world");
}

TEST(Pose, GeneaClipRoundTripAndForwardKinematics) {
  LLANIM_ASSET_OR_SKIP(path, "genea2023/fgd_reference/real/v0.bvh");
  const BvhMotion m = read_bvh(path);
  const auto pose = bvh_to_pose(m);
  ASSERT_EQ(pose.sizes(), (std::vector<int64_t>{300, 501}));
  // Root xyz = body_world's position channels.
  EXPECT_NEAR(pose[0][0].item<double>(), m.frame(0)[0], 1e-5);
  EXPECT_NEAR(pose[299][2].item<double>(), m.frame(299)[2], 1e-5);
  const BvhMotion back = pose_to_bvh(pose, m.skeleton, m.frame_time);
  EXPECT_TENSOR_NEAR(bvh_local_transforms(back).first, bvh_local_transforms(m).first, 1e-6);
  // FK from the float32 pose agrees with the BVH's world positions (cm) to float32 accuracy.
  const auto [rot, trans] = pose_local_transforms(pose, m.skeleton);
  const auto p = forward_kinematics(KinematicTree::from(m.skeleton), rot, trans);
  EXPECT_TENSOR_NEAR(p, world_positions(m), 2e-3);
  EXPECT_TENSOR_NEAR(world_positions(back), world_positions(m), 2e-3);
}

TEST(Pose, RejectsWrongWidth) {
  const Skeleton s = test_skeleton();
  EXPECT_THROW(pose_to_bvh(torch::zeros({2, 32}), s), Error);
  EXPECT_THROW(pose_local_transforms(torch::zeros({2, 34}), s), Error);
}

}  // namespace
}  // namespace llanim::motion
