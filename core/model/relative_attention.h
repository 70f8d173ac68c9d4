// Transformer-XL's relative multi-head self-attention ("RelPartialLearnableMultiHeadAttn",
// Dai et al. 2019, section 3.3): scores (q_i + u) . k_j + (q_i + v) . W_r R_{i-j} with the
// learnable biases u = r_w_bias, v = r_r_bias shared by all layers, the relative shift that turns
// a product with the R table into per-distance scores, the segment mask, and the self-attention
// module of one layer (fused q/k/v projection, no biases, post-LayerNorm residual).
#pragma once

#include <torch/torch.h>

namespace llanim::model {

// The relative shift. x: (..., Q, K + 1) scores against the distances K - 1, ..., 0, -1
// (relative_distances) -> (..., Q, K) view with y[i, j] = x[i, Q - 1 - i + j], the score of
// distance K - Q + i - j, for every j <= K - Q + i + 1 (the causal part and one more); entries
// further right hold other rows' values and must be masked. This is Transformer-XL's
// zero-pad-and-reshape trick with the zero column replaced by the distance -1, so the shift is a
// pure view of the flat buffer (offset Q - 1, row length K): no padding copy.
torch::Tensor rel_shift(const torch::Tensor& x);

// query_clip: (B, Q), key_clip: (B, K) int64 clip ids, the queries being the last Q key frames.
// -> (B, Q, K) bool: key j visible from query i iff j <= K - Q + i (no future), the clip ids
// match (memory of another clip is masked, also where a stream crosses a clip boundary
// mid-segment) and, with window >= 0, the distance K - Q + i - j <= window. window < 0 is
// Transformer-XL's span (docs/method.md "Attention span"): every memory frame is visible to every
// query of the segment, as `triu(ones(Q, K), 1 + M)` masks it; window = mem_len is the sliding
// window (each query sees at most mem_len frames back).
torch::Tensor attention_mask(const torch::Tensor& query_clip, const torch::Tensor& key_clip, int64_t window);

// The relative attention in plain tensor ops (einsum-like products, rel_shift, masked softmax):
// the reference the fused kernel is tested against. Arguments as fused_relative_attention.
torch::Tensor relative_attention_reference(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                                           const torch::Tensor& r, const torch::Tensor& r_w_bias,
                                           const torch::Tensor& r_r_bias, const torch::Tensor& mask, double scale,
                                           double dropatt, bool training);

// r_net(r_emb) of one layer, kept between calls in inference (eval mode, no gradient) while the
// position table (the same tensor for the same klen) and the projection weights are unchanged.
class PositionalKeyCache {
 public:
  torch::Tensor get(torch::nn::Linear& r_net, const torch::Tensor& r_emb, bool inference);

 private:
  torch::Tensor value_;
  const void* table_ = nullptr;
  const void* weight_ = nullptr;
  int64_t rows_ = -1, version_ = -1;
};

// What every attention layer of one segment shares (transformer_xl.cpp builds it once per call).
struct AttentionContext {
  torch::Tensor r_emb;     // (K + 1, d_model) position embeddings of the distances K - 1 .. -1 (K = M + Q)
  torch::Tensor r_w_bias;  // (n_head, d_head) the content bias
  torch::Tensor r_r_bias;  // (n_head, d_head) the position bias
  torch::Tensor mask;      // (B, Q, K) bool: the keys each query may attend to
};

// One layer's memory of the previous segments.
struct LayerMemory {
  torch::Tensor hidden;             // (B, M, d_model) (undefined or M = 0: none)
  torch::Tensor cached;             // its keys/values from the previous call, used instead of projecting
                                    // `hidden` when given (inference only)
  torch::Tensor* kv_out = nullptr;  // when not null, receives the keys/values of all K frames (B, K, 2 n_head d_head)
};

// One layer's relative self-attention: LayerNorm(w + Dropout(o_net(Attention(...)))).
class RelativeMultiHeadAttentionImpl : public torch::nn::Module {
 public:
  RelativeMultiHeadAttentionImpl(int64_t d_model, int64_t n_head, int64_t d_head, double dropout, double dropatt);

  // w: (B, Q, d_model) current frames; the segment's positions and mask; this layer's memory
  // (M frames, K = M + Q). -> (B, Q, d_model).
  torch::Tensor forward(const torch::Tensor& w, const AttentionContext& ctx, const LayerMemory& memory);

  torch::nn::Linear qkv_net{nullptr}, r_net{nullptr}, o_net{nullptr};
  torch::nn::LayerNorm layer_norm{nullptr};

 private:
  int64_t n_head_, d_head_;
  double dropout_, dropatt_;
  PositionalKeyCache r_cache_;
};
TORCH_MODULE(RelativeMultiHeadAttention);

// The attention proper on projected tensors, as fused_relative_attention's second form takes them
// (attention_kernel.h): q is columns [q_off, q_off + H*D) of q_src (B, Q, C1), the current frames'
// keys and values columns [kv_off, kv_off + 2*H*D) of kv_src (B, Q, C2) ([keys | values]), the
// memory's kv_mem (B, M, 2*H*D) (undefined: none), r_head (M + Q + 1, H*D) -> (B, Q, H*D): the
// fused kernel on the CPU, the reference elsewhere.
torch::Tensor relative_attention(const torch::Tensor& q_src, int64_t q_off, const torch::Tensor& kv_src, int64_t kv_off,
                                 const torch::Tensor& kv_mem, const torch::Tensor& r_head, const torch::Tensor& r_w_bias,
                                 const torch::Tensor& r_r_bias, const torch::Tensor& mask, double dropatt, bool training);

// Keys/values of the memory and the current frames, joined in time: (B, M + Q, 2*H*D).
// kv_mem may be undefined (no memory).
torch::Tensor join_memory(const torch::Tensor& kv_mem, const torch::Tensor& kv_cur);

}  // namespace llanim::model
