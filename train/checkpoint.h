// Training checkpoints: one directory per checkpoint, written under a temporary name and renamed,
// so a crash never leaves a half-written checkpoint where a resume would find it.
//
//   <run>/checkpoints/step-<global step, 8 digits>/
//       model.pt      the weights: a dict {parameter or buffer name: tensor} written with
//                     torch::pickle_save, readable in Python with `torch.load(path)`; the names
//                     are the model's named_parameters()/named_buffers() (core/model)
//       optimizer.pt  AdamW state (torch::save archive; LibTorch only)
//       rng.pt        LibTorch's default CPU generator state (dropout), torch::save archive
//       extra.pt      optional further named tensors (TrainingState::extra), torch::save archive
//       state.json    {"epoch", "step" (iterator position of the next batch), "global_step",
//                      "best_val", "val", "config_hash", "world_size" (processes that trained it)}
//   <run>/checkpoints/last, best   one line each: the directory name of the latest checkpoint
//                                  and of the one with the lowest validation loss
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>

#include <torch/torch.h>

namespace llanim::train {

namespace fs = std::filesystem;

struct TrainingState {
  int64_t epoch = 0;         // iterator position of the next batch
  int64_t step = 0;
  int64_t global_step = 0;   // optimiser steps taken
  double best_val = std::numeric_limits<double>::infinity();
  std::optional<double> val; // validation loss at this checkpoint, when measured
  std::string config_hash;   // hash of the resolved config the run was started with
  int64_t world_size = 1;    // data-parallel processes (train/distributed.h); a resume must use as many
  // Further named tensors saved with the checkpoint in extra.pt (the trainer keeps the segment
  // memory there when it checkpoints mid-epoch).
  std::map<std::string, torch::Tensor> extra;
};

// Named tensors of a module (parameters, then buffers), detached CPU tensors.
std::map<std::string, torch::Tensor> named_state(const torch::nn::Module& module);

// Writes `<dir>` atomically. `optimizer` may be null (weights-only export).
void save_checkpoint(const fs::path& dir, const torch::nn::Module& module,
                     const torch::optim::Optimizer* optimizer, const TrainingState& state);

// Reads a checkpoint directory into `module` (every name must match in name and shape) and
// `optimizer` (when given). Errors name the file: missing, truncated or foreign.
TrainingState load_checkpoint(const fs::path& dir, torch::nn::Module& module,
                              torch::optim::Optimizer* optimizer);
// The checkpoint's state.json alone (no tensors): where the run was and its validation record.
// Errors name the file (missing, malformed JSON, a missing or mistyped field).
TrainingState read_training_state(const fs::path& dir);

// The weights file alone: {name: tensor}. Accepts a checkpoint directory or its model.pt.
std::map<std::string, torch::Tensor> load_weights(const fs::path& path);
// Copies weights into a module; error naming `source` on a missing, extra or misshapen tensor.
void assign_weights(torch::nn::Module& module, const std::map<std::string, torch::Tensor>& weights,
                    const std::string& source);

// Resolves `best`, `last` or a path (checkpoint directory or model.pt) inside/outside `run_dir`.
fs::path resolve_checkpoint(const fs::path& run_dir, const std::string& which);
// Updates the `last`/`best` pointer file of a run atomically.
void set_checkpoint_pointer(const fs::path& run_dir, const std::string& which, const fs::path& dir);

}  // namespace llanim::train
