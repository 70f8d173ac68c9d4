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
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "data/genea.h"

namespace llanim::config {
class Config;
}
namespace llanim::model {
struct ModelConfig;
}
namespace llanim::motion {
struct Skeleton;
struct BvhMotion;
}
namespace llanim::train {
struct GenerationClip;  // train/training_data.h: one clip's features, both speakers
}

namespace llanim::infer {

namespace fs = std::filesystem;

struct GenerateRequest {
  fs::path run_dir;
  std::string checkpoint = "best";          // best | last | a checkpoint directory or model.pt
  std::optional<fs::path> cache;            // feature + motion cache (default: the run's train.cache)
  std::string split = data::kTestSplit;
  fs::path out_dir;
  int64_t batch_clips = 16;                 // clips generated together
  std::vector<std::string> overrides;       // "key=value" on top of the run's config (runtime.precision, ...)
  bool progress = true;
};

struct GenerateReport {
  int64_t clips = 0, frames = 0, model_calls = 0;
  double seconds = 0.0;
  std::string summary() const;
};

GenerateReport generate(const GenerateRequest& request);

using train::GenerationClip;

// The model side of generation, shared by `llanim generate` and `llanim animate`: a run's model,
// normaliser, skeleton and smoothing, loaded once.
class GestureGenerator {
 public:
  // Errors name the run directory (no checkpoint, no normaliser or skeleton) or the checkpoint.
  // `overrides` ("key=value") apply on top of the run's config; its runtime.precision is the
  // precision of the model's products (core/model/precision.h).
  GestureGenerator(const fs::path& run_dir, const std::string& checkpoint,
                   const std::vector<std::string>& overrides = {});
  const config::Config& config() const;
  const model::ModelConfig& model_config() const;
  const motion::Skeleton& skeleton() const;
  const fs::path& checkpoint() const;
  double fps() const;
  // The precision the model runs in, with the reason (runtime.precision of the run's config).
  const std::string& precision_reason() const;
  // Checks a clip's inputs against the run: speaker ids, feature sizes. `source` names the input
  // (the cache or the file) in the error.
  void check(const GenerationClip& clip, const std::string& audio_source, const std::string& text_source) const;
  // Motion of each clip of a batch: windows of W frames with the memory carried, ceil(max N / W)
  // model calls (added to *model_calls), de-normalised, smoothed, as BVH at the run's frame rate.
  std::vector<motion::BvhMotion> run(const std::vector<const GenerationClip*>& batch, int64_t* model_calls = nullptr) const;

 private:
  struct State;
  std::shared_ptr<State> s_;
};

}  // namespace llanim::infer
