// llama2.c checkpoints (docs/formats.md). v0 (legacy): seven int32 (dim, hidden_dim, n_layers, n_heads,
// n_kv_heads, vocab_size, seq_len; a negative vocab_size means a separate classifier), then
// float32 tensors grouped over layers: token embeddings, attention norms, wq, wk, wv, wo, ffn
// norms, w1, w2, w3, final norm, two RoPE tables (seq_len x head_dim/2, unused), [classifier].
// v1: magic "ak42" (0x616b3432), int32 version 1, the same seven ints, a shared-classifier byte,
// zeros up to 256 bytes; then all norms first (attention, ffn, final), token embeddings, wq, wk,
// wv, wo, w1, w2, w3 (each grouped over layers), [classifier]. v2 (int8 groups) is rejected.
// llama2.c has no config file: rms eps 1e-5 and rope theta 10000 are what its run.c uses.
#include <cstring>

#include "core/llm/llama_weights.h"
#include "core/util/error.h"

namespace llanim::llm {

std::shared_ptr<LlamaWeights> LlamaWeights::open_llama2c(const fs::path& file) {
  auto map = MappedFile::open(file);
  const uint8_t* p = map->data();
  const uint64_t size = map->size();
  auto ckpt = std::make_shared<LlamaWeights>();
  ckpt->path_ = file;
  ckpt->format_ = Format::Llama2c;
  ckpt->files_ = {file};

  uint32_t magic = 0;
  if (size >= 4) std::memcpy(&magic, p, 4);
  int version = 0;
  uint64_t header = 28;
  int32_t h[7];
  bool shared = false;
  if (magic == 0x616b3432u) {
    if (size < 256) fail(file, "truncated llama2.c header (" + std::to_string(size) + " bytes, expected 256)");
    int32_t v;
    std::memcpy(&v, p + 4, 4);
    if (v != 1)
      fail(file, "llama2.c checkpoint version " + std::to_string(v) +
                     " is not supported (only v0 and v1 float32 exports; re-export with --version 1)");
    version = 1;
    std::memcpy(h, p + 8, sizeof h);
    shared = p[36] != 0;
    header = 256;
  } else {
    if (size < 28) fail(file, "truncated llama2.c header (" + std::to_string(size) + " bytes)");
    std::memcpy(h, p, sizeof h);
    shared = h[5] > 0;
  }
  LlamaConfig& c = ckpt->config_;
  c.dim = h[0];
  c.hidden_dim = h[1];
  c.n_layers = h[2];
  c.n_heads = h[3];
  c.n_kv_heads = h[4];
  c.vocab_size = h[5] < 0 ? -static_cast<int64_t>(h[5]) : h[5];
  c.max_seq_len = h[6];
  c.head_dim = c.n_heads > 0 ? c.dim / c.n_heads : 0;
  c.rms_eps = 1e-5;
  c.rope_theta = 10000.0;
  c.tied_embeddings = shared;
  if (c.dim <= 0 || c.n_heads <= 0 || c.dim % c.n_heads != 0 || c.n_kv_heads <= 0)
    fail(file, "not a llama2.c checkpoint: implausible header (" + c.describe() + ")" +
                   (version == 0 ? "; wrong magic for v1 and no valid v0 header" : ""));
  c.validate(file);

  const int64_t L = c.n_layers, D = c.dim, F = c.hidden_dim, V = c.vocab_size;
  const int64_t Q = c.n_heads * c.head_dim, KV = c.n_kv_heads * c.head_dim;
  uint64_t off = header;
  auto add = [&](const std::string& name, std::vector<int64_t> shape, int64_t rope_heads = 0) {
    TensorEntry e;
    e.type = StoredType::F32;
    e.shape = shape;
    e.file = map;
    e.offset = off;
    uint64_t n = 4;
    for (int64_t d : shape) n *= static_cast<uint64_t>(d);
    e.nbytes = n;
    e.rope_permute_heads = rope_heads;
    off += n;
    if (!name.empty()) ckpt->entries_[name] = e;
  };
  auto per_layer = [&](const std::string& suffix, std::vector<int64_t> shape, int64_t rope_heads = 0) {
    for (int64_t l = 0; l < L; ++l) add(layer_tensor(l, suffix), shape, rope_heads);
  };
  const int64_t rope_table = c.max_seq_len * c.head_dim / 2;
  if (version == 0) {
    add("model.embed_tokens.weight", {V, D});
    per_layer("input_layernorm.weight", {D});
    per_layer("self_attn.q_proj.weight", {Q, D}, c.n_heads);
    per_layer("self_attn.k_proj.weight", {KV, D}, c.n_kv_heads);
    per_layer("self_attn.v_proj.weight", {KV, D});
    per_layer("self_attn.o_proj.weight", {D, Q});
    per_layer("post_attention_layernorm.weight", {D});
    per_layer("mlp.gate_proj.weight", {F, D});
    per_layer("mlp.down_proj.weight", {D, F});
    per_layer("mlp.up_proj.weight", {F, D});
    add("model.norm.weight", {D});
    add("", {rope_table});  // freq_cis_real (unused: RoPE is recomputed)
    add("", {rope_table});  // freq_cis_imag
  } else {
    per_layer("input_layernorm.weight", {D});
    per_layer("post_attention_layernorm.weight", {D});
    add("model.norm.weight", {D});
    add("model.embed_tokens.weight", {V, D});
    per_layer("self_attn.q_proj.weight", {Q, D}, c.n_heads);
    per_layer("self_attn.k_proj.weight", {KV, D}, c.n_kv_heads);
    per_layer("self_attn.v_proj.weight", {KV, D});
    per_layer("self_attn.o_proj.weight", {D, Q});
    per_layer("mlp.gate_proj.weight", {F, D});
    per_layer("mlp.down_proj.weight", {D, F});
    per_layer("mlp.up_proj.weight", {F, D});
  }
  if (!shared) add("lm_head.weight", {V, D});
  if (off > size)
    fail(file, "truncated llama2.c checkpoint: the header (" + c.describe() + ") needs " + std::to_string(off) +
                   " bytes, the file has " + std::to_string(size));
  if (off < size)
    fail(file, "llama2.c checkpoint has " + std::to_string(size - off) + " bytes after the last tensor (header " +
                   c.describe() + " does not describe this file)");
  ckpt->validate_tensors();
  return ckpt;
}

}  // namespace llanim::llm
