// bfloat16 matrix products with float32 accumulation and output, and float32 <-> bf16 conversion,
// for the mixed-precision paths (precision.h). The products go to oneDNN's
// dnnl_gemm_bf16bf16f32 (libdnnl.so.2, loaded by libtorch_cpu; found at run time like the attention
// kernel's dnnl_sgemm): C = alpha op(A) op(B) + beta C with bf16 A and B and float32 C, so a
// product is rounded only in its inputs, never in its sums or its result. Called outside a
// parallel region it uses the OpenMP threads LibTorch set; inside one (the attention kernel's
// tasks) it runs on the calling thread.
#pragma once

#include <cstdint>

#include <torch/torch.h>

namespace llanim::model {

// Whether dnnl_gemm_bf16bf16f32 was found.
bool bf16_gemm_available();

// Row-major C (m x n, ldc) = alpha op(A) op(B) + beta C; op(A) is m x k, op(B) k x n; A and B
// row-major with leading dimensions lda, ldb (ta: A is stored k x m, tb: B is stored n x k).
// Throws Error when oneDNN's routine is missing or fails.
void gemm_bf16(bool ta, bool tb, int64_t m, int64_t n, int64_t k, float alpha, const at::BFloat16* A, int64_t lda,
               const at::BFloat16* B, int64_t ldb, float beta, float* C, int64_t ldc);

// dst[i] = bf16(src[i]), rounded to nearest even (NaN stays NaN), on the calling thread.
void to_bf16(const float* src, at::BFloat16* dst, int64_t n);
// n rows of `cols` values at stride `ld` (>= cols) into a packed (n, cols) buffer.
void to_bf16_rows(const float* src, int64_t ld, int64_t n, int64_t cols, at::BFloat16* dst);
// A float32 tensor of any shape -> bf16, same shape, contiguous (on LibTorch's threads). A bf16
// tensor is returned as is (contiguous).
torch::Tensor to_bf16(const torch::Tensor& x);

// GFLOP/s of the mixed product (m x k) * (k x n) through gemm_bf16, the best of `reps` after one
// warm-up, on all of LibTorch's threads: the bf16 roofline of the benchmarks and `doctor`.
double measure_bf16_gemm_gflops(int64_t m, int64_t k, int64_t n, int reps = 5);
// The same shape through LibTorch's own bf16 torch::mm (oneDNN's matmul, bf16 output), for
// comparison in `doctor`.
double measure_torch_bf16_mm_gflops(int64_t m, int64_t k, int64_t n, int reps = 5);

}  // namespace llanim::model
