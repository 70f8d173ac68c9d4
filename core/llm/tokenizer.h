// The Llama sentencepiece tokenizer, through the dlopen'ed shim (shim/sentencepiece/spm_shim.h;
// docs/platform.md explains why sentencepiece cannot be linked into this program). The shim is looked
// up at $LLANIM_SPM_SHIM, else as libllanim_spm_shim.so next to the running executable (the
// build puts it beside `llanim` and `llanim_tests`), else in ../lib beside it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

namespace llanim::llm {

namespace fs = std::filesystem;

// Token ids of a text with, per token, the byte span [begin, end) of the text it covers. With
// byte fallback, a character's last byte piece carries the character's span and its other byte
// pieces have empty spans at the character's first byte.
struct Encoding {
  std::vector<int64_t> ids;
  std::vector<int64_t> begin, end;
};

class Tokenizer {
 public:
  // Loads a sentencepiece .model; Error naming the file when missing or not a model, or naming
  // the shim when it cannot be found or loaded.
  static Tokenizer load(const fs::path& model_file);

  int64_t vocab_size() const { return vocab_size_; }
  int64_t bos_id() const { return bos_; }  // -1 when the model has none
  int64_t eos_id() const { return eos_; }
  int64_t unk_id() const { return unk_; }

  // Ids of `text` without BOS/EOS (exactly what `spm_encode --output_format=id` prints).
  std::vector<int64_t> encode(const std::string& text) const;
  Encoding encode_with_spans(const std::string& text) const;
  std::vector<std::string> encode_pieces(const std::string& text) const;
  std::string piece(int64_t id) const;
  bool is_byte_piece(int64_t id) const;
  // Text of ids (control ids such as BOS are dropped, the leading word-boundary space is removed).
  std::string decode(const std::vector<int64_t>& ids) const;

  const fs::path& path() const { return path_; }
  const std::string& hash() const { return hash_; }  // FNV-1a of the model file

  // Options of `train` (a byte-fallback BPE like Llama-2's: identity normalisation, split
  // digits, dummy prefix, no whitespace squashing).
  struct TrainOptions {
    fs::path input;          // one sentence per line
    fs::path model_prefix;   // writes <prefix>.model and <prefix>.vocab
    int64_t vocab_size = 512;
    std::string model_type = "bpe";
    double character_coverage = 1.0;
  };
  // Trains with the shim's SentencePieceTrainer; Error with its message on failure.
  static void train(const TrainOptions& options);

 private:
  std::shared_ptr<void> handle_;
  fs::path path_;
  std::string hash_;
  int64_t vocab_size_ = 0, bos_ = -1, eos_ = -1, unk_ = -1;
};

}  // namespace llanim::llm
