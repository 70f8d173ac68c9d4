// The gesture model (gesture_model.h): input checks, speaker embedding, fusion, backbone, head,
// and the FLOP count used by the benchmarks.
#include "core/model/gesture_model.h"

#include "core/model/mixed_linear.h"
#include "core/model/thread_governor.h"
#include "core/util/error.h"

namespace llanim::model {

GestureModelImpl::GestureModelImpl(const ModelConfig& cfg) : cfg_(cfg) {
  cfg.validate();
  speaker_embedding = register_module("speaker_embedding", torch::nn::Embedding(cfg.n_speakers, cfg.speaker_dim));
  fusion = register_module("fusion", FeatureFusion(cfg));
  transformer = register_module("transformer", TransformerXL(cfg));
  head = register_module("head", torch::nn::Linear(cfg.d_model, cfg.pose_dim));
  output_mask = register_buffer("output_mask", torch::ones({cfg.pose_dim}));
  output_hold = register_buffer("output_hold", torch::zeros({cfg.pose_dim}));
}

torch::Tensor GestureModelImpl::embed(const SpeakerInputs& in, const torch::Tensor& clip_ids, const char* who) {
  const int64_t B = clip_ids.size(0), W = clip_ids.size(1);
  const auto check = [&](const torch::Tensor& x, bool used, int64_t dim, const char* name) {
    if (!used) return;
    if (!x.defined())
      throw Error(std::string("model (variant ") + variant_name(cfg_.variant) + "): the " + who + "'s " + name + " features are missing");
    if (x.dim() != 3 || x.size(0) != B || x.size(1) != W || x.size(2) != dim)
      throw Error(std::string("model: the ") + who + "'s " + name + " features must be (" + std::to_string(B) + ", " +
                  std::to_string(W) + ", " + std::to_string(dim) + "), got " + c10::str(x.sizes()));
  };
  check(in.text, cfg_.uses_text(), cfg_.text_dim, "text");
  check(in.audio, cfg_.uses_audio(), cfg_.audio_dim, "audio");
  if (!in.speaker.defined() || in.speaker.scalar_type() != torch::kInt64 ||
      !(in.speaker.sizes() == torch::IntArrayRef({B}) || in.speaker.sizes() == torch::IntArrayRef({B, W})))
    throw Error(std::string("model: the ") + who + "'s speaker ids must be int64 (" + std::to_string(B) + ") or (" +
                std::to_string(B) + ", " + std::to_string(W) + ")");
  if (in.speaker.numel() > 0) {
    const auto lo = in.speaker.min().item<int64_t>(), hi = in.speaker.max().item<int64_t>();
    if (lo < 0 || hi >= cfg_.n_speakers)
      throw Error(std::string("model: ") + who + " speaker id " + std::to_string(lo < 0 ? lo : hi) +
                  " outside [0, model.n_speakers = " + std::to_string(cfg_.n_speakers) + ")");
  }
  auto spk = speaker_embedding(in.speaker);                                   // (B, S) or (B, W, S)
  if (spk.dim() == 2) spk = spk.unsqueeze(1).expand({B, W, cfg_.speaker_dim});
  return fusion(in.audio, in.text, spk, clip_ids);
}

SegmentOutput GestureModelImpl::forward(const SpeakerInputs& main, const SpeakerInputs& interlocutor,
                                        const torch::Tensor& clip_ids, const Memory& memory) {
  if (!clip_ids.defined() || clip_ids.dim() != 2 || clip_ids.scalar_type() != torch::kInt64 || clip_ids.size(1) == 0)
    throw Error("model: clip_ids must be int64 (B, W) with W > 0");
  // Training steps and generation windows follow the cores other processes leave free
  // (runtime.threads: 0; thread_governor.h).
  adapt_threads();
  const auto x_main = embed(main, clip_ids, "main agent");
  const auto x_inter = cfg_.n_cross_layers > 0 ? embed(interlocutor, clip_ids, "interlocutor") : torch::Tensor();
  auto out = transformer(x_main, x_inter, clip_ids, memory);
  return {mixed_linear(out.hidden, head) * output_mask + output_hold, std::move(out.memory)};
}

double GestureModelImpl::flops_per_frame(bool training, int64_t batch) const {
  return model::flops_per_frame(cfg_, training, batch);
}

double flops_per_frame(const ModelConfig& cfg, bool training, int64_t batch) {
  const double d = static_cast<double>(cfg.d_model), hd = static_cast<double>(cfg.n_head * cfg.d_head);
  const double di = static_cast<double>(cfg.d_inner), W = static_cast<double>(cfg.seg_len);
  const double M = static_cast<double>(cfg.mem_len), K = M + W, R = K + 1;
  const double S = static_cast<double>(cfg.speaker_dim), A = static_cast<double>(cfg.audio_dim);
  const double T = static_cast<double>(cfg.text_dim), P = static_cast<double>(cfg.pose_dim);
  const double amort = 1.0 / (W * static_cast<double>(std::max<int64_t>(1, batch)));
  // f: forward FLOPs of products whose inputs need gradients (backward = 2x forward);
  // g: forward FLOPs of products with weight gradients only (backward = 1x forward).
  double f = 0, g = 0;
  const double speakers = cfg.n_cross_layers > 0 ? 2 : 1;
  if (cfg.variant == Variant::Audio) g += speakers * 2 * (A + S) * d;
  if (cfg.variant == Variant::Text) g += speakers * 2 * (T + S) * d;
  if (cfg.variant == Variant::Concat) g += speakers * 2 * (A + T + S) * d;
  if (cfg.variant == Variant::Cross) {
    g += speakers * 2 * (A + S + T + S) * d;
    // Scores and weighted sum per frame: over the segment's frames (time axis) or the frame's
    // d x d map (feature axis; its d^2 exponentials are not counted).
    f += speakers * 2 * (cfg.fusion_axis == ModelConfig::FusionAxis::Time ? 2 * W * d : 2 * d * d);
  }
  const double layers = static_cast<double>(cfg.n_layers());
  // Per layer: q, k, v of the current frames (self: one fused product; cross: q_net + kv_net),
  // k and v of the memory frames, the positional keys, the three attention products, o_net, FF.
  f += layers * (2 * d * 3 * hd + 2 * K * hd + 2 * R * hd + 2 * K * hd + 2 * hd * d + 2 * 2 * d * di);
  g += layers * ((M / W) * 2 * d * 2 * hd + R * amort * 2 * d * hd);
  f += 2 * d * P;
  return training ? 3 * f + 2 * g : f + g;
}

}  // namespace llanim::model
