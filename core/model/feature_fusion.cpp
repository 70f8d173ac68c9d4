// The input variants (feature_fusion.h).
#include "core/model/feature_fusion.h"

#include <cmath>
#include <limits>

#include "core/util/error.h"

namespace llanim::model {

FeatureFusionImpl::FeatureFusionImpl(const ModelConfig& cfg)
    : variant_(cfg.variant), d_model_(cfg.d_model), causal_(cfg.fusion_causal) {
  cfg.validate();
  const int64_t s = cfg.speaker_dim, d = cfg.d_model;
  if (variant_ == Variant::Audio || variant_ == Variant::Cross)
    audio_projection = register_module("audio_projection", torch::nn::Linear(cfg.audio_dim + s, d));
  if (variant_ == Variant::Text || variant_ == Variant::Cross)
    text_projection = register_module("text_projection", torch::nn::Linear(cfg.text_dim + s, d));
  if (variant_ == Variant::Concat)
    joint_projection = register_module("joint_projection", torch::nn::Linear(cfg.audio_dim + cfg.text_dim + s, d));
}

torch::Tensor FeatureFusionImpl::forward(const torch::Tensor& audio, const torch::Tensor& text,
                                         const torch::Tensor& speaker, const torch::Tensor& clip_ids) {
  if (variant_ == Variant::Audio) return audio_projection(torch::cat({audio, speaker}, -1));
  if (variant_ == Variant::Text) return text_projection(torch::cat({text, speaker}, -1));
  if (variant_ == Variant::Concat) return joint_projection(torch::cat({audio, text, speaker}, -1));
  // cross: one attention head over the segment's frames, audio as query, text as key and value.
  const auto xa = audio_projection(torch::cat({audio, speaker}, -1));   // (B, W, d)
  const auto xt = text_projection(torch::cat({text, speaker}, -1));     // (B, W, d)
  const int64_t W = xa.size(1);
  auto allowed = clip_ids.unsqueeze(2).eq(clip_ids.unsqueeze(1));        // (B, W, W)
  if (causal_) allowed = allowed.logical_and(torch::ones({W, W}, clip_ids.options().dtype(torch::kBool)).tril());
  const auto score = torch::matmul(xa, xt.transpose(1, 2)) / std::sqrt(static_cast<double>(d_model_));
  const auto prob = torch::softmax(score.masked_fill(allowed.logical_not(), -std::numeric_limits<double>::infinity()), -1);
  return torch::matmul(prob, xt);
}

}  // namespace llanim::model
