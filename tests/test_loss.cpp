// The geometric and kinetic loss (train/loss.h): every term against hand-computed values on a
// three-joint skeleton, validity masks and context frames, agreement of its positions with the
// foundation's forward kinematics on the GENEA skeleton, which terms carry gradients (also with
// detach_positions), and the loss of a tiny model falling under AdamW.
#include <chrono>
#include <cmath>
#include <sstream>

#include "core/config/config.h"
#include "core/model/gesture_model.h"
#include "core/motion/forward_kinematics.h"
#include "core/motion/pose.h"
#include "core/motion/rotations.h"
#include "core/util/error.h"
#include "data/synth/genea_skeleton.h"
#include "data/synth/random_motion.h"
#include "tests/test_util.h"
#include "train/fused_adamw.h"
#include "train/loss.h"

namespace llanim::train {
namespace {

using ::llanim::testing::max_abs_diff;

using motion::Channel;

// root (6 channels) -> "arm" (offset (0, 10, 0), ZXY) -> "arm_End" (offset (0, 5, 0)).
motion::Skeleton chain_skeleton() {
  motion::Skeleton s;
  motion::Joint root;
  root.name = "root";
  root.channels = {Channel::Xposition, Channel::Yposition, Channel::Zposition,
                   Channel::Zrotation, Channel::Xrotation, Channel::Yrotation};
  motion::Joint arm;
  arm.name = "arm";
  arm.parent = 0;
  arm.offset = {0, 10, 0};
  arm.channels = {Channel::Zrotation, Channel::Xrotation, Channel::Yrotation};
  motion::Joint end;
  end.name = "arm_End";
  end.parent = 1;
  end.offset = {0, 5, 0};
  end.end_site = true;
  s.joints = {root, arm, end};
  s.index_channels();
  return s;
}

// Mean 0 and standard deviation 1 in every dimension: normalised = de-normalised.
motion::Normalizer identity_normalizer(int64_t dim) {
  return motion::Normalizer::fit(motion::Normalizer::Kind::Standard,
                                 torch::cat({torch::ones({1, dim}), -torch::ones({1, dim})}, 0).to(torch::kFloat64));
}

LossWeights only(const std::string& term) {
  LossWeights w;
  w.rot = w.pos = w.root_pos = w.vel = w.root_vel = w.acc = w.kinetic = 0;
  if (term == "rot") w.rot = 1;
  if (term == "pos") w.pos = 1;
  if (term == "root_pos") w.root_pos = 1;
  if (term == "vel") w.vel = 1;
  if (term == "root_vel") w.root_vel = 1;
  if (term == "acc") w.acc = 1;
  if (term == "kinetic") w.kinetic = 1;
  return w;
}

// Three frames in the rest pose; the prediction moves the root by (1, 2, 3) in frame 1 and turns
// the arm 90 degrees about Z in frame 2.
struct HandCase {
  torch::Tensor pred, target;
};
HandCase hand_case() {
  const auto rest = torch::tensor({0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0}, torch::kFloat64);
  auto target = rest.repeat({1, 3, 1});   // (1, 3, 15)
  auto pred = target.clone();
  pred[0][1].narrow(0, 0, 3).copy_(torch::tensor({1.0, 2.0, 3.0}, torch::kFloat64));
  // Rz(90): columns (0, 1, 0) and (-1, 0, 0).
  pred[0][2].narrow(0, 9, 6).copy_(torch::tensor({0.0, 1.0, 0.0, -1.0, 0.0, 0.0}, torch::kFloat64));
  return {pred, target};
}

TEST(GestureLoss, TermsMatchHandComputedValues) {
  const auto sk = chain_skeleton();
  const auto layout = motion::PoseLayout::from(sk);
  ASSERT_EQ(layout.dim(), 15);
  const GestureLoss loss(sk, layout, identity_normalizer(15), LossWeights{});
  const auto c = hand_case();
  const auto t = loss(c.pred, c.target, torch::ones({1, 3}, torch::kBool));
  // rot: root shift 1+2+3 and the arm's 6D change 1+1+1+1 over 3 frames x 15 values.
  EXPECT_NEAR(t.parts.at("rot").item<double>(), 10.0 / 45, 1e-12);
  // pos: only arm_End moves in frame 2, from (0, 15, 0) to (-5, 10, 0): 10 over 3 x 2 joints x 3.
  EXPECT_NEAR(t.parts.at("pos").item<double>(), 10.0 / 18, 1e-12);
  EXPECT_NEAR(t.parts.at("root_pos").item<double>(), 6.0 / 9, 1e-12);
  // vel: the 1 -> 2 difference of arm_End (-5, -5, 0): 10 over 2 differences x 2 joints x 3.
  EXPECT_NEAR(t.parts.at("vel").item<double>(), 10.0 / 12, 1e-12);
  // root_vel: (1, 2, 3) then (-1, -2, -3): 12 over 2 x 3.
  EXPECT_NEAR(t.parts.at("root_vel").item<double>(), 2.0, 1e-12);
  // acc: one second difference, (-5, -5, 0): 10 over 1 x 2 x 3.
  EXPECT_NEAR(t.parts.at("acc").item<double>(), 10.0 / 6, 1e-12);
  // kinetic: squared velocity 25 + 25 over 2 x 2 x 3.
  EXPECT_NEAR(t.parts.at("kinetic").item<double>(), 50.0 / 12, 1e-12);
  const double total = 10.0 / 45 + 0.01 * (10.0 / 18 + 6.0 / 9) + 0.5 * (10.0 / 12 + 2.0) + 0.5 * 10.0 / 6 +
                       0.2 * 50.0 / 12;
  EXPECT_NEAR(t.total.item<double>(), total, 1e-12);

  // Without end sites only the arm joint counts, which never moves relative to the root.
  LossWeights no_ends;
  no_ends.end_sites = false;
  const GestureLoss loss2(sk, layout, identity_normalizer(15), no_ends);
  EXPECT_EQ(loss2.position_joints(), std::vector<int64_t>({1}));
  EXPECT_NEAR(loss2(c.pred, c.target, torch::ones({1, 3})).parts.at("pos").item<double>(), 0.0, 1e-12);
}

TEST(GestureLoss, ValidMaskAndContextFrames) {
  const auto sk = chain_skeleton();
  const GestureLoss loss(sk, motion::PoseLayout::from(sk), identity_normalizer(15), LossWeights{});
  const auto c = hand_case();
  // Frame 2 invalid: only frames 0, 1 and their difference count.
  auto t = loss(c.pred, c.target, torch::tensor({{1, 1, 0}}, torch::kBool));
  EXPECT_NEAR(t.parts.at("rot").item<double>(), 6.0 / 30, 1e-12);
  EXPECT_NEAR(t.parts.at("pos").item<double>(), 0.0, 1e-12);
  EXPECT_NEAR(t.parts.at("root_pos").item<double>(), 6.0 / 6, 1e-12);
  EXPECT_NEAR(t.parts.at("root_vel").item<double>(), 6.0 / 3, 1e-12);
  EXPECT_NEAR(t.parts.at("vel").item<double>(), 0.0, 1e-12);
  EXPECT_NEAR(t.parts.at("acc").item<double>(), 0.0, 1e-12);   // no complete second difference
  // Frame 0 as context: per-frame terms over frames 1, 2; differences ending in 1 and 2 count.
  t = loss(c.pred, c.target, torch::ones({1, 3}), 1);
  EXPECT_NEAR(t.parts.at("rot").item<double>(), 10.0 / 30, 1e-12);
  EXPECT_NEAR(t.parts.at("root_pos").item<double>(), 6.0 / 6, 1e-12);
  EXPECT_NEAR(t.parts.at("vel").item<double>(), 10.0 / 12, 1e-12);
  EXPECT_NEAR(t.parts.at("acc").item<double>(), 10.0 / 6, 1e-12);
  // Context 2: only frame 2, its velocity (1 -> 2) and its acceleration (0 -> 1 -> 2).
  t = loss(c.pred, c.target, torch::ones({1, 3}), 2);
  EXPECT_NEAR(t.parts.at("rot").item<double>(), 4.0 / 15, 1e-12);
  EXPECT_NEAR(t.parts.at("root_vel").item<double>(), 6.0 / 3, 1e-12);
  EXPECT_NEAR(t.parts.at("vel").item<double>(), 10.0 / 6, 1e-12);
  EXPECT_NEAR(t.parts.at("acc").item<double>(), 10.0 / 6, 1e-12);
  EXPECT_THROW(loss(c.pred, c.target, torch::ones({1, 2})), Error);
  EXPECT_THROW(loss(c.pred, c.target, torch::ones({1, 3}), 3), Error);
}

TEST(GestureLoss, NoDifferencesAcrossAClipBoundary) {
  const auto sk = chain_skeleton();
  const GestureLoss loss(sk, motion::PoseLayout::from(sk), identity_normalizer(15), LossWeights{});
  const auto c = hand_case();
  // Frames 0, 1 of one clip and frame 2 of the next: as if frame 2 were not there for the
  // differences, while every per-frame term keeps all three frames.
  const auto all = loss(c.pred, c.target, torch::ones({1, 3}));
  const auto cut = loss(c.pred, c.target, torch::ones({1, 3}), 0, torch::tensor({{4, 4, 5}}, torch::kInt64));
  const auto two = loss(c.pred, c.target, torch::tensor({{1, 1, 0}}, torch::kBool));
  EXPECT_NEAR(cut.parts.at("rot").item<double>(), all.parts.at("rot").item<double>(), 1e-12);
  EXPECT_NEAR(cut.parts.at("root_vel").item<double>(), two.parts.at("root_vel").item<double>(), 1e-12);
  EXPECT_NEAR(cut.parts.at("vel").item<double>(), two.parts.at("vel").item<double>(), 1e-12);
  EXPECT_NEAR(cut.parts.at("acc").item<double>(), 0.0, 1e-12);
  // With the two seam frames as context (the trainer's layout), the first difference and second
  // difference that end in the segment's first frame count when all frames share the clip.
  const auto seam = loss(c.pred, c.target, torch::ones({1, 3}), 2, torch::tensor({{4, 4, 4}}, torch::kInt64));
  EXPECT_NEAR(seam.parts.at("acc").item<double>(), 10.0 / 6, 1e-12);
  const auto no_seam = loss(c.pred, c.target, torch::ones({1, 3}), 2, torch::tensor({{3, 4, 4}}, torch::kInt64));
  EXPECT_NEAR(no_seam.parts.at("acc").item<double>(), 0.0, 1e-12);
  EXPECT_NEAR(no_seam.parts.at("vel").item<double>(), seam.parts.at("vel").item<double>(), 1e-12);
  EXPECT_THROW(loss(c.pred, c.target, torch::ones({1, 3}), 0, torch::zeros({1, 2}, torch::kInt64)), Error);
}

TEST(GestureLoss, SquaredErrorAndStaticScaling) {
  const auto sk = chain_skeleton();
  const auto c = hand_case();
  LossWeights l2 = only("rot");
  l2.norm = LossWeights::Norm::L2;
  const GestureLoss squared(sk, motion::PoseLayout::from(sk), identity_normalizer(15), l2);
  const auto t = squared(c.pred, c.target, torch::ones({1, 3}));
  EXPECT_NEAR(t.parts.at("rot").item<double>(), (c.pred - c.target).square().mean().item<double>(), 1e-12);
  // loss.scale static: a term divided by its divisor; the parts stay raw.
  LossWeights scaled = only("rot");
  scaled.scale_by_static = true;
  scaled.static_scale = {{"rot", 4.0}};
  const GestureLoss by_static(sk, motion::PoseLayout::from(sk), identity_normalizer(15), scaled);
  const auto u = by_static(c.pred, c.target, torch::ones({1, 3}));
  const GestureLoss plain(sk, motion::PoseLayout::from(sk), identity_normalizer(15), only("rot"));
  const auto p = plain(c.pred, c.target, torch::ones({1, 3}));
  EXPECT_NEAR(u.total.item<double>(), p.total.item<double>() / 4.0, 1e-12);
  EXPECT_NEAR(u.parts.at("rot").item<double>(), p.parts.at("rot").item<double>(), 1e-12);
}

// The arm of chain_skeleton() turning about Z by theta(t) = A sin(2 pi (t + shift) / 8), 16 frames.
torch::Tensor swinging_arm(double amplitude, int64_t shift) {
  auto x = torch::zeros({1, 16, 15}, torch::kFloat64);
  for (int64_t t = 0; t < 16; ++t) {
    const double th = amplitude * std::sin(2 * M_PI * double(t + shift) / 8.0);
    x[0][t].narrow(0, 3, 6).copy_(torch::tensor({1.0, 0.0, 0.0, 0.0, 1.0, 0.0}, torch::kFloat64));
    x[0][t].narrow(0, 9, 6).copy_(torch::tensor({std::cos(th), std::sin(th), 0.0, -std::sin(th), std::cos(th), 0.0}, torch::kFloat64));
  }
  return x;
}

TEST(GestureLoss, EnergyTermIgnoresPhaseAndScoresStillnessByTheTargetsMotion) {
  const auto sk = chain_skeleton();
  LossWeights w = only("none");
  w.norm = LossWeights::Norm::L2;
  w.energy = 1;
  w.energy_windows = {8};
  const GestureLoss loss(sk, motion::PoseLayout::from(sk), identity_normalizer(15), w);
  // Bones: root -> arm (the root never turns here) and arm -> arm_End (turns with the arm).
  EXPECT_EQ(loss.bone_joints(), std::vector<int64_t>({1, 2}));
  const auto target = swinging_arm(0.5, 0);
  const auto valid = torch::ones({1, 16});
  // The same swing half a period late: every 8-frame window holds the same angles, so the energy
  // term is 0 while the per-frame terms are not.
  const auto late = swinging_arm(0.5, 4);
  EXPECT_NEAR(loss(late, target, valid).parts.at("energy").item<double>(), 0.0, 1e-12);
  EXPECT_GT((late - target).abs().max().item<double>(), 0.5);
  // A still arm: per window (frames 0-7, 4-11, 8-15) the target bone direction (-sin, cos, 0)
  // has the temporal std s; the still one has none (the 1e-8 floor); the other bone never moves.
  const auto still = swinging_arm(0.0, 0);
  double expected = 0;
  for (int64_t start : {0, 4, 8}) {
    double mx = 0, my = 0, vx = 0, vy = 0;
    for (int64_t t = start; t < start + 8; ++t) {
      const double th = 0.5 * std::sin(2 * M_PI * double(t) / 8.0);
      mx += -std::sin(th) / 8, my += std::cos(th) / 8;
    }
    for (int64_t t = start; t < start + 8; ++t) {
      const double th = 0.5 * std::sin(2 * M_PI * double(t) / 8.0);
      vx += std::pow(-std::sin(th) - mx, 2) / 8, vy += std::pow(std::cos(th) - my, 2) / 8;
    }
    const double s = std::sqrt(vx + vy + 1e-8), s0 = std::sqrt(1e-8);
    expected += std::pow(s - s0, 2) / 2 / 3;   // mean over 2 bones and 3 windows
  }
  const auto t = loss(still, target, valid);
  EXPECT_NEAR(t.parts.at("energy").item<double>(), expected, 1e-9);
  EXPECT_NEAR(t.total.item<double>(), expected, 1e-9);
  // A window with an invalid frame does not count: with frames 12-15 invalid (and a wild swing
  // there), only windows 0-7 and 4-11 count, which hold the same full period as before.
  auto wild = target.clone();
  wild.narrow(1, 12, 4).copy_(swinging_arm(1.5, 1).narrow(1, 12, 4));
  auto part_valid = torch::ones({1, 16});
  part_valid.narrow(1, 12, 4).zero_();
  EXPECT_NEAR(loss(still, wild, part_valid).parts.at("energy").item<double>(), expected, 1e-9);
  EXPECT_GT(std::abs(loss(still, wild, valid).parts.at("energy").item<double>() - expected), 1e-3);
  // Per bone: each bone's energies in units of its own RMS target energy (floored): the moving
  // bone's distance becomes (s - s0)^2 / (s^2 + floor^2) whatever its amplitude.
  LossWeights wb = w;
  wb.energy_per_bone = true;
  wb.energy_floor = 0.05;
  const GestureLoss per_bone(sk, motion::PoseLayout::from(sk), identity_normalizer(15), wb);
  const double s = std::sqrt(2.0 * expected) + std::sqrt(1e-8);   // from expected = (s - s0)^2 / 2
  EXPECT_NEAR(per_bone(still, target, valid).parts.at("energy").item<double>(),
              std::pow(s - std::sqrt(1e-8), 2) / (s * s + 0.05 * 0.05) / 2, 1e-6);
  // The divisors from the training data (what the trainer fills in) equal the batch's own here,
  // the batch being the data; given, they are used instead of the batch's.
  wb.bone_energy_rms = per_bone.bone_energy_rms({target[0]});
  ASSERT_EQ(wb.bone_energy_rms.size(), 1u);
  ASSERT_EQ(wb.bone_energy_rms[0].size(), 2u);
  EXPECT_NEAR(wb.bone_energy_rms[0][1], std::sqrt(s * s + 0.05 * 0.05), 1e-6);
  EXPECT_NEAR(GestureLoss(sk, motion::PoseLayout::from(sk), identity_normalizer(15), wb)(still, target, valid).parts.at("energy").item<double>(),
              per_bone(still, target, valid).parts.at("energy").item<double>(), 1e-9);
  wb.bone_energy_rms = {{1.0, 1.0, 1.0}};   // divisors for another skeleton: a clear error
  EXPECT_THROW(GestureLoss(sk, motion::PoseLayout::from(sk), identity_normalizer(15), wb)(still, target, valid), Error);
  wb.bone_energy_rms = {{1.0, 1.0}};   // unit divisors: the plain term
  EXPECT_NEAR(GestureLoss(sk, motion::PoseLayout::from(sk), identity_normalizer(15), wb)(still, target, valid).parts.at("energy").item<double>(),
              expected, 1e-9);
  // It trains: a gradient reaches a nearly still prediction (an exactly constant one has none:
  // its variance is flat there); off (weight 0), there is no such term.
  auto pred = swinging_arm(0.01, 0).requires_grad_(true);
  loss(pred, target, valid).total.backward();
  EXPECT_GT(pred.grad().abs().sum().item<double>(), 0.0);
  EXPECT_EQ(GestureLoss(sk, motion::PoseLayout::from(sk), identity_normalizer(15), only("rot"))(still, target, valid)
                .parts.count("energy"), 0u);
}

// Smooth random motion on a skeleton: every channel a sinusoid around a random offset.
motion::BvhMotion random_motion(const motion::Skeleton& sk, int64_t frames, uint32_t seed) {
  data::synth::RandomMotionOptions o;
  o.rotation_offset_width = 40.0;
  o.position_offset_width = 30.0;
  o.bands = {{/*rotation_amplitude=*/20.0, /*position_amplitude=*/10.0, /*min_hz=*/0.2, /*max_hz=*/1.2}};
  return data::synth::random_smooth_motion(sk, frames, seed, o);
}

TEST(GestureLoss, PositionsMatchForwardKinematicsOnGeneaSkeleton) {
  const auto sk = data::synth::genea2023_skeleton();
  const auto layout = motion::PoseLayout::from(sk);
  ASSERT_EQ(layout.dim(), 501);
  auto m = random_motion(sk, 20, 3);
  const auto pose = motion::bvh_to_pose(m).to(torch::kFloat64);
  const GestureLoss loss(sk, layout, identity_normalizer(501), LossWeights{});
  const auto pos = loss.joint_positions(pose);   // (20, 109, 3)
  EXPECT_EQ(pos.sizes(), torch::IntArrayRef({20, sk.num_joints() - 1, 3}));
  // The foundation's FK with the root's position channels zeroed, relative to the root.
  for (int c = 0; c < 3; ++c)
    for (int64_t f = 0; f < m.num_frames; ++f) m.values[static_cast<size_t>(f * sk.num_channels + c)] = 0.0;
  const auto world = motion::world_positions(m);
  const auto rel = (world - world.select(1, 0).unsqueeze(1)).narrow(1, 1, sk.num_joints() - 1);
  EXPECT_TENSOR_NEAR(pos, rel, 1e-4);   // the pose vector is float32
  EXPECT_GT(rel.abs().max().item<double>(), 50.0);   // cm-sized, not a trivial pose
}

TEST(GestureLoss, GradientsReachThePositionTerms) {
  const auto sk = data::synth::genea2023_skeleton();
  const auto layout = motion::PoseLayout::from(sk);
  const auto pose = motion::bvh_to_pose(random_motion(sk, 12, 4));
  const auto norm = motion::Normalizer::fit(motion::Normalizer::Kind::Standard, pose.to(torch::kFloat64));
  const auto target = norm.normalize(pose).unsqueeze(0);
  torch::manual_seed(5);
  const auto pred0 = (target + 0.3 * torch::randn_like(target)).detach();
  const auto valid = torch::ones({1, 12});
  const auto grad_of = [&](LossWeights w) {
    auto pred = pred0.clone().requires_grad_(true);
    const GestureLoss loss(sk, layout, norm, w);
    const auto t = loss(pred, target, valid);
    if (!t.total.requires_grad()) return torch::zeros_like(pred);
    return torch::autograd::grad({t.total}, {pred})[0];
  };
  for (const char* term : {"pos", "root_pos", "vel", "root_vel", "acc", "kinetic"}) {
    const auto g = grad_of(only(term));
    const bool root = std::string(term).rfind("root", 0) == 0;
    // Root terms reach the root xyz; position terms reach the rotations.
    const auto part = root ? g.narrow(2, 0, 3) : g.narrow(2, 3, 498);
    EXPECT_GT(part.abs().sum().item<double>(), 0.0) << term;
    auto w = only(term);
    w.detach_positions = true;
    EXPECT_EQ(grad_of(w).abs().sum().item<double>(), 0.0) << term;
  }
  // detach_positions: the full loss's gradient is the rotation term's alone.
  LossWeights all;
  all.detach_positions = true;
  EXPECT_TENSOR_NEAR(grad_of(all), grad_of(only("rot")), 1e-9);
  LossWeights live;
  EXPECT_GT(max_abs_diff(grad_of(live), grad_of(only("rot"))), 1e-6);
}

TEST(GestureLoss, WeightsFromConfig) {
  // The defaults (docs/training.md "Loss units and weights"): every term, L2, scaled by a still pose's terms.
  const auto d = LossWeights::from_config(config::Config::defaults());
  EXPECT_DOUBLE_EQ(d.rot, 1.0);
  EXPECT_DOUBLE_EQ(d.pos, 1.0);
  EXPECT_DOUBLE_EQ(d.root_pos, 0.1);
  EXPECT_DOUBLE_EQ(d.vel, 0.05);
  EXPECT_DOUBLE_EQ(d.root_vel, 0.01);
  EXPECT_DOUBLE_EQ(d.acc, 0.02);
  EXPECT_DOUBLE_EQ(d.kinetic, 0.01);
  EXPECT_DOUBLE_EQ(d.energy, 3.0);   // docs/training.md "The whole body"
  EXPECT_TRUE(d.energy_per_bone);
  EXPECT_EQ(d.energy_windows, std::vector<int64_t>({8}));
  EXPECT_EQ(d.norm, LossWeights::Norm::L2);
  EXPECT_TRUE(d.scale_by_static);
  EXPECT_TRUE(d.seams);
  EXPECT_FALSE(d.detach_positions);
  // The paper's own setting.
  const auto paper = LossWeights::from_config(
      config::Config::load(std::filesystem::path(LLANIM_SOURCE_DIR) / "configs" / "llanimation_paper_loss.yaml"));
  EXPECT_DOUBLE_EQ(paper.pos, 0.01);
  EXPECT_DOUBLE_EQ(paper.vel, 0.5);
  EXPECT_DOUBLE_EQ(paper.kinetic, 0.2);
  EXPECT_EQ(paper.norm, LossWeights::Norm::L1);
  EXPECT_FALSE(paper.scale_by_static);
  EXPECT_THROW(LossWeights::from_config(config::Config::load(std::nullopt, {"loss.norm=l3"})), Error);
  EXPECT_TRUE(LossWeights::from_config(config::Config::load(std::nullopt, {"loss.detach_positions=true"})).detach_positions);
  EXPECT_THROW(LossWeights::from_config(config::Config::load(std::nullopt, {"loss.vel=-1"})), Error);
  EXPECT_THROW(LossWeights::from_config(config::Config::load(std::nullopt, {"loss.energy_windows=[1]"})), Error);
  EXPECT_DOUBLE_EQ(paper.energy, 0.0);   // the authors' loss has no energy term
}

TEST(GestureLoss, TinyModelLossFallsUnderAdamW) {
  const auto sk = data::synth::genea2023_skeleton();
  const auto layout = motion::PoseLayout::from(sk);
  const int64_t B = 2, W = 8;
  const auto pose = motion::bvh_to_pose(random_motion(sk, B * W, 6));
  const auto norm = motion::Normalizer::fit(motion::Normalizer::Kind::Standard, pose.to(torch::kFloat64));
  const auto target = norm.normalize(pose).view({B, W, layout.dim()});
  model::ModelConfig c;
  c.variant = model::Variant::Concat;
  c.text_dim = 16;
  c.audio_dim = 12;
  c.pose_dim = layout.dim();
  c.n_speakers = 2;
  c.d_model = 32;
  c.n_head = 2;
  c.d_head = 16;
  c.d_inner = 64;
  c.n_self_layers = 1;
  c.n_cross_layers = 1;
  c.dropout = 0.0;
  c.seg_len = W;
  c.mem_len = W;
  torch::manual_seed(7);
  model::GestureModel net(c);
  model::SpeakerInputs main, inter;
  for (auto* in : {&main, &inter}) {
    in->text = torch::randn({B, W, c.text_dim});
    in->audio = torch::randn({B, W, c.audio_dim});
    in->speaker = torch::tensor({0, 1}, torch::kInt64);
  }
  const auto clips = torch::arange(B, torch::kInt64).unsqueeze(1).expand({B, W}).contiguous();
  const GestureLoss loss(sk, layout, norm, LossWeights{});
  torch::optim::AdamW opt(net->parameters(), torch::optim::AdamWOptions(3e-3).weight_decay(0.01));
  const auto valid = torch::ones({B, W});
  std::vector<double> history;
  for (int step = 0; step < 50; ++step) {
    const auto out = net->forward(main, inter, clips, {});
    const auto t = loss(out.pose, target, valid);
    opt.zero_grad();
    t.total.backward();
    opt.step();
    history.push_back(t.total.item<double>());
  }
  EXPECT_LT(history.back(), 0.5 * history.front()) << history.front() << " -> " << history.back();
}

TEST(FusedAdamW, MatchesLibTorchAdamW) {
  torch::manual_seed(8);
  std::vector<torch::Tensor> a, b;
  for (const auto& shape : std::vector<std::vector<int64_t>>{{37, 5}, {1000}, {3, 4, 5}}) {
    a.push_back(torch::randn(shape).requires_grad_(true));
    b.push_back(a.back().detach().clone().requires_grad_(true));
  }
  // One non-contiguous parameter takes the fallback path.
  a.push_back(torch::randn({6, 4}).t().requires_grad_(true));
  b.push_back(a.back().detach().clone().t().contiguous().t().requires_grad_(true));
  const auto opts = torch::optim::AdamWOptions(1e-2).weight_decay(0.05).betas({0.8, 0.95}).eps(1e-6);
  torch::optim::AdamW reference(a, opts);
  FusedAdamW fused(b, opts);
  // As the trainer runs it (train/trainer.cpp): the learning rate set on the param group before
  // every step (warm-up and cosine schedules).
  const auto set_lr = [](torch::optim::Optimizer& o, double lr) {
    for (auto& g : o.param_groups()) static_cast<torch::optim::AdamWOptions&>(g.options()).lr(lr);
  };
  for (int step = 0; step < 5; ++step) {
    for (size_t i = 0; i < a.size(); ++i) {
      const auto g = torch::randn_like(a[i]) * static_cast<double>(i + 1);
      a[i].mutable_grad() = g.clone();
      b[i].mutable_grad() = g.clone();
    }
    set_lr(reference, 1e-2 * (step + 1) / 5.0);
    set_lr(fused, 1e-2 * (step + 1) / 5.0);
    reference.step();
    fused.step();
  }
  for (size_t i = 0; i < a.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_TENSOR_NEAR(b[i], a[i], 1e-5);
    EXPECT_GT(max_abs_diff(a[i], a[i].detach() * 0), 0.0);
  }
  // The same state layout: LibTorch's AdamW state of the first parameter.
  const auto key = c10::guts::to_string(b[0].unsafeGetTensorImpl());
  const auto& st = static_cast<torch::optim::AdamWParamState&>(*fused.state().at(key));
  EXPECT_EQ(st.step(), 5);
  const auto& ref_st =
      static_cast<torch::optim::AdamWParamState&>(*reference.state().at(c10::guts::to_string(a[0].unsafeGetTensorImpl())));
  EXPECT_TENSOR_NEAR(st.exp_avg_sq(), ref_st.exp_avg_sq(), 1e-6);
}

// A checkpoint's optimizer.pt written from FusedAdamW continues in LibTorch's AdamW and back
// (runs trained before the trainer used FusedAdamW resume with it).
TEST(FusedAdamW, OptimizerStateIsInterchangeableWithLibTorchs) {
  torch::manual_seed(9);
  auto p = torch::randn({64, 3}, torch::kFloat64).requires_grad_(true);
  auto q = p.detach().clone().requires_grad_(true);
  const auto opts = torch::optim::AdamWOptions(3e-3).weight_decay(0.01);
  FusedAdamW fused({p}, opts);
  torch::optim::AdamW plain({q}, opts);
  for (int step = 0; step < 3; ++step) {
    const auto g = torch::randn_like(p);
    p.mutable_grad() = g.clone();
    q.mutable_grad() = g.clone();
    fused.step();
    plain.step();
  }
  // Swap: LibTorch's AdamW takes FusedAdamW's state and vice versa.
  std::stringstream from_fused, from_plain;
  torch::save(fused, from_fused);
  torch::save(plain, from_plain);
  torch::optim::AdamW plain_resumed({p}, opts);
  FusedAdamW fused_resumed({q}, opts);
  torch::load(plain_resumed, from_fused);
  torch::load(fused_resumed, from_plain);
  for (int step = 0; step < 2; ++step) {
    const auto g = torch::randn_like(p);
    p.mutable_grad() = g.clone();
    q.mutable_grad() = g.clone();
    plain_resumed.step();
    fused_resumed.step();
  }
  EXPECT_TENSOR_NEAR(p, q, 1e-12);
}

}  // namespace
}  // namespace llanim::train
