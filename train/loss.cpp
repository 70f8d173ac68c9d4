// The geometric and kinetic loss (loss.h).
#include "train/loss.h"

#include "core/motion/rotations.h"
#include "core/util/error.h"

namespace llanim::train {

LossWeights LossWeights::from_config(const config::Config& cfg) {
  LossWeights w;
  const auto weight = [&](const char* key) {
    const double v = cfg.get_double(std::string("loss.") + key);
    if (!(v >= 0.0)) fail_config(std::string("loss.") + key, "must be >= 0, got " + std::to_string(v));
    return v;
  };
  w.rot = weight("rot");
  w.pos = weight("pos");
  w.root_pos = weight("root_pos");
  w.vel = weight("vel");
  w.root_vel = weight("root_vel");
  w.acc = weight("acc");
  w.kinetic = weight("kinetic");
  w.detach_positions = cfg.get_bool("loss.detach_positions");
  w.end_sites = cfg.get_bool("loss.end_sites");
  w.seams = cfg.get_bool("loss.seams");
  const std::string seam_terms = cfg.get_string("loss.seam_terms");
  if (seam_terms == "all") w.seam_in_every_term = true;
  else if (seam_terms != "differences") fail_config("loss.seam_terms", "expected differences or all, got '" + seam_terms + "'");
  const std::string norm = cfg.get_string("loss.norm");
  if (norm == "l1") w.norm = Norm::L1;
  else if (norm == "l2") w.norm = Norm::L2;
  else fail_config("loss.norm", "expected l1 or l2, got '" + norm + "'");
  const std::string scale = cfg.get_string("loss.scale");
  if (scale == "static") w.scale_by_static = true;
  else if (scale != "none") fail_config("loss.scale", "expected none or static, got '" + scale + "'");
  return w;
}

GestureLoss::GestureLoss(const motion::Skeleton& skeleton, const motion::PoseLayout& layout,
                         const motion::Normalizer& normalizer, LossWeights weights)
    : skeleton_(skeleton), layout_(layout), tree_(motion::KinematicTree::from(skeleton)), weights_(weights) {
  if (normalizer.dim() != layout.dim())
    throw Error("loss: the normaliser has " + std::to_string(normalizer.dim()) + " dimensions, the pose layout " +
                std::to_string(layout.dim()));
  center_ = normalizer.center().to(torch::kFloat64);
  scale_ = normalizer.scale().to(torch::kFloat64);
  const int64_t J = skeleton.num_joints(), R = static_cast<int64_t>(layout.rotation_joints.size());
  slot_.assign(J, R);
  for (int64_t r = 0; r < R; ++r) slot_[layout.rotation_joints[r]] = r;
  for (int64_t j = 0; j < J; ++j) {
    if (j == layout.root_joint) continue;   // at the origin by construction
    if (skeleton.joints[j].end_site && !weights.end_sites) continue;
    position_joints_.push_back(j);
  }
  if (position_joints_.empty()) throw Error("loss: the skeleton has no joints besides the root for the position terms");
  position_index_ = torch::tensor(position_joints_, torch::kInt64);
  slot_index_ = torch::tensor(slot_, torch::kInt64);
}

torch::Tensor GestureLoss::denormalize(const torch::Tensor& x) const {
  return x * scale_.to(x.options()) + center_.to(x.options());
}

torch::Tensor GestureLoss::joint_positions(const torch::Tensor& pose) const {
  const int64_t R = static_cast<int64_t>(layout_.rotation_joints.size());
  if (pose.dim() < 1 || pose.size(-1) != layout_.dim())
    throw Error("loss: expected poses (..., " + std::to_string(layout_.dim()) + "), got " + c10::str(pose.sizes()));
  auto shape = pose.sizes().slice(0, pose.dim() - 1).vec();
  auto six = shape;
  six.insert(six.end(), {R, 6});
  const auto rot = motion::sixd_to_matrix(pose.narrow(-1, 3, 6 * R).reshape(six));   // (..., R, 3, 3)
  auto eye = shape;
  eye.insert(eye.end(), {1, 3, 3});
  const auto local = torch::cat({rot, torch::eye(3, pose.options()).expand(eye)}, -3).index_select(-3, slot_index_.to(pose.device()));
  // Root translation zero: offsets only, so positions are relative to the root's offset.
  const auto p = motion::forward_kinematics(tree_, local, tree_.offsets.to(pose.options()));   // (..., J, 3)
  return (p - p.select(-2, layout_.root_joint).unsqueeze(-2)).index_select(-2, position_index_.to(pose.device()));
}

namespace {

// Mean of |a - b| (L1) or (a - b)^2 (L2) over the frames with m = 1, all values of a frame.
// a, b: (B, T, ...); m: (B, T).
torch::Tensor masked_distance(const torch::Tensor& a, const torch::Tensor& b, const torch::Tensor& m,
                              LossWeights::Norm norm) {
  const auto diff = norm == LossWeights::Norm::L1 ? (a - b).abs() : (a - b).square();
  const int64_t per_frame = diff.numel() / std::max<int64_t>(1, diff.size(0) * diff.size(1));
  const auto per = diff.reshape({diff.size(0), diff.size(1), -1}).sum(-1);   // (B, T)
  return (per * m).sum() / (m.sum() * static_cast<double>(per_frame)).clamp_min(1.0);
}

torch::Tensor frame_diff(const torch::Tensor& x) { return x.narrow(1, 1, x.size(1) - 1) - x.narrow(1, 0, x.size(1) - 1); }

}  // namespace

GestureLoss::Terms GestureLoss::operator()(const torch::Tensor& pred, const torch::Tensor& target,
                                           const torch::Tensor& valid, int64_t context,
                                           const torch::Tensor& clip_ids) const {
  const int64_t D = layout_.dim();
  if (pred.dim() != 3 || pred.size(2) != D || target.sizes() != pred.sizes())
    throw Error("loss: expected prediction and target (B, W, " + std::to_string(D) + "), got " +
                c10::str(pred.sizes()) + " and " + c10::str(target.sizes()));
  const int64_t B = pred.size(0), T = pred.size(1);
  if (valid.sizes() != torch::IntArrayRef({B, T}))
    throw Error("loss: expected valid (" + std::to_string(B) + ", " + std::to_string(T) + "), got " +
                c10::str(valid.sizes()));
  if (context < 0 || context >= T)
    throw Error("loss: context must be in [0, " + std::to_string(T) + "), got " + std::to_string(context));

  // Frame masks: m0 for per-frame terms, m1 for first and m2 for second differences.
  const auto v = valid.to(pred.scalar_type());
  auto real = torch::ones({T}, v.options());
  if (context > 0 && !weights_.seam_in_every_term) real.narrow(0, 0, context).zero_();
  const auto m0 = v * real;
  if (clip_ids.defined() && clip_ids.sizes() != torch::IntArrayRef({B, T}))
    throw Error("loss: expected clip ids (" + std::to_string(B) + ", " + std::to_string(T) + "), got " +
                c10::str(clip_ids.sizes()));
  // same[t]: frames t and t + 1 belong to one clip.
  const auto same = clip_ids.defined() ? clip_ids.narrow(1, 1, T - 1).eq(clip_ids.narrow(1, 0, T - 1)).to(v.scalar_type())
                                       : torch::ones({B, T - 1}, v.options());
  const auto m1 = v.narrow(1, 1, T - 1) * v.narrow(1, 0, T - 1) * real.narrow(0, 1, T - 1) * same;
  const auto m2 = T > 2 ? m1.narrow(1, 1, T - 2) * v.narrow(1, 0, T - 2) * same.narrow(1, 0, T - 2)
                        : torch::zeros({B, 0}, v.options());

  Terms out;
  out.parts["rot"] = masked_distance(pred, target, m0, weights_.norm);

  const auto pose_for_positions = weights_.detach_positions ? pred.detach() : pred;
  const auto pred_pose = denormalize(pose_for_positions);
  const auto pred_pos = joint_positions(pred_pose);           // (B, T, P, 3)
  const auto pred_root = pred_pose.narrow(-1, 0, 3);          // (B, T, 3)
  torch::Tensor tgt_pos, tgt_root;
  {
    torch::NoGradGuard no_grad;
    const auto tgt_pose = denormalize(target.detach());
    tgt_pos = joint_positions(tgt_pose);
    tgt_root = tgt_pose.narrow(-1, 0, 3);
  }
  out.parts["pos"] = masked_distance(pred_pos, tgt_pos, m0, weights_.norm);
  out.parts["root_pos"] = masked_distance(pred_root, tgt_root, m0, weights_.norm);
  const auto pred_vel = frame_diff(pred_pos), tgt_vel = frame_diff(tgt_pos);
  out.parts["vel"] = masked_distance(pred_vel, tgt_vel, m1, weights_.norm);
  out.parts["root_vel"] = masked_distance(frame_diff(pred_root), frame_diff(tgt_root), m1, weights_.norm);
  out.parts["kinetic"] = masked_distance(pred_vel.square(), tgt_vel.square(), m1, weights_.norm);
  out.parts["acc"] = T > 2 ? masked_distance(frame_diff(pred_vel), frame_diff(tgt_vel), m2, weights_.norm) : torch::zeros({}, pred.options());

  const auto& w = weights_;
  const auto term = [&](const char* name, double weight) {
    const auto it = w.static_scale.find(name);
    const double scale = w.scale_by_static && it != w.static_scale.end() && it->second > 0 ? it->second : 1.0;
    return out.parts[name] * (weight / scale);
  };
  out.total = term("rot", w.rot) + term("pos", w.pos) + term("root_pos", w.root_pos) + term("vel", w.vel) +
              term("root_vel", w.root_vel) + term("acc", w.acc) + term("kinetic", w.kinetic);
  return out;
}

}  // namespace llanim::train
