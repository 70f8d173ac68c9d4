// Words to token spans, overlapping windows and batched hidden-state extraction (see
// text_embedder.h for the rules).
#include "core/llm/text_embedder.h"

#include <algorithm>
#include <cmath>

#include "core/config/config.h"
#include "core/util/error.h"
#include "core/util/fs.h"

namespace llanim::llm {

WordAlignment align_words(const Tokenizer& tokenizer, const std::vector<std::string>& words) {
  WordAlignment a;
  std::vector<int64_t> wb, we;  // byte range of each word in the joined text
  for (const auto& w : words) {
    if (!a.text.empty() || !wb.empty()) a.text += ' ';
    wb.push_back(static_cast<int64_t>(a.text.size()));
    a.text += w;
    we.push_back(static_cast<int64_t>(a.text.size()));
  }
  const size_t n_words = words.size();
  a.word_tokens.assign(n_words, {});
  a.word_position.assign(n_words, 0);
  if (n_words == 0) return a;
  const Encoding enc = tokenizer.encode_with_spans(a.text);
  a.ids = enc.ids;
  const int64_t n = static_cast<int64_t>(enc.ids.size());
  std::vector<int64_t> owner(static_cast<size_t>(n), -1);
  const int64_t size = static_cast<int64_t>(a.text.size());
  // The word whose byte range holds byte p (words are separated by exactly one space), or -1.
  auto word_at = [&](int64_t p) -> int64_t {
    if (p < 0 || p >= size || a.text[static_cast<size_t>(p)] == ' ') return -1;
    const auto it = std::upper_bound(wb.begin(), wb.end(), p);
    const int64_t w = static_cast<int64_t>(it - wb.begin()) - 1;
    return w >= 0 && p < we[static_cast<size_t>(w)] ? w : -1;
  };
  for (int64_t j = 0; j < n; ++j) {
    const int64_t b = enc.begin[j], e = enc.end[j];
    if (e <= b) {
      // Empty span: a byte-fallback byte of a character whose surface sentencepiece gives to
      // its last byte; the span sits at the character's first byte.
      const int64_t w = word_at(b);
      owner[j] = w >= 0 ? w : (j > 0 ? owner[j - 1] : -1);
      continue;
    }
    int64_t p = e - 1;
    while (p >= b && a.text[static_cast<size_t>(p)] == ' ') --p;
    if (p >= b) owner[j] = word_at(p);  // else whitespace only: no word
  }
  for (int64_t j = 0; j < n; ++j)
    if (owner[j] >= 0) a.word_tokens[static_cast<size_t>(owner[j])].push_back(j);
  for (size_t w = 0; w < n_words; ++w) {
    if (!a.word_tokens[w].empty()) {
      a.word_position[w] = a.word_tokens[w].back() + 1;
      continue;
    }
    // No token of its own: the last token starting before the word's end (BOS if none).
    int64_t pos = 0;
    for (int64_t j = 0; j < n; ++j)
      if (enc.begin[j] < we[w]) pos = j + 1;
    a.word_position[w] = pos;
  }
  return a;
}

std::vector<Window> plan_windows(int64_t n, int64_t capacity, int64_t left) {
  if (capacity < 1) throw Error("plan_windows: window must hold at least one token after BOS");
  left = std::clamp<int64_t>(left, 0, capacity - 1);
  const int64_t stride = capacity - left;
  std::vector<Window> w;
  if (n <= 0) return w;
  for (int64_t begin = 0;; begin += stride) {
    Window x;
    x.begin = begin;
    x.end = std::min(n, begin + capacity);
    x.keep = begin == 0 ? 0 : begin + left;
    w.push_back(x);
    if (x.end >= n) break;
  }
  return w;
}

TextEmbedOptions TextEmbedOptions::from_config(const config::Config& cfg) {
  TextEmbedOptions o;
  o.layer = cfg.get_int("llm.layer");
  o.window = cfg.get_int("llm.window");
  o.window_overlap = cfg.get_double("llm.window_overlap");
  o.batch_tokens = cfg.get_int("llm.batch_tokens");
  if (o.window != 0 && o.window < 2) fail_config("llm.window", "must be 0 (context length) or at least 2");
  if (o.window_overlap < 0 || o.window_overlap >= 1) fail_config("llm.window_overlap", "must be in [0, 1)");
  if (o.batch_tokens < 1) fail_config("llm.batch_tokens", "must be positive");
  o.strip_punctuation = cfg.get_string("text.strip_punctuation");
  return o;
}


fs::path default_tokenizer_for(const fs::path& model) {
  std::error_code ec;
  const fs::path dir = fs::is_directory(model, ec) ? model : model.parent_path();
  const fs::path p = dir / "tokenizer.model";
  return fs::is_regular_file(p, ec) ? p : fs::path();
}

void check_tokenizer_matches(const Tokenizer& tokenizer, const LlamaWeights& checkpoint) {
  const int64_t mv = checkpoint.config().vocab_size, tv = tokenizer.vocab_size();
  if (mv != tv)
    fail(tokenizer.path(), "tokenizer vocabulary (" + std::to_string(tv) + " pieces) does not match the model " +
                               checkpoint.path().string() + " (vocab " + std::to_string(mv) + ")");
  const auto& pieces = checkpoint.vocabulary();
  if (!pieces.empty()) {
    for (int64_t i = 0; i < tv && i < static_cast<int64_t>(pieces.size()); ++i)
      if (tokenizer.piece(i) != pieces[static_cast<size_t>(i)])
        fail(tokenizer.path(), "tokenizer piece " + std::to_string(i) + " '" + tokenizer.piece(i) +
                                   "' differs from the model's '" + pieces[static_cast<size_t>(i)] + "' (" +
                                   checkpoint.path().string() + "): not this model's tokenizer");
  }
}

TextEmbedder::TextEmbedder(std::shared_ptr<LlamaModel> model, Tokenizer tokenizer, TextEmbedOptions options)
    : model_(std::move(model)), tokenizer_(std::move(tokenizer)), options_(options) {
  check_tokenizer_matches(tokenizer_, model_->checkpoint());
  const LlamaConfig& c = model_->config();
  if (options_.layer < -1 || options_.layer > c.n_layers)
    fail_config("llm.layer", "" + std::to_string(options_.layer) + " outside -1.." + std::to_string(c.n_layers) +
                " for " + model_->checkpoint().path().string());
  window_ = options_.window == 0 ? c.max_seq_len : std::min(options_.window, c.max_seq_len);
  if (window_ < 2) fail_config("llm.window", "the window must hold BOS and at least one token");
  left_ = static_cast<int64_t>(std::llround(options_.window_overlap * static_cast<double>(window_ - 1)));
  bos_ = tokenizer_.bos_id() >= 0 ? tokenizer_.bos_id() : c.bos_id;
}

std::string TextEmbedder::key() const {
  if (key_.empty())
    key_ = fs_util::hash_bytes(model_->checkpoint().fingerprint() + "|" + tokenizer_.hash() + "|layer " +
                               std::to_string(options_.layer) + "|window " + std::to_string(window_) + "|left " +
                               std::to_string(left_) +
                               (options_.strip_punctuation.empty() ? "" : "|strip " + options_.strip_punctuation));
  return key_;
}

std::vector<torch::Tensor> TextEmbedder::token_states(const std::vector<std::vector<int64_t>>& ids) const {
  const int64_t D = dim();
  std::vector<torch::Tensor> out;
  struct Job {
    size_t seq;
    Window w;
  };
  std::vector<Job> jobs;
  for (size_t s = 0; s < ids.size(); ++s) {
    out.push_back(torch::zeros({static_cast<int64_t>(ids[s].size()) + 1, D}, torch::kFloat32));
    const auto windows = plan_windows(static_cast<int64_t>(ids[s].size()), window_ - 1, left_);
    if (windows.empty()) jobs.push_back({s, Window{0, 0, 0}});  // BOS alone
    for (const auto& w : windows) jobs.push_back({s, w});
  }
  for (size_t j0 = 0; j0 < jobs.size();) {
    // One forward call: consecutive windows up to batch_tokens (at least one).
    std::vector<std::vector<int64_t>> batch;
    size_t j1 = j0;
    int64_t tokens = 0;
    while (j1 < jobs.size()) {
      const int64_t len = jobs[j1].w.end - jobs[j1].w.begin + 1;
      if (j1 > j0 && tokens + len > options_.batch_tokens) break;
      std::vector<int64_t> seq{bos_};
      const auto& src = ids[jobs[j1].seq];
      seq.insert(seq.end(), src.begin() + jobs[j1].w.begin, src.begin() + jobs[j1].w.end);
      batch.push_back(std::move(seq));
      tokens += len;
      ++j1;
    }
    const auto states = model_->hidden_states(batch, options_.layer);
    processed_ += tokens;
    for (size_t j = j0; j < j1; ++j) {
      const Window& w = jobs[j].w;
      const auto& h = states[j - j0];  // (1 + end - begin, D): BOS, then tokens begin..end-1
      auto& dst = out[jobs[j].seq];
      if (w.begin == 0) dst.narrow(0, 0, 1).copy_(h.narrow(0, 0, 1));  // BOS state of the first window
      const int64_t k = w.keep - w.begin, n = w.end - w.keep;
      if (n > 0) dst.narrow(0, 1 + w.keep, n).copy_(h.narrow(0, 1 + k, n));
    }
    j0 = j1;
  }
  return out;
}

std::vector<torch::Tensor> TextEmbedder::word_states(const std::vector<WordAlignment>& alignments) const {
  std::vector<std::vector<int64_t>> ids;
  for (const auto& a : alignments) ids.push_back(a.ids);
  const auto states = token_states(ids);
  std::vector<torch::Tensor> out;
  for (size_t i = 0; i < alignments.size(); ++i) {
    const auto& pos = alignments[i].word_position;
    const auto index = torch::tensor(pos, torch::kInt64);
    out.push_back(pos.empty() ? torch::zeros({0, dim()}, torch::kFloat32) : states[i].index_select(0, index));
  }
  return out;
}

}  // namespace llanim::llm
