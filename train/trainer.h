// The training loop of `llanim train`: AdamW over the stream iterator's segments with
// Transformer-XL memory carried between segments, learning-rate schedule, gradient clipping,
// validation every N epochs, a run directory with the resolved config, train.log, metrics.jsonl
// and atomic checkpoints, and exact resume (weights, optimiser, RNG, iterator position and the
// segment memory are all restored, so a resumed run ends with the same weights bit for bit).
//
// Run directory:
//   config.yaml      the resolved config, feature dims filled in from the caches (a resume reads it)
//   normalizer.*     the pose normaliser of the training cache; skeleton.bvh: its skeleton header
//   train.log        the log of every invocation
//   metrics.jsonl    one JSON object per logged step: {"step","epoch","loss","rot",...,"lr",
//                    "grad_norm","frames_per_s"}; validation lines {"step","epoch","val_loss",...}
//   checkpoints/     see train/checkpoint.h; plus memory.pt when saved mid-epoch
#pragma once

#include <filesystem>
#include <optional>
#include <string>

namespace llanim::config {
class Config;
}

namespace llanim::train {

namespace fs = std::filesystem;

struct TrainOptions {
  int64_t batch = 32;            // train.batch: streams per step
  int64_t epochs = 1300;         // train.epochs
  double lr = 1e-5;              // train.lr
  double weight_decay = 0.01;    // train.weight_decay
  double beta1 = 0.9, beta2 = 0.999;  // train.betas
  double eps = 1e-8;             // train.eps
  double grad_clip = 0.0;        // train.grad_clip: max global L2 norm, 0 = off
  std::string schedule = "constant";  // train.schedule: constant | cosine (after warm-up)
  int64_t warmup_steps = 0;      // train.warmup: linear warm-up steps from 0
  int64_t val_every = 10;        // train.val_every: validation loss every N epochs (0 = never)
  int64_t checkpoint_every = 10; // train.checkpoint_every: periodic checkpoint every N epochs
  int64_t keep_checkpoints = 3;  // train.keep_checkpoints: periodic checkpoints kept (best kept too)
  int64_t log_every = 10;        // train.log_every: metrics.jsonl line every N steps
  // train.select: what checkpoints/best points at: "last" (the latest checkpoint) or the one with
  // the lowest validation "val_loss" / "val_<term>" (docs/training.md "Checkpoint selection").
  std::string select = "last";
  // train.overfit_clips (fit check, docs/training.md "Fit check"): train on the first N training
  // clips only and validate on the same clips, so that the validation terms say how well the
  // model fits them against a static mean pose (static_* in metrics.jsonl). 0 = off.
  int64_t overfit_clips = 0;
  uint64_t seed = 1;             // runtime.seed
  static TrainOptions from_config(const config::Config& cfg);
  // Learning rate at optimiser step `step` (0-based) of `total_steps`.
  double lr_at(int64_t step, int64_t total_steps) const;
};

struct TrainRequest {
  fs::path run_dir;
  bool resume = false;
  // Stop (with a checkpoint) after this many optimiser steps of this invocation: an interruption
  // on purpose, used by the resume test and for time-boxed jobs.
  std::optional<int64_t> stop_after_steps;
  bool progress = true;          // progress line on stderr
};

struct TrainReport {
  int64_t global_step = 0, epoch = 0;
  double last_loss = 0.0;
  std::optional<double> best_val;
  // The last validation: total and rot of the model, and of a static mean pose on the same frames.
  std::optional<double> val_loss, val_rot, static_loss, static_rot;
  double seconds = 0.0, frames_per_s = 0.0;
  bool finished = false;         // all epochs done
  bool main_rank = true;         // rank 0 of a data-parallel run (or the only process)
};

// New run: `cfg` is resolved and saved as run_dir/config.yaml (run_dir must not hold a run yet).
// Resume: `cfg` must be the run's own config (see load_run_config) and run_dir/checkpoints/last
// must exist.
TrainReport train(config::Config cfg, const TrainRequest& request);

// The config saved in a run directory, with optional overrides ("a.b=v").
config::Config load_run_config(const fs::path& run_dir, const std::vector<std::string>& overrides = {});

}  // namespace llanim::train
