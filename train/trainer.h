// One training step of the gesture model, as `llanim train`, `llanim bench train`, the sweep and
// the tests all run it: forward over a segment with the Transformer-XL memory carried from the
// previous one, the loss with the previous segment's seam frames, backward, the gradient average
// over data-parallel ranks, gradient-norm clipping and the AdamW update (FusedAdamW, tested equal
// to LibTorch's AdamW). Also validation over a stream iterator and checkpoints of everything the
// step carries (weights, optimiser, memory and seam). The run around it (data, schedule, logging,
// checkpoint policy) is train/training_run.h.
#pragma once

#include <filesystem>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include <torch/torch.h>

#include "core/model/gesture_model.h"
#include "core/util/error.h"
#include "train/checkpoint.h"
#include "train/loss.h"
#include "train/stream_iterator.h"

namespace llanim::config {
class Config;
}

namespace llanim::train {

namespace fs = std::filesystem;

class FusedAdamW;
class GradientAverager;
class ProcessGroup;

// train.select: `last` (the latest checkpoint), or the one with the lowest validation loss
// (`val_loss`) or loss term (`val_<term>`: rot, pos, root_pos, vel, root_vel, acc, kinetic).
struct CheckpointSelection {
  enum class Kind { Last, ValLoss, ValTerm };
  Kind kind = Kind::Last;
  std::string term;   // the loss term of ValTerm ("rot", ...)
  // Error naming train.select for another text.
  static CheckpointSelection parse(const std::string& text);
  bool is_last() const { return kind == Kind::Last; }
  std::string name() const;   // the config text
};

struct TrainOptions {
  int64_t batch = 32;            // train.batch: streams per step
  int64_t epochs = 1300;         // train.epochs
  int64_t max_steps = 0;         // train.max_steps: the run ends after this many optimiser steps in all (0 = train.epochs decide)
  double lr = 1e-5;              // train.lr
  double weight_decay = 0.01;    // train.weight_decay
  double beta1 = 0.9, beta2 = 0.999;  // train.betas
  double eps = 1e-8;             // train.eps
  double grad_clip = 0.0;        // train.grad_clip: max global L2 norm, 0 = off
  enum class Schedule { Constant, Cosine };  // train.schedule: constant | cosine (after warm-up)
  Schedule schedule = Schedule::Constant;
  int64_t warmup_steps = 0;      // train.warmup: linear warm-up steps from 0
  int64_t val_every = 10;        // train.val_every: validation loss every N epochs (0 = never)
  int64_t val_every_steps = 0;   // train.val_every_steps: also every N optimiser steps inside an epoch (0 = never)
  int64_t checkpoint_every = 10; // train.checkpoint_every: periodic checkpoint every N epochs
  int64_t keep_checkpoints = 3;  // train.keep_checkpoints: periodic checkpoints kept (best kept too)
  int64_t log_every = 10;        // train.log_every: metrics.jsonl line every N steps
  // train.select: what checkpoints/best points at (docs/training.md "Checkpoint selection").
  CheckpointSelection select;
  // train.overfit_clips (fit check, docs/training.md "Fit check"): train on the first N training
  // clips only and validate on the same clips, so that the validation terms say how well the
  // model fits them against a static mean pose (static_* in metrics.jsonl). 0 = off.
  int64_t overfit_clips = 0;
  bool shuffle = true;           // train.shuffle: a new clip order every epoch (false: the clips' order)
  bool drop_last_segment = false;  // train.last_segment: drop (true) | pad (stream_iterator.h)
  // train.clip_boundary (docs/method.md "Clip boundaries"): where a stream moves from one clip
  // to the next, `mask`: memory frames and the earlier frames of a segment from another clip are
  // masked, and no difference of the loss spans two clips; `zero` (the authors' train.py): at a
  // step whose first frame belongs to another clip than the previous step's first frame, that
  // stream's memory and seam target frames are set to zero, and nothing else is masked.
  enum class ClipBoundary { Mask, Zero };
  ClipBoundary clip_boundary = ClipBoundary::Mask;
  uint64_t seed = 1;             // runtime.seed
  static TrainOptions from_config(const config::Config& cfg);
  // Whether a run at `global_step` (optimiser steps done) and `epoch` (epochs done) has done
  // all it was configured for (train.epochs, train.max_steps).
  bool finished(int64_t epoch, int64_t global_step) const {
    return epoch >= epochs || (max_steps > 0 && global_step >= max_steps);
  }
  // Learning rate at optimiser step `step` (0-based) of `total_steps`.
  double lr_at(int64_t step, int64_t total_steps) const;
};

// A loss term or the gradient norm of a step is NaN or Inf; thrown before the weights change.
struct NonFiniteStep : Error {
  using Error::Error;
};

// Wall time of the parts of the last step, seconds.
struct StepTimes {
  double forward = 0, loss = 0, backward = 0, all_reduce = 0, optimizer = 0, total = 0;
};

struct StepResult {
  double loss = 0;                        // total, mean over ranks
  std::map<std::string, double> parts;    // every term, mean over ranks
  double grad_norm = 0;                   // global L2 norm before clipping
  double frames = 0;                      // valid frames of the step, all ranks
  StepTimes times;
};

struct ValResult {
  double loss = 0.0;
  std::map<std::string, double> parts;
  // The same terms for a static mean pose (the normalised prediction 0 = the training mean): the
  // level a model that does not move reaches, logged as static_* (docs/training.md "Fit check").
  double static_loss = 0.0;
  std::map<std::string, double> static_parts;
  // Per body part (core/motion/body_parts.h): the temporal std of the predicted pose dimensions
  // over the validation frames, summed over the part's dimensions that move in the targets,
  // over the targets' (1 = as much motion as the data, 0 = still; docs/training.md "Fit check").
  std::map<std::string, double> movement_by_part;
};

class Trainer {
 public:
  // `net` on `device` in `dtype`; the optimiser is built here from `options` (lr is set per step).
  Trainer(model::GestureModel net, GestureLoss loss, const TrainOptions& options, ProcessGroup& group,
          torch::Device device, torch::ScalarType dtype);
  ~Trainer();

  // One optimiser step on segment `b` (this rank's streams; moved to the device here) at learning
  // rate `lr`. Throws NonFiniteStep, with nothing changed, when a term or the gradient norm is not
  // finite. (In adaptive-thread mode the model's forward lets the thread count follow the free
  // cores first: core/model/thread_governor.h.)
  StepResult step(Batch& b, double lr);
  // Forgets the memory and seam frames (the streams restart at an epoch's start).
  void start_epoch();
  // Mean validation terms over one pass of `it` (eval mode, its own memory and seams); ranks take
  // their shards and the sums are all-reduced.
  ValResult validate(StreamIterator& it);

  // Writes a checkpoint of the weights, optimiser and `state` to `dir` (rank 0 writes; every
  // rank must call it, the memory is gathered). With `with_memory` the segment memory and seam
  // frames go with it, to resume mid-epoch.
  void save(const fs::path& dir, TrainingState state, bool with_memory);
  // Reads a checkpoint written by save(): weights, optimiser, and this rank's shard of the memory
  // and seam frames. Returns its state (extra tensors consumed).
  TrainingState restore(const fs::path& dir);
  // Every rank takes rank 0's parameters and buffers (call once, after restore if any).
  void broadcast_from_main();

  model::GestureModel& model() { return net_; }
  const GestureLoss& loss() const { return loss_; }
  int64_t memory_length() const { return memory_.length(); }
  // Streams of the segment memory (this process's share of train.batch); 0 when there is none.
  int64_t memory_streams() const { return memory_.hidden.empty() || !memory_.hidden[0].defined() ? 0 : memory_.hidden[0].size(0); }

  // The last frames of the previous segment (trainer.cpp).
  struct Seam;

 private:
  model::GestureModel net_;
  GestureLoss loss_;
  TrainOptions options_;
  ProcessGroup& group_;
  torch::Device device_;
  torch::ScalarType dtype_;
  std::vector<torch::Tensor> params_;
  std::unique_ptr<FusedAdamW> optimizer_;
  std::unique_ptr<GradientAverager> averager_;
  model::Memory memory_;
  std::unique_ptr<Seam> seam_;
  torch::Tensor first_clip_;   // (B,) clip id of each stream's first frame in the previous step (clip_boundary: zero)
};

}  // namespace llanim::train
