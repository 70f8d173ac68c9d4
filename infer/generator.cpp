// Generation of BVH from a trained run (see generator.h).
#include "infer/generator.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <optional>

#include <spdlog/spdlog.h>

#include "core/config/config.h"
#include "core/model/cpu_runtime.h"
#include "core/model/gesture_model.h"
#include "core/model/precision.h"
#include "core/motion/bvh.h"
#include "core/motion/normalizer.h"
#include "core/motion/pose.h"
#include "core/motion/savitzky_golay.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/genea.h"
#include "train/checkpoint.h"
#include "train/training_run.h"
#include "train/training_data.h"

namespace llanim::infer {

// The run directory, its checkpoints and its data sources are the training module's formats.
using train::assign_weights;
using train::audio_frames;
using train::DataSources;
using train::load_generation_clips;
using train::load_run_config;
using train::load_run_standardisation;
using train::load_weights;
using train::locate_run_caches;
using train::resolve_checkpoint;
using train::SpeakerTrack;
using train::text_frames;

std::string GenerateReport::summary() const {
  char buf[200];
  std::snprintf(buf, sizeof buf, "%lld clips, %lld frames, %lld model calls in %.2f s (%.0f frames/s)",
                (long long)clips, (long long)frames, (long long)model_calls, seconds,
                frames / std::max(seconds, 1e-9));
  return buf;
}

namespace {

// Stacks frames [lo, hi) of one feature of every clip in `batch` into (B, hi - lo, D).
template <class F>
torch::Tensor stack_rows(const std::vector<const GenerationClip*>& batch, F&& rows) {
  std::vector<torch::Tensor> parts;
  for (const GenerationClip* c : batch) parts.push_back(rows(*c));
  return torch::stack(parts);
}

}  // namespace

struct GestureGenerator::State {
  config::Config cfg;
  model::ModelConfig mcfg;
  motion::Normalizer normalizer;
  motion::Skeleton skeleton;
  fs::path checkpoint;
  model::GestureModel net{nullptr};
  std::optional<motion::SavitzkyGolay> smooth;
  double fps = 30.0;
  model::PrecisionChoice precision;
};

GestureGenerator::GestureGenerator(const fs::path& run_dir, const std::string& checkpoint,
                                   const std::vector<std::string>& overrides)
    : s_(std::make_shared<State>()) {
  s_->cfg = load_run_config(run_dir, overrides);
  model::tune_cpu_runtime(model::CpuRuntimeOptions::from_config(s_->cfg));
  s_->precision = model::choose_precision(s_->cfg);
  s_->mcfg = model::ModelConfig::from_config(s_->cfg);
  s_->checkpoint = resolve_checkpoint(run_dir, checkpoint);
  s_->normalizer = motion::Normalizer::load(run_dir / "normalizer");
  s_->skeleton = motion::read_bvh_skeleton(run_dir / "skeleton.bvh");
  s_->net = model::GestureModel(s_->mcfg);
  assign_weights(*s_->net, load_weights(s_->checkpoint), s_->checkpoint.string());
  s_->net->eval();
  s_->smooth.emplace(static_cast<int>(s_->cfg.get_int("motion.smoothing.window")),
                     static_cast<int>(s_->cfg.get_int("motion.smoothing.order")));
  s_->fps = s_->cfg.get_double("data.fps");
}

const config::Config& GestureGenerator::config() const { return s_->cfg; }
const model::ModelConfig& GestureGenerator::model_config() const { return s_->mcfg; }
const motion::Skeleton& GestureGenerator::skeleton() const { return s_->skeleton; }
const fs::path& GestureGenerator::checkpoint() const { return s_->checkpoint; }
double GestureGenerator::fps() const { return s_->fps; }
const std::string& GestureGenerator::precision_reason() const { return s_->precision.reason; }

void GestureGenerator::check(const GenerationClip& c, const std::string& audio_source,
                             const std::string& text_source) const {
  const model::ModelConfig& mcfg = s_->mcfg;
  for (const SpeakerTrack* t : {&c.main, &c.interlocutor}) {
    if (t->speaker < 0 || t->speaker >= mcfg.n_speakers)
      throw Error(c.prefix + ": speaker id " + std::to_string(t->speaker) + " is outside the run's " +
                  std::to_string(mcfg.n_speakers) + " speakers");
    if (mcfg.uses_audio() && t->audio.cols() != mcfg.audio_dim)
      throw Error(audio_source + ": " + std::to_string(t->audio.cols()) +
                  "-d audio features, the run was trained on " + std::to_string(mcfg.audio_dim));
    if (mcfg.uses_text() && t->text_words.cols() != mcfg.text_dim)
      throw Error(text_source + ": " + std::to_string(t->text_words.cols()) +
                  "-d text features, the run was trained on " + std::to_string(mcfg.text_dim));
  }
}

std::vector<motion::BvhMotion> GestureGenerator::run(const std::vector<const GenerationClip*>& batch,
                                                     int64_t* model_calls) const {
  const model::ModelConfig& mcfg = s_->mcfg;
  torch::NoGradGuard no_grad;
  const model::PrecisionScope precision(s_->precision.precision);
  const int64_t W = mcfg.seg_len;
  const int64_t B = static_cast<int64_t>(batch.size());
  int64_t n_max = 0;
  for (const GenerationClip* c : batch) n_max = std::max(n_max, c->frames);
  const int64_t windows = (n_max + W - 1) / W;
  // Each row is its own clip; frames past a clip's end are padding, never attended by its real
  // frames (causal mask).
  const torch::Tensor clip_ids = torch::arange(B, torch::kInt64).unsqueeze(1).expand({B, W}).contiguous();
  model::Memory mem;
  std::vector<torch::Tensor> outputs;
  for (int64_t w = 0; w < windows; ++w) {
    const int64_t lo = w * W, hi = lo + W;
    auto speaker_inputs = [&](bool main) {
      model::SpeakerInputs in;
      auto pick = [&](const GenerationClip& c) -> const SpeakerTrack& { return main ? c.main : c.interlocutor; };
      if (mcfg.uses_audio())
        in.audio = stack_rows(batch, [&](const GenerationClip& c) { return audio_frames(pick(c), lo, hi); });
      if (mcfg.uses_text())
        in.text = stack_rows(batch, [&](const GenerationClip& c) { return text_frames(pick(c), lo, hi); });
      std::vector<int64_t> ids;
      for (const GenerationClip* c : batch) ids.push_back(pick(*c).speaker);
      in.speaker = torch::tensor(ids, torch::kInt64).unsqueeze(1).expand({B, W}).contiguous();
      return in;
    };
    auto out = s_->net->forward(speaker_inputs(true), speaker_inputs(false), clip_ids, mem);
    mem = out.memory;
    outputs.push_back(out.pose);
    if (model_calls) ++*model_calls;
  }
  const torch::Tensor pred = torch::cat(outputs, 1);  // (B, windows * W, P)
  std::vector<motion::BvhMotion> motions;
  for (int64_t b = 0; b < B; ++b) {
    const GenerationClip& c = *batch[static_cast<size_t>(b)];
    torch::Tensor pose = s_->normalizer.denormalize(pred[b].slice(0, 0, c.frames).to(torch::kFloat64));
    pose = (*s_->smooth)(pose);
    motions.push_back(motion::pose_to_bvh(pose.to(torch::kFloat32), s_->skeleton, 1.0 / s_->fps));
  }
  return motions;
}

GenerateReport generate(const GenerateRequest& req) {
  const auto t0 = std::chrono::steady_clock::now();
  const GestureGenerator gen(req.run_dir, req.checkpoint, req.overrides);
  if (req.progress) spdlog::info("{}", gen.precision_reason());
  DataSources sources =
      DataSources::from_config(gen.config(), gen.model_config().uses_audio(), gen.model_config().uses_text());
  if (req.cache) {
    sources.motion_cache = *req.cache;
    sources.audio_cache = *req.cache;
    sources.text_cache = *req.cache;
  } else {
    locate_run_caches(sources, req.run_dir, /*need_motion=*/true);
  }
  load_run_standardisation(sources, gen.config(), req.run_dir);
  std::vector<GenerationClip> clips = load_generation_clips(sources, req.split);
  for (const auto& c : clips) gen.check(c, sources.audio_cache.string(), sources.text_cache.string());

  // Longest first, so that each batch holds clips of similar length.
  std::vector<const GenerationClip*> order;
  for (const auto& c : clips) order.push_back(&c);
  std::stable_sort(order.begin(), order.end(),
                   [](const GenerationClip* a, const GenerationClip* b) { return a->frames > b->frames; });
  fs::create_directories(req.out_dir);
  GenerateReport report;
  const int64_t per_batch = std::max<int64_t>(1, req.batch_clips);
  for (size_t first = 0; first < order.size(); first += per_batch) {
    const std::vector<const GenerationClip*> batch(order.begin() + first,
                                                   order.begin() + std::min(order.size(), first + per_batch));
    const auto motions = gen.run(batch, &report.model_calls);
    for (size_t b = 0; b < batch.size(); ++b) {
      motion::write_bvh(req.out_dir / data::clip_file_name(batch[b]->prefix, data::Role::MainAgent, "bvh"), motions[b]);
      report.frames += batch[b]->frames;
      ++report.clips;
    }
    if (req.progress) spdlog::info("generated {}/{} clips", report.clips, clips.size());
  }
  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  spdlog::info("memory: {}", model::memory_summary());
  return report;
}

}  // namespace llanim::infer
