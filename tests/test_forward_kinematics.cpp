// Forward kinematics (core/motion/forward_kinematics.h): known poses on hand-built skeletons,
// agreement with a naive per-frame implementation, gradients, and pymo's positions on the real
// GENEA 2023 reference clip.
#include <chrono>
#include <cmath>
#include <cstdio>
#include <ctime>
#include <fstream>

#include <nlohmann/json.hpp>

#include "core/motion/bvh.h"
#include "core/motion/forward_kinematics.h"
#include "core/motion/rotations.h"
#include "core/util/error.h"
#include "core/util/npy.h"
#include "tests/test_motion.h"
#include "tests/test_util.h"

namespace llanim::motion {
namespace {

using C = Channel;

using testing::joint;

// root (6 channels, ZXY) -> spine (ZXY) -> head (end site); root -> arm (XYZ, with an extra
// Yposition channel) -> hand (YZX) -> hand_End.
Skeleton test_skeleton() {
  Skeleton s;
  s.joints = {
      joint("root", -1, {0.5, 0, 0}, {C::Xposition, C::Yposition, C::Zposition, C::Zrotation, C::Xrotation, C::Yrotation}),
      joint("spine", 0, {0, 10, 0}, {C::Zrotation, C::Xrotation, C::Yrotation}),
      joint("spine_End", 1, {0, 5, 0}, {}),
      joint("arm", 0, {3, 8, 1}, {C::Xrotation, C::Yposition, C::Yrotation, C::Zrotation}),
      joint("hand", 3, {4, 0, 0}, {C::Yrotation, C::Zrotation, C::Xrotation}),
      joint("hand_End", 4, {1, 0, -1}, {}),
  };
  s.index_channels();
  return s;
}

BvhMotion random_motion(const Skeleton& s, int64_t frames, uint64_t seed) {
  return testing::uniform_random_motion(s, frames, seed);
}

// Naive per-frame, per-joint forward kinematics with 3x3 matmuls, straight from the BVH
// definition, as an independent reference.
torch::Tensor naive_fk(const BvhMotion& m) {
  const Skeleton& s = m.skeleton;
  auto out = torch::zeros({m.num_frames, s.num_joints(), 3}, torch::kFloat64);
  for (int64_t f = 0; f < m.num_frames; ++f) {
    std::vector<torch::Tensor> Rw(s.num_joints()), pw(s.num_joints());
    for (int j = 0; j < s.num_joints(); ++j) {
      const Joint& jt = s.joints[j];
      auto R = torch::eye(3, torch::kFloat64);
      auto t = torch::tensor({jt.offset[0], jt.offset[1], jt.offset[2]}, torch::kFloat64);
      for (size_t n = 0; n < jt.channels.size(); ++n) {
        const double v = m.frame(f)[jt.first_channel + n];
        const char axis = channel_name(jt.channels[n])[0];
        if (is_rotation(jt.channels[n]))
          R = torch::matmul(R, axis_rotation(axis, torch::tensor(v * M_PI / 180, torch::kFloat64)));
        else
          t[axis - 'X'] += v;
      }
      if (jt.parent < 0) {
        Rw[j] = R;
        pw[j] = t;
      } else {
        Rw[j] = torch::matmul(Rw[jt.parent], R);
        pw[j] = pw[jt.parent] + torch::mv(Rw[jt.parent], t);
      }
      out[f][j] = pw[j];
    }
  }
  return out;
}

TEST(ForwardKinematics, TreeFromSkeleton) {
  const auto tree = KinematicTree::from(test_skeleton());
  EXPECT_EQ(tree.parents, (std::vector<int>{-1, 0, 1, 0, 3, 4}));
  EXPECT_EQ(tree.offsets.scalar_type(), torch::kFloat64);
  EXPECT_TENSOR_NEAR(tree.offsets[3], torch::tensor({3.0, 8.0, 1.0}, torch::kFloat64), 0.0);
  Skeleton bad = test_skeleton();
  bad.joints[1].parent = 4;  // a child before its parent
  EXPECT_THROW(KinematicTree::from(bad), Error);
}

TEST(ForwardKinematics, KnownPose) {
  // Root at (1, 2, 3) + offset (0.5, 0, 0), turned 90 degrees about Z: the spine's offset
  // (0, 10, 0) points along -x, its end site 5 further.
  const Skeleton s = test_skeleton();
  BvhMotion m;
  m.skeleton = s;
  m.num_frames = 1;
  m.values.assign(s.num_channels, 0.0);
  m.values[0] = 1, m.values[1] = 2, m.values[2] = 3, m.values[3] = 90;  // Zrotation of the root
  m.values[s.joints[3].first_channel + 1] = 2.5;                         // arm's Yposition
  const auto p = world_positions(m);
  ASSERT_EQ(p.sizes(), (std::vector<int64_t>{1, 6, 3}));
  const auto expect = [](double x, double y, double z) { return torch::tensor({x, y, z}, torch::kFloat64); };
  EXPECT_TENSOR_NEAR(p[0][0], expect(1.5, 2, 3), 1e-12);
  EXPECT_TENSOR_NEAR(p[0][1], expect(1.5 - 10, 2, 3), 1e-12);
  EXPECT_TENSOR_NEAR(p[0][2], expect(1.5 - 15, 2, 3), 1e-12);
  // arm: local translation (3, 8 + 2.5, 1) rotated by Rz(90): (-10.5, 3, 1).
  EXPECT_TENSOR_NEAR(p[0][3], expect(1.5 - 10.5, 2 + 3, 3 + 1), 1e-12);
}

TEST(ForwardKinematics, LocalTransformsFromChannels) {
  const Skeleton s = test_skeleton();
  const BvhMotion m = random_motion(s, 5, 2);
  const auto [rot, trans] = bvh_local_transforms(m);
  ASSERT_EQ(rot.sizes(), (std::vector<int64_t>{5, 6, 3, 3}));
  ASSERT_EQ(trans.sizes(), (std::vector<int64_t>{5, 6, 3}));
  EXPECT_EQ(rot.scalar_type(), torch::kFloat64);
  const int f = 3;
  const double* v = m.frame(f);
  const auto rad = [](double d) { return d * M_PI / 180; };
  // hand: Y Z X channels, angles in channel order.
  const int hc = s.joints[4].first_channel;
  EXPECT_TENSOR_NEAR(rot[f][4], euler_to_matrix(torch::tensor({rad(v[hc]), rad(v[hc + 1]), rad(v[hc + 2])}, torch::kFloat64), "YZX"), 1e-14);
  // arm: X (Yposition) Y Z: rotation XYZ, translation = offset + Yposition.
  const int ac = s.joints[3].first_channel;
  EXPECT_TENSOR_NEAR(rot[f][3], euler_to_matrix(torch::tensor({rad(v[ac]), rad(v[ac + 2]), rad(v[ac + 3])}, torch::kFloat64), "XYZ"), 1e-14);
  EXPECT_TENSOR_NEAR(trans[f][3], torch::tensor({3.0, 8.0 + v[ac + 1], 1.0}, torch::kFloat64), 1e-14);
  // root: translation = offset + position channels; end sites: identity and offset.
  EXPECT_TENSOR_NEAR(trans[f][0], torch::tensor({0.5 + v[0], v[1], v[2]}, torch::kFloat64), 1e-14);
  EXPECT_TENSOR_NEAR(rot[f][5], torch::eye(3, torch::kFloat64), 0.0);
  EXPECT_TENSOR_NEAR(trans[f][5], torch::tensor({1.0, 0.0, -1.0}, torch::kFloat64), 0.0);
  EXPECT_TENSOR_NEAR(trans[f][1], torch::tensor({0.0, 10.0, 0.0}, torch::kFloat64), 0.0);
}

TEST(ForwardKinematics, MatchesNaiveReference) {
  const BvhMotion m = random_motion(test_skeleton(), 20, 3);
  const auto ref = naive_fk(m);
  // Both paths: the fused no-gradient world_positions and the differentiable tensor one.
  EXPECT_TENSOR_NEAR(world_positions(m), ref, 1e-11);
  const auto [rot, trans] = bvh_local_transforms(m);
  EXPECT_TENSOR_NEAR(forward_kinematics(KinematicTree::from(m.skeleton), rot, trans), ref, 1e-11);
}

TEST(ForwardKinematics, BatchedOverLeadingDims) {
  const Skeleton s = test_skeleton();
  const auto tree = KinematicTree::from(s);
  const auto [rot, trans] = bvh_local_transforms(random_motion(s, 6, 4));
  const auto flat = forward_kinematics(tree, rot, trans);  // (6, J, 3)
  const auto batched = forward_kinematics(tree, rot.view({2, 3, 6, 3, 3}), trans.view({2, 3, 6, 3}));
  EXPECT_TENSOR_NEAR(batched.reshape({6, 6, 3}), flat, 1e-14);
  // Offsets-only translation (J, 3) broadcasts against batched rotations.
  const auto bcast = forward_kinematics(tree, rot, tree.offsets);
  EXPECT_EQ(bcast.sizes(), flat.sizes());
  EXPECT_TENSOR_NEAR(bcast, forward_kinematics(tree, rot, tree.offsets.expand({6, 6, 3})), 0.0);
  // float32 in, float32 out.
  EXPECT_EQ(forward_kinematics(tree, rot.to(torch::kFloat32), trans.to(torch::kFloat32)).scalar_type(), torch::kFloat32);
  EXPECT_THROW(forward_kinematics(tree, rot.narrow(1, 0, 5), trans), Error);
}

TEST(ForwardKinematics, GradientMatchesFiniteDifferences) {
  // d(sum of W * positions)/d(euler angles of the spine and the arm), through euler_to_matrix and
  // forward_kinematics, against central differences.
  const Skeleton s = test_skeleton();
  const auto tree = KinematicTree::from(s);
  const auto [rot0, trans] = bvh_local_transforms(random_motion(s, 1, 5));
  torch::manual_seed(9);
  const auto W = torch::randn({1, 6, 3}, torch::kFloat64);
  const auto loss = [&](const torch::Tensor& ang) {  // ang: (2, 3) for joints 1 (ZXY) and 3 (XYZ)
    const auto r1 = euler_to_matrix(ang[0], "ZXY").unsqueeze(0).unsqueeze(0);
    const auto r3 = euler_to_matrix(ang[1], "XYZ").unsqueeze(0).unsqueeze(0);
    const auto rot = torch::cat({rot0.narrow(1, 0, 1), r1, rot0.narrow(1, 2, 1), r3, rot0.narrow(1, 4, 2)}, 1);
    return (forward_kinematics(tree, rot, trans) * W).sum();
  };
  auto ang = torch::tensor({{0.3, -0.2, 0.9}, {1.2, 0.1, -0.7}}, torch::kFloat64).requires_grad_(true);
  loss(ang).backward();
  const auto g = ang.grad().clone();
  EXPECT_TRUE(torch::isfinite(g).all().item<bool>());
  torch::NoGradGuard no_grad;
  const double h = 1e-6;
  for (int k = 0; k < 6; ++k) {
    auto ap = ang.detach().clone(), am = ang.detach().clone();
    ap.view(-1)[k] += h;
    am.view(-1)[k] -= h;
    const double fd = (loss(ap).item<double>() - loss(am).item<double>()) / (2 * h);
    EXPECT_NEAR(g.view(-1)[k].item<double>(), fd, 1e-6) << k;
  }
}

// The 56 joints of the official FGD, in the order of its source (body_world first).
std::vector<std::string> fgd_source_joints(const std::filesystem::path& json_path) {
  std::ifstream in(json_path);
  const auto j = nlohmann::json::parse(in);
  return j.at("joints_as_listed_in_source").get<std::vector<std::string>>();
}

TEST(ForwardKinematics, MatchesPymoOnGeneaReference) {
  // real/v0.positions.npy: pymo MocapParameterizer('position') on real/v0.bvh, the 56 joints
  // joint-major xyz, (300, 168) float64.
  LLANIM_ASSET_OR_SKIP(bvh_path, "genea2023/fgd_reference/real/v0.bvh");
  LLANIM_ASSET_OR_SKIP(npy_path, "genea2023/fgd_reference/real/v0.positions.npy");
  LLANIM_ASSET_OR_SKIP(json_path, "genea2023/fgd_input.json");
  const BvhMotion m = read_bvh(bvh_path);
  ASSERT_EQ(m.skeleton.num_joints(), 110);  // 83 joints + 27 end sites
  const auto p = world_positions(m);
  ASSERT_EQ(p.sizes(), (std::vector<int64_t>{300, 110, 3}));
  std::vector<int64_t> idx;
  for (const auto& name : fgd_source_joints(json_path)) idx.push_back(m.skeleton.require(name));
  ASSERT_EQ(idx.size(), 56u);
  const auto ours = p.index_select(1, torch::tensor(idx)).reshape({300, 168});
  const auto ref = npy::load(npy_path);
  ASSERT_EQ(ref.sizes(), ours.sizes());
  const double err = testing::max_abs_diff(ours, ref);
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", err);
  RecordProperty("max_abs_error_cm", buf);
  EXPECT_LE(err, 1e-3);  // cm, on every frame (measured: ~2e-13)
  // The differentiable tensor path agrees as well.
  const auto [rot, trans] = bvh_local_transforms(m);
  const auto p2 = forward_kinematics(KinematicTree::from(m.skeleton), rot, trans);
  EXPECT_LE(testing::max_abs_diff(p2.index_select(1, torch::tensor(idx)).reshape({300, 168}), ref), 1e-3);
}

// Throughput of parse + FK on a one-minute GENEA clip (1800 frames on the real skeleton).
// Reports only (wall time and this process's CPU time, which is the fairer figure on a shared
// machine); run with --gtest_also_run_disabled_tests.
TEST(ForwardKinematics, DISABLED_SpeedOnOneMinuteGeneaClip) {
  LLANIM_ASSET_OR_SKIP(header, "genea2023/skeleton_header.bvh");
  BvhMotion m;
  m.skeleton = read_bvh_skeleton(header);
  m.num_frames = 1800;
  torch::manual_seed(0);
  const auto v = (torch::rand({1800, m.skeleton.num_channels}, torch::kFloat64) * 2 - 1) * 90;
  m.values.assign(v.data_ptr<double>(), v.data_ptr<double>() + v.numel());
  const std::string text = format_bvh(m);
  const auto wall = [] { return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch()).count(); };
  const auto cpu = [] { return static_cast<double>(std::clock()) / CLOCKS_PER_SEC; };
  world_positions(m);  // warm-up
  const int reps = 10;
  double parse_w = 0, fk_w = 0, parse_c = 0, fk_c = 0;
  for (int r = 0; r < reps; ++r) {
    const double w0 = wall(), c0 = cpu();
    const BvhMotion parsed = parse_bvh(text, "clip.bvh");
    const double w1 = wall(), c1 = cpu();
    const auto p = world_positions(parsed);
    const double w2 = wall(), c2 = cpu();
    ASSERT_EQ(p.size(0), 1800);
    parse_w += w1 - w0, fk_w += w2 - w1, parse_c += c1 - c0, fk_c += c2 - c1;
  }
  std::printf("torch threads %d, per 1800-frame clip: parse %.1f ms wall / %.1f ms cpu, "
              "world_positions %.1f ms wall / %.1f ms cpu; parse+FK %.0f frames/s wall, %.0f per cpu-second\n",
              torch::get_num_threads(), parse_w / reps * 1e3, parse_c / reps * 1e3, fk_w / reps * 1e3,
              fk_c / reps * 1e3, 1800 * reps / (parse_w + fk_w), 1800 * reps / (parse_c + fk_c));
}

TEST(ForwardKinematics, RejectsBadChannels) {
  Skeleton s = test_skeleton();
  s.joints[1].channels = {C::Zrotation, C::Xrotation};  // two rotation channels: no Euler order
  s.index_channels();
  EXPECT_THROW(world_positions(random_motion(s, 2, 1)), Error);
}

}  // namespace
}  // namespace llanim::motion
