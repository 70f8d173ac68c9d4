// What `llanim doctor` reports: LibTorch build, the BLAS library actually loaded, threads, and a
// measured matrix-product rate (the reference BLAS is ~15x slower than OpenBLAS, docs/platform.md).
#pragma once

#include <string>
#include <vector>

namespace llanim::sysinfo {

std::string torch_version();                 // e.g. "1.13.1"
// Real paths of loaded shared objects whose name contains "blas" or "lapack".
std::vector<std::string> loaded_blas_libraries();
// GFLOP/s of float32 torch::mm for (m x k) * (k x n), best of `reps` after one warm-up.
double measure_matmul_gflops(int64_t m, int64_t k, int64_t n, int reps = 5);
// Below this a BLAS is considered the reference implementation.
constexpr double kSlowBlasGflops = 20.0;

}  // namespace llanim::sysinfo
