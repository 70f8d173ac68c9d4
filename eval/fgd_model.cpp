// Loading either kind of FGD checkpoint and extracting latents (see fgd_model.h).
#include "eval/fgd_model.h"

#include <algorithm>
#include <sstream>

#include "core/util/error.h"
#include "eval/fgd.h"
#include "eval/torch_pickle.h"

namespace llanim::eval {

FgdModel FgdModel::load(const std::filesystem::path& checkpoint) {
  const PickleValue root = read_torch_pickle(checkpoint);
  FgdModel m;
  m.path_ = checkpoint;
  int64_t pose_dim = 0;
  const PickleValue* gen_dict = nullptr;
  try {
    pose_dim = root.at("pose_dim").as_int();
    m.n_frames_ = root.at("n_frames").as_int();
    gen_dict = &root.at("gen_dict");
    if (const PickleValue* meta = root.find("llanim_fgd")) {
      m.kind_ = Kind::Llanim;
      if (meta->at("format").as_int() != 1)
        throw Error("llanim_fgd format " + std::to_string(meta->at("format").as_int()) + " is not supported");
      const PickleValue& joints = meta->at("joints");
      if (joints.kind != PickleValue::Kind::List && joints.kind != PickleValue::Kind::Tuple)
        throw Error("llanim_fgd.joints is not a list");
      for (const auto& j : joints.items) m.joints_.push_back(j->as_string());
      m.mean_ = meta->at("mean").as_tensor().to(torch::kFloat64).flatten().clone();
      m.std_ = meta->at("std").as_tensor().to(torch::kFloat64).flatten().clone();
      m.stride_ = meta->at("stride").as_int();
    } else {
      m.kind_ = Kind::Official;
      for (const auto& j : genea2023_fgd_joints()) m.joints_.emplace_back(j.name);
      m.mean_ = genea2023_fgd_mean();
      m.std_ = genea2023_fgd_std();
      m.stride_ = kFgdChunkStride;
    }
  } catch (const Error& e) {
    fail(checkpoint, e.what());
  }
  const int64_t D = m.pose_dim();
  if (pose_dim != D || m.mean_.numel() != D || m.std_.numel() != D)
    fail(checkpoint, "pose_dim " + std::to_string(pose_dim) + " but " + std::to_string(m.joints_.size()) +
                         " joints (" + std::to_string(D) + " values), mean " + std::to_string(m.mean_.numel()) +
                         ", std " + std::to_string(m.std_.numel()));
  if (m.stride_ < 1 || m.n_frames_ < 1) fail(checkpoint, "n_frames and stride must be positive");
  if ((m.std_ <= 0).any().item<bool>()) fail(checkpoint, "normalisation std has values <= 0");
  try {
    const auto state = state_dict(*gen_dict, "gen_dict");
    check_fgd_dimensions(state, pose_dim, m.n_frames_, "gen_dict");
    m.model_ = FgdAutoencoder(pose_dim, m.n_frames_);
    load_state_dict(*m.model_, state, "gen_dict", "decoder.");
  } catch (const Error& e) {
    fail(checkpoint, e.what());
  } catch (const c10::Error& e) {
    fail(checkpoint, e.what_without_backtrace());
  }
  m.model_->eval();
  for (auto& p : m.model_->parameters()) p.set_requires_grad(false);
  return m;
}

std::vector<int64_t> FgdModel::joint_index(const motion::Skeleton& skeleton) const {
  std::vector<int64_t> idx;
  for (const auto& n : joints_) {
    const int j = skeleton.find(n);
    if (j < 0)
      throw Error("FGD checkpoint " + path_.string() + " (" + kind_name() + ") needs joint '" + n +
                  "', which the skeleton (" + std::to_string(skeleton.num_joints()) + " joints) lacks");
    idx.push_back(j);
  }
  return idx;
}

torch::Tensor FgdModel::chunks(const torch::Tensor& world, const std::vector<int64_t>& index) const {
  const int64_t F = world.size(0), D = pose_dim();
  const auto x = (world.to(torch::kFloat64).index_select(1, torch::tensor(index, torch::kLong)).reshape({F, D}) -
                  mean_) /
                 std_;
  std::vector<torch::Tensor> c;
  for (int64_t i = 0; i < F - n_frames_; i += stride_) c.push_back(x.slice(0, i, i + n_frames_));
  if (c.empty()) return torch::empty({0, n_frames_, D}, torch::kFloat64);
  return torch::stack(c);
}

torch::Tensor FgdModel::latents(const torch::Tensor& chunks) const {
  torch::NoGradGuard no_grad;
  if (chunks.size(0) == 0) return torch::empty({0, 32}, torch::kFloat64);
  const auto x = chunks.to(torch::kFloat32);
  std::vector<torch::Tensor> out;
  constexpr int64_t kBatch = 512;  // eval-mode BatchNorm: chunks are independent
  for (int64_t i = 0; i < x.size(0); i += kBatch)
    out.push_back(model_->encode(x.slice(0, i, std::min(i + kBatch, x.size(0)))));
  return torch::cat(out).to(torch::kFloat64);
}

}  // namespace llanim::eval
