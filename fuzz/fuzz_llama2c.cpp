// Fuzz target: llama2.c checkpoints (core/llm/llama_weights_llama2c.cpp).
#include "fuzz/fuzz_llm_checkpoint.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  llanim::fuzz::open_llm_checkpoint("fuzz.bin", data, size);
  return 0;
}
