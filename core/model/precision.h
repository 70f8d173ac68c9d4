// The compute precision of the gesture model and the Llama forward pass (`runtime.precision`,
// docs/performance.md "bfloat16"): float32 everywhere, or bfloat16 mixed precision, where the
// matrix products (linear layers, the attention kernel's products, the Llama projections) take
// bf16 operands and accumulate and return float32, while weights, optimiser state, layer norms,
// softmax, the loss and every reduction stay float32 (core/model/mixed_linear.h, attention_kernel.h).
//
// The setting is process-wide (like LibTorch's autocast state, but one value for every thread):
// commands set it from their config for as long as they run (PrecisionScope); library code that
// never sets it computes in float32.
#pragma once

#include <string>

namespace llanim::config {
class Config;
}

namespace llanim::model {

enum class Precision { Float32, BF16Mixed };
// The canonical config name: "32" or "bf16-mixed".
const char* precision_name(Precision p);

// What this machine offers for bf16 products: a processor with AVX512_BF16 or AMX-BF16 (bf16 dot
// products in hardware; without them oneDNN emulates bf16 at below the float32 rate) and oneDNN's
// dnnl_gemm_bf16bf16f32 in the libdnnl.so.2 that LibTorch loaded.
struct Bf16Support {
  bool avx512_bf16 = false, amx_bf16 = false;
  bool gemm = false;   // dnnl_gemm_bf16bf16f32 found
  bool usable() const { return (avx512_bf16 || amx_bf16) && gemm; }
  // Why it is not usable ("this processor has neither AVX512_BF16 nor AMX-BF16"), empty when it is.
  std::string missing() const;
  // "AVX512_BF16", "AMX-BF16 and AVX512_BF16" or "none".
  std::string instructions() const;
};
// The running machine's (cpuid, and a look-up of the oneDNN symbol; computed once).
const Bf16Support& bf16_support();

struct PrecisionChoice {
  Precision precision = Precision::Float32;
  std::string reason;   // one line: what was asked and why this precision was chosen
};
// runtime.precision: "auto" (the fastest precision this machine supports that is tested equal in
// quality: bf16-mixed with bf16 hardware, else 32), "32" / "32-true" / "fp32" / "float32", or
// "bf16-mixed" / "bf16". An unknown name is an error listing the valid ones; bf16 on a machine
// without `support` is an error naming the key and the missing instruction set; bf16 with
// runtime.dtype float64 (`float64`) is an error (float64 is for reference checks) and auto then
// picks 32. Errors name `key`.
PrecisionChoice choose_precision(const std::string& name, bool float64, const Bf16Support& support,
                                 const std::string& key = "runtime.precision");
// The same from a config's runtime.precision and runtime.dtype on this machine.
PrecisionChoice choose_precision(const config::Config& cfg);

// The process-wide compute precision (Float32 until set).
Precision compute_precision();
void set_compute_precision(Precision p);
inline bool bf16_products() { return compute_precision() == Precision::BF16Mixed; }

// Sets the precision for its lifetime and restores the previous one.
class PrecisionScope {
 public:
  explicit PrecisionScope(Precision p);
  ~PrecisionScope();
  PrecisionScope(const PrecisionScope&) = delete;
  PrecisionScope& operator=(const PrecisionScope&) = delete;

 private:
  Precision previous_;
};

}  // namespace llanim::model
