// GGUF v3 checkpoints (docs/formats.md): magic "GGUF", u32 version, u64 tensor count, u64 metadata count,
// typed key/value metadata (strings are u64 length + bytes, arrays a u32 element type + u64
// count), tensor infos (name, u32 rank, u64 dims innermost first, u32 type, u64 offset) and the
// data section aligned to general.alignment (32), each tensor's offset relative to it. Only the
// llama architecture; F32, F16, BF16 and Q8_0 tensors. GGUF (like llama2.c) stores q/k rows in
// the interleaved RoPE order. Versions 2 and 3 share this layout.
#include <algorithm>
#include <cstring>
#include <optional>

#include "core/llm/llama_weights.h"
#include "core/util/error.h"

namespace llanim::llm {

namespace {

enum GgufType : uint32_t {
  kU8 = 0, kI8 = 1, kU16 = 2, kI16 = 3, kU32 = 4, kI32 = 5, kF32 = 6, kBool = 7, kString = 8, kArray = 9,
  kU64 = 10, kI64 = 11, kF64 = 12
};

// A bounds-checked reader over the mapped file.
struct Reader {
  const uint8_t* p;
  uint64_t size, pos = 0;
  fs::path file;
  void need(uint64_t n, const char* what) {
    if (n > size - pos) fail(file, std::string("truncated GGUF file while reading ") + what);
  }
  template <typename T>
  T get(const char* what) {
    need(sizeof(T), what);
    T v;
    std::memcpy(&v, p + pos, sizeof(T));
    pos += sizeof(T);
    return v;
  }
  std::string str(const char* what) {
    const uint64_t n = get<uint64_t>(what);
    need(n, what);
    std::string s(reinterpret_cast<const char*>(p + pos), n);
    pos += n;
    return s;
  }
};

struct Value {
  uint32_t type = 0;
  double number = 0;  // every numeric scalar
  std::string text;
  std::vector<std::string> strings;  // string arrays
};

uint64_t scalar_size(uint32_t t, const fs::path& file) {
  switch (t) {
    case kU8: case kI8: case kBool: return 1;
    case kU16: case kI16: return 2;
    case kU32: case kI32: case kF32: return 4;
    case kU64: case kI64: case kF64: return 8;
    default: fail(file, "unknown GGUF value type " + std::to_string(t));
  }
}

double read_number(Reader& r, uint32_t t) {
  switch (t) {
    case kU8: return r.get<uint8_t>("value");
    case kI8: return r.get<int8_t>("value");
    case kBool: return r.get<uint8_t>("value");
    case kU16: return r.get<uint16_t>("value");
    case kI16: return r.get<int16_t>("value");
    case kU32: return r.get<uint32_t>("value");
    case kI32: return r.get<int32_t>("value");
    case kF32: return r.get<float>("value");
    case kU64: return static_cast<double>(r.get<uint64_t>("value"));
    case kI64: return static_cast<double>(r.get<int64_t>("value"));
    case kF64: return r.get<double>("value");
    default: fail(r.file, "unknown GGUF value type " + std::to_string(t));
  }
}

Value read_value(Reader& r, uint32_t t) {
  Value v;
  v.type = t;
  if (t == kString) {
    v.text = r.str("string value");
  } else if (t == kArray) {
    const uint32_t et = r.get<uint32_t>("array type");
    const uint64_t n = r.get<uint64_t>("array length");
    if (et == kString) {
      if (n > r.size) fail(r.file, "truncated GGUF file (array length)");
      v.strings.reserve(n);
      for (uint64_t i = 0; i < n; ++i) v.strings.push_back(r.str("string array"));
    } else if (et == kArray) {
      fail(r.file, "nested GGUF arrays are not supported");
    } else {
      const uint64_t es = scalar_size(et, r.file);
      if (n > (r.size - r.pos) / es) fail(r.file, "truncated GGUF file while reading an array");
      r.pos += n * es;  // numeric arrays (scores, token types) are not needed
    }
  } else {
    v.number = read_number(r, t);
  }
  return v;
}

// The header's tensor and metadata counts.
struct GgufCounts {
  uint64_t tensors, metadata;
};

// Magic, version and counts; leaves r at the first metadata key.
GgufCounts read_header(Reader& r) {
  if (r.size < 4 || std::memcmp(r.p, "GGUF", 4) != 0) fail(r.file, "bad magic: not a GGUF file (expected \"GGUF\")");
  r.pos = 4;
  const uint32_t version = r.get<uint32_t>("version");
  if (version != 2 && version != 3) fail(r.file, "GGUF version " + std::to_string(version) + " not supported (2, 3)");
  GgufCounts n;
  n.tensors = r.get<uint64_t>("tensor count");
  n.metadata = r.get<uint64_t>("metadata count");
  if (n.tensors > (1u << 20) || n.metadata > (1u << 20)) fail(r.file, "implausible GGUF tensor/metadata counts");
  return n;
}

// The key/value metadata (a later duplicate key wins).
struct Metadata {
  std::map<std::string, Value> kv;
  fs::path file;

  bool has(const std::string& key) const { return kv.count(key) > 0; }
  // Error naming the file when the key is missing or not a number and there is no default.
  double num(const std::string& key, std::optional<double> dflt = std::nullopt) const {
    const auto it = kv.find(key);
    if (it == kv.end() || it->second.type == kString || it->second.type == kArray) {
      if (dflt) return *dflt;
      fail(file, "GGUF metadata lacks numeric key " + key);
    }
    return it->second.number;
  }
};

Metadata read_metadata(Reader& r, uint64_t n_kv) {
  Metadata md;
  md.file = r.file;
  for (uint64_t i = 0; i < n_kv; ++i) {
    const std::string key = r.str("metadata key");
    const uint32_t t = r.get<uint32_t>("metadata type");
    md.kv[key] = read_value(r, t);
  }
  return md;
}

// The llama.* hyperparameters (vocab_size and tied_embeddings come from the tensors).
LlamaConfig llama_config(const Metadata& md) {
  const std::string arch = md.has("general.architecture") ? md.kv.at("general.architecture").text : "";
  if (arch != "llama") fail(md.file, "GGUF architecture '" + arch + "' is not supported (llama)");
  LlamaConfig c;
  c.dim = static_cast<int64_t>(md.num("llama.embedding_length"));
  c.hidden_dim = static_cast<int64_t>(md.num("llama.feed_forward_length"));
  c.n_layers = static_cast<int64_t>(md.num("llama.block_count"));
  c.n_heads = static_cast<int64_t>(md.num("llama.attention.head_count"));
  c.n_kv_heads = static_cast<int64_t>(md.num("llama.attention.head_count_kv", static_cast<double>(c.n_heads)));
  c.head_dim = c.n_heads > 0 ? c.dim / c.n_heads : 0;
  c.max_seq_len = static_cast<int64_t>(md.num("llama.context_length", 2048));
  // Stored as float32 (1e-5 reads back as 9.99999975e-06), used as stored, like llama.cpp.
  c.rms_eps = static_cast<double>(static_cast<float>(md.num("llama.attention.layer_norm_rms_epsilon", 1e-5)));
  c.rope_theta = md.num("llama.rope.freq_base", 10000.0);
  c.bos_id = static_cast<int64_t>(md.num("tokenizer.ggml.bos_token_id", 1));
  c.eos_id = static_cast<int64_t>(md.num("tokenizer.ggml.eos_token_id", 2));
  if (md.has("llama.rope.dimension_count") && static_cast<int64_t>(md.num("llama.rope.dimension_count")) != c.head_dim)
    fail(md.file, "partial RoPE (rope.dimension_count != head dim) is not supported");
  return c;
}

struct TensorInfo {
  std::string name;
  std::vector<int64_t> shape;   // torch order (outermost first)
  uint32_t type;
  uint64_t offset;              // relative to the data section
};

std::vector<TensorInfo> read_tensor_infos(Reader& r, uint64_t n_tensors) {
  std::vector<TensorInfo> infos;
  for (uint64_t i = 0; i < n_tensors; ++i) {
    TensorInfo in;
    in.name = r.str("tensor name");
    const uint32_t rank = r.get<uint32_t>("tensor rank");
    if (rank == 0 || rank > 4) fail(r.file, "tensor " + in.name + ": rank " + std::to_string(rank));
    std::vector<int64_t> dims(rank);
    for (auto& d : dims) d = static_cast<int64_t>(r.get<uint64_t>("tensor dims"));
    in.shape.assign(dims.rbegin(), dims.rend());  // GGUF lists the innermost dimension first
    in.type = r.get<uint32_t>("tensor type");
    in.offset = r.get<uint64_t>("tensor offset");
    infos.push_back(in);
  }
  return infos;
}

// The data section starts at the first multiple of general.alignment after the tensor infos.
uint64_t data_section_start(const Reader& r, const Metadata& md) {
  const uint64_t align = static_cast<uint64_t>(md.num("general.alignment", 32));
  if (align == 0 || (align & (align - 1)) != 0) fail(r.file, "general.alignment must be a power of two");
  const uint64_t data_start = (r.pos + align - 1) / align * align;
  if (data_start > r.size) fail(r.file, "truncated GGUF file (no tensor data)");
  return data_start;
}

// GGUF names -> Hugging Face names; "" for tensors a plain Llama forward does not use. Sets
// *rope_heads to the head count whose rows need the RoPE permutation (q, k), else 0.
std::string hf_tensor_name(const std::string& g, const LlamaConfig& c, const fs::path& file, int64_t* rope_heads) {
  *rope_heads = 0;
  if (g == "token_embd.weight") return "model.embed_tokens.weight";
  if (g == "output_norm.weight") return "model.norm.weight";
  if (g == "output.weight") return "lm_head.weight";
  if (g.rfind("blk.", 0) == 0) {
    const size_t dot = g.find('.', 4);
    if (dot == std::string::npos) return "";
    const std::string l = g.substr(4, dot - 4), rest = g.substr(dot + 1);
    // "blk.<layer>.": the layer must be a small decimal number (c.n_layers is checked later).
    if (l.empty() || l.size() > 6 || !std::all_of(l.begin(), l.end(), [](char ch) { return ch >= '0' && ch <= '9'; }))
      fail(file, "tensor '" + g + "' has no layer number after 'blk.'");
    const int64_t layer = std::stoll(l);
    if (rest == "attn_norm.weight") return layer_tensor(layer, "input_layernorm.weight");
    if (rest == "ffn_norm.weight") return layer_tensor(layer, "post_attention_layernorm.weight");
    if (rest == "attn_q.weight") return *rope_heads = c.n_heads, layer_tensor(layer, "self_attn.q_proj.weight");
    if (rest == "attn_k.weight") return *rope_heads = c.n_kv_heads, layer_tensor(layer, "self_attn.k_proj.weight");
    if (rest == "attn_v.weight") return layer_tensor(layer, "self_attn.v_proj.weight");
    if (rest == "attn_output.weight") return layer_tensor(layer, "self_attn.o_proj.weight");
    if (rest == "ffn_gate.weight") return layer_tensor(layer, "mlp.gate_proj.weight");
    if (rest == "ffn_up.weight") return layer_tensor(layer, "mlp.up_proj.weight");
    if (rest == "ffn_down.weight") return layer_tensor(layer, "mlp.down_proj.weight");
  }
  return "";
}

// The stored type and byte range of one tensor in the mapped file r reads; error when its type
// is not supported or its data runs past the end.
TensorEntry tensor_entry(const TensorInfo& in, const Reader& r, const std::shared_ptr<MappedFile>& map,
                         uint64_t data_start) {
  TensorEntry e;
  uint64_t count = 1;
  for (int64_t d : in.shape) count *= static_cast<uint64_t>(d);
  switch (in.type) {
    case 0: e.type = StoredType::F32; e.nbytes = count * 4; break;
    case 1: e.type = StoredType::F16; e.nbytes = count * 2; break;
    case 30: e.type = StoredType::BF16; e.nbytes = count * 2; break;
    case 8:
      if (count % 32 != 0) fail(r.file, "tensor " + in.name + ": Q8_0 size not a multiple of 32");
      e.type = StoredType::Q8_0;
      e.nbytes = count / 32 * 34;
      break;
    default:
      fail(r.file, "tensor " + in.name + ": GGUF type " + std::to_string(in.type) +
                       " not supported (F32, F16, BF16, Q8_0; re-quantize or convert)");
  }
  e.shape = in.shape;
  e.file = map;
  e.offset = data_start + in.offset;
  if (in.offset > r.size || e.offset + e.nbytes > r.size)
    fail(r.file, "tensor " + in.name + ": data at offset " + std::to_string(in.offset) +
                     " runs past the end of the file (truncated?)");
  return e;
}

}  // namespace

std::shared_ptr<LlamaWeights> LlamaWeights::open_gguf(const fs::path& file) {
  auto map = MappedFile::open(file);
  Reader r{map->data(), map->size(), 0, file};
  const GgufCounts n = read_header(r);
  const Metadata md = read_metadata(r, n.metadata);

  auto ckpt = std::make_shared<LlamaWeights>();
  ckpt->path_ = file;
  ckpt->format_ = Format::Gguf;
  ckpt->files_ = {file};
  ckpt->config_ = llama_config(md);
  LlamaConfig& c = ckpt->config_;
  if (md.has("tokenizer.ggml.tokens")) ckpt->vocabulary_ = md.kv.at("tokenizer.ggml.tokens").strings;

  const std::vector<TensorInfo> infos = read_tensor_infos(r, n.tensors);
  const uint64_t data_start = data_section_start(r, md);
  for (const auto& in : infos) {
    TensorEntry e = tensor_entry(in, r, map, data_start);
    int64_t rope_heads = 0;
    const std::string name = hf_tensor_name(in.name, c, file, &rope_heads);
    if (name.empty()) continue;  // tensors a plain Llama forward does not use (e.g. rope_freqs)
    e.rope_permute_heads = rope_heads;
    ckpt->entries_[name] = e;
  }
  if (!ckpt->entries_.count("model.embed_tokens.weight")) fail(file, "GGUF file lacks token_embd.weight");
  c.vocab_size = ckpt->entries_["model.embed_tokens.weight"].shape[0];
  c.tied_embeddings = !ckpt->entries_.count("lm_head.weight");
  ckpt->validate_tensors();
  return ckpt;
}

}  // namespace llanim::llm
