// `llanim doctor`: checks the machine before a long run: LibTorch version, BLAS in use, thread
// count, measured float32 and bf16 matrix-product rates with a loud warning for the reference
// BLAS, the precision runtime.precision: auto gives on this machine (core/model/precision.h), and
// whether the speech models of `align` / `transcribe` (docs/speech.md) are installed.
#include <cstdio>

#include "apps/llanim/command.h"
#include "core/model/bf16_gemm.h"
#include "core/model/precision.h"
#include "core/model/thread_governor.h"
#include "core/util/system_info.h"
#include "data/speech/speech.h"
#include "data/speech/synthetic_speech.h"

namespace llanim::cli {
namespace {

Registrar reg("doctor", "Report LibTorch, BLAS, threads, measured float32 and bf16 GFLOP/s and the precision", [](CLI::App& sub) {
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
    const auto& bf16 = model::bf16_support();
    std::printf("bf16         instructions: %s; oneDNN dnnl_gemm_bf16bf16f32: %s\n", bf16.instructions().c_str(),
                bf16.gemm ? "found" : "missing");
    if (bf16.gemm) {
      const double mixed = model::measure_bf16_gemm_gflops(720, 1024, 4096);
      const double torch_bf16 = model::measure_torch_bf16_mm_gflops(720, 1024, 4096);
      std::printf("matmul bf16  %.1f GFLOP/s = %.2fx float32 (bf16 operands, float32 sums and result: the path of "
                  "bf16-mixed); LibTorch's bf16 torch::mm %.1f GFLOP/s\n",
                  mixed, mixed / gflops, torch_bf16);
    }
    std::printf("precision    %s\n", model::choose_precision("auto", false, bf16).reason.c_str());
    // The defaults of the speech: section (a config may name other models).
    const data::speech::SpeechOptions speech;
    const bool models = std::filesystem::is_directory(speech.acoustic_model) &&
                        std::filesystem::is_regular_file(speech.dictionary) &&
                        std::filesystem::is_regular_file(speech.language_model);
    std::printf("speech       pocketsphinx en-us models: %s; espeak-ng (speech tests, bench align): %s\n",
                models ? "installed" : "missing (apt-get install pocketsphinx-en-us)",
                data::speech::espeak_available() ? "installed" : "missing");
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
