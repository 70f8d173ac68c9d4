// Relative sinusoidal position embedding (positional_embedding.h).
#include "core/model/positional_embedding.h"

#include "core/util/error.h"

namespace llanim::model {

torch::Tensor relative_distances(int64_t klen, const torch::TensorOptions& options) {
  if (klen <= 0) throw Error("relative_distances: klen must be positive, got " + std::to_string(klen));
  return torch::arange(static_cast<double>(klen - 1), -2.0, -1.0, options);
}

torch::Tensor sinusoid_embedding(const torch::Tensor& pos_seq, int64_t d_model) {
  if (d_model <= 0 || d_model % 2 != 0)
    throw Error("sinusoid_embedding: d_model must be positive and even, got " + std::to_string(d_model));
  if (pos_seq.dim() != 1) throw Error("sinusoid_embedding: expected distances (R), got " + c10::str(pos_seq.sizes()));
  // Computed in float64 and rounded once: the same table for any dtype the model runs in.
  const auto opts = pos_seq.options().dtype(torch::kFloat64);
  const auto inv_freq = 1.0 / torch::pow(10000.0, torch::arange(0.0, static_cast<double>(d_model), 2.0, opts) /
                                                      static_cast<double>(d_model));
  const auto angle = torch::outer(pos_seq.to(torch::kFloat64), inv_freq);   // (R, d_model / 2)
  return torch::cat({angle.sin(), angle.cos()}, -1).to(pos_seq.scalar_type());
}

}  // namespace llanim::model
