// `llanim generate`: BVH motion for every clip of a split from a trained run (infer/generator.h).
#include <cstdio>

#include "apps/llanim/command.h"
#include "infer/generator.h"

namespace llanim::cli {
namespace {

struct GenerateArgs {
  std::string run, checkpoint = "best", data, split = data::kTestSplit, out;
  int64_t batch = 16;
  std::vector<std::string> overrides;
  bool quiet = false;
};

Registrar reg("generate", "Generate BVH motion for a split with a trained run", [](CLI::App& sub) {
  auto args = std::make_shared<GenerateArgs>();
  sub.add_option("--run", args->run, "run directory written by `llanim train`")->required();
  sub.add_option("--checkpoint", args->checkpoint, "best, last, or a checkpoint directory / model.pt")
      ->capture_default_str();
  sub.add_option("--data", args->data,
                 "cache with the split's motion and features (prepare + embed-*; default: the run's train.cache)");
  sub.add_option("--split", args->split, "trn, val or tst")->capture_default_str();
  sub.add_option("--out", args->out, "output directory for <prefix>_main-agent.bvh files")->required();
  sub.add_option("--batch", args->batch, "clips generated together")->capture_default_str();
  sub.add_option("--set", args->overrides, "override a key of the run's config, e.g. --set runtime.precision=32")
      ->type_name("KEY=VALUE");
  sub.add_flag("--quiet", args->quiet, "no progress lines");
  sub.callback([args] {
    infer::GenerateRequest req;
    req.run_dir = args->run;
    req.checkpoint = args->checkpoint;
    if (!args->data.empty()) req.cache = args->data;
    req.split = args->split;
    req.out_dir = args->out;
    req.batch_clips = args->batch;
    req.overrides = args->overrides;
    req.progress = !args->quiet;
    const auto r = infer::generate(req);
    std::printf("generate: %s -> %s\n", r.summary().c_str(), req.out_dir.string().c_str());
  });
}, 41);

}  // namespace
}  // namespace llanim::cli
