// The compute precision setting and what the machine supports (precision.h).
#include "core/model/precision.h"

#include <cpuid.h>

#include <atomic>

#include "core/config/config.h"
#include "core/model/bf16_gemm.h"
#include "core/util/error.h"

namespace llanim::model {

namespace {

std::atomic<int> g_precision{static_cast<int>(Precision::Float32)};

// The OS saves the AVX-512 registers (XCR0 bits 5-7 with SSE/AVX 1-2) and, for AMX, the tile
// state (bits 17-18).
uint64_t xcr0() {
  uint32_t eax = 0, ebx = 0, ecx = 0, edx = 0;
  if (!__get_cpuid(1, &eax, &ebx, &ecx, &edx) || !(ecx & (1u << 27))) return 0;   // OSXSAVE
  uint32_t lo = 0, hi = 0;
  __asm__ volatile("xgetbv" : "=a"(lo), "=d"(hi) : "c"(0));
  return (static_cast<uint64_t>(hi) << 32) | lo;
}

Bf16Support detect() {
  Bf16Support s;
  uint32_t eax = 0, ebx = 0, ecx = 0, edx = 0;
  const uint64_t x = xcr0();
  const bool avx512_os = (x & 0xE6) == 0xE6, amx_os = (x & (3ull << 17)) == (3ull << 17);
  if (__get_cpuid_count(7, 0, &eax, &ebx, &ecx, &edx)) {
    const bool avx512f = ebx & (1u << 16);
    s.amx_bf16 = amx_os && (edx & (1u << 22));
    const uint32_t max_sub = eax;
    if (max_sub >= 1 && __get_cpuid_count(7, 1, &eax, &ebx, &ecx, &edx))
      s.avx512_bf16 = avx512_os && avx512f && (eax & (1u << 5));
  }
  s.gemm = bf16_gemm_available();
  return s;
}

}  // namespace

const char* precision_name(Precision p) { return p == Precision::BF16Mixed ? "bf16-mixed" : "32"; }

std::string Bf16Support::missing() const {
  if (!avx512_bf16 && !amx_bf16) return "this processor has neither AVX512_BF16 nor AMX-BF16";
  if (!gemm) return "oneDNN's dnnl_gemm_bf16bf16f32 was not found in libdnnl.so.2";
  return "";
}

std::string Bf16Support::instructions() const {
  if (avx512_bf16 && amx_bf16) return "AMX-BF16 and AVX512_BF16";
  if (amx_bf16) return "AMX-BF16";
  if (avx512_bf16) return "AVX512_BF16";
  return "none";
}

const Bf16Support& bf16_support() {
  static const Bf16Support s = detect();
  return s;
}

PrecisionChoice choose_precision(const std::string& name, bool float64, const Bf16Support& support,
                                 const std::string& key) {
  const bool want_auto = name == "auto";
  const bool want_32 = name == "32" || name == "32-true" || name == "fp32" || name == "float32";
  const bool want_bf16 = name == "bf16-mixed" || name == "bf16";
  if (!want_auto && !want_32 && !want_bf16)
    fail_config(key, "unknown precision '" + name + "'; valid: auto, 32 (also 32-true, fp32, float32), "
                     "bf16-mixed (also bf16)");
  if (want_32) return {Precision::Float32, "precision 32: float32 products (" + key + ": " + name + ")"};
  if (float64) {
    if (want_bf16) fail_config(key, name + " cannot be combined with runtime.dtype float64 (set one of them)");
    return {Precision::Float32, "precision 32: runtime.dtype is float64, so no bf16 products (" + key + ": auto)"};
  }
  if (!support.usable()) {
    if (want_bf16)
      fail_config(key, name + " needs bf16 products in hardware, but " + support.missing() +
                           " (use 32, or auto to choose by machine)");
    return {Precision::Float32, "precision 32: float32 products, because " + support.missing() + " (" + key +
                                    ": auto; bf16 without it would be slower than float32)"};
  }
  return {Precision::BF16Mixed, "precision bf16-mixed: bf16 products with float32 accumulation, float32 weights, "
                                "optimiser state, norms, softmax and loss (" + key + ": " + name + "; this processor has " +
                                support.instructions() + ")"};
}

PrecisionChoice choose_precision(const config::Config& cfg) {
  return choose_precision(cfg.get_string("runtime.precision"), cfg.get_string("runtime.dtype") == "float64",
                          bf16_support());
}

Precision compute_precision() { return static_cast<Precision>(g_precision.load(std::memory_order_relaxed)); }

void set_compute_precision(Precision p) { g_precision.store(static_cast<int>(p), std::memory_order_relaxed); }

PrecisionScope::PrecisionScope(Precision p) : previous_(compute_precision()) { set_compute_precision(p); }
PrecisionScope::~PrecisionScope() { set_compute_precision(previous_); }

}  // namespace llanim::model
