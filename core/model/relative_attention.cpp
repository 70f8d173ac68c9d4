// Relative multi-head attention (relative_attention.h): the shift, the mask, the reference
// computation and the self-attention module.
#include "core/model/relative_attention.h"

#include <cmath>

#include "core/model/attention_kernel.h"
#include "core/model/dropout.h"
#include "core/model/mixed_linear.h"
#include "core/util/error.h"

namespace llanim::model {

torch::Tensor rel_shift(const torch::Tensor& x) {
  if (x.dim() < 2 || x.size(-1) < x.size(-2))
    throw Error("rel_shift: expected (..., Q, K + 1) with K >= Q, got " + c10::str(x.sizes()));
  const int64_t Q = x.size(-2), K = x.size(-1) - 1;
  auto lead = x.sizes().slice(0, x.dim() - 2).vec();
  auto flat = x.contiguous().reshape({-1, Q * (K + 1)}).narrow(1, Q - 1, Q * K);
  lead.push_back(Q);
  lead.push_back(K);
  return flat.view(lead);
}

torch::Tensor attention_mask(const torch::Tensor& query_clip, const torch::Tensor& key_clip, int64_t window) {
  if (query_clip.dim() != 2 || key_clip.dim() != 2 || query_clip.size(0) != key_clip.size(0) ||
      query_clip.size(1) > key_clip.size(1))
    throw Error("attention_mask: expected query clips (B, Q) and key clips (B, K >= Q), got " +
                c10::str(query_clip.sizes()) + " and " + c10::str(key_clip.sizes()));
  const int64_t Q = query_clip.size(1), K = key_clip.size(1);
  const auto opts = torch::TensorOptions().dtype(torch::kInt64);
  const auto pos_q = torch::arange(K - Q, K, opts).unsqueeze(1);   // (Q, 1) key position of each query
  const auto pos_k = torch::arange(0, K, opts).unsqueeze(0);       // (1, K)
  const auto dist = pos_q - pos_k;                                  // (Q, K)
  const auto visible = window >= 0 ? (dist >= 0).logical_and(dist <= window) : dist >= 0;   // (Q, K)
  const auto same_clip = query_clip.unsqueeze(2).eq(key_clip.unsqueeze(1));   // (B, Q, K)
  return same_clip.logical_and(visible.unsqueeze(0));
}

torch::Tensor relative_attention_reference(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                                           const torch::Tensor& r, const torch::Tensor& r_w_bias,
                                           const torch::Tensor& r_r_bias, const torch::Tensor& mask, double scale,
                                           double dropatt, bool training) {
  // (B, H, Q, K) content scores (a) + (c), and positional scores (b) + (d) after the shift.
  const auto qh = q.permute({0, 2, 1, 3});
  const auto ac = torch::matmul(qh + r_w_bias.unsqueeze(1), k.permute({0, 2, 3, 1}));
  const auto bd_raw = torch::matmul(qh + r_r_bias.unsqueeze(1), r.permute({1, 2, 0}));   // (B, H, Q, K+1)
  auto score = (ac + rel_shift(bd_raw)) * scale;
  score = score.masked_fill(mask.logical_not().unsqueeze(1), -std::numeric_limits<double>::infinity());
  // Rows without any allowed key give zeros (as the kernel), not NaN.
  auto prob = torch::softmax(score, -1).nan_to_num(0.0);
  prob = torch::dropout(prob, dropatt, training);
  return torch::matmul(prob, v.permute({0, 2, 1, 3})).permute({0, 2, 1, 3}).contiguous();
}

torch::Tensor join_memory(const torch::Tensor& kv_mem, const torch::Tensor& kv_cur) {
  if (!kv_mem.defined() || kv_mem.size(1) == 0) return kv_cur;
  return torch::cat({kv_mem, kv_cur}, 1);
}

torch::Tensor relative_attention(const torch::Tensor& q_src, int64_t q_off, const torch::Tensor& kv_src, int64_t kv_off,
                                 const torch::Tensor& kv_mem, const torch::Tensor& r_head, const torch::Tensor& r_w_bias,
                                 const torch::Tensor& r_r_bias, const torch::Tensor& mask, double dropatt, bool training) {
  const int64_t H = r_w_bias.size(0), D = r_w_bias.size(1), HD = H * D;
  const int64_t B = q_src.size(0), Q = q_src.size(1);
  const int64_t M = kv_mem.defined() ? kv_mem.size(1) : 0, K = M + Q;
  if (q_src.size(2) < q_off + HD || kv_src.size(2) < kv_off + 2 * HD || (M > 0 && kv_mem.size(2) != 2 * HD) ||
      r_head.size(0) != K + 1 || r_head.size(1) != HD)
    throw Error("relative attention: expected q of " + std::to_string(HD) + " channels, keys/values of " +
                std::to_string(2 * HD) + " and r (K+1, " + std::to_string(HD) + "), got q " + c10::str(q_src.sizes()) +
                ", kv " + c10::str(kv_src.sizes()) + ", memory kv " + (M > 0 ? c10::str(kv_mem.sizes()) : "none") +
                " and r " + c10::str(r_head.sizes()));
  const auto rh = r_head.view({K + 1, H, D});
  const double scale = 1.0 / std::sqrt(static_cast<double>(D));
  if (q_src.device().is_cpu() && (q_src.scalar_type() == torch::kFloat32 || q_src.scalar_type() == torch::kFloat64))
    return fused_relative_attention(q_src, q_off, kv_src, kv_off, M > 0 ? kv_mem : torch::Tensor(), rh, r_w_bias,
                                    r_r_bias, mask, scale, dropatt, training)
        .view({B, Q, HD});
  const auto kv = join_memory(M > 0 ? kv_mem : torch::Tensor(), kv_src.narrow(2, kv_off, 2 * HD));
  const auto qh = q_src.narrow(2, q_off, HD).reshape({B, Q, H, D});
  const auto kh = kv.narrow(2, 0, HD).reshape({B, K, H, D});
  const auto vh = kv.narrow(2, HD, HD).reshape({B, K, H, D});
  return relative_attention_reference(qh, kh, vh, rh, r_w_bias, r_r_bias, mask, scale, dropatt, training)
      .reshape({B, Q, HD});
}

torch::Tensor PositionalKeyCache::get(torch::nn::Linear& r_net, const torch::Tensor& r_emb, bool inference) {
  if (!inference) {
    value_ = torch::Tensor();
    return mixed_linear(r_emb, r_net);
  }
  const auto& w = r_net->weight;
  if (!value_.defined() || table_ != r_emb.data_ptr() || rows_ != r_emb.size(0) || weight_ != w.data_ptr() ||
      version_ != static_cast<int64_t>(w._version())) {
    value_ = mixed_linear(r_emb, r_net);
    table_ = r_emb.data_ptr();
    rows_ = r_emb.size(0);
    weight_ = w.data_ptr();
    version_ = static_cast<int64_t>(w._version());
  }
  return value_;
}

RelativeMultiHeadAttentionImpl::RelativeMultiHeadAttentionImpl(int64_t d_model, int64_t n_head, int64_t d_head,
                                                               double dropout, double dropatt)
    : n_head_(n_head), d_head_(d_head), dropout_(dropout), dropatt_(dropatt) {
  const int64_t hd = n_head * d_head;
  qkv_net = register_module("qkv_net", torch::nn::Linear(torch::nn::LinearOptions(d_model, 3 * hd).bias(false)));
  r_net = register_module("r_net", torch::nn::Linear(torch::nn::LinearOptions(d_model, hd).bias(false)));
  o_net = register_module("o_net", torch::nn::Linear(torch::nn::LinearOptions(hd, d_model).bias(false)));
  layer_norm = register_module("layer_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d_model})));
}

torch::Tensor RelativeMultiHeadAttentionImpl::forward(const torch::Tensor& w, const AttentionContext& ctx,
                                                      const LayerMemory& memory) {
  const torch::Tensor &mem = memory.hidden, &cached = memory.cached;
  const int64_t hd = n_head_ * d_head_;
  // One product for q, k and v of the current frames; the memory (detached) only needs k and v,
  // from the same weights (rows hd .. 3 hd of qkv_net), with no gradient towards its input.
  torch::Tensor qkv, kv_mem;   // (B, Q, 3 hd), (B, M, 2 hd)
  if (!cached.defined() && mem.defined() && mem.size(1) > 0) {
    std::tie(qkv, kv_mem) = mixed_linear_with_memory(w, mem, qkv_net->weight, hd);
  } else {
    qkv = mixed_linear(w, qkv_net);
    kv_mem = cached;
  }
  // Keys/values of all K frames, joined only where the cache for the next window needs them.
  if (memory.kv_out) *memory.kv_out = join_memory(kv_mem, qkv.narrow(2, hd, 2 * hd));   // (B, K, 2 hd)
  const bool inference = !is_training() && !torch::GradMode::is_enabled();
  const auto r_head = r_cache_.get(r_net, ctx.r_emb, inference);        // (K + 1, hd)
  const auto attn = relative_attention(qkv, 0, qkv, hd, kv_mem, r_head, ctx.r_w_bias, ctx.r_r_bias, ctx.mask, dropatt_,
                                       is_training());
  return layer_norm(dropout_add(w, mixed_linear(attn, o_net), dropout_, is_training()));
}

}  // namespace llanim::model
