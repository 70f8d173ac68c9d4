// `llanim train`: trains a gesture model from a YAML config into a run directory, or resumes one
// (train/training_run.h).
#include <cstdio>

#include <spdlog/fmt/fmt.h>

#include "apps/llanim/command.h"
#include "core/util/error.h"
#include "train/training_run.h"

namespace llanim::cli {
namespace {

struct TrainArgs {
  ConfigOptions config;
  std::string out, resume, cache;
  int64_t stop_after = 0, overfit = 0;
  bool quiet = false;
};

Registrar reg("train", "Train a gesture model (config -> run directory), or resume a run", [](CLI::App& sub) {
  auto args = std::make_shared<TrainArgs>();
  add_config_options(sub, args->config);
  sub.add_option("--out", args->out, "run directory to create (default: train.out)");
  sub.add_option("--resume", args->resume, "continue the run in this directory from its last checkpoint");
  sub.add_option("--cache", args->cache, "motion + feature cache (sets train.cache)");
  sub.add_option("--stop-after-steps", args->stop_after,
                 "checkpoint and stop after N optimiser steps (resume later with --resume)");
  sub.add_option("--overfit-clips", args->overfit,
                 "fit check: train and validate on the first N training clips only (sets train.overfit_clips)");
  sub.add_flag("--quiet", args->quiet, "no progress line");
  sub.callback([args] {
    train::TrainRequest req;
    req.progress = !args->quiet;
    if (args->stop_after > 0) req.stop_after_steps = args->stop_after;
    config::Config cfg;
    if (!args->resume.empty()) {
      if (!args->config.file.empty() || !args->out.empty())
        throw Error("--resume continues a run with its own config.yaml: do not combine it with --config or --out");
      req.run_dir = args->resume;
      req.resume = true;
      cfg = train::load_run_config(req.run_dir, args->config.overrides);
      if (!threads_from_command_line()) apply_threads(cfg.get_int("runtime.threads"));
    } else {
      cfg = args->config.resolve();
      if (!args->out.empty()) cfg.set_string("train.out", args->out);
      if (cfg.is_null("train.out")) throw Error("no run directory: give --out DIR (or set train.out)");
      req.run_dir = cfg.get_string("train.out");
    }
    if (!args->cache.empty()) cfg.set_string("train.cache", args->cache);
    if (args->overfit > 0) cfg.set_int("train.overfit_clips", args->overfit);
    const auto r = train::train(cfg, req);
    if (!r.main_rank) return;  // rank 0 reports for a data-parallel run
    std::printf("train: %s after %lld steps (epoch %lld), last loss %.5f%s, %.0f frames/s -> %s\n",
                r.finished ? "finished" : "stopped", (long long)r.global_step, (long long)r.epoch, r.last_loss,
                r.best_val ? (", best validation loss " + std::to_string(*r.best_val)).c_str() : "",
                r.frames_per_s, req.run_dir.string().c_str());
    if (cfg.get_int("train.overfit_clips") > 0 && r.val_loss && r.static_loss)
      std::printf("fit check: loss %.4f on the training clips = %.1f%% of a static mean pose's %.4f (rot %.4f vs %.4f)\n",
                  *r.val_loss, 100.0 * *r.val_loss / *r.static_loss, *r.static_loss, *r.val_rot, *r.static_rot);
    if (cfg.get_int("train.overfit_clips") > 0 && !r.movement_by_part.empty()) {
      // A model whose loss is low can still hold a body part still (docs/training.md "Fit check").
      const double min_movement = cfg.get_double("train.overfit_min_movement");
      if (!(min_movement >= 0)) fail_config("train.overfit_min_movement", "must be >= 0");
      std::string parts, still;
      for (const auto& [part, m] : r.movement_by_part) {
        parts += (parts.empty() ? "" : ", ") + part + " " + fmt::format("{:.2f}", m);
        if (m < min_movement) still += (still.empty() ? "" : ", ") + part;
      }
      std::printf("fit check: movement per body part (predicted / training motion): %s\n", parts.c_str());
      if (!still.empty())
        throw Error("fit check failed: " + still + " moved less than train.overfit_min_movement (" +
                    fmt::format("{:g}", min_movement) + ") of the training motion (" + parts + ") in " + req.run_dir.string());
    }
  });
}, 40);

}  // namespace
}  // namespace llanim::cli
