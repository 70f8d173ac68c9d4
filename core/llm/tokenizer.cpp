// Tokenizer: the sentencepiece shim loaded with dlopen(RTLD_NOW | RTLD_LOCAL | RTLD_DEEPBIND),
// so that sentencepiece's own protobuf copy binds to itself and never to LibTorch's (docs/platform.md).
#include "core/llm/tokenizer.h"

#include <dlfcn.h>

#include <cstdlib>
#include <mutex>

#include "core/util/error.h"
#include "core/util/fs.h"
#include "shim/sentencepiece/spm_shim.h"

namespace llanim::llm {

namespace {

constexpr const char* kShimName = "libllanim_spm_shim.so";

// The shim's functions, resolved once per process.
struct Shim {
  fs::path path;
  int (*abi)() = nullptr;
  const char* (*last_error)() = nullptr;
  void* (*load)(const char*) = nullptr;
  void (*free_handle)(void*) = nullptr;
  int (*vocab_size)(void*) = nullptr;
  int (*special_ids)(void*, int*) = nullptr;
  int (*id_to_piece)(void*, int, char*, int) = nullptr;
  int (*piece_flags)(void*, int) = nullptr;
  int (*encode)(void*, const char*, size_t, int*, int*, int*, int) = nullptr;
  long (*decode)(void*, const int*, int, char*, long) = nullptr;
  int (*train)(const char*) = nullptr;
};

std::vector<fs::path> shim_candidates() {
  std::vector<fs::path> c;
  if (const char* env = std::getenv("LLANIM_SPM_SHIM"); env && *env) c.emplace_back(env);
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) {
    c.push_back(exe.parent_path() / kShimName);
    c.push_back(exe.parent_path().parent_path() / "lib" / kShimName);
  }
  return c;
}

template <typename F>
void resolve(void* lib, const fs::path& path, const char* name, F& out) {
  void* sym = ::dlsym(lib, name);
  if (!sym) fail(path, std::string("sentencepiece shim lacks symbol ") + name);
  out = reinterpret_cast<F>(sym);
}

const Shim& shim() {
  static std::once_flag once;
  static Shim s;
  static std::string error;
  std::call_once(once, [] {
    std::string tried;
    for (const auto& p : shim_candidates()) {
      std::error_code ec;
      if (!fs::is_regular_file(p, ec)) {
        tried += (tried.empty() ? "" : ", ") + p.string();
        continue;
      }
#if defined(__SANITIZE_ADDRESS__)
      // AddressSanitizer refuses RTLD_DEEPBIND; the sanitizer build (README "Sanitizer build")
      // gives the uninstrumented shim a link namespace of its own instead, which keeps its
      // protobuf away from LibTorch's just as well (docs/platform.md). Buffers cross the C
      // interface caller-owned, so the namespace's separate C library never frees ours.
      void* lib = ::dlmopen(LM_ID_NEWLM, p.c_str(), RTLD_NOW | RTLD_LOCAL);
#else
      void* lib = ::dlopen(p.c_str(), RTLD_NOW | RTLD_LOCAL | RTLD_DEEPBIND);
#endif
      if (!lib) {
        const char* e = ::dlerror();
        error = p.string() + ": cannot load the sentencepiece shim: " + (e ? e : "unknown dlopen error");
        return;
      }
      try {
        resolve(lib, p, "llanim_spm_abi", s.abi);
        resolve(lib, p, "llanim_spm_last_error", s.last_error);
        resolve(lib, p, "llanim_spm_load", s.load);
        resolve(lib, p, "llanim_spm_free", s.free_handle);
        resolve(lib, p, "llanim_spm_vocab_size", s.vocab_size);
        resolve(lib, p, "llanim_spm_special_ids", s.special_ids);
        resolve(lib, p, "llanim_spm_id_to_piece", s.id_to_piece);
        resolve(lib, p, "llanim_spm_piece_flags", s.piece_flags);
        resolve(lib, p, "llanim_spm_encode", s.encode);
        resolve(lib, p, "llanim_spm_decode", s.decode);
        resolve(lib, p, "llanim_spm_train", s.train);
      } catch (const Error& e) {
        error = e.what();
        return;
      }
      if (s.abi() != LLANIM_SPM_SHIM_ABI) {
        error = p.string() + ": sentencepiece shim ABI " + std::to_string(s.abi()) + ", expected " +
                std::to_string(LLANIM_SPM_SHIM_ABI) + " (rebuild)";
        return;
      }
      s.path = p;
      return;
    }
    error = std::string(kShimName) + ": sentencepiece shim not found (tried " + tried +
            "; build target llanim_spm_shim or set LLANIM_SPM_SHIM)";
  });
  if (s.path.empty()) throw Error(error);
  return s;
}

std::string shim_error() { return shim().last_error(); }

}  // namespace


Tokenizer Tokenizer::load(const fs::path& model_file) {
  const Shim& s = shim();
  std::error_code ec;
  if (!fs::is_regular_file(model_file, ec)) fail(model_file, "tokenizer model not found");
  void* h = s.load(model_file.c_str());
  if (!h) fail(model_file, "not a sentencepiece model: " + shim_error());
  Tokenizer t;
  t.handle_ = std::shared_ptr<void>(h, [free_handle = s.free_handle](void* p) { free_handle(p); });
  t.path_ = model_file;
  t.hash_ = fs_util::hash_file(model_file);
  t.vocab_size_ = s.vocab_size(h);
  int special[4];
  s.special_ids(h, special);
  t.unk_ = special[0];
  t.bos_ = special[1];
  t.eos_ = special[2];
  return t;
}

Encoding Tokenizer::encode_with_spans(const std::string& text) const {
  const Shim& s = shim();
  // At most one piece per byte, plus the dummy-prefix piece.
  int cap = static_cast<int>(text.size()) + 4;
  for (;;) {
    std::vector<int> ids(cap), b(cap), e(cap);
    const int n = s.encode(handle_.get(), text.data(), text.size(), ids.data(), b.data(), e.data(), cap);
    if (n < 0) fail(path_, "cannot encode text: " + shim_error());
    if (n > cap) {
      cap = n;
      continue;
    }
    Encoding enc;
    enc.ids.assign(ids.begin(), ids.begin() + n);
    enc.begin.assign(b.begin(), b.begin() + n);
    enc.end.assign(e.begin(), e.begin() + n);
    return enc;
  }
}

std::vector<int64_t> Tokenizer::encode(const std::string& text) const { return encode_with_spans(text).ids; }

std::vector<std::string> Tokenizer::encode_pieces(const std::string& text) const {
  std::vector<std::string> out;
  for (int64_t id : encode(text)) out.push_back(piece(id));
  return out;
}

std::string Tokenizer::piece(int64_t id) const {
  const Shim& s = shim();
  char buf[256];
  const int n = s.id_to_piece(handle_.get(), static_cast<int>(id), buf, sizeof buf);
  if (n < 0) fail(path_, shim_error());
  if (n <= static_cast<int>(sizeof buf)) return std::string(buf, static_cast<size_t>(n));
  std::string big(static_cast<size_t>(n), '\0');
  s.id_to_piece(handle_.get(), static_cast<int>(id), big.data(), n);
  return big;
}

bool Tokenizer::is_byte_piece(int64_t id) const {
  const int f = shim().piece_flags(handle_.get(), static_cast<int>(id));
  if (f < 0) fail(path_, shim_error());
  return (f & 8) != 0;
}

std::string Tokenizer::decode(const std::vector<int64_t>& ids) const {
  const Shim& s = shim();
  std::vector<int> v(ids.begin(), ids.end());
  std::string out(ids.size() * 8 + 16, '\0');
  long n = s.decode(handle_.get(), v.data(), static_cast<int>(v.size()), out.data(), static_cast<long>(out.size()));
  if (n < 0) fail(path_, "cannot decode: " + shim_error());
  if (n > static_cast<long>(out.size())) {
    out.assign(static_cast<size_t>(n), '\0');
    n = s.decode(handle_.get(), v.data(), static_cast<int>(v.size()), out.data(), n);
  }
  out.resize(static_cast<size_t>(n));
  return out;
}

void Tokenizer::train(const TrainOptions& o) {
  const Shim& s = shim();
  std::error_code ec;
  if (!fs::is_regular_file(o.input, ec)) fail(o.input, "tokenizer training text not found");
  // The trainer's argument string is split at whitespace.
  for (const auto& p : {o.input, o.model_prefix})
    if (p.string().find_first_of(" \t\n") != std::string::npos) fail(p, "path must not contain whitespace");
  // Llama-2's tokenizer settings (byte fallback, split digits, identity normalisation, dummy
  // prefix, whitespace kept), one thread so that the result is deterministic.
  const std::string args =
      "--input=" + o.input.string() + " --model_prefix=" + o.model_prefix.string() +
      " --vocab_size=" + std::to_string(o.vocab_size) + " --model_type=" + o.model_type +
      " --character_coverage=" + std::to_string(o.character_coverage) +
      " --byte_fallback=true --split_digits=true --normalization_rule_name=identity"
      " --add_dummy_prefix=true --remove_extra_whitespaces=false --allow_whitespace_only_pieces=true"
      " --unk_id=0 --bos_id=1 --eos_id=2 --pad_id=-1 --num_threads=1"
      " --hard_vocab_limit=false";
  if (s.train(args.c_str()) != 0) fail(o.input, "sentencepiece training failed: " + shim_error());
}

}  // namespace llanim::llm
