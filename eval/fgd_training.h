// Training an own FGD autoencoder (`llanim train-fgd`, docs/metrics.md) on the world joint positions of a
// motion cache, for skeletons other than GENEA's or other joint sets. The architecture is the
// official one (Yoon et al.'s EmbeddingNet as shipped with GENEA 2023): the encoder of
// eval/fgd_autoencoder.h and its decoder
//   pre_net  Linear(32, 64), BatchNorm1d, LeakyReLU(True) (slope 1: identity), Linear(64, 4 n)
//   net      view (B, 4, n); ConvTranspose1d(4, 32, 3), BN, LeakyReLU(0.2);
//            ConvTranspose1d(32, 32, 3), BN, LeakyReLU(0.2); Conv1d(32, 32, 3); Conv1d(32, D, 3)
// with the official key names, so the official checkpoint's full gen_dict loads into it.
// Training as train_AE.py: chunks of n_frames (30) at stride 15 of (x - mean) / std, mean and std
// per dimension over all training frames (std floored at min_std), shuffled batches of 64 (the
// last partial batch dropped), Adam lr 5e-4, betas (0.5, 0.999), 50 epochs; loss per chunk =
// mean L1(recon - x) + mean L1 of frame differences, summed over the batch.
// The checkpoint (written atomically) is a torch zip archive {pose_dim, n_frames, gen_dict,
// llanim_fgd: {format 1, joints, mean, std, stride, epochs, loss, ...}} (eval/fgd_model.h).
#pragma once

#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "data/genea.h"
#include "eval/fgd_autoencoder.h"

namespace llanim::config {
class Config;
}

namespace llanim::eval {

// feat (B, 32) -> poses (B, n_frames, pose_dim).
struct FgdDecoderImpl : torch::nn::Module {
  FgdDecoderImpl(int64_t pose_dim, int64_t n_frames);
  torch::Tensor forward(const torch::Tensor& feat);
  int64_t pose_dim, n_frames;
  torch::nn::Sequential pre_net{nullptr}, net{nullptr};
};
TORCH_MODULE(FgdDecoder);

// The trainable EmbeddingNet: `pose_encoder` + `decoder`.
struct FgdEmbeddingNetImpl : torch::nn::Module {
  FgdEmbeddingNetImpl(int64_t pose_dim, int64_t n_frames);
  // poses (B, n_frames, pose_dim) -> {latent (B, 32), reconstruction (B, n_frames, pose_dim)}
  std::pair<torch::Tensor, torch::Tensor> forward(const torch::Tensor& poses);
  FgdEncoder pose_encoder{nullptr};
  FgdDecoder decoder{nullptr};
};
TORCH_MODULE(FgdEmbeddingNet);

// The official reconstruction loss: per chunk mean |recon - x| + mean |diff(recon) - diff(x)|
// over frames and dimensions, summed over the batch. x, recon: (B, n_frames, D).
torch::Tensor fgd_reconstruction_loss(const torch::Tensor& recon, const torch::Tensor& x);

struct FgdTrainOptions {
  std::filesystem::path cache;                    // `llanim prepare` output
  std::vector<std::string> splits = {data::kTrainSplit};
  std::vector<std::string> roles = {"main-agent"};
  std::string joint_set = "all";                  // fgd | all | list (eval/fd_stats.h)
  std::vector<std::string> joints;
  int64_t n_frames = 30, stride = 15, epochs = 50, batch_size = 64;
  double lr = 5e-4, beta1 = 0.5, beta2 = 0.999, min_std = 0.1;
  uint64_t seed = 1;
  static FgdTrainOptions from_config(const config::Config& cfg);  // `evaluate.train_fgd`
};

struct FgdTrainReport {
  std::vector<std::string> joints;
  int64_t tracks = 0, frames = 0, chunks = 0, batches_per_epoch = 0;
  std::vector<double> epoch_loss;  // mean per-chunk loss of each epoch
  double seconds = 0;
};

// Trains and writes the checkpoint to `out` (atomically). `progress(epoch, loss)` after every
// epoch. Errors: no cache, no track of the chosen splits/roles, unknown joints, fewer chunks than
// one batch.
FgdTrainReport train_fgd_autoencoder(const FgdTrainOptions& options, const std::filesystem::path& out,
                                     const std::function<void(int64_t, double)>& progress = {});

}  // namespace llanim::eval
