// `llanim synth --out DIR`: writes a synthetic dyadic corpus in the GENEA 2023 layout (see
// data/synth/synth.h), so that the pipeline can be demonstrated and tested on any machine.
// Flags override the config's `synth.*` keys.
#include <chrono>
#include <cstdio>
#include <optional>

#include <torch/torch.h>

#include "apps/llanim/command.h"
#include "core/config/config.h"
#include "core/util/error.h"
#include "data/synth/synth.h"

namespace llanim::cli {
namespace {

struct SynthArgs {
  ConfigOptions config;
  std::string out;
  std::optional<int> clips, speakers;
  std::optional<double> seconds;
  std::optional<int64_t> seed;
  std::optional<double> genea_size;
  bool force = false;
};

// GENEA 2023's shape (docs/data.md "The GENEA-size corpus"): 372 / 41 / 70 clips, 56-567 s with a
// mean of 183 s, 17 speakers, 44.1 kHz audio; `fraction` scales the clip counts.
void set_genea_size(config::Config& cfg, double fraction) {
  if (!(fraction > 0.0 && fraction <= 1.0)) throw Error("--genea-size: the fraction must be in (0, 1], got " + std::to_string(fraction));
  const auto count = [&](int n) { return std::max<int64_t>(2, std::llround(n * fraction)); };
  cfg.set_int("synth.clips", count(372));
  cfg.set_int("synth.val_clips", count(41));
  cfg.set_int("synth.tst_clips", count(70));
  cfg.set_double("synth.seconds", 183.0);
  cfg.set("synth.seconds_range=[56.0, 567.0]");
  cfg.set_int("synth.speakers", 17);
  cfg.set_int("synth.sample_rate", 44100);
}

Registrar reg("synth", "Write a synthetic dyadic corpus in the GENEA 2023 layout", [](CLI::App& sub) {
  auto args = std::make_shared<SynthArgs>();
  sub.add_option("--out", args->out, "Output directory (must not exist or be empty)")->required();
  sub.add_option("--clips", args->clips, "Training clips (val and tst get a quarter each, at least 2)");
  sub.add_option("--seconds", args->seconds, "Length of each clip in seconds");
  sub.add_option("--speakers", args->speakers, "Number of distinct speakers");
  sub.add_option("--seed", args->seed, "Corpus seed (same seed, same bytes)");
  sub.add_flag("--force", args->force, "Replace an existing synthetic corpus at --out");
  sub.add_option("--genea-size", args->genea_size,
                 "GENEA 2023's shape: 372/41/70 clips of 56-567 s (mean 183), 17 speakers, 44.1 kHz; "
                 "--genea-size F scales the clip counts by F (e.g. 0.125)")
      ->expected(0, 1)
      ->default_str("1.0");
  add_config_options(sub, args->config);
  sub.callback([args] {
    auto cfg = args->config.resolve();
    if (args->genea_size) set_genea_size(cfg, *args->genea_size);
    if (args->clips) cfg.set_int("synth.clips", *args->clips);
    if (args->seconds) {
      char buf[64];
      std::snprintf(buf, sizeof buf, "synth.seconds=%.17g", *args->seconds);
      cfg.set(buf);
    }
    if (args->speakers) cfg.set_int("synth.speakers", *args->speakers);
    if (args->seed) cfg.set_int("synth.seed", *args->seed);
    auto opt = data::synth::options_from_config(cfg);
    opt.threads = std::max(1, torch::get_num_threads());
    const auto t0 = std::chrono::steady_clock::now();
    const auto sum = data::synth::write_corpus(args->out, opt, args->force);
    const double secs = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::printf("wrote %s: %d trn + %d val + %d tst clips of %s%.1f s, %d speakers, %d Hz, seed %llu: "
                "%d files, %.1f MB in %.1f s\n",
                args->out.c_str(), sum.clips[0], sum.clips[1], sum.clips[2],
                opt.seconds_max > opt.seconds_min ? "mean " : "", opt.seconds, opt.speakers, opt.sample_rate,
                static_cast<unsigned long long>(opt.seed), sum.files, sum.bytes / 1e6, secs);
  });
}, 20);

}  // namespace
}  // namespace llanim::cli
