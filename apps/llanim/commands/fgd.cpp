// `llanim fgd`: the official GENEA 2023 FGD between two directories of BVH files (a simple
// command until `llanim evaluate` reports every metric).
#include <chrono>
#include <cstdio>

#include "apps/llanim/command.h"
#include "eval/fgd.h"

namespace llanim::cli {
namespace {

struct FgdOptions {
  std::string real, generated, checkpoint;
};

Registrar reg("fgd", "Official GENEA 2023 FGD between two directories of BVH files", [](CLI::App& sub) {
  auto opts = std::make_shared<FgdOptions>();
  sub.add_option("--real", opts->real, "Directory of real (ground-truth) .bvh files")->required();
  sub.add_option("--generated", opts->generated, "Directory of generated .bvh files")->required();
  sub.add_option("--checkpoint", opts->checkpoint,
                 "Official feature extractor (genea_challenge_2023 model_checkpoint_30.bin)")
      ->required();
  sub.callback([opts] {
    const auto start = std::chrono::steady_clock::now();
    const eval::FgdEvaluator fgd(opts->checkpoint);
    const auto real = eval::bvh_files_in(opts->real);
    const auto generated = eval::bvh_files_in(opts->generated);
    const auto r = fgd.compare_bvh(real, generated);
    const double seconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    std::printf("fgd            %.6f\n", r.fgd);
    std::printf("fgd_raw_space  %.6f\n", r.fgd_raw_space);
    std::printf("chunks         %lld real (%zu files), %lld generated (%zu files)\n",
                static_cast<long long>(r.chunks_real), real.size(),
                static_cast<long long>(r.chunks_generated), generated.size());
    std::printf("time           %.2f s\n", seconds);
  });
}, 60);

}  // namespace
}  // namespace llanim::cli
