// The sentencepiece shim: a C interface over SentencePieceProcessor / SentencePieceTrainer,
// built as its own shared library that links only sentencepiece (see spm_shim.h for why).
// Nothing here may include LibTorch or protobuf headers of the main program.
#include "shim/sentencepiece/spm_shim.h"

#include <algorithm>
#include <cstring>
#include <exception>
#include <string>
#include <vector>

#include <sentencepiece_processor.h>
#include <sentencepiece_trainer.h>

#define SHIM_API extern "C" __attribute__((visibility("default")))

namespace sentencepiece::logging {
void SetMinLogLevel(int v);  // exported by libsentencepiece, not declared in its public headers
}

namespace {

thread_local std::string g_error;

int set_error(const std::string& what) {
  g_error = what;
  return -1;
}

sentencepiece::SentencePieceProcessor* proc(void* handle) {
  return static_cast<sentencepiece::SentencePieceProcessor*>(handle);
}

// sentencepiece logs with std::cerr. Under RTLD_DEEPBIND the shim's libraries bind to
// libstdc++'s own std::cerr, which is never constructed when the main program holds a copy
// relocation of it (any executable that uses std::cerr/std::cout does): writing to it crashes.
// So sentencepiece's logging is switched off entirely; its failures still come back as Status
// messages, which the shim returns. Level 4 is above FATAL (3).
void silence_logging() { sentencepiece::logging::SetMinLogLevel(4); }

bool valid_id(void* handle, int id) { return id >= 0 && id < proc(handle)->GetPieceSize(); }

}  // namespace

SHIM_API int llanim_spm_abi(void) { return LLANIM_SPM_SHIM_ABI; }

SHIM_API const char* llanim_spm_last_error(void) { return g_error.c_str(); }

SHIM_API void* llanim_spm_load(const char* path) {
  try {
    silence_logging();
    auto* p = new sentencepiece::SentencePieceProcessor();
    const auto status = p->Load(path);
    if (!status.ok()) {
      delete p;
      set_error(status.ToString());
      return nullptr;
    }
    return p;
  } catch (const std::exception& e) {
    set_error(e.what());
    return nullptr;
  }
}

SHIM_API void llanim_spm_free(void* handle) { delete proc(handle); }

SHIM_API int llanim_spm_vocab_size(void* handle) { return proc(handle)->GetPieceSize(); }

SHIM_API int llanim_spm_special_ids(void* handle, int out[4]) {
  auto* p = proc(handle);
  out[0] = p->unk_id();
  out[1] = p->bos_id();
  out[2] = p->eos_id();
  out[3] = p->pad_id();
  return 0;
}

SHIM_API int llanim_spm_id_to_piece(void* handle, int id, char* buf, int cap) {
  if (!valid_id(handle, id)) return set_error("piece id " + std::to_string(id) + " out of range");
  const std::string& s = proc(handle)->IdToPiece(id);
  if (cap > 0) std::memcpy(buf, s.data(), std::min<size_t>(s.size(), static_cast<size_t>(cap)));
  return static_cast<int>(s.size());
}

SHIM_API int llanim_spm_piece_flags(void* handle, int id) {
  if (!valid_id(handle, id)) return set_error("piece id " + std::to_string(id) + " out of range");
  auto* p = proc(handle);
  return (p->IsUnknown(id) ? 1 : 0) | (p->IsControl(id) ? 2 : 0) | (p->IsUnused(id) ? 4 : 0) |
         (p->IsByte(id) ? 8 : 0);
}

SHIM_API int llanim_spm_encode(void* handle, const char* text, size_t len, int* ids, int* begins, int* ends,
                               int cap) {
  try {
    const auto spt = proc(handle)->EncodeAsImmutableProto(absl::string_view(text, len));
    const int n = static_cast<int>(spt.pieces_size());
    for (int i = 0; i < n && i < cap; ++i) {
      const auto piece = spt.pieces(i);
      ids[i] = static_cast<int>(piece.id());
      begins[i] = static_cast<int>(piece.begin());
      ends[i] = static_cast<int>(piece.end());
    }
    return n;
  } catch (const std::exception& e) {
    return set_error(e.what());
  }
}

SHIM_API long llanim_spm_decode(void* handle, const int* ids, int n, char* buf, long cap) {
  try {
    for (int i = 0; i < n; ++i)
      if (!valid_id(handle, ids[i])) return set_error("piece id " + std::to_string(ids[i]) + " out of range");
    std::string out;
    const auto status = proc(handle)->Decode(std::vector<int>(ids, ids + n), &out);
    if (!status.ok()) return set_error(status.ToString());
    if (cap > 0) std::memcpy(buf, out.data(), std::min<size_t>(out.size(), static_cast<size_t>(cap)));
    return static_cast<long>(out.size());
  } catch (const std::exception& e) {
    return set_error(e.what());
  }
}

SHIM_API int llanim_spm_train(const char* args) {
  try {
    silence_logging();
    const auto status = sentencepiece::SentencePieceTrainer::Train(args);
    if (!status.ok()) return set_error(status.ToString());
    return 0;
  } catch (const std::exception& e) {
    return set_error(e.what());
  }
}
