// The audio feature cache written by `llanim embed-audio` (this comment is its contract).
// It may share its directory with the motion cache of `llanim prepare`; it only uses these names:
//
//   CACHE/audio_index.json                    encoder (id, hash, dim, settings), fps, and per track:
//                                             WAV path and hash, source hash (PASE+ .npy), frames
//   CACHE/<split>/<prefix>_<role>.audio.npy   float16 (N, D) features at fps (30)
//
// Frame count N (audio/frames.h): the motion's frame count (the BVH's "Frames:") when the track
// has a BVH, else round(WAV seconds * fps) (the tst main agent). A WAV whose duration gives a
// count more than audio.frame_tolerance frames away from the motion's is an error naming both.
//
// Encoders (audio.encoder / --encoder):
//   builtin            log-mel + energy + F0 + voicing (audio/builtin_encoder.h), 249-d by default
//   pase-npy:DIR       per-clip (N, 768) .npy files of the official PASE+ (scripts/extract_pase_plus.py):
//                      DIR/<split>/<prefix>_<role>.npy, or DIR/<prefix>_<role>.npy; row count
//                      within the tolerance of N (extra rows dropped, the last row repeated)
//   torchscript:PATH   a TorchScript module (1, samples) -> (1, T, D) (audio/torchscript_encoder.h)
//
// A track is up to date when its WAV hash, source hash, frame count and the encoder hash match the
// index and its .npy exists; everything else is recomputed. All inputs are checked (layout, WAV
// headers, durations against the motion, PASE+ files present) before anything is written. Every
// file is written atomically and the index is rewritten as tracks finish (at most once a second,
// marked incomplete until the end), so an interrupted run resumes where it stopped. A new cache
// that fails on bad input is removed instead (docs/formats.md).
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/util/row_source.h"

#include "core/audio/audio_io.h"
#include "core/audio/builtin_encoder.h"
#include "data/genea.h"

namespace llanim::config {
class Config;
}

namespace llanim::data {

struct AudioEncoderSpec {
  enum class Kind { Builtin, PaseNpy, TorchScript };
  Kind kind = Kind::Builtin;
  fs::path path;  // PaseNpy: the directory of .npy files; TorchScript: the module file
  // "builtin" | "pase-npy:DIR" | "torchscript:PATH"; Error for anything else or an empty path.
  static AudioEncoderSpec parse(const std::string& text);
  std::string text() const;
};

struct EmbedAudioOptions {
  fs::path data_root;                 // data.root / --data
  fs::path cache_dir;                 // prepare.out / --out
  AudioEncoderSpec encoder;           // audio.encoder / --encoder
  audio::BuiltinOptions builtin;      // audio.builtin.*
  audio::ResampleQuality resample_quality = audio::ResampleQuality::SincMedium;  // audio.resample_quality
  int64_t frame_tolerance = 2;        // audio.frame_tolerance
  int64_t torchscript_stack = 1;      // audio.torchscript.stack
  double fps = 30.0;                  // data.fps
  int threads = 1;                    // tracks encoded in parallel (builtin, pase-npy)
  std::vector<std::string> splits = kSplits;  // those present are embedded
  bool progress = true;               // progress line on stderr
  static EmbedAudioOptions from_config(const config::Config& cfg);
};

struct EmbedAudioReport {
  int64_t processed = 0, skipped = 0;  // tracks
  double audio_seconds = 0.0;          // audio encoded this run
  double seconds = 0.0;                // wall time
  int64_t dim = 0;
  std::string encoder;
  std::string summary() const;
};

EmbedAudioReport embed_audio(const EmbedAudioOptions& options);

// The cache key of the encoder these options describe (audio_index.json's encoder.hash): the
// encoder kind, its settings (for a TorchScript module, the module file's hash), fps, resampling.
std::string audio_encoder_hash(const EmbedAudioOptions& options);

// Read side, for training and evaluation.
class AudioFeatureCache {
 public:
  struct Entry {
    std::string split, prefix;
    Role role = Role::MainAgent;
    int64_t frames = 0;
    fs::path wav;
    std::string file;  // relative to the cache directory
  };

  // Error naming the directory when there is no complete audio index (run `llanim embed-audio`).
  static AudioFeatureCache open(const fs::path& dir);

  const fs::path& dir() const { return dir_; }
  int64_t dim() const { return dim_; }
  double fps() const { return fps_; }
  fs::path index_path() const { return dir_ / "audio_index.json"; }
  const std::string& encoder() const { return encoder_; }  // e.g. "builtin", "pase-npy:/x"
  // audio_encoder_hash of the options the features were computed with, and those settings as
  // JSON text (for messages): `llanim animate` encodes a new recording only with the same.
  const std::string& encoder_hash() const { return encoder_hash_; }
  const std::string& encoder_settings() const { return encoder_settings_; }
  const std::vector<Entry>& entries() const { return entries_; }
  const Entry* find(const std::string& split, const std::string& prefix, Role role) const;
  bool has(const std::string& split, const std::string& prefix, Role role) const;
  // (N, D) float32. Error naming the track when absent, or the file when its shape is wrong.
  torch::Tensor features(const std::string& split, const std::string& prefix, Role role) const;
  // The same rows, read on demand (core/util/row_source.h), the shape checked against the index.
  RowSource feature_rows(const std::string& split, const std::string& prefix, Role role) const;

  // "<split>/<prefix>_<role>.audio.npy"
  static std::string track_file(const std::string& split, const std::string& prefix, Role role);

 private:
  fs::path dir_;
  int64_t dim_ = 0;
  double fps_ = 30.0;
  std::string encoder_, encoder_hash_, encoder_settings_;
  std::vector<Entry> entries_;
  std::map<std::string, size_t> by_key_;
};

// The "Frames:" count of a BVH file, reading only up to that line. Error naming the file.
int64_t bvh_frame_count(const fs::path& path);

}  // namespace llanim::data
