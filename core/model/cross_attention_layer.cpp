// Cross layer (cross_attention_layer.h). Only the current frames' queries are computed (the UEA
// code projects memory queries too and discards them).
#include "core/model/cross_attention_layer.h"

#include "core/model/dropout.h"
#include "core/model/mixed_linear.h"

namespace llanim::model {

RelativeCrossAttentionImpl::RelativeCrossAttentionImpl(int64_t d_model, int64_t n_head, int64_t d_head,
                                                       double dropout, double dropatt)
    : n_head_(n_head), d_head_(d_head), dropout_(dropout), dropatt_(dropatt) {
  const int64_t hd = n_head * d_head;
  const auto no_bias = [](int64_t in, int64_t out) { return torch::nn::LinearOptions(in, out).bias(false); };
  q_net = register_module("q_net", torch::nn::Linear(no_bias(d_model, hd)));
  kv_net = register_module("kv_net", torch::nn::Linear(no_bias(d_model, 2 * hd)));
  r_net = register_module("r_net", torch::nn::Linear(no_bias(d_model, hd)));
  o_net = register_module("o_net", torch::nn::Linear(no_bias(hd, d_model)));
  layer_norm = register_module("layer_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d_model})));
}

torch::Tensor RelativeCrossAttentionImpl::forward(const torch::Tensor& h, const torch::Tensor& c,
                                                  const AttentionContext& ctx, const LayerMemory& memory) {
  const torch::Tensor &mem = memory.hidden, &cached = memory.cached;
  torch::Tensor kv_cur, kv_mem;   // (B, Q, 2 hd), (B, M, 2 hd)
  if (!cached.defined() && mem.defined() && mem.size(1) > 0) {
    std::tie(kv_cur, kv_mem) = mixed_linear_with_memory(c, mem, kv_net->weight, 0);
  } else {
    kv_cur = mixed_linear(c, kv_net);
    kv_mem = cached;
  }
  if (memory.kv_out) *memory.kv_out = join_memory(kv_mem, kv_cur);   // (B, K, 2 hd), for the next window's cache
  const bool inference = !is_training() && !torch::GradMode::is_enabled();
  const auto attn = relative_attention(mixed_linear(h, q_net), 0, kv_cur, 0, kv_mem, r_cache_.get(r_net, ctx.r_emb, inference),
                                       ctx.r_w_bias, ctx.r_r_bias, ctx.mask, dropatt_, is_training());
  return layer_norm(dropout_add(h, mixed_linear(attn, o_net), dropout_, is_training()));
}

CrossAttentionLayerImpl::CrossAttentionLayerImpl(int64_t d_model, int64_t n_head, int64_t d_head, int64_t d_inner,
                                                 double dropout, double dropatt) {
  attention = register_module("attention", RelativeCrossAttention(d_model, n_head, d_head, dropout, dropatt));
  feed_forward = register_module("feed_forward", PositionwiseFeedForward(d_model, d_inner, dropout));
}

torch::Tensor CrossAttentionLayerImpl::forward(const torch::Tensor& h, const torch::Tensor& c,
                                               const AttentionContext& ctx, const LayerMemory& memory) {
  return feed_forward(attention(h, c, ctx, memory));
}

}  // namespace llanim::model
