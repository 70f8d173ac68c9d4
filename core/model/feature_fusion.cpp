// The input variants (feature_fusion.h).
#include "core/model/feature_fusion.h"

#include <cmath>
#include <algorithm>
#include <limits>

#include "core/model/mixed_linear.h"
#include "core/util/error.h"

namespace llanim::model {

namespace {

// The feature-axis reading (docs/method.md "Cross-attention fusion"): for every frame, with the
// audio projection a and the text projection t as column vectors of d features, the formula's
// softmax(a t^T / sqrt(d)) t: out_k = sum_l softmax_l(a_k t_l / sqrt(d)) t_l. The (d, d) map of
// every frame is evaluated in chunks of frames and never kept: the backward pass recomputes it,
// with (s_k = a_k / sqrt(d), p_kl the map, out_k the output)
//   d out_k / d a_k = var_k / sqrt(d),  var_k = sum_l p_kl t_l^2 - out_k^2,
//   d out_k / d t_m = p_km (1 + s_k (t_m - out_k)).
class FeatureAxisAttention : public torch::autograd::Function<FeatureAxisAttention> {
 public:
  // a, t: (N, d) -> (N, d).
  static torch::Tensor forward(torch::autograd::AutogradContext* ctx, const torch::Tensor& a, const torch::Tensor& t,
                               double scale) {
    ctx->save_for_backward({a, t});
    ctx->saved_data["scale"] = scale;
    auto out = torch::empty_like(t);
    for_each_chunk(a, t, [&](int64_t lo, int64_t hi) {
      const auto tc = t.slice(0, lo, hi);
      const auto p = torch::softmax((a.slice(0, lo, hi) * scale).unsqueeze(2) * tc.unsqueeze(1), -1);   // (n, d, d)
      out.slice(0, lo, hi).copy_(torch::matmul(p, tc.unsqueeze(2)).squeeze(2));
    });
    return out;
  }

  static torch::autograd::tensor_list backward(torch::autograd::AutogradContext* ctx, torch::autograd::tensor_list grads) {
    const auto saved = ctx->get_saved_variables();
    const auto &a = saved[0], &t = saved[1];
    const double scale = ctx->saved_data["scale"].toDouble();
    const auto g = grads[0].contiguous();
    auto ga = torch::empty_like(a), gt = torch::empty_like(t);
    for_each_chunk(a, t, [&](int64_t lo, int64_t hi) {
      const auto tc = t.slice(0, lo, hi), gc = g.slice(0, lo, hi);
      const auto sc = a.slice(0, lo, hi) * scale;                                     // (n, d)
      const auto p = torch::softmax(sc.unsqueeze(2) * tc.unsqueeze(1), -1);          // (n, d, d)
      const auto out = torch::matmul(p, tc.unsqueeze(2)).squeeze(2);
      const auto var = torch::matmul(p, tc.square().unsqueeze(2)).squeeze(2) - out.square();
      ga.slice(0, lo, hi).copy_(gc * var * scale);
      // sum_k over rows of p: (n, 1, d) x (n, d, d) -> (n, d).
      const auto rows = [&](const torch::Tensor& w) { return torch::matmul(w.unsqueeze(1), p).squeeze(1); };
      gt.slice(0, lo, hi).copy_(rows(gc) + tc * rows(gc * sc) - rows(gc * sc * out));
    });
    return {ga, gt, torch::Tensor()};
  }

 private:
  // Calls f(lo, hi) over chunks of frames whose (n, d, d) maps hold at most 2^24 values.
  template <typename F>
  static void for_each_chunk(const torch::Tensor& a, const torch::Tensor& t, F&& f) {
    const int64_t N = a.size(0), d = a.size(1);
    const int64_t n = std::max<int64_t>(1, (int64_t{1} << 24) / std::max<int64_t>(1, d * d));
    for (int64_t lo = 0; lo < N; lo += n) f(lo, std::min(N, lo + n));
  }
};

}  // namespace

FeatureFusionImpl::FeatureFusionImpl(const ModelConfig& cfg)
    : variant_(cfg.variant), d_model_(cfg.d_model), causal_(cfg.fusion_causal), axis_(cfg.fusion_axis) {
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
  if (variant_ == Variant::Audio) return mixed_linear(torch::cat({audio, speaker}, -1), audio_projection);
  if (variant_ == Variant::Text) return mixed_linear(torch::cat({text, speaker}, -1), text_projection);
  if (variant_ == Variant::Concat) return mixed_linear(torch::cat({audio, text, speaker}, -1), joint_projection);
  // cross: one attention head, audio as query, text as key and value.
  const auto xa = mixed_linear(torch::cat({audio, speaker}, -1), audio_projection);   // (B, W, d)
  const auto xt = mixed_linear(torch::cat({text, speaker}, -1), text_projection);     // (B, W, d)
  if (axis_ == ModelConfig::FusionAxis::Feature) {
    const int64_t B = xa.size(0), W = xa.size(1);
    return FeatureAxisAttention::apply(xa.reshape({B * W, d_model_}), xt.reshape({B * W, d_model_}),
                                       1.0 / std::sqrt(static_cast<double>(d_model_)))
        .view({B, W, d_model_});
  }
  const int64_t W = xa.size(1);
  auto allowed = clip_ids.unsqueeze(2).eq(clip_ids.unsqueeze(1));        // (B, W, W)
  if (causal_) allowed = allowed.logical_and(torch::ones({W, W}, clip_ids.options().dtype(torch::kBool)).tril());
  const auto score = torch::matmul(xa, xt.transpose(1, 2)) / std::sqrt(static_cast<double>(d_model_));
  const auto prob = torch::softmax(score.masked_fill(allowed.logical_not(), -std::numeric_limits<double>::infinity()), -1);
  return torch::matmul(prob, xt);
}

}  // namespace llanim::model
