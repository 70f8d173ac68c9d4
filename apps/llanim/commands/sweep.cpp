// `llanim sweep`: the paper's ablation as one command (sweep/sweep.h does the work): every
// variant (and seed) of the config's `sweep:` section trained, generated and evaluated, and the
// comparison written in the form of the paper's Table 1 (sweep.out/table.{md,csv,tex}).
//
// A sweep file is an ordinary config (`inherit:` a base such as llanimation_base.yaml) plus a
// `sweep:` section.
#include <cstdio>

#include "apps/llanim/command.h"
#include "core/util/error.h"
#include "eval/sweep_table.h"
#include "sweep/sweep.h"

namespace llanim::cli {
namespace {

struct SweepArgs {
  ConfigOptions config;
  std::string out;
  bool quiet = false;
};

Registrar reg("sweep", "Train, generate and evaluate every variant of an ablation (the paper's Table 1)",
              [](CLI::App& sub) {
  auto args = std::make_shared<SweepArgs>();
  add_config_options(sub, args->config);
  sub.add_option("--out", args->out, "sweep directory (default: sweep.out)");
  sub.add_flag("--quiet", args->quiet, "no progress lines");
  sub.callback([args] {
    sweep::SweepRequest req;
    req.config = args->config.resolve();
    if (!args->out.empty()) req.config.set_string("sweep.out", args->out);
    req.progress = !args->quiet;
    const sweep::SweepResult r = sweep::run_sweep(req);
    if (!r.table) {
      std::printf("sweep: %zu runs trained and generated -> %s\n", r.runs.size(), r.plan.out.string().c_str());
      return;
    }
    std::printf("%s\nsweep: table written to %s/table.{md,csv,tex}\n", eval::sweep_table_markdown(*r.table).c_str(),
                r.plan.out.string().c_str());
  });
}, 45);

}  // namespace
}  // namespace llanim::cli
