// `llanim prepare`: builds or updates the motion cache of a GENEA 2023 corpus (data/motion_cache.h):
// pose vectors, world positions and word tables per track, and the fitted pose normaliser.
#include <cstdio>

#include "apps/llanim/command.h"
#include "data/motion_cache.h"

namespace llanim::cli {
namespace {

struct PrepareArgs {
  std::string data, out;
  ConfigOptions config;
};

Registrar reg("prepare", "Parse a GENEA corpus into the motion cache (poses, positions, words, normaliser)",
              [](CLI::App& sub) {
                auto args = std::make_shared<PrepareArgs>();
                sub.add_option("--data", args->data, "GENEA 2023 layout root with trn/ val/ tst/ (default: data.root)");
                sub.add_option("--out", args->out, "cache directory (default: prepare.out)");
                add_config_options(sub, args->config);
                sub.callback([args] {
                  auto cfg = args->config.resolve();
                  // The command line wins over the config; the saved config records what was used.
                  if (!args->data.empty()) cfg.set_string("data.root", args->data);
                  if (!args->out.empty()) cfg.set_string("prepare.out", args->out);
                  const auto options = data::PrepareOptions::from_config(cfg);
                  const auto report = data::prepare_cache(options, &cfg);
                  std::printf("prepare: %s -> %s\n", report.summary().c_str(), options.cache_dir.string().c_str());
                });
              },
              20);

}  // namespace
}  // namespace llanim::cli
