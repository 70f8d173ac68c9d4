// One fuzz target per LLM checkpoint format (core/llm/llama_weights.h): the input is written under
// the format's file name and opened, and every tensor the reader lists is read.
#pragma once

#include "core/llm/llama_weights.h"
#include "fuzz/fuzz_util.h"

namespace llanim::fuzz {

inline void open_llm_checkpoint(const std::string& name, const uint8_t* data, size_t size) {
  const auto path = write_input(name, data, size);
  expect_only_llanim_errors([&] {
    const auto ck = llm::LlamaWeights::open(path);
    for (const auto& n : ck->names()) expect_only_llanim_errors([&] { ck->get(n); });
  });
}

}  // namespace llanim::fuzz
