// From words to Llama hidden states (docs/method.md). A transcript's words, in time order, are joined
// with single spaces and tokenised as one sequence (BOS first); every word's embedding is the
// hidden state of its *last* BPE token.
//
// Word -> token mapping uses sentencepiece's byte spans of every token in the joined text: a
// token belongs to the word that holds the last non-space byte it covers. Consequences:
//  - punctuation attached to a word ("well," "###", "can't", "42", "café") belongs to that word,
//    so the word's last token is its trailing punctuation or last digit (split_digits) or its
//    last byte-fallback piece; a whitespace-only piece ("▁" before digits) belongs to no word;
//  - all byte-fallback pieces of a character stay with its word (sentencepiece gives the
//    character's span to its last byte piece and empty spans to the others);
//  - a word that gets no token of its own (sentencepiece normalisation removed all its bytes,
//    or a piece spans it and the next word) takes the hidden state of the last token that
//    starts before the word's end, i.e. of the context the model has seen up to it; BOS (0)
//    when there is none. Its token list is empty.
//
// Transcripts longer than one window (llm.window, default the model's context) are run in
// overlapping windows, each starting with BOS at position 0: window k covers content tokens
// [k*stride, k*stride + C) with C = window - 1 and stride = C - L, and keeps the states of the
// tokens after its first L = round(window_overlap * C) (the first window keeps all), so every
// token keeps at least L tokens of left context.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/llm/llama.h"
#include "core/llm/tokenizer.h"

namespace llanim::llm {

struct WordAlignment {
  std::string text;                              // the words joined with single spaces
  std::vector<int64_t> ids;                      // tokens of `text`, no BOS
  std::vector<std::vector<int64_t>> word_tokens; // per word: indices into `ids` of its own tokens
  std::vector<int64_t> word_position;            // per word: sequence position (BOS = 0, ids[i] at i + 1) of its state
};
WordAlignment align_words(const Tokenizer& tokenizer, const std::vector<std::string>& words);

struct Window {
  int64_t begin = 0, end = 0;  // content tokens [begin, end) in this window (after BOS)
  int64_t keep = 0;            // states kept for tokens [keep, end)
};
// Windows over `n` content tokens, `capacity` content tokens each (window - 1), `left` tokens of
// left context in every window after the first.
std::vector<Window> plan_windows(int64_t n, int64_t capacity, int64_t left);

struct TextEmbedOptions {
  int64_t layer = -1;            // llm.layer
  int64_t window = 0;            // llm.window (0 = context length)
  double window_overlap = 0.5;   // llm.window_overlap
  int64_t batch_tokens = 8192;   // llm.batch_tokens
  // text.strip_punctuation: characters removed from every word before it reaches the model (the
  // authors' word features strip ",.!?"; docs/method.md "Features"). The callers strip the words
  // (data::strip_word_characters, which also drops words left empty); the embedder's key records
  // the setting so that a cache tells what its words went through. Empty: words as written.
  std::string strip_punctuation;
  static TextEmbedOptions from_config(const config::Config& cfg);
};

// The tokenizer that ships with a model: tokenizer.model in the model's directory (or beside
// the model file); empty when there is none.
fs::path default_tokenizer_for(const fs::path& model);

// Errors naming both files when the tokenizer's vocabulary does not match the model's (size, or
// the pieces a GGUF file carries).
void check_tokenizer_matches(const Tokenizer& tokenizer, const LlamaWeights& checkpoint);

class TextEmbedder {
 public:
  TextEmbedder(std::shared_ptr<LlamaModel> model, Tokenizer tokenizer, TextEmbedOptions options = {});

  int64_t dim() const { return model_->config().dim; }
  int64_t window() const { return window_; }
  int64_t bos_id() const { return bos_; }
  const Tokenizer& tokenizer() const { return tokenizer_; }
  const LlamaModel& model() const { return *model_; }
  const TextEmbedOptions& options() const { return options_; }
  // Cache key: model fingerprint, tokenizer hash, layer, window and overlap (and the stripped
  // punctuation when any).
  std::string key() const;

  // States of BOS + every token of each sequence of content ids: (1 + n_i, dim) float32.
  // All windows of all sequences are batched into forward calls of at most batch_tokens tokens.
  std::vector<torch::Tensor> token_states(const std::vector<std::vector<int64_t>>& ids) const;
  // Word embeddings of several aligned transcripts: (n_words_i, dim) float32 each.
  std::vector<torch::Tensor> word_states(const std::vector<WordAlignment>& alignments) const;
  // Tokens pushed through the model by the calls so far (BOS and window overlaps included).
  int64_t tokens_processed() const { return processed_; }

 private:
  std::shared_ptr<LlamaModel> model_;
  Tokenizer tokenizer_;
  TextEmbedOptions options_;
  int64_t window_ = 0, left_ = 0, bos_ = 1;
  mutable std::string key_;
  mutable int64_t processed_ = 0;
};

}  // namespace llanim::llm
