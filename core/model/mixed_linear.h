// The gesture model's linear layers in the compute precision (precision.h). In float32 (or
// float64, or off the CPU) they are LibTorch's linear. With bf16-mixed on the CPU each product
// takes bf16 operands and returns float32 (bf16_gemm.h): the input is rounded to bf16 once, the
// weight's bf16 copy comes from a cache that the optimiser refreshes in its own pass
// (Bf16WeightCache; FusedAdamW writes it while it updates the float32 master weight), and backward
// computes dX = dY W and dW = dY^T X from bf16 copies of dY, W and X into float32, so every
// gradient the optimiser sees is float32 and nothing is summed in bf16. Differentiable in x,
// weight and bias.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <unordered_map>

#include <torch/torch.h>

namespace llanim::model {

// x: (..., in) float32 (or bf16, used as is); weight: (out, in); bias: (out) or undefined
// -> (..., out) float32: x W^T + b.
torch::Tensor mixed_linear(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias = {});
inline torch::Tensor mixed_linear(const torch::Tensor& x, const torch::nn::Linear& m) {
  return mixed_linear(x, m->weight, m->bias);
}

// The current frames and the memory through one bias-free projection, as attention layers make
// their keys and values: x (B, Q, in) -> y = x W^T (B, Q, out); mem (B, M, in) -> y_mem =
// mem W[mem_row0:]^T (B, M, out - mem_row0) (rows before mem_row0, the queries, are not computed
// for the memory). One autograd node writes the weight gradient of both in one buffer
// (dW = dy^T x, dW[mem_row0:] += dy_mem^T mem), where projecting the memory with a slice of the
// weight would scatter a gradient into zeros and add it. In the compute precision, as mixed_linear.
std::pair<torch::Tensor, torch::Tensor> mixed_linear_with_memory(const torch::Tensor& x, const torch::Tensor& mem,
                                                                 const torch::Tensor& weight, int64_t mem_row0);

// bf16 copies of float32 weights (or views of them, such as rows of a fused projection), kept
// while the weight's storage is alive and its version unchanged. Only the calling thread of the
// model uses it; it is locked anyway.
class Bf16WeightCache {
 public:
  // The bf16 copy of `w` (contiguous, same shape), converted when missing or stale.
  torch::Tensor get(const torch::Tensor& w);
  // The bf16 copy of the whole tensor `p` when one is cached (not of its views), else undefined:
  // FusedAdamW writes the new bf16 values into it while it updates p and then calls
  // mark_current(p) (after bumping p's version).
  torch::Tensor cached_copy(const torch::Tensor& p);
  void mark_current(const torch::Tensor& p);
  // Drops every copy.
  void clear();
  size_t size() const;

 private:
  struct Key {
    const void* data;
    int64_t numel, rows;
    bool operator==(const Key& o) const { return data == o.data && numel == o.numel && rows == o.rows; }
  };
  struct KeyHash {
    size_t operator()(const Key& k) const {
      return std::hash<const void*>()(k.data) ^ (std::hash<int64_t>()(k.numel) * 31) ^ (std::hash<int64_t>()(k.rows) * 131);
    }
  };
  struct Entry {
    c10::weak_intrusive_ptr<c10::StorageImpl> storage;
    uint32_t version = 0;
    torch::Tensor copy;
  };
  static Key key_of(const torch::Tensor& w);
  static bool valid(const Entry& e, const torch::Tensor& w);
  mutable std::mutex mutex_;
  std::unordered_map<Key, Entry, KeyHash> entries_;
};
Bf16WeightCache& bf16_weights();

}  // namespace llanim::model
