// Transformer-XL's relative sinusoidal position embedding (Dai et al. 2019): a distance d becomes
// [sin(d * f_0) .. sin(d * f_{n-1}), cos(d * f_0) .. cos(d * f_{n-1})] with
// f_k = 1 / 10000^(2k / d_model), the inverse frequencies of Vaswani et al.
#pragma once

#include <torch/torch.h>

namespace llanim::model {

// The distances one segment's attention needs, for klen = memory + current frames:
// klen - 1, klen - 2, ..., 1, 0, -1 (klen + 1 values; the last, a distance into the future, only
// makes the relative shift a plain view, see relative_attention.h, and is always masked).
torch::Tensor relative_distances(int64_t klen, const torch::TensorOptions& options = torch::kFloat32);

// pos_seq: (R) distances -> (R, d_model) embeddings (d_model even).
torch::Tensor sinusoid_embedding(const torch::Tensor& pos_seq, int64_t d_model);

}  // namespace llanim::model
