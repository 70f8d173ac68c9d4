// Floating-point type names (dtype.h).
#include "core/util/dtype.h"

namespace llanim {

std::optional<c10::ScalarType> parse_float_dtype(const std::string& name) {
  if (name == "float32") return c10::ScalarType::Float;
  if (name == "float16") return c10::ScalarType::Half;
  if (name == "bfloat16") return c10::ScalarType::BFloat16;
  if (name == "float64") return c10::ScalarType::Double;
  return std::nullopt;
}

const char* float_dtype_name(c10::ScalarType type) {
  switch (type) {
    case c10::ScalarType::Float: return "float32";
    case c10::ScalarType::Half: return "float16";
    case c10::ScalarType::BFloat16: return "bfloat16";
    case c10::ScalarType::Double: return "float64";
    default: return "?";
  }
}

}  // namespace llanim
