// Fuzz target: a safetensors file (core/llm/llama_weights_safetensors.cpp) beside a fixed, valid
// Hugging Face config.json, so that the header and offsets are what is fuzzed.
#include <fstream>

#include "fuzz/fuzz_llm_checkpoint.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool config_written = [] {
    llanim::llm::LlamaConfig c;
    c.dim = 8, c.hidden_dim = 16, c.n_layers = 1, c.n_heads = 2, c.n_kv_heads = 2, c.head_dim = 4;
    c.vocab_size = 16, c.max_seq_len = 32;
    std::ofstream(llanim::fuzz::scratch() / "config.json") << llanim::llm::hf_config_json(c, "float32");
    return true;
  }();
  (void)config_written;
  llanim::fuzz::open_llm_checkpoint("model.safetensors", data, size);
  return 0;
}
