// Tests of words -> tokens -> hidden states (core/llm/text_embedder.h) and of the frame
// expansion of word-level features (data/text_cache.h): last-BPE-token mapping with the real
// Llama-2 tokenizer on multi-piece words, punctuation, `###`, digits, apostrophes and non-ASCII
// text; overlapping windows; batching; 30 fps alignment.
#include <gtest/gtest.h>

#include "core/llm/text_embedder.h"
#include "core/util/error.h"
#include "data/text_cache.h"
#include "tests/test_util.h"

namespace llanim::llm {
namespace {

using ::llanim::testing::max_abs_diff;
const char* kBoundary = "\xe2\x96\x81";  // sentencepiece's word-boundary mark

std::vector<std::string> pieces_of(const Tokenizer& tok, const WordAlignment& a, size_t w) {
  std::vector<std::string> p;
  for (int64_t j : a.word_tokens[w]) p.push_back(tok.piece(a.ids[static_cast<size_t>(j)]));
  return p;
}

TEST(TextWords, LastTokenMappingWithLlama2Tokenizer) {
  LLANIM_ASSET_OR_SKIP(model, "llama2-tokenizer/tokenizer.model");
  const auto tok = Tokenizer::load(model);
  const std::vector<std::string> words = {"I", "was", "thinking", "about", "eating", "crab,", "###", "well...", "42",
                                          "can't", "caf\xc3\xa9", "\xf0\x9f\x98\x80", "\"yes\""};
  const WordAlignment a = align_words(tok, words);
  std::string joined;
  for (const auto& w : words) joined += (joined.empty() ? "" : " ") + w;
  EXPECT_EQ(a.text, joined);
  EXPECT_EQ(a.ids, tok.encode(joined));  // one sequence, exactly the tokenizer's ids
  ASSERT_EQ(a.word_tokens.size(), words.size());
  // docs/method.md's examples: "thinking" is one piece; "eating" -> "▁e","ating" keeps "ating".
  EXPECT_EQ(pieces_of(tok, a, 2), (std::vector<std::string>{std::string(kBoundary) + "thinking"}));
  EXPECT_EQ(pieces_of(tok, a, 4), (std::vector<std::string>{std::string(kBoundary) + "e", "ating"}));
  // Trailing punctuation belongs to its word and is its last token.
  EXPECT_EQ(pieces_of(tok, a, 5).back(), ",");
  EXPECT_EQ(pieces_of(tok, a, 5).front(), std::string(kBoundary) + "c");
  // Digits are split one by one; the lone "▁" before them belongs to no word.
  EXPECT_EQ(pieces_of(tok, a, 8), (std::vector<std::string>{"4", "2"}));
  // The emoji falls back to its 4 UTF-8 bytes, all owned by the word.
  EXPECT_EQ(pieces_of(tok, a, 11).size(), 4u);
  std::vector<bool> owned(a.ids.size(), false);
  for (size_t w = 0; w < words.size(); ++w) {
    ASSERT_FALSE(a.word_tokens[w].empty()) << words[w];
    std::vector<int64_t> ids;
    for (int64_t j : a.word_tokens[w]) {
      ids.push_back(a.ids[static_cast<size_t>(j)]);
      EXPECT_FALSE(owned[static_cast<size_t>(j)]) << "token owned twice";
      owned[static_cast<size_t>(j)] = true;
    }
    // A word's own tokens spell exactly the word, in order, contiguously.
    EXPECT_EQ(tok.decode(ids), words[w]);
    for (size_t k = 1; k < a.word_tokens[w].size(); ++k) EXPECT_EQ(a.word_tokens[w][k], a.word_tokens[w][k - 1] + 1);
    // Its embedding position is its last token (BOS is position 0).
    EXPECT_EQ(a.word_position[w], a.word_tokens[w].back() + 1);
    if (w > 0) {
      EXPECT_GT(a.word_position[w], a.word_position[w - 1]);
    }
  }
  // Tokens owned by no word are only whitespace pieces.
  for (size_t j = 0; j < a.ids.size(); ++j)
    if (!owned[j]) {
      EXPECT_EQ(tok.piece(a.ids[j]), kBoundary);
    }
}

// A word that gets no token of its own (here an empty word: the joined text has two spaces in a
// row, and the lone boundary piece belongs to no word) has an empty token list and takes the state
// of the last token that starts before its end, i.e. of the context up to it (text_embedder.h).
TEST(TextWords, WordWithoutItsOwnTokenTakesThePrecedingContext) {
  LLANIM_ASSET_OR_SKIP(model, "llama2-tokenizer/tokenizer.model");
  const auto tok = Tokenizer::load(model);
  const std::vector<std::string> words = {"so", "", "yes"};
  const WordAlignment a = align_words(tok, words);
  ASSERT_EQ(a.word_tokens.size(), 3u);
  ASSERT_FALSE(a.word_tokens[0].empty());
  ASSERT_TRUE(a.word_tokens[1].empty()) << "the empty word should own no token";
  ASSERT_FALSE(a.word_tokens[2].empty());
  // "so" ends at byte 2, the empty word at byte 3 ("so" + " " + "" + " " + "yes"): the last
  // token starting before byte 3 is at most the boundary piece after "so", never a token of "yes".
  const Encoding e = tok.encode_with_spans(a.text);
  int64_t expect = 0;
  for (size_t i = 0; i < e.ids.size(); ++i)
    if (e.begin[i] < 3) expect = static_cast<int64_t>(i) + 1;
  EXPECT_EQ(a.word_position[1], expect);
  EXPECT_GE(a.word_position[1], a.word_position[0]);
  EXPECT_LT(a.word_position[1], a.word_tokens[2].front() + 1);
  // A leading word without a token takes BOS (position 0).
  const WordAlignment lead = align_words(tok, {"", "yes"});
  ASSERT_TRUE(lead.word_tokens[0].empty());
  EXPECT_EQ(lead.word_position[0], 0);
}

TEST(TextWords, EmptyTranscript) {
  LLANIM_ASSET_OR_SKIP(model, "llama2-tokenizer/tokenizer.model");
  const auto a = align_words(Tokenizer::load(model), {});
  EXPECT_TRUE(a.ids.empty());
  EXPECT_TRUE(a.word_position.empty());
}

TEST(TextWords, WindowPlan) {
  const auto w = plan_windows(10, 4, 2);
  ASSERT_EQ(w.size(), 4u);
  int64_t next = 0;
  for (size_t k = 0; k < w.size(); ++k) {
    EXPECT_EQ(w[k].keep, next) << "every token kept exactly once, in order";
    EXPECT_LE(w[k].end - w[k].begin, 4);
    if (k > 0) {
      EXPECT_GE(w[k].keep - w[k].begin, 2) << "at least 2 tokens of left context";
    }
    next = w[k].end;
  }
  EXPECT_EQ(next, 10);
  EXPECT_EQ(plan_windows(3, 4, 2).size(), 1u);
  EXPECT_TRUE(plan_windows(0, 4, 2).empty());
  EXPECT_EQ(plan_windows(5, 1, 0).size(), 5u);
}

TEST(TextWords, OverlappingWindowsAndBatching) {
  LLANIM_ASSET_OR_SKIP(bin, "stories260K/stories260K.bin");
  LLANIM_ASSET_OR_SKIP(tok_file, "stories260K/tok512.model");
  const auto model = LlamaModel::open(bin);
  const auto tok = Tokenizer::load(tok_file);
  const auto ids = tok.encode("Once upon a time, there was a little girl named Lily. She loved to play outside.");
  const int64_t n = static_cast<int64_t>(ids.size());
  ASSERT_GT(n, 15);
  TextEmbedOptions whole;
  const auto full = TextEmbedder(model, tok, whole).token_states({ids}).front();  // one window
  std::vector<int64_t> seq{1};
  seq.insert(seq.end(), ids.begin(), ids.end());
  EXPECT_LE(max_abs_diff(full, model->hidden_states({seq}).front()), 2e-5);

  TextEmbedOptions small;
  small.window = 8;             // 7 content tokens per window
  small.window_overlap = 0.5;   // 4 of them left context (round(3.5))
  small.batch_tokens = 5;       // every window its own forward call
  const TextEmbedder e(model, tok, small);
  const auto win = e.token_states({ids, {ids.begin(), ids.begin() + 3}});
  ASSERT_EQ(win[0].sizes(), full.sizes());
  // The first window's tokens see the same context as in one sequence.
  EXPECT_LE(max_abs_diff(win[0].narrow(0, 0, 8), full.narrow(0, 0, 8)), 2e-5);
  // Every later token's state is its state in its own window [BOS] + ids[begin:end].
  for (const auto& w : plan_windows(n, 7, 4)) {
    std::vector<int64_t> s{1};
    s.insert(s.end(), ids.begin() + w.begin, ids.begin() + w.end);
    const auto h = model->hidden_states({s}).front();
    for (int64_t t = w.keep; t < w.end; ++t)
      EXPECT_LE(max_abs_diff(win[0][1 + t], h[1 + t - w.begin]), 2e-5) << "token " << t;
  }
  EXPECT_GT(max_abs_diff(win[0], full), 1e-3);  // later tokens really lost far context
  // Batching does not change anything.
  small.batch_tokens = 1000;
  const auto batched = TextEmbedder(model, tok, small).token_states({ids, {ids.begin(), ids.begin() + 3}});
  // (Matrix products over different batch shapes round differently: a few 1e-6.)
  EXPECT_LE(max_abs_diff(batched[0], win[0]), 2e-5);
  EXPECT_LE(max_abs_diff(batched[1], win[1]), 2e-5);
  // Word states pick the last token's state.
  const auto a = align_words(tok, {"Once", "upon", "a", "time,"});
  const auto ws = e.word_states({a}).front();
  const auto ts = e.token_states({a.ids}).front();
  ASSERT_EQ(ws.size(0), 4);
  for (int64_t w = 0; w < 4; ++w) EXPECT_LE(max_abs_diff(ws[w], ts[a.word_position[static_cast<size_t>(w)]]), 0.0);
}

TEST(TextWords, ExpandWordsToFrames) {
  const auto emb = torch::arange(1, 7, torch::kFloat32).view({3, 2}).to(torch::kFloat16);
  // word 0: [0, 0.5) -> frames 0..14; word 1: [0.5, 1.0) -> 15..29; word 2 zero length; gap after 1 s.
  const std::vector<double> starts = {0.0, 0.5, 1.2}, ends = {0.5, 1.0, 1.2};
  const auto f = data::expand_words_to_frames(starts, ends, emb, 0, 40);
  ASSERT_EQ(f.sizes(), (std::vector<int64_t>{40, 2}));
  EXPECT_EQ(f.scalar_type(), torch::kFloat32);
  EXPECT_EQ(f[0][0].item<float>(), 1.0f);
  EXPECT_EQ(f[14][1].item<float>(), 2.0f);
  EXPECT_EQ(f[15][0].item<float>(), 3.0f);
  EXPECT_EQ(f[29][0].item<float>(), 3.0f);
  EXPECT_EQ(f.narrow(0, 30, 10).abs().sum().item<float>(), 0.0f);  // silence and the zero-length word
  // A window equals the slice of the whole expansion.
  EXPECT_TRUE(torch::equal(data::expand_words_to_frames(starts, ends, emb, 10, 20), f.narrow(0, 10, 10)));
  // Overlap: the later word wins.
  const auto o = data::expand_words_to_frames({0.0, 0.2}, {0.5, 0.4}, emb.narrow(0, 0, 2), 0, 20);
  EXPECT_EQ(o[5][0].item<float>(), 1.0f);
  EXPECT_EQ(o[6][0].item<float>(), 3.0f);
  EXPECT_EQ(o[11][0].item<float>(), 3.0f);
  EXPECT_EQ(o[12][0].item<float>(), 1.0f);
  EXPECT_THROW(data::expand_words_to_frames({0.0}, {1.0}, emb, 0, 10), Error);
}

}  // namespace
}  // namespace llanim::llm
