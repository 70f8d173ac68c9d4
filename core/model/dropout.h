// Dropout for training on the CPU, fast and reproducible. LibTorch's CPU dropout draws one
// Bernoulli sample per element from a locked generator (about 20 ns an element here, a tenth of a
// training step at the paper's sizes); these draw one 64-bit seed from LibTorch's default
// generator per call (so torch::manual_seed and a saved generator state reproduce them) and
// derive each element's keep/drop decision from a counter-based hash of (seed, element index):
// vectorisable, parallel, independent of the thread count, and the mask never needs storing
// (backward recomputes it). Outside training, or with p = 0, every function is the identity
// (or the plain relu / sum). On a GPU (runtime.device cuda) they fall back to LibTorch's dropout.
#pragma once

#include <torch/torch.h>

namespace llanim::model {

// x: any shape, float32 or float64 -> same shape; kept elements are scaled by 1 / (1 - p).
torch::Tensor dropout(const torch::Tensor& x, double p, bool training);
// dropout(relu(x), p) in one pass; backward needs only the output.
torch::Tensor relu_dropout(const torch::Tensor& x, double p, bool training);
// residual + dropout(x) in one pass (the post-LayerNorm residual branch). Same shapes.
torch::Tensor dropout_add(const torch::Tensor& residual, const torch::Tensor& x, double p, bool training);

// The keep decision for element `index` under `seed` at drop probability p (exposed for tests):
// true with probability 1 - p, independently per index.
bool dropout_keeps(uint64_t seed, uint64_t index, double p);
// One seed drawn from LibTorch's default CPU generator.
uint64_t draw_seed();

}  // namespace llanim::model
