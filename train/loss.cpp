// The geometric and kinetic loss (loss.h).
#include "train/loss.h"

#include <cmath>

#include "core/motion/body_parts.h"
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
  w.energy = weight("energy");
  w.energy_windows = cfg.get_ints("loss.energy_windows");
  if (w.energy > 0 && w.energy_windows.empty()) fail_config("loss.energy_windows", "needs at least one window length when loss.energy > 0");
  w.energy_per_bone = cfg.get_bool("loss.energy_per_bone");
  w.energy_floor = cfg.get_double("loss.energy_floor");
  if (!(w.energy_floor > 0)) fail_config("loss.energy_floor", "must be > 0, got " + std::to_string(w.energy_floor));
  for (const int64_t k : w.energy_windows)
    if (k < 2) fail_config("loss.energy_windows", "window lengths must be >= 2 frames, got " + std::to_string(k));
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
  std::vector<int64_t> parents;
  std::vector<double> lengths;
  for (const int64_t j : position_joints_) {
    const auto& o = skeleton.joints[j].offset;
    const double length = std::sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2]);
    if (skeleton.joints[j].parent < 0 || length < 1e-6) continue;   // no bone to point along
    bone_joints_.push_back(j);
    parents.push_back(skeleton.joints[j].parent);
    lengths.push_back(length);
  }
  bone_child_index_ = torch::tensor(bone_joints_, torch::kInt64);
  bone_parent_index_ = torch::tensor(parents, torch::kInt64);
  bone_length_ = torch::tensor(lengths, torch::kFloat64);
}

std::vector<std::string> GestureLoss::dimension_parts() const {
  std::vector<std::string> out(static_cast<size_t>(layout_.dim()));
  for (size_t r = 0; r < layout_.rotation_joints.size(); ++r) {
    const std::string part = motion::body_part(skeleton_.joints[layout_.rotation_joints[r]].name);
    for (size_t k = 0; k < 6; ++k) out[3 + 6 * r + k] = part;
  }
  return out;
}

torch::Tensor GestureLoss::denormalize(const torch::Tensor& x) const {
  return x * scale_.to(x.options()) + center_.to(x.options());
}

torch::Tensor GestureLoss::root_relative_positions(const torch::Tensor& pose) const {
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
  return p - p.select(-2, layout_.root_joint).unsqueeze(-2);
}

torch::Tensor GestureLoss::joint_positions(const torch::Tensor& pose) const {
  return root_relative_positions(pose).index_select(-2, position_index_.to(pose.device()));
}

torch::Tensor GestureLoss::bones_of(const torch::Tensor& p) const {
  const auto bone = p.index_select(-2, bone_child_index_.to(p.device())) -
                    p.index_select(-2, bone_parent_index_.to(p.device()));   // (..., K, 3)
  // A bone's length is its OFFSET's: rotations do not change it, so dividing by the constant
  // gives unit vectors without a norm in the graph.
  return bone / bone_length_.to(p.options()).unsqueeze(-1);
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

// Per window of k frames (stride max(1, k / 2)) and bone: the temporal std of a bone direction.
// u: (B, T, K, 3) -> (B, nW, K); T >= k.
torch::Tensor window_energy(const torch::Tensor& u, int64_t k) {
  const auto w = u.unfold(1, k, std::max<int64_t>(1, k / 2));   // (B, nW, K, 3, k)
  const auto var = (w - w.mean(-1, /*keepdim=*/true)).square().mean(-1).sum(-1);   // (B, nW, K)
  // The small floor keeps the square root's gradient finite for a bone that does not move.
  return (var + 1e-8).sqrt();
}

// The energy term: the distance between predicted and target window energies, averaged over the
// windows whose frames all count (frames, and one clip: same) and over bones and window lengths; with
// per_bone each bone's energies are first divided by the root mean square of its target energies
// over those windows (floored at `floor`).
// pred_u, tgt_u: (B, T, K, 3); frames: (B, T) the frames that count; same: (B, T - 1).
torch::Tensor energy_term(const torch::Tensor& pred_u, const torch::Tensor& tgt_u, const torch::Tensor& frames,
                          const torch::Tensor& same, const LossWeights& weights) {
  const auto& windows = weights.energy_windows;
  const double floor = weights.energy_floor;
  torch::Tensor sum = torch::zeros({}, pred_u.options());
  int64_t used = 0;
  const int64_t T = pred_u.size(1);
  for (size_t i = 0; i < windows.size(); ++i) {
    const int64_t k = windows[i];
    if (k > T) continue;
    const int64_t stride = std::max<int64_t>(1, k / 2);
    auto mw = frames.unfold(1, k, stride).prod(-1);                           // (B, nW)
    mw = mw * same.unfold(1, k - 1, stride).prod(-1);
    auto ep = window_energy(pred_u, k), et = window_energy(tgt_u, k);   // (B, nW, K)
    if (weights.energy_per_bone) {
      torch::Tensor unit;   // (K)
      if (i < weights.bone_energy_rms.size()) {
        if (static_cast<int64_t>(weights.bone_energy_rms[i].size()) != ep.size(-1))
          throw Error("loss: " + std::to_string(weights.bone_energy_rms[i].size()) + " per-bone energy divisors for " +
                      std::to_string(ep.size(-1)) + " bones (loss.energy_per_bone: computed for another skeleton?)");
        unit = torch::tensor(weights.bone_energy_rms[i], torch::kFloat64).to(ep.options());
      } else {
        const auto mean_sq = (et.square() * mw.unsqueeze(-1)).sum(std::vector<int64_t>{0, 1}) / mw.sum().clamp_min(1.0);
        unit = (mean_sq + floor * floor).sqrt().detach();
      }
      ep = ep / unit;
      et = et / unit;
    }
    sum = sum + masked_distance(ep, et, mw, weights.norm);
    ++used;
  }
  return used ? sum / double(used) : sum;
}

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
  // One forward-kinematics pass per side serves the position terms and the energy term's bones.
  const auto pred_all = root_relative_positions(pred_pose);   // (B, T, J, 3)
  const auto pred_pos = pred_all.index_select(-2, position_index_.to(pred.device()));   // (B, T, P, 3)
  const auto pred_root = pred_pose.narrow(-1, 0, 3);          // (B, T, 3)
  torch::Tensor tgt_all, tgt_pos, tgt_root;
  {
    torch::NoGradGuard no_grad;
    const auto tgt_pose = denormalize(target.detach());
    tgt_all = root_relative_positions(tgt_pose);
    tgt_pos = tgt_all.index_select(-2, position_index_.to(pred.device()));
    tgt_root = tgt_pose.narrow(-1, 0, 3);
  }
  out.parts["pos"] = masked_distance(pred_pos, tgt_pos, m0, weights_.norm);
  out.parts["root_pos"] = masked_distance(pred_root, tgt_root, m0, weights_.norm);
  const auto pred_vel = frame_diff(pred_pos), tgt_vel = frame_diff(tgt_pos);
  out.parts["vel"] = masked_distance(pred_vel, tgt_vel, m1, weights_.norm);
  out.parts["root_vel"] = masked_distance(frame_diff(pred_root), frame_diff(tgt_root), m1, weights_.norm);
  out.parts["kinetic"] = masked_distance(pred_vel.square(), tgt_vel.square(), m1, weights_.norm);
  out.parts["acc"] = T > 2 ? masked_distance(frame_diff(pred_vel), frame_diff(tgt_vel), m2, weights_.norm) : torch::zeros({}, pred.options());
  if (weights_.energy > 0) {   // off, it costs nothing (and the authors' profile has no such term)
    torch::Tensor tgt_u;
    {
      torch::NoGradGuard no_grad;
      tgt_u = bones_of(tgt_all);
    }
    // Context frames (the previous segment's last frames, prediction detached) are real motion:
    // windows may start in them, which gives a 30-frame segment a full 16-frame window more.
    out.parts["energy"] = energy_term(bones_of(pred_all), tgt_u, v, same, weights_);
  }

  const auto& w = weights_;
  const auto term = [&](const char* name, double weight) {
    const auto it = w.static_scale.find(name);
    const double scale = w.scale_by_static && it != w.static_scale.end() && it->second > 0 ? it->second : 1.0;
    return out.parts[name] * (weight / scale);
  };
  out.total = term("rot", w.rot) + term("pos", w.pos) + term("root_pos", w.root_pos) + term("vel", w.vel) +
              term("root_vel", w.root_vel) + term("acc", w.acc) + term("kinetic", w.kinetic);
  if (w.energy > 0) out.total = out.total + term("energy", w.energy);
  return out;
}

std::vector<std::vector<double>> GestureLoss::bone_energy_rms(const std::vector<torch::Tensor>& targets) const {
  torch::NoGradGuard no_grad;
  const auto K = static_cast<int64_t>(bone_joints_.size());
  std::vector<std::vector<double>> out;
  for (const int64_t k : weights_.energy_windows) {
    auto sum_sq = torch::zeros({K}, torch::kFloat64);
    int64_t windows = 0;
    for (const auto& t : targets) {
      if (t.dim() != 2 || t.size(0) < k) continue;
      const auto e = window_energy(bones_of(root_relative_positions(denormalize(t.to(torch::kFloat64)))).unsqueeze(0), k);
      sum_sq += e.square().sum(std::vector<int64_t>{0, 1});
      windows += e.size(1);
    }
    const auto rms = (sum_sq / double(std::max<int64_t>(1, windows)) + weights_.energy_floor * weights_.energy_floor).sqrt();
    out.emplace_back(rms.data_ptr<double>(), rms.data_ptr<double>() + K);
  }
  return out;
}

}  // namespace llanim::train
