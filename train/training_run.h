// A training run of `llanim train`: the run directory, the data, the epochs of train::Trainer
// steps (train/trainer.h) over the stream iterator's segments with the learning-rate schedule,
// validation every N epochs, train.log, metrics.jsonl, atomic checkpoints, and exact resume
// (weights, optimiser, RNG, iterator position and the segment memory are all restored, so a
// resumed run ends with the same weights bit for bit).
//
// Run directory:
//   config.yaml      the resolved config, feature dims filled in from the caches (a resume reads it)
//   normalizer.*     the pose normaliser of the training cache; skeleton.bvh: its skeleton header
//   train.log        the log of every invocation
//   metrics.jsonl    one JSON object per logged step: {"step","epoch","loss","rot",...,"lr",
//                    "grad_norm","frames_per_s"}; validation lines {"step","epoch","val_loss",...}
//   checkpoints/     see train/checkpoint.h; plus memory.pt when saved mid-epoch
// A run is started once checkpoints/last exists. Every option is checked before anything is
// written; a run that fails or is killed before its first checkpoint leaves a directory that both
// a rerun with the same --out and `--resume` accept: either starts the run again (removing only
// the files listed in kRunStartFiles, training_run.cpp).
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "train/trainer.h"

namespace llanim::train {

namespace fs = std::filesystem;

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
  // The last validation's movement per body part (ValResult::movement_by_part, train/trainer.h).
  std::map<std::string, double> movement_by_part;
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
