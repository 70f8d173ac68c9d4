// ModelConfig (model_config.h): reading and checking the `model:` section.
#include "core/model/model_config.h"

#include "core/util/error.h"

namespace llanim::model {

const char* variant_name(Variant v) {
  switch (v) {
    case Variant::Audio: return "audio";
    case Variant::Text: return "text";
    case Variant::Concat: return "concat";
    case Variant::Cross: return "cross";
  }
  return "?";
}

Variant parse_variant(const std::string& name) {
  for (const Variant v : {Variant::Audio, Variant::Text, Variant::Concat, Variant::Cross})
    if (name == variant_name(v)) return v;
  fail_config("model.variant", "expected audio, text, concat or cross, got '" + name + "'");
}

ModelConfig ModelConfig::from_config(const config::Config& cfg) {
  ModelConfig m;
  m.variant = parse_variant(cfg.get_string("model.variant"));
  m.text_dim = cfg.get_int("model.text_dim");
  m.audio_dim = cfg.get_int("model.audio_dim");
  m.pose_dim = cfg.get_int("model.pose_dim");
  m.n_speakers = cfg.get_int("model.n_speakers");
  m.speaker_dim = cfg.get_int("model.speaker_dim");
  m.d_model = cfg.get_int("model.d_model");
  m.n_head = cfg.get_int("model.n_head");
  m.d_head = cfg.get_int("model.d_head");
  m.d_inner = cfg.get_int("model.d_inner");
  m.n_self_layers = cfg.get_int("model.n_self_layers");
  m.n_cross_layers = cfg.get_int("model.n_cross_layers");
  m.dropout = cfg.get_double("model.dropout");
  m.dropatt = cfg.get_double("model.dropatt");
  m.seg_len = cfg.get_int("model.seg_len");
  m.mem_len = cfg.get_int("model.mem_len");
  const std::string memory = cfg.get_string("model.cross_memory");
  if (memory == "main") m.cross_memory = CrossMemory::Main;
  else if (memory == "interlocutor") m.cross_memory = CrossMemory::Interlocutor;
  else fail_config("model.cross_memory", "expected main or interlocutor, got '" + memory + "'");
  const std::string span = cfg.get_string("model.attention_span");
  if (span == "xl") m.attention_span = AttentionSpan::TransformerXL;
  else if (span == "window") m.attention_span = AttentionSpan::SlidingWindow;
  else if (span == "same_length") m.attention_span = AttentionSpan::SameLength;
  else fail_config("model.attention_span", "expected xl, window or same_length, got '" + span + "'");
  m.fusion_causal = cfg.get_bool("model.fusion_causal");
  const std::string axis = cfg.get_string("model.fusion_axis");
  if (axis == "time") m.fusion_axis = FusionAxis::Time;
  else if (axis == "feature") m.fusion_axis = FusionAxis::Feature;
  else fail_config("model.fusion_axis", "expected time or feature, got '" + axis + "'");
  m.hold_constant = cfg.get_bool("model.hold_constant");
  m.init_std = cfg.get_double("model.init_std");
  m.validate();
  return m;
}

void ModelConfig::validate() const {
  const auto bad = [](const std::string& key, const std::string& what) {
    fail_config("model." + key, what);
  };
  const auto positive = [&](const char* key, int64_t v) {
    if (v <= 0) bad(key, "must be positive, got " + std::to_string(v));
  };
  if (uses_text()) positive("text_dim", text_dim);
  if (uses_audio()) positive("audio_dim", audio_dim);
  positive("pose_dim", pose_dim);
  positive("n_speakers", n_speakers);
  positive("speaker_dim", speaker_dim);
  positive("d_model", d_model);
  positive("n_head", n_head);
  positive("d_head", d_head);
  positive("d_inner", d_inner);
  positive("n_self_layers", n_self_layers);
  positive("seg_len", seg_len);
  if (n_cross_layers < 0) bad("n_cross_layers", "must be >= 0, got " + std::to_string(n_cross_layers));
  if (mem_len < 0) bad("mem_len", "must be >= 0, got " + std::to_string(mem_len));
  if (!(dropout >= 0.0 && dropout < 1.0)) bad("dropout", "must be in [0, 1), got " + std::to_string(dropout));
  if (!(dropatt >= 0.0 && dropatt < 1.0)) bad("dropatt", "must be in [0, 1), got " + std::to_string(dropatt));
  if (!(init_std > 0.0)) bad("init_std", "must be positive, got " + std::to_string(init_std));
  if (attention_span == AttentionSpan::SameLength && mem_len < 1)
    bad("attention_span", "same_length needs model.mem_len >= 1 (a query sees itself and mem_len - 1 frames back)");

}

}  // namespace llanim::model
