// `llanim doctor`: checks the machine before a long run: LibTorch version, BLAS in use, thread
// count and a measured matrix-product rate, with a loud warning for the reference BLAS.
#include <cstdio>

#include "apps/llanim/command.h"
#include "core/model/thread_governor.h"
#include "core/util/system_info.h"

namespace llanim::cli {
namespace {

Registrar reg("doctor", "Report LibTorch, BLAS, threads and measured GFLOP/s", [](CLI::App& sub) {
  sub.callback([] {
    std::printf("LibTorch     %s\n", sysinfo::torch_version().c_str());
    const auto blas = sysinfo::loaded_blas_libraries();
    if (blas.empty()) std::printf("BLAS         (none loaded)\n");
    for (size_t i = 0; i < blas.size(); ++i)
      std::printf("%s %s\n", i == 0 ? "BLAS        " : "            ", blas[i].c_str());
    std::printf("threads      %d (intra-op; %s), %d (inter-op)\n", torch::get_num_threads(),
                model::adaptive_threads() ? "runtime.threads 0: the cores other processes left free at start"
                                          : "fixed by --threads",
                torch::get_num_interop_threads());
    const double gflops = sysinfo::measure_matmul_gflops(720, 1024, 4096);
    std::printf("matmul       %.1f GFLOP/s (float32, 720x1024 * 1024x4096)\n", gflops);
    if (gflops < sysinfo::kSlowBlasGflops) {
      std::printf(
          "\n"
          "!!! WARNING: matrix products run at %.1f GFLOP/s, below %.0f GFLOP/s.\n"
          "!!! LibTorch is probably using the reference BLAS. Install the OpenMP OpenBLAS:\n"
          "!!!   sudo apt-get install libopenblas0-openmp   (or run scripts/setup.sh)\n"
          "!!! Training and feature extraction will be about 15x slower otherwise.\n",
          gflops, sysinfo::kSlowBlasGflops);
    }
  });
}, 1);

}  // namespace
}  // namespace llanim::cli
