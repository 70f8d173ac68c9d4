// One cross layer of the cross-attentive Transformer-XL (UEA GENEA 2023 entry, docs/method.md): queries
// from the main agent's encoder output h, keys and values from the interlocutor stream c (the
// interlocutor's projected input for the first cross layer, the previous cross layer's output
// after it), both with the layer's memory in front, relative positions as in self-attention;
// the residual is on the encoder stream: LayerNorm(h + Dropout(o_net(Attention))), then the
// position-wise feed-forward block.
#pragma once

#include <torch/torch.h>

#include "core/model/feed_forward.h"
#include "core/model/relative_attention.h"

namespace llanim::model {

class RelativeCrossAttentionImpl : public torch::nn::Module {
 public:
  RelativeCrossAttentionImpl(int64_t d_model, int64_t n_head, int64_t d_head, double dropout, double dropatt);
  // h: (B, Q, d_model) query stream; c: (B, Q, d_model) key/value stream (current frames);
  // memory.hidden: (B, M, d_model) placed before c for the keys/values; the segment's positions and
  // mask as for RelativeMultiHeadAttention::forward. -> (B, Q, d_model).
  torch::Tensor forward(const torch::Tensor& h, const torch::Tensor& c, const AttentionContext& ctx,
                        const LayerMemory& memory);

  torch::nn::Linear q_net{nullptr}, kv_net{nullptr}, r_net{nullptr}, o_net{nullptr};
  torch::nn::LayerNorm layer_norm{nullptr};

 private:
  int64_t n_head_, d_head_;
  double dropout_, dropatt_;
  PositionalKeyCache r_cache_;
};
TORCH_MODULE(RelativeCrossAttention);

class CrossAttentionLayerImpl : public torch::nn::Module {
 public:
  CrossAttentionLayerImpl(int64_t d_model, int64_t n_head, int64_t d_head, int64_t d_inner, double dropout,
                          double dropatt);
  // Arguments as RelativeCrossAttention::forward. -> (B, Q, d_model).
  torch::Tensor forward(const torch::Tensor& h, const torch::Tensor& c, const AttentionContext& ctx,
                        const LayerMemory& memory);

  RelativeCrossAttention attention{nullptr};
  PositionwiseFeedForward feed_forward{nullptr};
};
TORCH_MODULE(CrossAttentionLayer);

}  // namespace llanim::model
