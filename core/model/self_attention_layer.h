// One self-attention layer of the Transformer-XL (Transformer-XL's own code calls it
// "RelPartialLearnableDecoderLayer"): relative multi-head self-attention over [memory, current
// frames] of the main agent, then the position-wise feed-forward block, each with a post-LayerNorm
// residual.
#pragma once

#include <torch/torch.h>

#include "core/model/feed_forward.h"
#include "core/model/relative_attention.h"

namespace llanim::model {

class SelfAttentionLayerImpl : public torch::nn::Module {
 public:
  SelfAttentionLayerImpl(int64_t d_model, int64_t n_head, int64_t d_head, int64_t d_inner, double dropout, double dropatt);
  // Arguments as RelativeMultiHeadAttention::forward. -> (B, Q, d_model).
  torch::Tensor forward(const torch::Tensor& w, const AttentionContext& ctx, const LayerMemory& memory);

  RelativeMultiHeadAttention attention{nullptr};
  PositionwiseFeedForward feed_forward{nullptr};
};
TORCH_MODULE(SelfAttentionLayer);

}  // namespace llanim::model
