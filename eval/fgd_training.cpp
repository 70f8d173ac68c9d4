// Own FGD autoencoder: decoder, loss, training on a motion cache, checkpoint (see fgd_training.h).
#include "eval/fgd_training.h"

#include <torch/csrc/jit/serialization/pickle.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "core/config/config.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/motion_cache.h"
#include "eval/fd_stats.h"

namespace llanim::eval {

namespace nn = torch::nn;

FgdDecoderImpl::FgdDecoderImpl(int64_t pose_dim_, int64_t n_frames_) : pose_dim(pose_dim_), n_frames(n_frames_) {
  const auto identity = nn::LeakyReLUOptions().negative_slope(1.0);  // LeakyReLU(True) in the source
  const auto leaky = nn::LeakyReLUOptions().negative_slope(0.2);
  pre_net = register_module("pre_net", nn::Sequential(nn::Linear(32, 64), nn::BatchNorm1d(64), nn::LeakyReLU(identity),
                                                      nn::Linear(64, 4 * n_frames)));
  net = register_module(
      "net", nn::Sequential(nn::ConvTranspose1d(nn::ConvTranspose1dOptions(4, 32, 3)), nn::BatchNorm1d(32),
                            nn::LeakyReLU(leaky), nn::ConvTranspose1d(nn::ConvTranspose1dOptions(32, 32, 3)),
                            nn::BatchNorm1d(32), nn::LeakyReLU(leaky), nn::Conv1d(nn::Conv1dOptions(32, 32, 3)),
                            nn::Conv1d(nn::Conv1dOptions(32, pose_dim, 3))));
}

torch::Tensor FgdDecoderImpl::forward(const torch::Tensor& feat) {
  auto out = pre_net->forward(feat).view({feat.size(0), 4, -1});  // (B, 4, n)
  return net->forward(out).transpose(1, 2);                       // (B, n, D)
}

FgdEmbeddingNetImpl::FgdEmbeddingNetImpl(int64_t pose_dim, int64_t n_frames) {
  pose_encoder = register_module("pose_encoder", FgdEncoder(pose_dim, n_frames));
  decoder = register_module("decoder", FgdDecoder(pose_dim, n_frames));
}

std::pair<torch::Tensor, torch::Tensor> FgdEmbeddingNetImpl::forward(const torch::Tensor& poses) {
  auto z = pose_encoder->forward(poses);
  return {z, decoder->forward(z)};
}

torch::Tensor fgd_reconstruction_loss(const torch::Tensor& recon, const torch::Tensor& x) {
  auto loss = (recon - x).abs().mean({1, 2});
  const auto dr = recon.slice(1, 1) - recon.slice(1, 0, -1), dx = x.slice(1, 1) - x.slice(1, 0, -1);
  loss = loss + (dr - dx).abs().mean({1, 2});
  return loss.sum();
}

FgdTrainOptions FgdTrainOptions::from_config(const config::Config& cfg) {
  const std::string p = "evaluate.train_fgd.";
  FgdTrainOptions o;
  o.splits = cfg.get_strings(p + "splits");
  o.roles = cfg.get_strings(p + "roles");
  o.joint_set = cfg.get_string(p + "joint_set");
  o.joints = cfg.get_strings(p + "joints");
  o.n_frames = cfg.get_int(p + "n_frames");
  o.stride = cfg.get_int(p + "stride");
  o.epochs = cfg.get_int(p + "epochs");
  o.batch_size = cfg.get_int(p + "batch_size");
  o.lr = cfg.get_double(p + "lr");
  const auto betas = cfg.get_doubles(p + "betas");
  if (betas.size() != 2) throw Error(p + "betas must be [beta1, beta2]");
  o.beta1 = betas[0];
  o.beta2 = betas[1];
  o.min_std = cfg.get_double(p + "min_std");
  o.seed = static_cast<uint64_t>(cfg.get_int(p + "seed"));
  if (o.n_frames < 1 || o.stride < 1 || o.epochs < 1 || o.batch_size < 2 || o.lr <= 0 || o.min_std <= 0)
    throw Error(p + "n_frames, stride, epochs must be >= 1, batch_size >= 2, lr and min_std > 0");
  return o;
}

FgdTrainReport train_fgd_autoencoder(const FgdTrainOptions& o, const std::filesystem::path& out,
                                     const std::function<void(int64_t, double)>& progress) {
  const auto t0 = std::chrono::steady_clock::now();
  if (FgdEncoderImpl::conv_output_frames(o.n_frames) <= 0)
    fail_config("evaluate.train_fgd.n_frames", std::to_string(o.n_frames) + " is too short for the encoder");
  const auto cache = data::MotionCache::open(o.cache);
  FgdTrainReport rep;
  rep.joints = resolve_joint_set(o.joint_set, o.joints, cache.skeleton(), "evaluate.train_fgd");
  std::vector<int64_t> index;
  for (const auto& n : rep.joints) index.push_back(cache.skeleton().find(n));
  const auto idx = torch::tensor(index, torch::kLong);
  const int64_t D = static_cast<int64_t>(index.size()) * 3;

  // Selected positions of every training track, float64 (F, D).
  std::vector<torch::Tensor> tracks;
  for (const auto& e : cache.entries()) {
    if (!e.has_motion()) continue;
    if (std::find(o.splits.begin(), o.splits.end(), e.split) == o.splits.end()) continue;
    if (std::find(o.roles.begin(), o.roles.end(), data::role_name(e.role)) == o.roles.end()) continue;
    const auto p = cache.positions(e);
    tracks.push_back(p.to(torch::kFloat64).index_select(1, idx).reshape({p.size(0), D}));
  }
  if (tracks.empty())
    fail(o.cache, "no motion track in splits [" + [&] {
      std::string s;
      for (const auto& x : o.splits) s += (s.empty() ? "" : ", ") + x;
      return s;
    }() + "] for the roles of evaluate.train_fgd.roles");
  rep.tracks = static_cast<int64_t>(tracks.size());

  // Mean and (population) std per dimension over all frames, two passes.
  auto sum = torch::zeros({D}, torch::kFloat64);
  for (const auto& t : tracks) {
    sum += t.sum(0);
    rep.frames += t.size(0);
  }
  const auto mean = sum / double(rep.frames);
  auto sq = torch::zeros({D}, torch::kFloat64);
  for (const auto& t : tracks) sq += (t - mean).pow(2).sum(0);
  const auto stdv = torch::clamp_min(torch::sqrt(sq / double(rep.frames)), o.min_std);

  // Normalised float32 frames per track; chunks are (track, first frame) references.
  std::vector<torch::Tensor> norm;
  std::vector<std::pair<int64_t, int64_t>> refs;
  for (size_t k = 0; k < tracks.size(); ++k) {
    norm.push_back(((tracks[k] - mean) / stdv).to(torch::kFloat32).contiguous());
    for (int64_t i = 0; i < tracks[k].size(0) - o.n_frames; i += o.stride) refs.emplace_back(int64_t(k), i);
  }
  tracks.clear();
  rep.chunks = static_cast<int64_t>(refs.size());
  rep.batches_per_epoch = rep.chunks / o.batch_size;
  if (rep.batches_per_epoch == 0)
    fail(o.cache, std::to_string(rep.chunks) + " chunks of " + std::to_string(o.n_frames) +
                      " frames: fewer than one batch of " + std::to_string(o.batch_size) +
                      " (lower evaluate.train_fgd.batch_size or add data)");

  torch::manual_seed(o.seed);
  FgdEmbeddingNet net(D, o.n_frames);
  net->train();
  torch::optim::Adam opt(net->parameters(),
                         torch::optim::AdamOptions(o.lr).betas(std::make_tuple(o.beta1, o.beta2)));
  for (int64_t epoch = 0; epoch < o.epochs; ++epoch) {
    const auto perm = torch::randperm(rep.chunks, torch::kLong);
    const int64_t* pi = perm.data_ptr<int64_t>();
    double total = 0;
    for (int64_t b = 0; b < rep.batches_per_epoch; ++b) {
      std::vector<torch::Tensor> batch;
      batch.reserve(static_cast<size_t>(o.batch_size));
      for (int64_t k = 0; k < o.batch_size; ++k) {
        const auto& [t, i] = refs[static_cast<size_t>(pi[b * o.batch_size + k])];
        batch.push_back(norm[static_cast<size_t>(t)].slice(0, i, i + o.n_frames));
      }
      const auto x = torch::stack(batch);
      opt.zero_grad();
      const auto recon = net->forward(x).second;
      const auto loss = fgd_reconstruction_loss(recon, x);
      loss.backward();
      opt.step();
      total += loss.item<double>();
    }
    rep.epoch_loss.push_back(total / double(rep.batches_per_epoch * o.batch_size));
    if (progress) progress(epoch, rep.epoch_loss.back());
  }
  net->eval();

  c10::Dict<std::string, torch::Tensor> gen;
  for (const auto& p : net->named_parameters(true)) gen.insert(p.key(), p.value().detach().clone());
  for (const auto& b : net->named_buffers(true)) gen.insert(b.key(), b.value().detach().clone());
  c10::impl::GenericDict meta(c10::StringType::get(), c10::AnyType::get());
  meta.insert("format", int64_t(1));
  meta.insert("generator", std::string("llanim train-fgd"));
  meta.insert("joints", c10::List<std::string>(rep.joints));
  meta.insert("mean", mean);
  meta.insert("std", stdv);
  meta.insert("stride", int64_t(o.n_frames / 2 > 0 ? o.n_frames / 2 : 1));
  meta.insert("train_stride", o.stride);
  meta.insert("epochs", o.epochs);
  meta.insert("batch_size", o.batch_size);
  meta.insert("lr", o.lr);
  // A tensor, not a list: LibTorch pickles double lists with a helper the plain unpickler lacks.
  meta.insert("loss", torch::tensor(rep.epoch_loss, torch::kFloat64));
  meta.insert("frames", rep.frames);
  meta.insert("chunks", rep.chunks);
  meta.insert("cache", std::filesystem::absolute(o.cache).string());
  c10::impl::GenericDict root(c10::StringType::get(), c10::AnyType::get());
  root.insert("pose_dim", D);
  root.insert("n_frames", o.n_frames);
  root.insert("gen_dict", gen);
  root.insert("llanim_fgd", meta);
  const auto bytes = torch::pickle_save(c10::IValue(root));
  fs_util::write_file_atomic(out, std::string(bytes.begin(), bytes.end()));
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace llanim::eval
