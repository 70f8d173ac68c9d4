// An FGD feature extractor of either kind, detected from the checkpoint's contents:
//
//   official  the GENEA 2023 fgd_autoencoder_30.bin ({pose_dim, n_frames, gen_dict}): the 56
//             joints and fixed normalisation of the challenge (eval/fgd.h); pose_dim must be 168.
//   llanim    a `llanim train-fgd` checkpoint: the same dict plus `llanim_fgd` = {format, joints,
//             mean, std, stride, ...} describing its own joint set and normalisation (any
//             skeleton). Both are torch zip archives (Python's torch.load reads them too).
//
// Features: world positions of the checkpoint's joints (F, 3K) -> (x - mean) / std -> chunks of
// n_frames at stride n_frames / 2 (range(0, F - n_frames, stride), the official chunking: 30 and
// 15 for both kinds) -> the encoder (float32, eval mode) -> 32-d latents. With the official
// checkpoint this is exactly FgdEvaluator's pipeline.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/motion/skeleton.h"
#include "eval/fgd_autoencoder.h"

namespace llanim::eval {

class FgdModel {
 public:
  enum class Kind { Official, Llanim };

  // Errors (naming the file): missing, truncated or not a torch zip checkpoint, neither kind,
  // shapes that do not match the architecture.
  static FgdModel load(const std::filesystem::path& checkpoint);

  Kind kind() const { return kind_; }
  const char* kind_name() const { return kind_ == Kind::Official ? "official-genea2023" : "llanim"; }
  const std::filesystem::path& path() const { return path_; }
  const std::vector<std::string>& joints() const { return joints_; }
  const torch::Tensor& mean() const { return mean_; }  // (D) float64
  const torch::Tensor& std() const { return std_; }    // (D) float64
  int64_t n_frames() const { return n_frames_; }
  int64_t stride() const { return stride_; }
  int64_t pose_dim() const { return static_cast<int64_t>(joints_.size()) * 3; }

  // Joint indices of this model's joints in `skeleton`; Error naming the first missing joint.
  std::vector<int64_t> joint_index(const motion::Skeleton& skeleton) const;
  // world (F, J, 3) -> normalised chunks (C, n_frames, D) float64 (C = 0 when F <= n_frames).
  torch::Tensor chunks(const torch::Tensor& world, const std::vector<int64_t>& joint_index) const;
  // chunks (C, n_frames, D) -> latents (C, 32) float64. Thread-safe (eval-mode forward).
  torch::Tensor latents(const torch::Tensor& chunks) const;

 private:
  Kind kind_ = Kind::Official;
  std::filesystem::path path_;
  std::vector<std::string> joints_;
  torch::Tensor mean_, std_;
  int64_t n_frames_ = 30, stride_ = 15;
  mutable FgdAutoencoder model_{nullptr};
};

}  // namespace llanim::eval
