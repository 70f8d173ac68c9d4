// The four LLAnimation input variants (docs/method.md), mapping one speaker's per-frame features and
// speaker embedding S to the model width d:
//   audio  (PASE+ only):  X = W_a [A, S] + b_a
//   text   (Llama only):  X = W_t [T, S] + b_t
//   concat (+):           X = W [A, T, S] + b
//   cross  (x):           X_a = W_a [A, S] + b_a, X_t = W_t [T, S] + b_t,
//                         X = softmax(X_a X_t^T / sqrt(d)) X_t   (audio queries, text keys/values)
// One module serves both speakers (the shared input projection of docs/method.md). In the cross variant
// (docs/method.md "Cross-attention fusion") the attention runs within the current segment, never
// across a clip boundary, in one of two readings of the paper's formula (model.fusion_axis):
//   time:    X_a, X_t are (W, d): a W x W map, audio frames query text frames; with `causal`
//            (model.fusion_causal) never to text frames after the audio frame;
//   feature: per frame, X_a and X_t are d-vectors: a d x d map over the feature dimension,
//            out_k = sum_l softmax_l(X_a,k X_t,l / sqrt(d)) X_t,l (no frame sees another).
#pragma once

#include <string>

#include <torch/torch.h>

#include "core/model/model_config.h"

namespace llanim::model {

class FeatureFusionImpl : public torch::nn::Module {
 public:
  explicit FeatureFusionImpl(const ModelConfig& cfg);
  // audio: (B, W, audio_dim) or undefined when the variant has no audio; text: (B, W, text_dim)
  // or undefined; speaker: (B, W, speaker_dim) embeddings; clip_ids: (B, W) int64.
  // -> (B, W, d_model).
  torch::Tensor forward(const torch::Tensor& audio, const torch::Tensor& text, const torch::Tensor& speaker,
                        const torch::Tensor& clip_ids);

  // Present per variant: audio -> audio_projection; text -> text_projection;
  // concat -> joint_projection; cross -> audio_projection and text_projection.
  torch::nn::Linear audio_projection{nullptr}, text_projection{nullptr}, joint_projection{nullptr};

 private:
  Variant variant_;
  int64_t d_model_;
  bool causal_;
  ModelConfig::FusionAxis axis_;
};
TORCH_MODULE(FeatureFusion);

}  // namespace llanim::model
