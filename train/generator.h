// Generation of `llanim generate`: a trained run turned into BVH for every clip of a split.
// Each clip is walked in windows of W frames with no overlap, the Transformer-XL memory carried
// from window to window (ceil(N / W) model calls per clip); clips are batched together (sorted by
// length so that a batch wastes few padded frames), both speakers' features condition the model.
// The prediction is de-normalised, smoothed with Savitzky-Golay (motion.smoothing: 9, 2),
// converted from 6D back to Euler angles in each joint's channel order, and written as BVH with
// the dataset's skeleton at the dataset's frame rate: <out>/<prefix>_main-agent.bvh, the
// dataset's own file name, so that `llanim evaluate` matches it with the real motion.
#pragma once

#include <filesystem>
#include <optional>
#include <string>

#include <torch/torch.h>

namespace llanim::model {
class GestureModel;
}

namespace llanim::train {

namespace fs = std::filesystem;

struct GenerateRequest {
  fs::path run_dir;
  std::string checkpoint = "best";          // best | last | a checkpoint directory or model.pt
  std::optional<fs::path> cache;            // feature + motion cache (default: the run's train.cache)
  std::string split = "tst";
  fs::path out_dir;
  int64_t batch_clips = 16;                 // clips generated together
  bool progress = true;
};

struct GenerateReport {
  int64_t clips = 0, frames = 0, model_calls = 0;
  double seconds = 0.0;
  std::string summary() const;
};

GenerateReport generate(const GenerateRequest& request);

}  // namespace llanim::train
