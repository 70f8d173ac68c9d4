// The LLAnimation gesture model: per speaker, features (+ an 8-d learned speaker embedding) through
// the variant's input fusion (feature_fusion.h, one module shared by both speakers), the
// cross-attentive Transformer-XL over the main agent with the interlocutor in the cross layers
// (transformer_xl.h), and a linear head to the normalised pose vector. One call = one segment of
// W frames; the memory carries the context to the next segment.
//
// Parameter names (named_parameters(), the checkpoint keys), for the paper's sizes:
//   speaker_embedding.weight                                   (n_speakers, speaker_dim)
//   fusion.audio_projection.{weight,bias}                      audio, cross  ((d, audio_dim + speaker_dim), (d))
//   fusion.text_projection.{weight,bias}                       text, cross   ((d, text_dim + speaker_dim), (d))
//   fusion.joint_projection.{weight,bias}                      concat        ((d, audio_dim + text_dim + speaker_dim), (d))
//   transformer.r_w_bias, transformer.r_r_bias                 (n_head, d_head), shared by all layers
//   transformer.self_layers.<l>.attention.qkv_net.weight       (3 n_head d_head, d)  rows: [q | k | v]
//   transformer.self_layers.<l>.attention.r_net.weight         (n_head d_head, d)
//   transformer.self_layers.<l>.attention.o_net.weight         (d, n_head d_head)
//   transformer.self_layers.<l>.attention.layer_norm.{weight,bias}
//   transformer.self_layers.<l>.feed_forward.linear1.{weight,bias}   (d_inner, d), (d_inner)
//   transformer.self_layers.<l>.feed_forward.linear2.{weight,bias}   (d, d_inner), (d)
//   transformer.self_layers.<l>.feed_forward.layer_norm.{weight,bias}
//   transformer.cross_layers.<c>.attention.q_net.weight        (n_head d_head, d)
//   transformer.cross_layers.<c>.attention.kv_net.weight       (2 n_head d_head, d)  rows: [k | v]
//   transformer.cross_layers.<c>.attention.{r_net,o_net}.weight, .layer_norm.{weight,bias}
//   transformer.cross_layers.<c>.feed_forward.*                (as in the self layers)
//   head.{weight,bias}                                         (pose_dim, d), (pose_dim)
//   output_mask                                                (pose_dim) buffer: 1 for the dimensions that
//                                                              vary in the training data, 0 for constant ones
//                                                              (their prediction is exactly the training value;
//                                                              docs/method.md "Constant pose dimensions")
//   output_hold                                                (pose_dim) buffer: that value (normalised) where the
//                                                              mask is 0, else 0 (absent from checkpoints before 2026-12)
// (UEA's names: feature_embedding = the fusion projection, encoder_layers = self_layers,
// decoder_layers = cross_layers, dec_attn = attention, pos_ff.CoreNet.0/3 = linear1/linear2,
// decoder = head.) Head counts and sizes are layer-independent.
#pragma once

#include <torch/torch.h>

#include "core/model/feature_fusion.h"
#include "core/model/model_config.h"
#include "core/model/transformer_xl.h"

namespace llanim::model {

struct SpeakerInputs {             // one speaker's features for one segment
  torch::Tensor text;              // (B, W, text_dim) float32, undefined when the variant has no text
  torch::Tensor audio;             // (B, W, audio_dim) float32, undefined when no audio
  torch::Tensor speaker;           // (B,) int64 speaker ids, or (B, W) where a stream changes speaker mid-segment
};

struct SegmentOutput {
  torch::Tensor pose;              // (B, W, pose_dim), normalised pose prediction
  Memory memory;                   // memory for the next segment (detached, last mem_len frames)
};

class GestureModelImpl : public torch::nn::Module {
 public:
  explicit GestureModelImpl(const ModelConfig& cfg);
  // clip_ids: (B, W) int64, the clip each current frame belongs to. Attention from query frame i
  // to key frame j is allowed iff j <= i, i - j <= mem_len and clip_ids match (memory masked, not
  // zeroed, where a stream crosses a clip boundary, also mid-segment). The interlocutor's inputs
  // may be left undefined when the model has no cross layers. W may differ from seg_len (e.g. the
  // last, shorter window of a clip).
  SegmentOutput forward(const SpeakerInputs& main, const SpeakerInputs& interlocutor, const torch::Tensor& clip_ids,
                        const Memory& memory);
  const ModelConfig& config() const { return cfg_; }
  // Matrix-product FLOPs per generated frame of a segment of seg_len frames with a full memory
  // (mem_len frames): forward only, or forward + backward (training: input and weight gradients,
  // weight gradients only for the memory's and positions' projections and the input fusion).
  // The positional projection, shared by the batch, is amortised over `batch` sequences.
  double flops_per_frame(bool training, int64_t batch = 32) const;

  torch::nn::Embedding speaker_embedding{nullptr};
  FeatureFusion fusion{nullptr};
  TransformerXL transformer{nullptr};
  torch::nn::Linear head{nullptr};
  torch::Tensor output_mask;   // (pose_dim), multiplies the head's output; all ones until the trainer sets it
  torch::Tensor output_hold;   // (pose_dim), added to it: the held dimensions' normalised training value, else 0

 private:
  torch::Tensor embed(const SpeakerInputs& in, const torch::Tensor& clip_ids, const char* who);

  ModelConfig cfg_;
};
TORCH_MODULE(GestureModel);

// GestureModelImpl::flops_per_frame for a config, without building the model.
double flops_per_frame(const ModelConfig& cfg, bool training, int64_t batch = 32);

}  // namespace llanim::model
