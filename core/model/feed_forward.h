// Position-wise feed-forward block of a Transformer-XL layer (post-LayerNorm):
// LayerNorm(x + Dropout(Linear2(Dropout(ReLU(Linear1(x)))))), Linear1: d_model -> d_inner.
#pragma once

#include <torch/torch.h>

namespace llanim::model {

class PositionwiseFeedForwardImpl : public torch::nn::Module {
 public:
  PositionwiseFeedForwardImpl(int64_t d_model, int64_t d_inner, double dropout);
  // x: (B, L, d_model) -> (B, L, d_model).
  torch::Tensor forward(const torch::Tensor& x);

  torch::nn::Linear linear1{nullptr}, linear2{nullptr};
  torch::nn::LayerNorm layer_norm{nullptr};

 private:
  double dropout_;
};
TORCH_MODULE(PositionwiseFeedForward);

}  // namespace llanim::model
