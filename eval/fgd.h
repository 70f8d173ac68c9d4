// The official GENEA 2023 Frechet Gesture Distance: world positions of 56 joints (168 values per
// frame, joint-major xyz) -> normalised with the challenge's fixed mean/std -> chunks of 30
// frames at stride 15 (`for i in range(0, n - 30, 15)`, so the last possible chunk is never
// taken) -> the official encoder (fgd_autoencoder_30.bin) -> 32-d latents; FGD is the Frechet
// distance of the real and generated latent sets. `fgd_raw_space` is the same distance on the
// normalised chunks themselves (30 * 168 = 5040 values each), as the official evaluator's
// get_fgd(use_feat_space=False).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/motion/skeleton.h"
#include "eval/fgd_autoencoder.h"

namespace llanim::eval {

struct FgdJoint {
  const char* name;
  double mean[3];  // normalisation mean of the joint's world x, y, z (cm)
  double std[3];
};

// The 56 joints the official extractor reads, in input order (body_world first), with the
// normalisation statistics shipped with the challenge's train_AE.py.
const std::vector<FgdJoint>& genea2023_fgd_joints();
// (168) float64, joint-major xyz.
torch::Tensor genea2023_fgd_mean();
torch::Tensor genea2023_fgd_std();

constexpr int64_t kFgdChunkFrames = 30;
constexpr int64_t kFgdChunkStride = 15;

// world: (F, J, 3) positions of every joint of `skeleton` (forward_kinematics.h order)
// -> (F, 168) of the FGD joints. Error naming a joint the skeleton lacks.
torch::Tensor select_fgd_joints(const torch::Tensor& world, const motion::Skeleton& skeleton);

// positions: (F, 168) or (F, 56, 3) -> normalised chunks (C, frames, 168) float64 with
// C = len(range(0, F - frames, stride)) (0 when F <= frames).
torch::Tensor fgd_chunks(const torch::Tensor& positions, int64_t frames = kFgdChunkFrames,
                         int64_t stride = kFgdChunkStride);

// BVH file -> (F, 168) world positions of the FGD joints (forward kinematics as pymo's position
// parameterizer computes them). Errors name the file.
torch::Tensor fgd_positions_from_bvh(const std::filesystem::path& bvh);
// The *.bvh files of a directory, sorted by name (the official scripts glob and sort). Error
// naming the directory when it is missing or holds no BVH.
std::vector<std::filesystem::path> bvh_files_in(const std::filesystem::path& dir);

struct FgdResult {
  double fgd = 0.0;            // Frechet distance of the latents (the reported FGD)
  double fgd_raw_space = 0.0;  // Frechet distance of the normalised chunks
  int64_t chunks_real = 0, chunks_generated = 0;
};

class FgdEvaluator {
 public:
  // Loads the official checkpoint (fgd_autoencoder_30.bin); its pose_dim must be 168.
  explicit FgdEvaluator(const std::filesystem::path& checkpoint);

  // chunks: (C, n_frames, 168) normalised -> latents (C, 32) float64. The encoder runs in
  // float32 on the chunks rounded to float32, as the official evaluator does.
  torch::Tensor latents(const torch::Tensor& chunks) const;

  // Chunks of every clip, concatenated: clips are (F_i, 168) or (F_i, 56, 3) world positions.
  torch::Tensor chunks_of(const std::vector<torch::Tensor>& clips) const;

  // FGD between two sets of clips given as positions. Error when a side has fewer than 2 chunks.
  FgdResult compare_positions(const std::vector<torch::Tensor>& real,
                              const std::vector<torch::Tensor>& generated) const;
  // FGD between two sets of BVH files, or the *.bvh files of two directories.
  FgdResult compare_bvh(const std::vector<std::filesystem::path>& real,
                        const std::vector<std::filesystem::path>& generated) const;
  FgdResult compare_bvh_dirs(const std::filesystem::path& real_dir,
                             const std::filesystem::path& generated_dir) const;
  // Same, from already chunked (C, n_frames, 168) sets.
  FgdResult compare_chunks(const torch::Tensor& real, const torch::Tensor& generated) const;

  int64_t n_frames() const { return model_->n_frames; }

 private:
  mutable FgdAutoencoder model_{nullptr};  // forward is non-const in LibTorch
};

}  // namespace llanim::eval
