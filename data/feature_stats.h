// Standardisation of the model's input features (docs/method.md "Input standardisation"):
// per-dimension mean and standard deviation of a feature cache, fitted on its trn split (both
// roles), stored in the cache beside its index and copied into every run that uses them, so that
// train, generate and animate apply exactly the same (x - mean) / std.
//
//   CACHE/audio_stats.{json,center.npy,scale.npy}   over every audio frame of trn (written by embed-audio)
//   CACHE/text_stats.{json,center.npy,scale.npy}    over every word vector of trn (written by embed-text);
//                                                  silence is no word, so it stays the zero vector
//   RUN/audio_stats.*, RUN/text_stats.*             the run's copies (when features.*_standardize is on)
//
// The files are motion::Normalizer files of kind "standard".
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include "core/motion/normalizer.h"

namespace llanim::config {
class Config;
}

namespace llanim::data {

namespace fs = std::filesystem;

class AudioFeatureCache;
class TextFeatureCache;

enum class FeatureKind { Audio, Text };

// "<dir>/audio_stats" or "<dir>/text_stats" (the stem of the three files).
fs::path feature_stats_stem(const fs::path& dir, FeatureKind kind);

// Fits the statistics on the cache's trn tracks and writes them into the cache. nullopt (and
// nothing written) when the cache holds no trn track. Scales are floored at 1e-3 of the largest
// one, so a nearly constant dimension stays nearly constant.
std::optional<motion::Normalizer> write_audio_stats(const AudioFeatureCache& cache);
std::optional<motion::Normalizer> write_text_stats(const TextFeatureCache& cache);

// Reads statistics written above (or a run's copy). Error naming the file, with `how_to_make`
// (e.g. "run `llanim embed-audio` again") when they are missing.
motion::Normalizer read_feature_stats(const fs::path& stem, const std::string& how_to_make);

// Which inputs a run standardises: features.audio_standardize (auto: on for the built-in audio
// encoder, off for imported PASE+ and TorchScript features) and features.text_standardize.
struct Standardisation {
  bool audio = false, text = false;
  // `audio_encoder`: the audio cache's encoder id ("builtin", "pase-npy:DIR", ...), for auto.
  static Standardisation from_config(const config::Config& cfg, bool builtin_audio_encoder);
};

}  // namespace llanim::data
