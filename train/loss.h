// The LLAnimation training loss (docs/method.md): L1 terms on the pose vector and on joint positions
// from differentiable forward kinematics, with their temporal differences:
//   total = rot * L1(pose) + pos * L1(positions) + root_pos * L1(root)
//         + vel * L1(d positions) + root_vel * L1(d root) + acc * L1(d^2 positions)
//         + kinetic * L1((d positions)^2)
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
    std::map<std::string, torch::Tensor> parts;   // unweighted: rot, pos, root_pos, vel, root_vel, acc, kinetic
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
  // (..., pose_dim) normalised -> de-normalised.
  torch::Tensor denormalize(const torch::Tensor& x) const;

  const LossWeights& weights() const { return weights_; }
  const std::vector<int64_t>& position_joints() const { return position_joints_; }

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
};

}  // namespace llanim::train
