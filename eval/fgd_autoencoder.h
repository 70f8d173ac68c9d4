// The motion autoencoder of the official GENEA 2023 FGD (Yoon et al. 2020's EmbeddingNet as
// shipped with the challenge): only its encoder is needed to compute FGD. Submodule names follow
// the Python module tree, so the checkpoint's `gen_dict` keys map by name
// ("pose_encoder.net.0.0.weight", ..., "pose_encoder.out_net.6.bias").
//
// Precision: the official checkpoint holds float32 weights and the official evaluator feeds
// float32 chunks, so the encoder runs in float32 by default; `.to(torch::kFloat64)` works too.
#pragma once

#include <filesystem>
#include <map>
#include <string>

#include <torch/torch.h>

namespace llanim::eval {

// Conv1d (k3, or k4 stride 2 when `downsample`), BatchNorm1d, LeakyReLU(0.2); no padding.
// A Sequential subclass because LibTorch cannot nest plain Sequentials (templated forward).
struct ConvNormReluImpl : torch::nn::SequentialImpl {
  ConvNormReluImpl(int64_t in_channels, int64_t out_channels, bool downsample);
  // x: (B, C_in, T) -> (B, C_out, T')
  torch::Tensor forward(torch::Tensor x) { return SequentialImpl::forward(std::move(x)); }
};
TORCH_MODULE(ConvNormRelu);

// poses (B, n_frames, pose_dim) -> latent (B, 32).
struct FgdEncoderImpl : torch::nn::Module {
  FgdEncoderImpl(int64_t pose_dim, int64_t n_frames);
  torch::Tensor forward(const torch::Tensor& poses);

  // Length of the conv stack's output for `n_frames` input frames (10 for 30).
  static int64_t conv_output_frames(int64_t n_frames);

  int64_t pose_dim, n_frames;
  // net: 3 x ConvNormRelu (168->128, 128->64, 64->64 downsampling), then Conv1d 64->32 k3.
  torch::nn::Sequential net{nullptr};
  // out_net: Linear(32*L, 256), BN, LeakyReLU(1.0), Linear(256, 128), BN, LeakyReLU(1.0),
  // Linear(128, 32). The Python source built those activations as `LeakyReLU(True)`: slope 1.0,
  // i.e. the identity; kept as modules so that the indices (and key names) match.
  torch::nn::Sequential out_net{nullptr};
};
TORCH_MODULE(FgdEncoder);

// The autoencoder as the checkpoint names it. Only the encoder is built for now; the decoder
// (`decoder.*` keys) is needed only to train an own FGD autoencoder (docs/metrics.md) and will be added
// as a `decoder` submodule then.
struct FgdAutoencoderImpl : torch::nn::Module {
  FgdAutoencoderImpl(int64_t pose_dim, int64_t n_frames);
  // poses (B, n_frames, pose_dim) -> latent (B, 32)
  torch::Tensor encode(const torch::Tensor& poses) { return pose_encoder->forward(poses); }

  int64_t pose_dim, n_frames;
  FgdEncoder pose_encoder{nullptr};
};
TORCH_MODULE(FgdAutoencoder);

// Copies every parameter and buffer of `module` from `state` by name. Errors (naming `what`) for
// a missing key, a shape mismatch, or a key that is neither used nor under `ignore_prefix`.
void load_state_dict(torch::nn::Module& module, const std::map<std::string, torch::Tensor>& state,
                     const std::string& what, const std::string& ignore_prefix = "");

// Checks a checkpoint's `pose_dim` and `n_frames` against the shapes of the first convolution
// ((128, pose_dim, 3)) and the first linear layer ((256, 32 * conv frames)) in its state dict
// before any network is built: the file's own tensors bound both numbers, so a crafted header
// cannot ask for a huge network. Error (naming `what`) on a mismatch or a missing key.
void check_fgd_dimensions(const std::map<std::string, torch::Tensor>& state, int64_t pose_dim, int64_t n_frames,
                          const std::string& what);

// Reads a checkpoint {pose_dim, n_frames, gen_dict} (the official fgd_autoencoder_30.bin) and
// returns the autoencoder in eval mode (BatchNorm with running statistics), float32, no grad.
FgdAutoencoder load_fgd_autoencoder(const std::filesystem::path& checkpoint);

}  // namespace llanim::eval
