// Feature standardisation statistics (feature_stats.h).
#include "data/feature_stats.h"

#include "core/config/config.h"
#include "core/util/error.h"
#include "data/audio_cache.h"
#include "data/genea.h"
#include "data/text_cache.h"

namespace llanim::data {

namespace {

constexpr double kRelativeFloor = 1e-3;

std::optional<motion::Normalizer> finish(std::optional<motion::Normalizer::Accumulator>& acc, const fs::path& stem) {
  if (!acc) return std::nullopt;
  motion::Normalizer n = acc->finish();
  n = n.with_min_scale(kRelativeFloor * n.scale().max().item<double>());
  n.save(stem);
  return n;
}

}  // namespace

fs::path feature_stats_stem(const fs::path& dir, FeatureKind kind) {
  return dir / (kind == FeatureKind::Audio ? "audio_stats" : "text_stats");
}

std::optional<motion::Normalizer> write_audio_stats(const AudioFeatureCache& cache) {
  std::optional<motion::Normalizer::Accumulator> acc;
  for (const auto& e : cache.entries()) {
    if (e.split != kTrainSplit) continue;
    if (!acc) acc.emplace(motion::Normalizer::Kind::Standard, cache.dim());
    acc->add(cache.features(e.split, e.prefix, e.role).to(torch::kFloat64));
  }
  return finish(acc, feature_stats_stem(cache.dir(), FeatureKind::Audio));
}

std::optional<motion::Normalizer> write_text_stats(const TextFeatureCache& cache) {
  std::optional<motion::Normalizer::Accumulator> acc;
  for (const std::string& track : cache.tracks()) {
    // "<split>/<prefix>_<role>"
    const auto slash = track.find('/'), us = track.rfind('_');
    if (slash == std::string::npos || us == std::string::npos || us < slash) continue;
    if (track.substr(0, slash) != kTrainSplit) continue;
    const std::string prefix = track.substr(slash + 1, us - slash - 1), role = track.substr(us + 1);
    const Role r = role == role_name(Role::MainAgent) ? Role::MainAgent : Role::Interlocutor;
    const WordEmbeddings w = cache.words(kTrainSplit, prefix, r);
    if (w.emb.size(0) == 0) continue;
    if (!acc) acc.emplace(motion::Normalizer::Kind::Standard, cache.dim());
    acc->add(w.emb.to(torch::kFloat64));
  }
  return finish(acc, feature_stats_stem(cache.dir(), FeatureKind::Text));
}

motion::Normalizer read_feature_stats(const fs::path& stem, const std::string& how_to_make) {
  const fs::path json = stem.string() + ".json";
  if (!fs::exists(json)) fail(json, "missing: no feature standardisation statistics (" + how_to_make + ")");
  return motion::Normalizer::load(stem);
}

Standardisation Standardisation::from_config(const config::Config& cfg, bool builtin_audio_encoder) {
  Standardisation s;
  const std::string a = cfg.get_string("features.audio_standardize");
  if (a == "auto") s.audio = builtin_audio_encoder;
  else if (a == "true") s.audio = true;
  else if (a == "false") s.audio = false;
  else fail_config("features.audio_standardize", "expected auto, true or false, got '" + a + "'");
  s.text = cfg.get_bool("features.text_standardize");
  return s;
}

}  // namespace llanim::data
