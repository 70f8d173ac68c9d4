// The floating-point type names configs and command lines use ("float32", "float16", "bfloat16",
// "float64"), read in one place: runtime.dtype, llm.tiny.dtype, `bench llm --dtype` and the
// safetensors writer's torch_dtype all go through these.
#pragma once

#include <optional>
#include <string>

#include <c10/core/ScalarType.h>

namespace llanim {

// The type named, or nullopt for any other text.
std::optional<c10::ScalarType> parse_float_dtype(const std::string& name);
// The name parse_float_dtype reads ("float32", ...); "?" for a type that has none.
const char* float_dtype_name(c10::ScalarType type);

}  // namespace llanim
