// Sizes and options of the LLAnimation gesture model (the `model:` section of the config): the
// input variant (docs/method.md: audio, text, concat or cross), feature dimensions, the cross-attentive
// Transformer-XL's sizes (docs/method.md) and its segment / memory lengths. Torch-free.
#pragma once

#include <cstdint>
#include <string>

#include "core/config/config.h"

namespace llanim::model {

// The four input variants of the paper's Table 1 (docs/method.md): PASE+ alone, Llama-2 alone,
// both concatenated, and audio queries cross-attending to text.
enum class Variant { Audio, Text, Concat, Cross };
const char* variant_name(Variant v);  // "audio" | "text" | "concat" | "cross", as in the config
// Error naming model.variant for any other name.
Variant parse_variant(const std::string& name);
// Which features a variant reads (docs/method.md "Variants and backbone"): audio all but text, text all but audio.
inline bool uses_audio(Variant v) { return v != Variant::Text; }
inline bool uses_text(Variant v) { return v != Variant::Audio; }

struct ModelConfig {
  Variant variant = Variant::Text;  // model.variant
  int64_t text_dim = 4096;        // Llama-2 hidden size
  int64_t audio_dim = 768;        // 3 x 256 PASE+ vectors per frame (or the built-in audio dim)
  int64_t pose_dim = 501;         // root xyz + 6D per rotation joint
  int64_t n_speakers = 17;
  int64_t speaker_dim = 8;        // learned speaker embedding, concatenated to the features
  int64_t d_model = 1024;
  int64_t n_head = 32;
  int64_t d_head = 32;
  int64_t d_inner = 4096;
  int64_t n_self_layers = 6;      // self-attention layers over the main agent
  int64_t n_cross_layers = 2;     // cross layers, keys/values from the interlocutor
  double dropout = 0.2;
  double dropatt = 0.0;           // dropout on attention probabilities
  int64_t seg_len = 90;           // W: frames per segment (one model call)
  int64_t mem_len = 180;          // cached frames of memory
  // Which keys a query sees (docs/method.md "Attention span"): Transformer-XL's span ("xl":
  // all memory frames and the segment up to itself), a sliding window ("window": itself and at
  // most mem_len frames back, the behaviour of llanim before 2026-12), or the authors' code's
  // mask ("same_length": itself and mem_len - 1 frames back, exactly mem_len keys once the memory
  // is full).
  enum class AttentionSpan { TransformerXL, SlidingWindow, SameLength };
  AttentionSpan attention_span = AttentionSpan::TransformerXL;
  // Memory of the first cross layer (model.cross_memory): "main" (the UEA release: the main
  // agent's encoder output, so memory keys come from the main agent and current keys from the
  // interlocutor) or "interlocutor" (the interlocutor's own projected input, one timeline for
  // keys and values).
  enum class CrossMemory { Main, Interlocutor };
  CrossMemory cross_memory = CrossMemory::Main;
  bool fusion_causal = true;      // cross variant, time axis: text frames after the audio query are masked
  // The cross variant's attention (docs/method.md "Cross-attention fusion"): over the frames of
  // the segment ("time": a W x W map per segment, audio frames query text frames) or, per frame,
  // over the feature dimension ("feature": a d x d map of the frame's two d-vectors, the paper's
  // "attention on the feature dimension"; fusion_causal does not apply, no frame sees another).
  enum class FusionAxis { Time, Feature };
  FusionAxis fusion_axis = FusionAxis::Time;
  // model.hold_constant: pose dimensions that never vary in the training data are held at their
  // training value (docs/method.md "Constant pose dimensions"); false = every output is predicted
  // (the authors' code).
  bool hold_constant = true;
  double init_std = 0.02;         // std of the N(0, std) init of r_w_bias and r_r_bias

  // From the `model:` section; Error naming the key for an invalid value.
  static ModelConfig from_config(const config::Config& cfg);
  // Error naming the field when sizes or options are invalid.
  void validate() const;

  bool uses_text() const { return model::uses_text(variant); }
  bool uses_audio() const { return model::uses_audio(variant); }
  int64_t n_layers() const { return n_self_layers + n_cross_layers; }
  // attention_mask's window (the largest distance back a query sees): -1 for Transformer-XL's
  // span, mem_len for the sliding window, mem_len - 1 for the authors' same-length mask.
  int64_t attention_window() const {
    switch (attention_span) {
      case AttentionSpan::TransformerXL: return -1;
      case AttentionSpan::SlidingWindow: return mem_len;
      case AttentionSpan::SameLength: return mem_len - 1;
    }
    return -1;
  }
};

}  // namespace llanim::model
