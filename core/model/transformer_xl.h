// The cross-attentive Transformer-XL backbone (docs/method.md): n_self relative self-attention layers over
// the main agent, then n_cross cross layers whose keys/values come from the interlocutor, with
// segment-level recurrence: each layer attends over [memory, current segment], the memory being
// the layer's input from the previous segments (detached, last mem_len frames). Relative
// sinusoidal positions, r_w_bias / r_r_bias shared by all layers (N(0, init_std)).
#pragma once

#include <map>
#include <vector>

#include <torch/torch.h>

#include "core/model/cross_attention_layer.h"
#include "core/model/self_attention_layer.h"
#include "core/model/model_config.h"

namespace llanim::model {

// Transformer-XL segment memory (detached). Empty = no memory (the first segment of a stream).
struct Memory {
  // Per layer (self layers first, then cross layers): (B, M, d_model), M <= mem_len. For self
  // layer l, the input of layer l; for cross layer c >= 1, the output of cross layer c - 1; for
  // cross layer 0, the encoder output (model.cross_memory = main) or the interlocutor's input
  // (interlocutor).
  std::vector<torch::Tensor> hidden;
  torch::Tensor clip_ids;   // (B, M) int64: clip id of each memory frame
  // Inference only (no gradient, eval mode): the keys/values of the memory frames per layer,
  // (B, M, 2 n_head d_head). Filled by forward when it runs without gradient in eval mode, used
  // by the next such call (an entry that is undefined or of another length is recomputed from
  // `hidden`); ignored in training.
  std::vector<torch::Tensor> kv;

  bool empty() const { return hidden.empty() || !hidden.front().defined() || hidden.front().size(1) == 0; }
  int64_t length() const { return empty() ? 0 : hidden.front().size(1); }
};

struct BackboneOutput {
  torch::Tensor hidden;   // (B, W, d_model), after the final dropout
  Memory memory;          // for the next segment
};

class TransformerXLImpl : public torch::nn::Module {
 public:
  explicit TransformerXLImpl(const ModelConfig& cfg);
  // main, interlocutor: (B, W, d_model) projected inputs of the two speakers; clip_ids: (B, W).
  // Attention from query frame i to key frame j is allowed iff j <= i, i - j <= mem_len and the
  // clip ids match. The interlocutor may be undefined when there are no cross layers.
  BackboneOutput forward(const torch::Tensor& main, const torch::Tensor& interlocutor, const torch::Tensor& clip_ids,
                         const Memory& memory);

  torch::Tensor r_w_bias, r_r_bias;   // (n_head, d_head)
  torch::nn::ModuleList self_layers{nullptr}, cross_layers{nullptr};

 private:
  torch::Tensor position_table(int64_t klen, const torch::TensorOptions& options);
  void check_memory(const Memory& memory, int64_t B) const;

  ModelConfig cfg_;
  std::map<std::pair<int64_t, int>, torch::Tensor> positions_;   // sinusoid tables per (klen, dtype)
};
TORCH_MODULE(TransformerXL);

}  // namespace llanim::model
