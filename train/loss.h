// The LLAnimation training loss (docs/method.md): L1 terms on the pose vector and on joint positions
// from differentiable forward kinematics, with their temporal differences:
//   total = rot * L1(pose) + pos * L1(positions) + root_pos * L1(root)
//         + vel * L1(d positions) + root_vel * L1(d root) + acc * L1(d^2 positions)
//         + kinetic * L1((d positions)^2) + energy * L1(windowed motion energy of every bone)
// (with loss.norm: l2 every L1 is a mean squared error; with loss.scale: static every term is
// divided by a static mean pose's value of it on the training data: docs/training.md "Loss").
// parts hold the raw (unscaled, unweighted) terms.
// pose: the normalised pose vector (root xyz + 6D per joint, as the model predicts it; the UEA
// release's "rotation" term covers the whole vector). Positions are world joint positions in the
// skeleton's units (cm for GENEA) computed with the root translation set to zero, so they are
// relative to the root (the root's own rotation still applies), of every joint but the root,
// end sites included unless `end_sites: false`; root = the de-normalised root xyz (cm).
// d = difference between consecutive frames (per frame, not per second: the UEA release's
// convention, for which the default weights were chosen; at 30 fps 1 cm/frame = 30 cm/s).
// Every L1 is a mean over the frames that count (valid, see below) and the values in a frame.
// With `detach_positions` the positions come from detached predictions (the UEA release's
// behaviour), so only the pose term has a gradient.
// The energy term (docs/training.md "The whole body") compares how much each bone moves, not
// where it is: per window of k frames (loss.energy_windows, windows overlapping by half) and per
// bone (the unit direction from a joint's parent to the joint, every bone with a length), the
// temporal std of the direction (sqrt of the summed variance of its 3 coordinates), predicted
// against target. Its value does not depend on the phase of a motion within the window, so a nod
// whose timing the model is unsure of still lowers it, where every other term is lowest for no
// nod at all; and every bone counts alike, however short (a head turn as much as an arm swing),
// and with energy_per_bone however little it moves. With detach_positions it has no gradient either.
#pragma once

#include <map>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/config/config.h"
#include "core/motion/forward_kinematics.h"
#include "core/motion/normalizer.h"
#include "core/motion/pose.h"
#include "core/motion/skeleton.h"

namespace llanim::train {

struct LossWeights {
  double rot = 1, pos = 0.01, root_pos = 0.01, vel = 0.5, root_vel = 0.5, acc = 0.5, kinetic = 0.2;
  double energy = 0;                        // loss.energy: weight of the bone-energy term (0 = off)
  std::vector<int64_t> energy_windows{8};   // loss.energy_windows: window lengths (frames), each >= 2
  // loss.energy_per_bone: each bone's energies are divided by the root mean square of its target
  // energies on the training data (plus energy_floor squared under the root), so that a bone that
  // moves little (the head's nod) counts as much as one that moves a lot (the arms'); false: unit
  // directions as they are.
  bool energy_per_bone = false;
  double energy_floor = 0.05;               // loss.energy_floor: in units of a bone's direction (0.05 = 3 degrees)
  // Per window length (energy_windows' order), per bone (bone_joints() order): that divisor,
  // filled by the trainer from the training clips (GestureLoss::bone_energy_rms). Empty: each
  // batch's own targets give it (for direct use of the loss; a data-parallel run would then
  // differ from one process, whose batch is the whole global batch).
  std::vector<std::vector<double>> bone_energy_rms;
  // loss.norm: the distance of every term: L1 (|a - b|, the paper's) or L2 (squared error).
  enum class Norm { L1, L2 };
  Norm norm = Norm::L1;
  // loss.scale "static": each term is divided by its value for a static mean pose on the training
  // data (static_scale, filled by the trainer), so that every term is 1 for a model that does not
  // move and the weights say how much each matters, whatever the skeleton's units. "none": raw
  // units (cm, per frame), for which the UEA weights above were chosen.
  bool scale_by_static = false;
  std::map<std::string, double> static_scale;   // term -> divisor (absent = 1)
  bool detach_positions = false;
  bool end_sites = true;   // end sites take part in the position terms
  bool seams = true;       // the trainer prepends the previous segment's last 2 frames (docs/method.md "Loss")
  // loss.seam_terms: the prepended frames count only as the earlier ends of differences
  // ("differences") or in every term's mean, as the authors' train.py computes it on the joined
  // W + 2 frames ("all"; their prediction is detached either way).
  bool seam_in_every_term = false;
  // From the `loss:` section; Error naming the key for a negative weight.
  static LossWeights from_config(const config::Config& cfg);
};

class GestureLoss {
 public:
  GestureLoss(const motion::Skeleton& skeleton, const motion::PoseLayout& layout, const motion::Normalizer& normalizer,
              LossWeights weights);

  struct Terms {
    torch::Tensor total;                          // scalar, weighted sum
    std::map<std::string, torch::Tensor> parts;   // unweighted: rot, pos, root_pos, vel, root_vel, acc, kinetic, energy
  };
  // pred, target: (B, W, pose_dim) normalised; valid: (B, W) bool or float, the frames that count.
  // The first `context` frames (e.g. the last frames of the previous segment, prediction
  // detached) count only as the earlier ends of velocity and acceleration differences: a
  // difference counts when every frame in it is valid, its last frame is not context and, when
  // clip_ids (B, W) int64 is given, all its frames belong to one clip (a stream that crosses from
  // one clip into the next has no velocity there).
  Terms operator()(const torch::Tensor& pred, const torch::Tensor& target, const torch::Tensor& valid,
                   int64_t context = 0, const torch::Tensor& clip_ids = {}) const;

  // pose: (..., pose_dim) de-normalised -> (..., P, 3) root-relative positions of the joints the
  // position terms use (in skeleton order), differentiable.
  torch::Tensor joint_positions(const torch::Tensor& pose) const;
  // Per window length of weights().energy_windows and per bone: the root mean square of the
  // target energies over every window of `targets` (each (T, pose_dim) normalised), with the
  // floor: the divisors of energy_per_bone (LossWeights::bone_energy_rms).
  std::vector<std::vector<double>> bone_energy_rms(const std::vector<torch::Tensor>& targets) const;
  // (..., pose_dim) normalised -> de-normalised.
  torch::Tensor denormalize(const torch::Tensor& x) const;

  const LossWeights& weights() const { return weights_; }
  const std::vector<int64_t>& position_joints() const { return position_joints_; }
  const std::vector<int64_t>& bone_joints() const { return bone_joints_; }
  // The body part (core/motion/body_parts.h) of every pose dimension: its joint's, "" for the root
  // translation and joints of no part.
  std::vector<std::string> dimension_parts() const;

 private:
  motion::Skeleton skeleton_;
  motion::PoseLayout layout_;
  motion::KinematicTree tree_;
  LossWeights weights_;
  torch::Tensor center_, scale_;          // (pose_dim) float64
  std::vector<int64_t> position_joints_;  // joints of the position terms
  torch::Tensor position_index_;          // the same as an int64 tensor
  std::vector<int64_t> slot_;             // per joint: its rotation slot, or R (identity) for end sites
  torch::Tensor slot_index_;
  std::vector<int64_t> bone_joints_;      // joints whose bone (from the parent) the energy term uses
  torch::Tensor bone_child_index_, bone_parent_index_, bone_length_;   // (K), (K), (K) float64
  // pose: (..., pose_dim) de-normalised -> (..., J, 3) every joint's position relative to the root.
  torch::Tensor root_relative_positions(const torch::Tensor& pose) const;
  // p: (..., J, 3) root-relative positions -> (..., K, 3) unit bone directions.
  torch::Tensor bones_of(const torch::Tensor& p) const;
};

}  // namespace llanim::train
