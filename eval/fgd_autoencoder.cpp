// The official GENEA 2023 FGD encoder and loading it from the official torch checkpoint.
#include "eval/fgd_autoencoder.h"

#include <limits>
#include <set>
#include <sstream>

#include "core/util/error.h"
#include "eval/torch_pickle.h"

namespace llanim::eval {

namespace nn = torch::nn;

ConvNormReluImpl::ConvNormReluImpl(int64_t in_channels, int64_t out_channels, bool downsample) {
  const int64_t k = downsample ? 4 : 3, s = downsample ? 2 : 1;
  push_back(nn::Conv1d(nn::Conv1dOptions(in_channels, out_channels, k).stride(s)));
  push_back(nn::BatchNorm1d(out_channels));
  push_back(nn::LeakyReLU(nn::LeakyReLUOptions().negative_slope(0.2)));
}

int64_t FgdEncoderImpl::conv_output_frames(int64_t n_frames) {
  const int64_t after_two = n_frames - 4;                // two k3 convolutions
  const int64_t after_down = (after_two - 4) / 2 + 1;    // k4 stride 2
  return after_down - 2;                                 // final k3 convolution
}

FgdEncoderImpl::FgdEncoderImpl(int64_t pose_dim_, int64_t n_frames_)
    : pose_dim(pose_dim_), n_frames(n_frames_) {
  const int64_t frames = conv_output_frames(n_frames);
  if (pose_dim <= 0 || frames <= 0)
    throw Error("FGD encoder: pose_dim " + std::to_string(pose_dim) + ", n_frames " +
                std::to_string(n_frames) + " too small for the conv stack");
  net = register_module(
      "net", nn::Sequential(ConvNormRelu(pose_dim, 128, false), ConvNormRelu(128, 64, false),
                            ConvNormRelu(64, 64, true), nn::Conv1d(nn::Conv1dOptions(64, 32, 3))));
  const auto identity = nn::LeakyReLUOptions().negative_slope(1.0);
  out_net = register_module(
      "out_net", nn::Sequential(nn::Linear(32 * frames, 256), nn::BatchNorm1d(256),
                                nn::LeakyReLU(identity), nn::Linear(256, 128),
                                nn::BatchNorm1d(128), nn::LeakyReLU(identity),
                                nn::Linear(128, 32)));
}

torch::Tensor FgdEncoderImpl::forward(const torch::Tensor& poses) {
  if (poses.dim() != 3 || poses.size(1) != n_frames || poses.size(2) != pose_dim) {
    std::ostringstream os;
    os << "FGD encoder expects (B, " << n_frames << ", " << pose_dim << "), got " << poses.sizes();
    throw Error(os.str());
  }
  auto out = net->forward(poses.transpose(1, 2));  // (B, pose_dim, T): channels are the dims
  return out_net->forward(out.flatten(1));
}

FgdAutoencoderImpl::FgdAutoencoderImpl(int64_t pose_dim_, int64_t n_frames_)
    : pose_dim(pose_dim_), n_frames(n_frames_) {
  pose_encoder = register_module("pose_encoder", FgdEncoder(pose_dim, n_frames));
}

void load_state_dict(nn::Module& module, const std::map<std::string, torch::Tensor>& state,
                     const std::string& what, const std::string& ignore_prefix) {
  torch::NoGradGuard no_grad;
  std::set<std::string> used;
  auto copy = [&](const std::string& name, torch::Tensor& target) {
    const auto it = state.find(name);
    if (it == state.end()) throw Error(what + ": missing key " + name);
    if (it->second.sizes() != target.sizes()) {
      std::ostringstream os;
      os << what << ": " << name << " has shape " << it->second.sizes() << ", the module expects "
         << target.sizes();
      throw Error(os.str());
    }
    target.copy_(it->second.to(target.scalar_type()));
    used.insert(name);
  };
  for (auto& p : module.named_parameters(true)) copy(p.key(), p.value());
  for (auto& b : module.named_buffers(true)) copy(b.key(), b.value());
  for (const auto& [key, value] : state) {
    if (used.count(key)) continue;
    if (!ignore_prefix.empty() && key.rfind(ignore_prefix, 0) == 0) continue;
    throw Error(what + ": unexpected key " + key);
  }
}

void check_fgd_dimensions(const std::map<std::string, torch::Tensor>& state, int64_t pose_dim, int64_t n_frames,
                          const std::string& what) {
  const auto expect = [&](const std::string& key, std::vector<int64_t> shape, const std::string& from) {
    const auto it = state.find(key);
    if (it == state.end()) throw Error(what + ": missing key " + key);
    if (it->second.sizes() != torch::IntArrayRef(shape)) {
      std::ostringstream os;
      os << what << ": " << key << " has shape " << it->second.sizes() << ", but " << from << " needs "
         << torch::IntArrayRef(shape);
      throw Error(os.str());
    }
  };
  if (pose_dim <= 0 || n_frames <= 0 || FgdEncoderImpl::conv_output_frames(n_frames) <= 0)
    throw Error(what + ": pose_dim " + std::to_string(pose_dim) + ", n_frames " + std::to_string(n_frames) +
                " too small for the conv stack");
  expect("pose_encoder.net.0.0.weight", {128, pose_dim, 3}, "pose_dim " + std::to_string(pose_dim));
  const int64_t frames = FgdEncoderImpl::conv_output_frames(n_frames);
  if (frames > std::numeric_limits<int64_t>::max() / 32)
    throw Error(what + ": n_frames " + std::to_string(n_frames) + " is too large");
  expect("pose_encoder.out_net.0.weight", {256, 32 * frames}, "n_frames " + std::to_string(n_frames));
}

FgdAutoencoder load_fgd_autoencoder(const std::filesystem::path& checkpoint) {
  const PickleValue root = read_torch_pickle(checkpoint);
  int64_t pose_dim = 0, n_frames = 0;
  const PickleValue* gen_dict = nullptr;
  try {
    pose_dim = root.at("pose_dim").as_int();
    n_frames = root.at("n_frames").as_int();
    gen_dict = &root.at("gen_dict");
  } catch (const Error& e) {
    fail(checkpoint, e.what());
  }
  FgdAutoencoder model{nullptr};
  try {
    const auto state = state_dict(*gen_dict, "gen_dict");
    check_fgd_dimensions(state, pose_dim, n_frames, "gen_dict");
    model = FgdAutoencoder(pose_dim, n_frames);
    load_state_dict(*model, state, "gen_dict", "decoder.");
  } catch (const Error& e) {
    fail(checkpoint, e.what());
  }
  model->eval();
  for (auto& p : model->parameters()) p.set_requires_grad(false);
  return model;
}

}  // namespace llanim::eval
