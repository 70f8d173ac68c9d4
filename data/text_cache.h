// The text feature cache written by `llanim embed-text` (this comment is its contract).
// Under the cache directory (which may be the `prepare` motion cache):
//
//   text_index.json                        model fingerprint, tokenizer hash, settings, dim, and
//                                          per track: transcript hash, n_words, n_tokens
//   <split>/<prefix>_<role>.text.npy       float16 (n_words, D): each word's Llama hidden state
//   <split>/<prefix>_<role>.text.json      word table [{"start", "end", "text", "tokens": [ids]}]
//
// Word-level storage is what keeps the training set's text features small: a word lasts about
// a dozen 30 fps frames, and float16 halves float32 again, so the cache is >= 8x smaller than
// frame-level float32 features. Frames are expanded on the fly (expand_words_to_frames).
//
// Every file is written atomically and a track enters the index only after both its files are
// in place, so an interrupted run resumes where it stopped and never accepts a partial file.
// A track is recomputed when its transcript's hash changed; everything is recomputed when the
// model, tokenizer, layer or window settings changed (the index key).
#pragma once

#include <filesystem>
#include <functional>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/llm/llama.h"
#include "core/llm/text_embedder.h"
#include "core/util/row_source.h"
#include "data/genea.h"

namespace llanim::config {
class Config;
}

namespace llanim::data {

struct WordEmbeddings {
  std::vector<double> starts, ends;  // seconds
  torch::Tensor emb;                 // (n_words, D) float16
};

// (t1 - t0, D) float32 for frames t0..t1-1: frame t gets word w's vector when
// starts[w] <= t / fps < ends[w] (a later word wins where words overlap), else zeros.
torch::Tensor expand_words_to_frames(const std::vector<double>& starts, const std::vector<double>& ends,
                                     const torch::Tensor& emb, int64_t t0, int64_t t1, double fps = 30.0);

class TextFeatureCache {
 public:
  // Error naming the directory when it has no text_index.json (run `llanim embed-text`).
  static TextFeatureCache open(const fs::path& dir);
  int64_t dim() const { return dim_; }
  const fs::path& dir() const { return dir_; }
  bool has(const std::string& split, const std::string& prefix, Role role) const;
  WordEmbeddings words(const std::string& split, const std::string& prefix, Role role) const;
  // The word times, with the vectors left in the file and read on demand
  // (core/util/row_source.h). Errors as words().
  struct WordRows {
    std::vector<double> starts, ends;   // seconds
    RowSource rows;                     // (n_words, D)
  };
  WordRows word_rows(const std::string& split, const std::string& prefix, Role role) const;
  // (num_frames, D) float32 (see expand_words_to_frames).
  torch::Tensor frames(const std::string& split, const std::string& prefix, Role role, int64_t num_frames,
                       double fps = 30.0) const;
  // "<split>/<prefix>_<role>" of every cached track.
  std::vector<std::string> tracks() const;

  // What the features were made with (text_index.json "model", "tokenizer", "settings", "key";
  // docs/formats.md "Cache indexes"), so that a new transcript can be embedded the same way
  // (`llanim animate`).
  struct Provenance {
    fs::path model, tokenizer;                   // absolute paths when embed-text ran
    std::string model_fingerprint, tokenizer_hash;
    std::string key;                             // TextEmbedder::key(); empty in older indexes
    std::optional<int64_t> layer, window;        // llm.layer, the window used; unset when not recorded
    std::optional<double> window_overlap;
    std::optional<std::string> strip_punctuation;   // text.strip_punctuation the words were embedded with
  };
  const Provenance& provenance() const { return provenance_; }
  const fs::path& index_path() const { return index_path_; }

 private:
  fs::path dir_, index_path_;
  int64_t dim_ = 0;
  std::map<std::string, int64_t> n_words_;
  Provenance provenance_;
};

struct EmbedTextOptions {
  fs::path data_root;   // GENEA layout root (data.root / --data)
  fs::path cache_dir;   // text.out / --out
  fs::path model;       // llm.model / --model
  fs::path tokenizer;   // llm.tokenizer / --tokenizer
  std::vector<std::string> splits = kSplits;  // splits that exist are embedded
  double fps = 30.0;    // data.fps (only for the size report)
  llm::TextEmbedOptions embed;
  llm::LlamaOptions llama;
  static EmbedTextOptions from_config(const config::Config& cfg);
};

struct EmbedTextReport {
  int64_t processed = 0, skipped = 0;  // tracks
  int64_t words = 0, tokens = 0;       // of the processed tracks (tokens through the model)
  double seconds = 0.0;
  int64_t word_bytes = 0;              // float16 word-level bytes of all cached tracks
  int64_t frame_bytes = 0;             // float32 frame-level bytes the same tracks would need
  std::string summary() const;
};

// Builds or updates the cache. `progress` receives one line per batch ("clips 12/60 ..."); the
// default prints to stdout. `cfg`, when given, is saved as <cache>/text_config.yaml.
EmbedTextReport embed_text_cache(const EmbedTextOptions& options, const config::Config* cfg = nullptr,
                                 const std::function<void(const std::string&)>& progress = {});

// File stem of a track inside the cache: "<split>/<prefix>_<role>".
std::string text_track_stem(const std::string& split, const std::string& prefix, Role role);

}  // namespace llanim::data
