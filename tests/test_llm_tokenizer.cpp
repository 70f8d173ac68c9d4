// Tests of the sentencepiece tokenizer loaded through the dlopen'ed shim (core/llm/tokenizer.h):
// the real Llama-2 tokenizer's documented ids, byte spans, decoding, training a BPE model in the
// same process as LibTorch, and clear errors for bad files.
#include <gtest/gtest.h>

#include "core/llm/tokenizer.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "tests/test_util.h"

namespace llanim::llm {
namespace {

using ::llanim::testing::ScratchDir;

TEST(LlmTokenizer, Llama2DocumentedIds) {
  LLANIM_ASSET_OR_SKIP(model, "llama2-tokenizer/tokenizer.model");
  const auto tok = Tokenizer::load(model);
  EXPECT_EQ(tok.vocab_size(), 32000);
  EXPECT_EQ(tok.bos_id(), 1);
  EXPECT_EQ(tok.eos_id(), 2);
  EXPECT_EQ(tok.encode("Hello world, this is a test."),
            (std::vector<int64_t>{15043, 3186, 29892, 445, 338, 263, 1243, 29889}));
  // docs/method.md: "eating" -> "▁e","ating", "crab" -> "▁c","rab", "thinking" one piece.
  EXPECT_EQ(tok.encode_pieces("eating crab thinking"),
            (std::vector<std::string>{"\xe2\x96\x81" "e", "ating", "\xe2\x96\x81" "c", "rab", "\xe2\x96\x81thinking"}));
  EXPECT_EQ(tok.decode(tok.encode("Hello world, this is a test.")), "Hello world, this is a test.");
}

TEST(LlmTokenizer, SpansCoverTheInputBytes) {
  LLANIM_ASSET_OR_SKIP(model, "llama2-tokenizer/tokenizer.model");
  const auto tok = Tokenizer::load(model);
  const std::string text = "I'm eating 42 crabs, caf\xc3\xa9 ### \xf0\x9f\x98\x80!";
  const Encoding enc = tok.encode_with_spans(text);
  ASSERT_EQ(enc.ids.size(), enc.begin.size());
  ASSERT_EQ(enc.ids.size(), enc.end.size());
  int64_t prev_end = 0;
  for (size_t i = 0; i < enc.ids.size(); ++i) {
    EXPECT_LE(enc.begin[i], enc.end[i]);
    EXPECT_GE(enc.begin[i], prev_end) << "spans must not overlap or go backwards";
    EXPECT_LE(enc.end[i], static_cast<int64_t>(text.size()));
    if (enc.end[i] > enc.begin[i]) prev_end = enc.end[i];
    if (enc.end[i] == enc.begin[i]) {
      EXPECT_TRUE(tok.is_byte_piece(enc.ids[i]));
    }
  }
  EXPECT_EQ(prev_end, static_cast<int64_t>(text.size()));
  EXPECT_EQ(tok.decode(enc.ids), text);
  // The emoji is not in the vocabulary: it falls back to its four UTF-8 bytes.
  int bytes = 0;
  for (int64_t id : enc.ids) bytes += tok.is_byte_piece(id) ? 1 : 0;
  EXPECT_EQ(bytes, 4);
}

TEST(LlmTokenizer, TrainsBpeInProcess) {
  ScratchDir dir;
  std::string corpus;
  const char* words[] = {"yes", "no", "big", "eat", "me", "you", "well", "think", "thinking", "really", "###"};
  for (int i = 0; i < 400; ++i) {
    for (int j = 0; j < 9; ++j) corpus += std::string(words[(i * 7 + j * 3) % 11]) + (j == 8 ? "" : " ");
    corpus += "\n";
  }
  fs_util::write_file_atomic(dir / "corpus.txt", corpus);
  Tokenizer::TrainOptions opt;
  opt.input = dir / "corpus.txt";
  opt.model_prefix = dir / "tok";
  opt.vocab_size = 300;
  Tokenizer::train(opt);
  const auto tok = Tokenizer::load(dir / "tok.model");
  EXPECT_EQ(tok.vocab_size(), 300);
  EXPECT_EQ(tok.bos_id(), 1);
  const std::string text = "you think really big ### 123 caf\xc3\xa9";
  EXPECT_EQ(tok.decode(tok.encode(text)), text);  // byte fallback keeps unseen characters
  // Training again gives the same model byte for byte (the model records its own training
  // arguments, so the second run uses the same paths).
  const std::string first = fs_util::hash_file(dir / "tok.model");
  std::filesystem::remove(dir / "tok.model");
  Tokenizer::train(opt);
  EXPECT_EQ(fs_util::hash_file(dir / "tok.model"), first);
}

TEST(LlmTokenizer, BadModelFileIsAClearError) {
  ScratchDir dir;
  fs_util::write_file_atomic(dir / "bad.model", "this is not a protobuf");
  try {
    Tokenizer::load(dir / "bad.model");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.model"), std::string::npos) << e.what();
  }
  EXPECT_THROW(Tokenizer::load(dir / "missing.model"), Error);
}

}  // namespace
}  // namespace llanim::llm
