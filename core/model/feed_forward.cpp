// Position-wise feed-forward block (feed_forward.h). ReLU and the first dropout are one pass, the
// second dropout and the residual another (dropout.h).
#include "core/model/feed_forward.h"

#include "core/model/dropout.h"
#include "core/model/mixed_linear.h"

namespace llanim::model {

PositionwiseFeedForwardImpl::PositionwiseFeedForwardImpl(int64_t d_model, int64_t d_inner, double dropout)
    : dropout_(dropout) {
  linear1 = register_module("linear1", torch::nn::Linear(d_model, d_inner));
  linear2 = register_module("linear2", torch::nn::Linear(d_inner, d_model));
  layer_norm = register_module("layer_norm", torch::nn::LayerNorm(torch::nn::LayerNormOptions({d_model})));
}

torch::Tensor PositionwiseFeedForwardImpl::forward(const torch::Tensor& x) {
  const auto hidden = relu_dropout(mixed_linear(x, linear1), dropout_, is_training());
  return layer_norm(dropout_add(x, mixed_linear(hidden, linear2), dropout_, is_training()));
}

}  // namespace llanim::model
