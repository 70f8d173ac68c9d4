// Self-attention layer (self_attention_layer.h).
#include "core/model/self_attention_layer.h"

namespace llanim::model {

SelfAttentionLayerImpl::SelfAttentionLayerImpl(int64_t d_model, int64_t n_head, int64_t d_head, int64_t d_inner, double dropout,
                                   double dropatt) {
  attention = register_module("attention", RelativeMultiHeadAttention(d_model, n_head, d_head, dropout, dropatt));
  feed_forward = register_module("feed_forward", PositionwiseFeedForward(d_model, d_inner, dropout));
}

torch::Tensor SelfAttentionLayerImpl::forward(const torch::Tensor& w, const AttentionContext& ctx,
                                              const LayerMemory& memory) {
  return feed_forward(attention(w, ctx, memory));
}

}  // namespace llanim::model
