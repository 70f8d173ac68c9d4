// Llama checkpoints on disk (docs/formats.md): llama2.c `.bin` (v0, v1), Hugging Face safetensors
// (single file or sharded, with config.json) and GGUF v3, memory-mapped and read through one
// interface with Hugging Face tensor names. Weights stored as F32, F16, BF16 (and GGUF Q8_0)
// are handed out as float32; the mapping is never copied whole into memory.
//
// RoPE layout: llama2.c and GGUF keep Meta's interleaved (x0, x1) pairs in the rows of q/k;
// Hugging Face permutes those rows for its rotate-half RoPE. LlamaWeights::get returns q/k rows
// in the Hugging Face order for every format, so one forward pass (rotate-half) gives the same
// hidden states whatever the file format.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

namespace llanim::llm {

namespace fs = std::filesystem;

enum class Format { Llama2c, Safetensors, Gguf };
const char* format_name(Format f);

struct LlamaConfig {
  int64_t dim = 0;          // model width (hidden_size)
  int64_t hidden_dim = 0;   // feed-forward width (intermediate_size)
  int64_t n_layers = 0;
  int64_t n_heads = 0;
  int64_t n_kv_heads = 0;   // grouped-query attention: n_heads is a multiple of it
  int64_t head_dim = 0;     // dim / n_heads unless the checkpoint says otherwise
  int64_t vocab_size = 0;
  int64_t max_seq_len = 0;  // context length
  double rms_eps = 1e-5;
  double rope_theta = 10000.0;
  bool tied_embeddings = false;  // the classifier is the token embedding table
  int64_t bos_id = 1, eos_id = 2;
  // Checks sizes for consistency; Error naming `source`.
  void validate(const fs::path& source) const;
  int64_t parameters() const;          // weights, counting a tied table once
  double flops_per_token(int64_t context) const;  // forward, 2 per multiply-add, no classifier
  std::string describe() const;        // "dim 64, 5 layers, 8 heads (4 kv), ..."
};

// A read-only memory mapping of a whole file.
class MappedFile {
 public:
  static std::shared_ptr<MappedFile> open(const fs::path& path);
  ~MappedFile();
  MappedFile(const MappedFile&) = delete;
  MappedFile& operator=(const MappedFile&) = delete;
  const uint8_t* data() const { return data_; }
  uint64_t size() const { return size_; }
  const fs::path& path() const { return path_; }
  // Drops the resident pages of [offset, offset + length) (they are re-read if touched again).
  void release(uint64_t offset, uint64_t length) const;
  // Asks the OS to start reading [offset, offset + length) in the background.
  void prefetch(uint64_t offset, uint64_t length) const;

 private:
  MappedFile() = default;
  fs::path path_;
  const uint8_t* data_ = nullptr;
  uint64_t size_ = 0;
};

enum class StoredType { F32, F16, BF16, Q8_0 };

// One tensor inside a mapped file.
struct TensorEntry {
  StoredType type = StoredType::F32;
  std::vector<int64_t> shape;             // torch order (outermost first)
  std::shared_ptr<MappedFile> file;
  uint64_t offset = 0, nbytes = 0;        // byte range in the file
  int64_t rope_permute_heads = 0;         // > 0: rows are interleaved-RoPE, permute for this many heads
};

class LlamaWeights {
 public:
  // Detects the format of `path`: a directory (Hugging Face: config.json and model.safetensors
  // or model.safetensors.index.json), a .safetensors / index .json file, a GGUF file, or a
  // llama2.c .bin. Errors name the file: unknown format, wrong magic, truncated file, offsets
  // past the end, missing shard, missing or mis-shaped tensors, unsupported features.
  static std::shared_ptr<LlamaWeights> open(const fs::path& path);

  const LlamaConfig& config() const { return config_; }
  Format format() const { return format_; }
  const fs::path& path() const { return path_; }

  // Hugging Face names: model.embed_tokens.weight, model.layers.N.{input_layernorm,
  // post_attention_layernorm}.weight, model.layers.N.self_attn.{q,k,v,o}_proj.weight,
  // model.layers.N.mlp.{gate,up,down}_proj.weight, model.norm.weight, lm_head.weight (the
  // embedding table when tied).
  bool has(const std::string& name) const;
  std::vector<std::string> names() const;
  const TensorEntry& entry(const std::string& name) const;
  // The weight as float32. For aligned F32 storage this is a zero-copy view of the read-only
  // mapping: never write into it.
  torch::Tensor get(const std::string& name) const;
  // The weight as bfloat16 (runtime.precision bf16-mixed): for BF16 storage a zero-copy view of
  // the read-only mapping (never write into it) unless its rows need the RoPE permutation or its
  // bytes are unaligned; other stored types are converted (rounded to nearest even).
  torch::Tensor get_bf16(const std::string& name) const;
  // Rows `ids` (int64, any shape) of a 2-D weight, as float32 (ids.sizes() + [cols]).
  torch::Tensor rows(const std::string& name, const torch::Tensor& ids) const;
  // Lets the OS drop the mapped pages of a tensor (layer-by-layer evaluation of big models).
  void release(const std::string& name) const;
  // Starts reading a tensor's pages in the background (the next layer, while this one computes).
  void prefetch(const std::string& name) const;

  // Total bytes of weight data as stored, and as float32.
  uint64_t stored_bytes() const;
  // Content key for caches: FNV-1a of the files (sampled for files over 512 MB: size, head,
  // tail and 64 evenly spaced 1 MB blocks), plus config.json for Hugging Face checkpoints.
  std::string fingerprint() const;
  // Token pieces stored in the checkpoint (GGUF's tokenizer.ggml.tokens), empty when none.
  const std::vector<std::string>& vocabulary() const { return vocabulary_; }

  // Format readers (checkpoint_*.cpp); normally reached through open().
  static std::shared_ptr<LlamaWeights> open_llama2c(const fs::path& file);
  static std::shared_ptr<LlamaWeights> open_safetensors(const fs::path& path);
  static std::shared_ptr<LlamaWeights> open_gguf(const fs::path& file);

 protected:
  // Checks that every tensor of config_ exists with the right shape.
  void validate_tensors() const;
  fs::path path_;
  Format format_ = Format::Safetensors;
  LlamaConfig config_;
  std::map<std::string, TensorEntry> entries_;
  std::vector<fs::path> files_;   // every file the checkpoint consists of (for fingerprint)
  std::vector<std::string> vocabulary_;
};

// Hugging Face names of layer `l`'s tensors.
std::string layer_tensor(int64_t layer, const std::string& suffix);  // "model.layers.<l>.<suffix>"

// Writes a safetensors file (header sorted by name, padded to 8 bytes; data in `dtype`:
// torch::kFloat32, kFloat16 or kBFloat16). Tensors are produced one at a time by `produce`, so a
// large file never has to be held in memory. Written atomically.
struct SafetensorsEntry {
  std::string name;
  std::vector<int64_t> shape;
};
void write_safetensors(const fs::path& path, const std::vector<SafetensorsEntry>& entries, torch::Dtype dtype,
                       const std::function<torch::Tensor(const SafetensorsEntry&)>& produce);
// The Hugging Face config.json of a Llama config.
std::string hf_config_json(const LlamaConfig& c, const std::string& torch_dtype);

// Writes <dir>/model.safetensors and <dir>/config.json: a Llama of shape `c` with seeded
// normal(0, init_std) weights (norm weights 1), tensors drawn one by one in name order from one
// generator, so the same seed writes the same bytes. Used by `make-tiny-llm` and `bench llm`.
void write_random_llama(const fs::path& dir, const LlamaConfig& c, torch::Dtype dtype, uint64_t seed,
                        double init_std = 0.02);

}  // namespace llanim::llm
