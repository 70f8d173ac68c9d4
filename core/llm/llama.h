// The Llama-2 forward pass in LibTorch on CPU over any LlamaWeights: RMSNorm, grouped-query
// attention with rotate-half RoPE (rope theta and rms eps from the checkpoint), SwiGLU
// feed-forward, tied or separate classifier. The residual stream, norms, RoPE, attention scores
// and softmax are float32; the seven projections of each layer run in the model's precision
// (runtime.precision, core/model/precision.h): float32 weights, or bf16 weights (a bf16
// checkpoint's bytes as stored, no conversion) with bf16 activations and float32 sums
// (core/model/bf16_gemm.h).
//
// Big models are evaluated layer by layer: when the weights in the compute precision (4 or 2
// bytes a parameter) exceed `resident_mb` (by default two thirds of physical memory: a 7B model
// stays resident in bf16, 12.6 GiB, on a 24 GB machine, and streams in float32, 25 GiB), each call reads one layer, pushes every sequence of
// the batch through it, drops it (and tells the OS to drop its mapped pages), and moves on, so
// peak memory is about one layer of weights plus the activations of the batch. Smaller models
// keep their weights for the model's lifetime (in bf16, a bf16 checkpoint's mapped pages).
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/llm/llama_weights.h"

namespace llanim::config {
class Config;
}

namespace llanim::llm {

struct LlamaOptions {
  // llm.resident_mb: keep the weights (in the compute precision) when they fit in this many MB;
  // kAutoResident = two thirds of physical memory (auto_resident_mb()), 0 = always layer by layer.
  static constexpr int64_t kAutoResident = -1;
  int64_t resident_mb = kAutoResident;
  int64_t chunk_rows = 2048;   // llm.chunk_tokens: tokens per matrix-product chunk (bounds activations)
  int64_t attention_block = 256;  // query rows per attention block (bounds the score matrix)
  bool bf16 = false;           // runtime.precision resolved to bf16-mixed: bf16 weights and products
  static LlamaOptions from_config(const config::Config& cfg);
};

// Two thirds of this machine's physical memory in MB (what llm.resident_mb: auto allows).
int64_t auto_resident_mb();

class LlamaModel {
 public:
  explicit LlamaModel(std::shared_ptr<LlamaWeights> checkpoint, LlamaOptions options = {});
  static std::shared_ptr<LlamaModel> open(const fs::path& path, LlamaOptions options = {});

  const LlamaConfig& config() const { return ckpt_->config(); }
  const LlamaWeights& checkpoint() const { return *ckpt_; }
  bool resident() const { return resident_; }
  // One line for the log: the weights' size in the compute precision, resident or layer by layer,
  // and the llm.resident_mb limit that decided it.
  std::string residency() const;
  bool bf16() const { return options_.bf16; }

  // Hidden states of a batch of token sequences (ids include BOS where wanted; positions start
  // at 0 in every sequence): one (T_i, dim) float32 tensor per sequence. `layer` follows
  // Hugging Face's `hidden_states` index: 0 = token embeddings, k = after k decoder layers,
  // n_layers = after the final RMSNorm (`last_hidden_state`); -1 means n_layers.
  std::vector<torch::Tensor> hidden_states(const std::vector<std::vector<int64_t>>& sequences,
                                           int64_t layer = -1) const;
  // Classifier output of one sequence: (T, vocab) float32.
  torch::Tensor logits(const std::vector<int64_t>& ids) const;
  // Wall time spent so far reading and converting weights vs computing (for `bench llm`).
  struct Timing {
    double weights_seconds = 0.0, compute_seconds = 0.0;
  };
  Timing timing() const;

  // Greedy (temperature 0) continuation of `prompt` by `steps` tokens (stops after `stop_id`).
  std::vector<int64_t> generate_greedy(const std::vector<int64_t>& prompt, int64_t steps, int64_t stop_id = -1) const;

 private:
  struct LayerWeights {  // norms float32, projections float32 or bf16 (options_.bf16); q/k rows in the rotate-half order
    torch::Tensor attn_norm, wq, wk, wv, wo, ffn_norm, w_gate, w_up, w_down;
  };
  LayerWeights load_layer(int64_t l) const;
  void release_layer(int64_t l) const;
  const LayerWeights& layer_weights(int64_t l, LayerWeights& scratch) const;
  torch::Tensor final_norm_weight() const;

  std::shared_ptr<LlamaWeights> ckpt_;
  LlamaOptions options_;
  bool resident_ = false;
  std::string residency_;
  mutable std::mutex mutex_;
  mutable std::vector<LayerWeights> cache_;  // resident layers, filled on first use
  mutable Timing timing_;
};

}  // namespace llanim::llm
