// Fuzz target: GGUF checkpoints (core/llm/llama_weights_gguf.cpp).
#include "fuzz/fuzz_llm_checkpoint.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  llanim::fuzz::open_llm_checkpoint("fuzz.gguf", data, size);
  return 0;
}
