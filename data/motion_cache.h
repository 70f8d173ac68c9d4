// The motion cache written by `llanim prepare`: every BVH of a GENEA corpus parsed once into the
// model's pose vectors and world joint positions, every transcript into a word table, and the
// pose normaliser fitted on the training split. Layout under the cache directory:
//
//   index.json                               what is cached, from which sources (content hashes)
//   config.yaml                              the resolved config of the last prepare
//   skeleton.bvh                             the corpus skeleton (header only, canonical text)
//   normalizer.{json,center.npy,scale.npy}   fitted on trn poses of both roles
//   <split>/<prefix>_<role>.pose.npy         (F, D) float32, D = 3 + 6 * rotation joints (501)
//   <split>/<prefix>_<role>.positions.npy    (F, J, 3) float32, world positions of all J joints
//                                            (end sites included), file units (cm)
//   <split>/<prefix>_<role>.words.json       {"source": tsv, "words": [[start, end, text], ...]}
//
// Every file is written atomically. Re-running skips tracks whose BVH and TSV hashes match the
// index; the normaliser is re-fitted only when the set of training BVHs (or the normaliser kind)
// changed. Before anything is written, all sources are checked: the layout (data/genea.h), every
// transcript (data/tsv.h), and every BVH header against the first one (one skeleton per corpus)
// and its Frame Time against data.fps, so a bad corpus fails fast and leaves the cache as it
// was. If processing fails later (a corrupt frame line), the index written lists only the
// tracks that are consistent, marked incomplete; the next run resumes from there.
//
// The normaliser is fitted on every trn BVH, data.exclude included: exclusion concerns empty
// transcripts, not motion. WAV files are listed with their paths but not hashed (audio features
// have their own cache).
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/motion/normalizer.h"
#include "core/util/row_source.h"
#include "core/motion/skeleton.h"
#include "data/genea.h"
#include "data/tsv.h"

namespace llanim::config {
class Config;
}

namespace llanim::data {

struct PrepareOptions {
  fs::path data_root;   // GENEA layout root (data.root / --data)
  fs::path cache_dir;   // output (prepare.out / --out)
  motion::Normalizer::Kind normalizer = motion::Normalizer::Kind::Standard;  // motion.normalizer
  double fps = 30.0;    // data.fps: every BVH's Frame Time must be 1/fps
  // Splits to cache. trn is required (the normaliser); val and tst are cached when present.
  std::vector<std::string> splits = kSplits;
  // From a config: data.root, prepare.out, motion.normalizer, data.fps (root/out may be null).
  static PrepareOptions from_config(const config::Config& cfg);
};

struct PrepareReport {
  int64_t processed = 0;        // tracks whose motion or words were (re)computed
  int64_t skipped = 0;          // tracks found up to date
  int64_t frames_processed = 0; // motion frames parsed this run
  double seconds = 0.0;         // wall time of the whole run
  bool normalizer_fitted = false;
  std::string summary() const;  // "processed N, skipped M, F frames in S s (R frames/s)..."
};

// Builds or updates the cache. `cfg`, when given, is saved as <cache>/config.yaml.
PrepareReport prepare_cache(const PrepareOptions& options, const config::Config* cfg = nullptr);

// Read side of the cache, for training and evaluation.
class MotionCache {
 public:
  struct Entry {
    std::string split, prefix;
    Role role = Role::MainAgent;
    int64_t speaker_id = -1;
    bool has_fingers = false;
    fs::path bvh, wav, tsv;        // sources (bvh empty: no motion, tst main agent)
    int64_t frames = 0;            // 0 without motion
    bool has_motion() const { return !bvh.empty(); }
  };

  // Error naming the directory when there is no complete index (run `llanim prepare`).
  static MotionCache open(const fs::path& dir);

  const fs::path& dir() const { return dir_; }
  const std::vector<Entry>& entries() const { return entries_; }
  // The entry of one track, or nullptr.
  const Entry* find(const std::string& split, const std::string& prefix, Role role) const;
  const Entry& require(const std::string& split, const std::string& prefix, Role role) const;

  torch::Tensor pose(const Entry& e) const;       // (F, D) float32, not normalised
  RowSource pose_rows(const Entry& e) const;      // the same, read on demand (core/util/row_source.h)
  torch::Tensor positions(const Entry& e) const;  // (F, J, 3) float32
  std::vector<Word> words(const Entry& e) const;

  const motion::Normalizer& normalizer() const { return normalizer_; }
  // The normaliser of `kind` as `prepare` fits it (trn poses of both roles): the cache's own when
  // it is of that kind, else fitted now from the cached poses (one pass, streamed per track).
  motion::Normalizer normalizer_of_kind(motion::Normalizer::Kind kind) const;
  const motion::Skeleton& skeleton() const { return skeleton_; }
  double fps() const { return fps_; }

  // File names inside the cache (relative to dir()).
  static std::string track_stem(const std::string& split, const std::string& prefix, Role role);

 private:
  fs::path dir_;
  std::vector<Entry> entries_;
  motion::Normalizer normalizer_;
  motion::Skeleton skeleton_;
  double fps_ = 30.0;
};

}  // namespace llanim::data
