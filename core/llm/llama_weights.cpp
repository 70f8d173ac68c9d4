// Format-independent part of Llama checkpoints: memory mapping, format detection, float32
// views and conversions, RoPE row permutation, shape validation, fingerprints.
#include "core/llm/llama_weights.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <fstream>
#include <sstream>

#include "core/model/bf16_gemm.h"
#include "core/util/error.h"
#include "core/util/fs.h"

namespace llanim::llm {

const char* format_name(Format f) {
  switch (f) {
    case Format::Llama2c: return "llama2.c";
    case Format::Safetensors: return "safetensors";
    case Format::Gguf: return "gguf";
  }
  return "?";
}

void LlamaConfig::validate(const fs::path& source) const {
  auto need = [&](bool ok, const std::string& what) {
    if (!ok) fail(source, "bad model config: " + what + " (" + describe() + ")");
  };
  need(dim > 0 && hidden_dim > 0 && n_layers > 0 && n_heads > 0 && n_kv_heads > 0 && vocab_size > 0,
       "sizes must be positive");
  need(n_heads % n_kv_heads == 0, "n_heads must be a multiple of n_kv_heads");
  need(head_dim > 0 && head_dim % 2 == 0, "head_dim must be even");
  need(max_seq_len > 0, "context length must be positive");
  need(rms_eps > 0 && rope_theta > 0, "rms eps and rope theta must be positive");
  // Bounds that keep byte counts far from overflow and catch garbage headers.
  need(dim <= (1 << 16) && hidden_dim <= (1 << 18) && n_layers <= 1024 && n_heads <= 1024 &&
           vocab_size <= (1 << 22) && max_seq_len <= (1 << 22),
       "implausibly large sizes");
}

int64_t LlamaConfig::parameters() const {
  const int64_t q = n_heads * head_dim, kv = n_kv_heads * head_dim;
  const int64_t per_layer = dim * q + 2 * dim * kv + q * dim + 3 * dim * hidden_dim + 2 * dim;
  return vocab_size * dim * (tied_embeddings ? 1 : 2) + n_layers * per_layer + dim;
}

double LlamaConfig::flops_per_token(int64_t context) const {
  const double q = static_cast<double>(n_heads * head_dim), kv = static_cast<double>(n_kv_heads * head_dim);
  const double d = static_cast<double>(dim);
  const double proj = d * q + 2 * d * kv + q * d + 3 * d * static_cast<double>(hidden_dim);
  // Scores and weighted values: on average half the context (causal).
  const double attn = 2.0 * q * static_cast<double>(context) / 2.0;
  return 2.0 * static_cast<double>(n_layers) * (proj + attn);
}

std::string LlamaConfig::describe() const {
  std::ostringstream s;
  s << "dim " << dim << ", hidden " << hidden_dim << ", " << n_layers << " layers, " << n_heads << " heads ("
    << n_kv_heads << " kv, head dim " << head_dim << "), vocab " << vocab_size << ", context " << max_seq_len
    << ", rms eps " << rms_eps << ", rope theta " << rope_theta << (tied_embeddings ? ", tied classifier" : "");
  return s.str();
}

// ---- MappedFile -----------------------------------------------------------------------------

std::shared_ptr<MappedFile> MappedFile::open(const fs::path& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) fail(path, errno == ENOENT ? "file not found" : std::string("cannot open: ") + std::strerror(errno));
  struct stat st {};
  if (::fstat(fd, &st) != 0) {
    ::close(fd);
    fail(path, "cannot stat");
  }
  auto m = std::shared_ptr<MappedFile>(new MappedFile());
  m->path_ = path;
  m->size_ = static_cast<uint64_t>(st.st_size);
  if (m->size_ == 0) {
    ::close(fd);
    fail(path, "empty file");
  }
  void* p = ::mmap(nullptr, m->size_, PROT_READ, MAP_PRIVATE, fd, 0);
  ::close(fd);
  if (p == MAP_FAILED) fail(path, std::string("cannot memory-map: ") + std::strerror(errno));
  m->data_ = static_cast<const uint8_t*>(p);
  return m;
}

MappedFile::~MappedFile() {
  if (data_) ::munmap(const_cast<uint8_t*>(data_), size_);
}

void MappedFile::release(uint64_t offset, uint64_t length) const {
  const uint64_t page = static_cast<uint64_t>(::sysconf(_SC_PAGESIZE));
  // Whole pages inside the range only, so that a neighbouring tensor's pages stay.
  const uint64_t begin = (offset + page - 1) / page * page, end = std::min(size_, offset + length) / page * page;
  if (end > begin) ::madvise(const_cast<uint8_t*>(data_ + begin), end - begin, MADV_DONTNEED);
}

void MappedFile::prefetch(uint64_t offset, uint64_t length) const {
  const uint64_t page = static_cast<uint64_t>(::sysconf(_SC_PAGESIZE));
  const uint64_t begin = offset / page * page, end = std::min(size_, offset + length);
  if (end > begin) ::madvise(const_cast<uint8_t*>(data_ + begin), end - begin, MADV_WILLNEED);
}

// ---- LlamaWeights ---------------------------------------------------------------------------

std::string layer_tensor(int64_t layer, const std::string& suffix) {
  return "model.layers." + std::to_string(layer) + "." + suffix;
}

std::shared_ptr<LlamaWeights> LlamaWeights::open(const fs::path& path) {
  std::error_code ec;
  if (fs::is_directory(path, ec)) return open_safetensors(path);
  if (!fs::exists(path, ec)) fail(path, "model not found");
  const std::string ext = path.extension().string();
  if (ext == ".safetensors" || ext == ".json") return open_safetensors(path);
  std::ifstream in(path, std::ios::binary);
  char magic[8] = {0};
  in.read(magic, 8);
  if (in.gcount() < 8) fail(path, "file too short to be a checkpoint (" + std::to_string(in.gcount()) + " bytes)");
  uint32_t m32;
  std::memcpy(&m32, magic, 4);
  if (std::memcmp(magic, "GGUF", 4) == 0 || ext == ".gguf") return open_gguf(path);
  if (m32 == 0x616b3432u || ext == ".bin") return open_llama2c(path);
  // safetensors: u64 header size followed by '{'.
  std::ifstream in2(path, std::ios::binary);
  in2.seekg(8);
  const int c = in2.get();
  if (c == '{') return open_safetensors(path);
  fail(path, "unknown checkpoint format (expected a llama2.c .bin, a safetensors file or directory, or GGUF)");
}

bool LlamaWeights::has(const std::string& name) const {
  if (name == "lm_head.weight" && config_.tied_embeddings) return true;
  return entries_.count(name) > 0;
}

std::vector<std::string> LlamaWeights::names() const {
  std::vector<std::string> n;
  for (const auto& [k, v] : entries_) n.push_back(k);
  return n;
}

const TensorEntry& LlamaWeights::entry(const std::string& name) const {
  const std::string key = name == "lm_head.weight" && config_.tied_embeddings ? "model.embed_tokens.weight" : name;
  const auto it = entries_.find(key);
  if (it == entries_.end()) fail(path_, "missing tensor " + name);
  return it->second;
}

namespace {

float f16_to_f32(uint16_t h) {
  const uint32_t sign = static_cast<uint32_t>(h & 0x8000) << 16;
  const uint32_t exp = (h >> 10) & 0x1f, mant = h & 0x3ff;
  uint32_t bits;
  if (exp == 0) {
    if (mant == 0) {
      bits = sign;
    } else {  // subnormal: value = mant * 2^-24
      float v = static_cast<float>(mant) * 5.9604644775390625e-8f;
      std::memcpy(&bits, &v, 4);
      bits |= sign;
    }
  } else if (exp == 31) {
    bits = sign | 0x7f800000u | (mant << 13);
  } else {
    bits = sign | ((exp + 112) << 23) | (mant << 13);
  }
  float out;
  std::memcpy(&out, &bits, 4);
  return out;
}

// GGUF Q8_0: blocks of 32 weights, each a float16 scale then 32 int8 values.
torch::Tensor dequantize_q8_0(const uint8_t* p, int64_t count) {
  torch::Tensor out = torch::empty({count}, torch::kFloat32);
  float* o = out.data_ptr<float>();
  const int64_t blocks = count / 32;
  for (int64_t b = 0; b < blocks; ++b) {
    const uint8_t* blk = p + b * 34;
    uint16_t h;
    std::memcpy(&h, blk, 2);
    const float d = f16_to_f32(h);
    const auto* q = reinterpret_cast<const int8_t*>(blk + 2);
    for (int i = 0; i < 32; ++i) o[b * 32 + i] = d * static_cast<float>(q[i]);
  }
  return out;
}

// Rows of q/k from Meta's interleaved pairs to Hugging Face's rotate-half order:
// (heads, head_dim/2, 2, cols) -> (heads, 2, head_dim/2, cols).
torch::Tensor interleaved_to_half(const torch::Tensor& w, int64_t heads) {
  const int64_t rows = w.size(0), cols = w.size(1);
  return w.view({heads, rows / heads / 2, 2, cols}).transpose(1, 2).reshape({rows, cols}).contiguous();
}

// The stored bytes as a tensor of the stored dtype (a view of the mapping), or float32 for Q8_0.
torch::Tensor stored_view(const TensorEntry& e) {
  const uint8_t* p = e.file->data() + e.offset;
  int64_t count = 1;
  for (int64_t d : e.shape) count *= d;
  void* ptr = const_cast<uint8_t*>(p);
  auto keep = e.file;  // the view keeps the mapping alive
  auto deleter = [keep](void*) {};
  switch (e.type) {
    case StoredType::F32:
      if (reinterpret_cast<uintptr_t>(p) % 4 != 0)  // unaligned: copy rather than hand BLAS a bad pointer
        return torch::from_blob(ptr, e.shape, torch::kFloat32).clone();
      return torch::from_blob(ptr, e.shape, deleter, torch::TensorOptions().dtype(torch::kFloat32));
    case StoredType::F16:
      return torch::from_blob(ptr, e.shape, deleter, torch::TensorOptions().dtype(torch::kFloat16));
    case StoredType::BF16:
      return torch::from_blob(ptr, e.shape, deleter, torch::TensorOptions().dtype(torch::kBFloat16));
    case StoredType::Q8_0:
      return dequantize_q8_0(p, count).view(e.shape);
  }
  return {};
}

}  // namespace

namespace {

// bfloat16 -> float32 is a 16-bit shift; done here in parallel because it runs over every weight
// of a big model once per forward pass (7B: 6.7e9 values).
torch::Tensor bf16_to_f32(const uint8_t* p, const std::vector<int64_t>& shape) {
  torch::Tensor out = torch::empty(shape, torch::kFloat32);
  const int64_t n = out.numel();
  auto* o = reinterpret_cast<uint32_t*>(out.data_ptr<float>());
  at::parallel_for(0, n, 1 << 16, [&](int64_t a, int64_t b) {
    for (int64_t i = a; i < b; ++i) {
      uint16_t h;
      std::memcpy(&h, p + 2 * i, 2);
      o[i] = static_cast<uint32_t>(h) << 16;
    }
  });
  return out;
}

}  // namespace

torch::Tensor LlamaWeights::get(const std::string& name) const {
  const TensorEntry& e = entry(name);
  torch::Tensor t = e.type == StoredType::BF16 ? bf16_to_f32(e.file->data() + e.offset, e.shape) : stored_view(e);
  if (t.scalar_type() != torch::kFloat32) t = t.to(torch::kFloat32);
  if (e.rope_permute_heads > 0) t = interleaved_to_half(t, e.rope_permute_heads);
  return t;
}

torch::Tensor LlamaWeights::get_bf16(const std::string& name) const {
  const TensorEntry& e = entry(name);
  if (e.type != StoredType::BF16) return model::to_bf16(get(name));
  const uint8_t* p = e.file->data() + e.offset;
  torch::Tensor t = stored_view(e);
  if (reinterpret_cast<uintptr_t>(p) % 2 != 0) t = t.clone();
  if (e.rope_permute_heads > 0) t = interleaved_to_half(t, e.rope_permute_heads);
  return t;
}

torch::Tensor LlamaWeights::rows(const std::string& name, const torch::Tensor& ids) const {
  const TensorEntry& e = entry(name);
  if (e.shape.size() != 2) fail(path_, "tensor " + name + " is not a matrix");
  const torch::Tensor flat = ids.reshape({-1}).to(torch::kInt64);
  if (flat.numel() > 0) {
    const int64_t lo = flat.min().item<int64_t>(), hi = flat.max().item<int64_t>();
    if (lo < 0 || hi >= e.shape[0])
      fail(path_, "token id " + std::to_string(lo < 0 ? lo : hi) + " outside the vocabulary of " +
                      std::to_string(e.shape[0]));
  }
  torch::Tensor r = stored_view(e).index_select(0, flat);
  if (e.rope_permute_heads > 0) fail(path_, "rows() of a RoPE-permuted tensor");
  std::vector<int64_t> shape(ids.sizes().begin(), ids.sizes().end());
  shape.push_back(e.shape[1]);
  return r.to(torch::kFloat32).view(shape);
}

void LlamaWeights::release(const std::string& name) const {
  const TensorEntry& e = entry(name);
  e.file->release(e.offset, e.nbytes);
}

void LlamaWeights::prefetch(const std::string& name) const {
  const TensorEntry& e = entry(name);
  e.file->prefetch(e.offset, e.nbytes);
}

uint64_t LlamaWeights::stored_bytes() const {
  uint64_t n = 0;
  for (const auto& [k, e] : entries_) n += e.nbytes;
  return n;
}

void LlamaWeights::validate_tensors() const {
  const LlamaConfig& c = config_;
  c.validate(path_);
  auto expect = [&](const std::string& name, std::vector<int64_t> shape) {
    const TensorEntry& e = entry(name);
    if (e.shape != shape) {
      auto str = [](const std::vector<int64_t>& s) {
        std::string o = "[";
        for (size_t i = 0; i < s.size(); ++i) o += (i ? ", " : "") + std::to_string(s[i]);
        return o + "]";
      };
      fail(path_, "tensor " + name + " has shape " + str(e.shape) + ", expected " + str(shape));
    }
    if (e.offset + e.nbytes > e.file->size())
      fail(e.file->path(), "tensor " + name + ": data runs past the end of the file (truncated?)");
  };
  const int64_t q = c.n_heads * c.head_dim, kv = c.n_kv_heads * c.head_dim;
  expect("model.embed_tokens.weight", {c.vocab_size, c.dim});
  expect("model.norm.weight", {c.dim});
  if (!c.tied_embeddings) expect("lm_head.weight", {c.vocab_size, c.dim});
  for (int64_t l = 0; l < c.n_layers; ++l) {
    expect(layer_tensor(l, "input_layernorm.weight"), {c.dim});
    expect(layer_tensor(l, "post_attention_layernorm.weight"), {c.dim});
    expect(layer_tensor(l, "self_attn.q_proj.weight"), {q, c.dim});
    expect(layer_tensor(l, "self_attn.k_proj.weight"), {kv, c.dim});
    expect(layer_tensor(l, "self_attn.v_proj.weight"), {kv, c.dim});
    expect(layer_tensor(l, "self_attn.o_proj.weight"), {c.dim, q});
    expect(layer_tensor(l, "mlp.gate_proj.weight"), {c.hidden_dim, c.dim});
    expect(layer_tensor(l, "mlp.up_proj.weight"), {c.hidden_dim, c.dim});
    expect(layer_tensor(l, "mlp.down_proj.weight"), {c.dim, c.hidden_dim});
  }
}

namespace {

// FNV-1a of a file, sampled beyond 512 MB (hashing a 13 GB checkpoint byte by byte on every
// run would cost minutes; the samples still catch any re-export or different model).
std::string file_fingerprint(const fs::path& p) {
  std::error_code ec;
  const uint64_t size = fs::file_size(p, ec);
  if (ec) fail(p, "cannot stat");
  constexpr uint64_t kFull = 512ull << 20, kBlock = 1ull << 20;
  if (size <= kFull) return fs_util::hash_file(p);
  auto m = MappedFile::open(p);
  std::string sample = std::to_string(size) + ":";
  auto take = [&](uint64_t off, uint64_t n) {
    sample.append(reinterpret_cast<const char*>(m->data() + off), n);
    m->release(off, n);
  };
  take(0, 16 * kBlock);
  take(size - 16 * kBlock, 16 * kBlock);
  for (int i = 0; i < 64; ++i) take((size - kBlock) / 64 * static_cast<uint64_t>(i), kBlock);
  return fs_util::hash_bytes(sample);
}

}  // namespace

std::string LlamaWeights::fingerprint() const {
  std::string all;
  for (const auto& f : files_) all += file_fingerprint(f) + ";";
  return files_.size() == 1 ? all.substr(0, all.size() - 1) : fs_util::hash_bytes(all);
}

}  // namespace llanim::llm
