// bf16 products through oneDNN and float32 <-> bf16 conversion (bf16_gemm.h).
#include "core/model/bf16_gemm.h"

#include <ATen/Parallel.h>
#include <dlfcn.h>

#include <chrono>
#include <cstring>
#include <string>

#include "core/util/error.h"

namespace llanim::model {

namespace {

// oneDNN 2.x, row-major: C (M x N) = alpha op(A) op(B) + beta C, A and B bf16, C float32.
using dnnl_gemm_bf16_fn = int (*)(char, char, int64_t, int64_t, int64_t, float, const uint16_t*, int64_t,
                                  const uint16_t*, int64_t, float, float*, int64_t);

dnnl_gemm_bf16_fn onednn_gemm_bf16() {
  static const dnnl_gemm_bf16_fn fn = [] {
    auto f = reinterpret_cast<dnnl_gemm_bf16_fn>(dlsym(RTLD_DEFAULT, "dnnl_gemm_bf16bf16f32"));
    if (!f) {
      // libtorch_cpu links libdnnl.so.2; a process that has not loaded it yet still can.
      if (void* h = dlopen("libdnnl.so.2", RTLD_NOW | RTLD_GLOBAL | RTLD_NOLOAD))
        f = reinterpret_cast<dnnl_gemm_bf16_fn>(dlsym(h, "dnnl_gemm_bf16bf16f32"));
    }
    return f;
  }();
  return fn;
}

// Round to nearest even on the bits; a NaN stays a (quiet) NaN. Written branch-free so that the
// loops below vectorise.
inline uint16_t bf16_bits(uint32_t u) {
  const uint32_t rounded = (u + 0x7FFFu + ((u >> 16) & 1u)) >> 16;
  const uint32_t nan = (u >> 16) | 0x40u;
  return static_cast<uint16_t>((u & 0x7FFFFFFFu) > 0x7F800000u ? nan : rounded);
}

__attribute__((target_clones("avx512f", "avx2", "default"))) void convert(const uint32_t* __restrict__ src,
                                                                          uint16_t* __restrict__ dst, int64_t n) {
  for (int64_t i = 0; i < n; ++i) dst[i] = bf16_bits(src[i]);
}

}  // namespace

bool bf16_gemm_available() { return onednn_gemm_bf16() != nullptr; }

void gemm_bf16(bool ta, bool tb, int64_t m, int64_t n, int64_t k, float alpha, const at::BFloat16* A, int64_t lda,
               const at::BFloat16* B, int64_t ldb, float beta, float* C, int64_t ldc) {
  if (m == 0 || n == 0) return;
  const auto fn = onednn_gemm_bf16();
  if (!fn) throw Error("bf16 products: oneDNN's dnnl_gemm_bf16bf16f32 was not found in libdnnl.so.2 "
                       "(set runtime.precision: 32)");
  if (k == 0) {   // oneDNN wants k > 0; C = beta C
    for (int64_t i = 0; i < m; ++i)
      for (int64_t j = 0; j < n; ++j) C[i * ldc + j] = beta == 0.0f ? 0.0f : beta * C[i * ldc + j];
    return;
  }
  const int status = fn(ta ? 'T' : 'N', tb ? 'T' : 'N', m, n, k, alpha, reinterpret_cast<const uint16_t*>(A), lda,
                        reinterpret_cast<const uint16_t*>(B), ldb, beta, C, ldc);
  if (status != 0)
    throw Error("bf16 products: dnnl_gemm_bf16bf16f32 failed with status " + std::to_string(status) + " (" +
                std::to_string(m) + " x " + std::to_string(n) + " x " + std::to_string(k) + ")");
}

void to_bf16(const float* src, at::BFloat16* dst, int64_t n) {
  convert(reinterpret_cast<const uint32_t*>(src), reinterpret_cast<uint16_t*>(dst), n);
}

void to_bf16_rows(const float* src, int64_t ld, int64_t n, int64_t cols, at::BFloat16* dst) {
  if (ld == cols) return to_bf16(src, dst, n * cols);
  for (int64_t i = 0; i < n; ++i) to_bf16(src + i * ld, dst + i * cols, cols);
}

torch::Tensor to_bf16(const torch::Tensor& x_in) {
  if (x_in.scalar_type() == torch::kBFloat16) return x_in.contiguous();
  if (x_in.scalar_type() != torch::kFloat32 || !x_in.device().is_cpu())
    throw Error("to_bf16: expected a float32 CPU tensor, got " + std::string(c10::toString(x_in.scalar_type())));
  const auto x = x_in.contiguous();
  auto y = torch::empty(x.sizes(), x.options().dtype(torch::kBFloat16));
  const float* s = x.data_ptr<float>();
  at::BFloat16* d = y.data_ptr<at::BFloat16>();
  at::parallel_for(0, x.numel(), 1 << 16, [&](int64_t b, int64_t e) { to_bf16(s + b, d + b, e - b); });
  return y;
}

namespace {

template <typename F>
double best_gflops(int64_t m, int64_t k, int64_t n, int reps, F&& run) {
  run();   // warm-up: thread pool, oneDNN's kernel generation
  double best = 1e30;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    run();
    best = std::min(best, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  }
  return 2.0 * static_cast<double>(m) * static_cast<double>(k) * static_cast<double>(n) / best / 1e9;
}

}  // namespace

double measure_bf16_gemm_gflops(int64_t m, int64_t k, int64_t n, int reps) {
  torch::NoGradGuard no_grad;
  const auto a = to_bf16(torch::randn({m, k}));
  const auto b = to_bf16(torch::randn({k, n}));
  auto c = torch::empty({m, n});
  return best_gflops(m, k, n, reps, [&] {
    gemm_bf16(false, false, m, n, k, 1.0f, a.data_ptr<at::BFloat16>(), k, b.data_ptr<at::BFloat16>(), n, 0.0f,
              c.data_ptr<float>(), n);
  });
}

double measure_torch_bf16_mm_gflops(int64_t m, int64_t k, int64_t n, int reps) {
  torch::NoGradGuard no_grad;
  const auto a = torch::randn({m, k}).to(torch::kBFloat16);
  const auto b = torch::randn({k, n}).to(torch::kBFloat16);
  torch::Tensor c;
  return best_gflops(m, k, n, reps, [&] { c = torch::mm(a, b); });
}

}  // namespace llanim::model
