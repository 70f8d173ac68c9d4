// A training run of `llanim train` (training_run.h).
#include "train/training_run.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <unistd.h>

#include <nlohmann/json.hpp>
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/spdlog.h>

#include "core/config/config.h"
#include "core/model/cpu_runtime.h"
#include "core/model/gesture_model.h"
#include "core/model/precision.h"
#include "core/motion/bvh.h"
#include "core/motion/pose.h"
#include "core/util/dtype.h"
#include "core/util/duration.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/memory_usage.h"
#include "data/audio_cache.h"
#include "data/feature_stats.h"
#include "data/genea.h"
#include "data/motion_cache.h"
#include "data/text_cache.h"
#include "train/checkpoint.h"
#include "train/distributed.h"
#include "train/loss.h"
#include "train/method_profile.h"
#include "train/metrics_log.h"
#include "train/stream_iterator.h"
#include "train/training_data.h"

namespace llanim::train {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

// Adds run_dir/train.log to the default logger for the lifetime of the object.
class RunLog {
 public:
  explicit RunLog(const fs::path& file) {
    sink_ = std::make_shared<spdlog::sinks::basic_file_sink_mt>(file.string(), /*truncate=*/false);
    sink_->set_pattern("[%Y-%m-%d %H:%M:%S] %l %v");
    spdlog::default_logger()->sinks().push_back(sink_);
  }
  ~RunLog() {
    auto& sinks = spdlog::default_logger()->sinks();
    sinks.erase(std::remove(sinks.begin(), sinks.end(), sink_), sinks.end());
  }

 private:
  std::shared_ptr<spdlog::sinks::basic_file_sink_mt> sink_;
};

// runtime.device: cpu, or cuda (the GPU of this rank's LOCAL_RANK) with a CUDA LibTorch.
torch::Device runtime_device(const config::Config& cfg, const DistributedConfig& dist) {
  const std::string d = cfg.get_string("runtime.device");
  if (d == "cpu") return torch::kCPU;
  if (d != "cuda") fail_config("runtime.device", "must be cpu or cuda, not '" + d + "'");
  if (!torch::cuda::is_available())
    fail_config("runtime.device", "cuda, but this LibTorch sees no CUDA device (Debian's libtorch is CPU-only; README "
                                  "\"Scaling out\" says how to build llanim against a CUDA LibTorch)");
  if (dist.local_rank >= static_cast<int64_t>(torch::cuda::device_count()))
    throw Error("distributed: local rank " + std::to_string(dist.local_rank) + " has no GPU (this machine has " +
                std::to_string(torch::cuda::device_count()) + ")");
  return torch::Device(torch::kCUDA, static_cast<c10::DeviceIndex>(dist.local_rank));
}

// runtime.dtype: the floating-point type of the weights, features and targets.
torch::ScalarType runtime_dtype(const config::Config& cfg) {
  const std::string t = cfg.get_string("runtime.dtype");
  const auto dtype = parse_float_dtype(t);
  if (dtype != torch::kFloat32 && dtype != torch::kFloat64)
    fail_config("runtime.dtype", "must be float32 or float64, not '" + t + "'");
  return *dtype;
}


// The dropout generator's seed of one rank at one step: ranks must not share dropout masks, and a
// resumed data-parallel run draws what an uninterrupted one would (the generator states of the
// other ranks are not checkpointed).
uint64_t rank_seed(uint64_t seed, int64_t rank, int64_t global_step) {
  uint64_t x = seed * 0x9E3779B97F4A7C15ULL ^ (static_cast<uint64_t>(rank) + 1) * 0xBF58476D1CE4E5B9ULL ^
               static_cast<uint64_t>(global_step) * 0x94D049BB133111EBULL;
  x ^= x >> 31;  // splitmix64 finaliser
  x *= 0xBF58476D1CE4E5B9ULL;
  x ^= x >> 27;
  return x & 0x7FFFFFFFFFFFFFFFULL;
}

// `last` (docs/training.md "Checkpoint selection").
std::optional<double> selection_value(const CheckpointSelection& select, const ValResult& v) {
  switch (select.kind) {
    case CheckpointSelection::Kind::Last: return std::nullopt;
    case CheckpointSelection::Kind::ValLoss: return v.loss;
    case CheckpointSelection::Kind::ValTerm: break;
  }
  return v.parts.at(select.term);
}

// A normalised pose dimension whose training values all lie within this range is constant.
constexpr double kConstantTolerance = 1e-6;

// Every loss term of a static mean pose (the normalised prediction 0) on windows of the training
// clips: one window of `seg` frames in every ten, so that it stays cheap on a GENEA-sized corpus
// (loss.scale: static divides each term by this; docs/training.md "Loss").
std::map<std::string, double> static_term_values(const GestureLoss& loss, const std::vector<TrainingClip>& clips,
                                                 int64_t seg, const torch::Device& device, torch::ScalarType dtype) {
  torch::NoGradGuard no_grad;
  std::map<std::string, double> sum;
  double weight = 0;
  for (const auto& c : clips)
    for (int64_t lo = 0; lo + 3 <= c.frames(); lo += 10 * seg) {
      const int64_t hi = std::min(c.frames(), lo + seg);
      const auto target = c.pose.read(lo, hi).unsqueeze(0).to(device, dtype);
      const auto valid = torch::ones({1, hi - lo}, torch::TensorOptions().dtype(torch::kBool).device(device));
      const auto terms = loss(torch::zeros_like(target), target, valid);
      for (const auto& [k, v] : terms.parts) sum[k] += v.item<double>() * double(hi - lo);
      weight += double(hi - lo);
    }
  for (auto& [k, v] : sum) v /= std::max(1.0, weight);
  return sum;
}

// Deletes periodic checkpoints beyond the newest `keep`, never the best or the last.
void prune_checkpoints(const fs::path& run_dir, int64_t keep) {
  const fs::path dir = run_dir / "checkpoints";
  std::set<std::string> protect;
  for (const char* p : {"best", "last"}) {
    if (fs::exists(dir / p)) {
      std::string n = fs_util::read_file(dir / p);
      while (!n.empty() && std::isspace(static_cast<unsigned char>(n.back()))) n.pop_back();
      protect.insert(n);
    }
  }
  std::vector<std::string> steps;
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string n = e.path().filename().string();
    if (e.is_directory() && n.rfind("step-", 0) == 0) steps.push_back(n);
  }
  std::sort(steps.begin(), steps.end());
  int64_t kept = 0;
  for (auto it = steps.rbegin(); it != steps.rend(); ++it) {
    if (protect.count(*it)) continue;
    if (++kept > keep) fs::remove_all(dir / *it);
  }
}

// The files a run writes before its first checkpoint (training_run.h, "Run directory").
const char* const kRunStartFiles[] = {
    "config.yaml",           "skeleton.bvh",         "loss_scales.json",     "train.log",
    "metrics.jsonl",         "normalizer.json",      "normalizer.center.npy", "normalizer.scale.npy",
    "audio_stats.json",      "audio_stats.center.npy", "audio_stats.scale.npy", "text_stats.json",
    "text_stats.center.npy", "text_stats.scale.npy"};

// A run directory that never reached its first checkpoint (training failed or was killed
// first): removes what the start wrote, so that the run can begin again; other files stay.
void clear_unstarted_run(const fs::path& run_dir) {
  bool any = false;
  for (const char* name : kRunStartFiles) any = fs::remove(run_dir / name) || any;
  std::error_code ec;
  if (fs::is_directory(run_dir / "checkpoints", ec)) {
    fs::remove_all(run_dir / "checkpoints");
    any = true;
  }
  if (any) spdlog::info("{}: it held a run that stopped before its first checkpoint; starting that run again", run_dir.string());
}

std::string step_name(int64_t global_step) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "step-%08lld", static_cast<long long>(global_step));
  return buf;
}

// ---- The phases of a run, in the order train() takes them ----

// The caches a run reads. A new run records them as absolute paths, so that generate and animate
// work from any directory (train/training_data.h, locate_run_caches); an unset feature cache is
// the motion cache (train.audio_cache / train.text_cache: null). A resume finds those it recorded.
DataSources resolve_sources(config::Config& cfg, const TrainRequest& req, model::Variant variant) {
  DataSources sources = DataSources::from_config(cfg, model::uses_audio(variant), model::uses_text(variant));
  if (req.resume) {
    locate_run_caches(sources, req.run_dir, /*need_motion=*/true);
    return sources;
  }
  const auto absolute = [&](const char* key, fs::path& dir) {
    if (cfg.is_null(key)) return false;
    dir = fs::absolute(dir).lexically_normal();
    cfg.set_string(key, dir.string());
    return true;
  };
  absolute("train.cache", sources.motion_cache);
  if (!absolute("train.audio_cache", sources.audio_cache)) sources.audio_cache = sources.motion_cache;
  if (!absolute("train.text_cache", sources.text_cache)) sources.text_cache = sources.motion_cache;
  return sources;
}

// Input standardisation (data/feature_stats.h): a new run resolves features.*_standardize and
// takes the statistics from the caches (the run keeps copies); a resumed run reads its copies.
void resolve_standardisation(config::Config& cfg, DataSources& sources, bool resume, const fs::path& run_dir) {
  if (resume) {
    load_run_standardisation(sources, cfg, run_dir);
    return;
  }
  const bool use_audio = sources.use_audio, use_text = sources.use_text;
  const bool builtin = use_audio && data::AudioEncoderSpec::parse(data::AudioFeatureCache::open(sources.audio_cache).encoder()).kind ==
                                        data::AudioEncoderSpec::Kind::Builtin;
  const auto standardise = data::Standardisation::from_config(cfg, builtin);
  cfg.set_bool("features.audio_standardize", standardise.audio && use_audio);
  cfg.set_bool("features.text_standardize", standardise.text && use_text);
  if (standardise.audio && use_audio)
    sources.audio_stats = data::read_feature_stats(
        data::feature_stats_stem(sources.audio_cache, data::FeatureKind::Audio),
        "run `llanim embed-audio` on this cache again: it writes them, or set features.audio_standardize: false");
  if (standardise.text && use_text)
    sources.text_stats = data::read_feature_stats(
        data::feature_stats_stem(sources.text_cache, data::FeatureKind::Text),
        "run `llanim embed-text` on this cache again: it writes them, or set features.text_standardize: false");
}

// The pose normaliser (motion.normalizer): a new run takes the motion cache's when it is of that
// kind and fits one on the cache's trn poses otherwise (as `prepare` would have); a resumed run
// reads its own copy.
void resolve_normaliser(const config::Config& cfg, DataSources& sources, bool resume, const fs::path& run_dir) {
  if (resume) {
    sources.normalizer = motion::Normalizer::load(run_dir / "normalizer");
    return;
  }
  const auto kind = motion::Normalizer::parse_kind(cfg.get_string("motion.normalizer"), "motion.normalizer");
  const auto cache = data::MotionCache::open(sources.motion_cache);
  if (cache.normalizer().kind() != kind)
    spdlog::info("motion.normalizer is {} but {} was prepared with {}: fitting a {} normaliser on its trn poses",
                 motion::Normalizer::kind_name(kind), sources.motion_cache.string(),
                 motion::Normalizer::kind_name(cache.normalizer().kind()), motion::Normalizer::kind_name(kind));
  sources.normalizer = cache.normalizer_of_kind(kind);
}

// The run's text settings must be those its text cache was embedded with (checked before the
// data is loaded).
void check_text_settings(const config::Config& cfg, const DataSources& sources) {
  if (!sources.use_text) return;
  const auto prov = data::TextFeatureCache::open(sources.text_cache).provenance();
  const std::string want = cfg.get_string("text.strip_punctuation"), have = prov.strip_punctuation.value_or("");
  if (want != have)
    fail_config("text.strip_punctuation", "is \"" + want + "\" but the words of " + sources.text_cache.string() +
                                              " were embedded with \"" + have + "\" (run `llanim embed-text` with the "
                                              "same setting, or set it to \"" + have + "\")");
}

// The clips a run trains and validates on. A fit check (train.overfit_clips) validates on its
// training clips; a missing val split only skips validation.
struct RunData {
  TrainingData trn;
  std::optional<TrainingData> val;
};

RunData load_run_data(const DataSources& sources, const TrainOptions& opt) {
  RunData d{load_training_data(sources, data::kTrainSplit, sources.swap_roles), std::nullopt};
  if (opt.overfit_clips > 0) {
    if (static_cast<int64_t>(d.trn.clips.size()) > opt.overfit_clips) d.trn.clips.resize(static_cast<size_t>(opt.overfit_clips));
    d.val = d.trn;   // the same clips (tensors are shared, never written)
    std::string names;
    for (const auto& c : d.trn.clips) names += (names.empty() ? "" : ", ") + c.name;
    spdlog::info("fit check: training and validating on {} clip(s): {}", d.trn.clips.size(), names);
  } else if (opt.val_every > 0) {
    try {
      d.val = load_training_data(sources, data::kValSplit, false);
    } catch (const Error& e) {
      spdlog::warn("no validation data ({}); validation loss is skipped", e.what());
    }
  }
  return d;
}

// Feature dims: 0 in the config takes the cache's; any other value must agree with it. Read
// from the caches' indexes before any data is loaded, so that a mismatch costs nothing.
model::ModelConfig resolve_model_config(config::Config& cfg, const DataSources& sources) {
  const auto take_dim = [&](const char* key, int64_t cache_dim, const fs::path& cache) {
    const int64_t dim = cfg.get_int(key);
    if (dim == 0) cfg.set_int(key, cache_dim);
    else if (dim != cache_dim)
      fail_config(key, "is " + std::to_string(dim) + " but " + cache.string() + " holds " + std::to_string(cache_dim) +
                           "-d features (set it to 0 to take the cache's)");
  };
  if (sources.use_audio) take_dim("model.audio_dim", data::AudioFeatureCache::open(sources.audio_cache).dim(), sources.audio_cache);
  if (sources.use_text) take_dim("model.text_dim", data::TextFeatureCache::open(sources.text_cache).dim(), sources.text_cache);
  take_dim("model.pose_dim", data::MotionCache::open(sources.motion_cache).normalizer().dim(), sources.motion_cache);
  return model::ModelConfig::from_config(cfg);
}

// The speaker table must hold every speaker of the data.
void check_speakers(const model::ModelConfig& mcfg, const TrainingData& trn, const DataSources& sources) {
  if (trn.max_speaker >= mcfg.n_speakers)
    fail_config("model.n_speakers", "is " + std::to_string(mcfg.n_speakers) + " but the data has speaker index " +
                                        std::to_string(trn.max_speaker) + " (metadata id " +
                                        std::to_string(trn.max_speaker + sources.speaker_id_offset) +
                                        " - data.speaker_id_offset " + std::to_string(sources.speaker_id_offset) +
                                        ", clip " + trn.max_speaker_clip + ")");
}

// The run is self-contained: the dims actually used, the normaliser and the skeleton are saved
// with it, so generation and animation need no access to the training cache.
void write_run_start(const fs::path& run_dir, const TrainingData& trn, const DataSources& sources, const config::Config& cfg) {
  trn.normalizer.save(run_dir / "normalizer");
  if (sources.audio_stats) sources.audio_stats->save(data::feature_stats_stem(run_dir, data::FeatureKind::Audio));
  if (sources.text_stats) sources.text_stats->save(data::feature_stats_stem(run_dir, data::FeatureKind::Text));
  fs_util::write_file_atomic(run_dir / "skeleton.bvh", motion::format_bvh_header(trn.skeleton));
  cfg.save(run_dir / "config.yaml");
}

// Pose dimensions that never vary in the training data (legs of a seated corpus, joints the
// capture does not track) are not predicted: the model's output there is held at the training
// value, so that no noise of the network moves a joint that never moves (docs/method.md
// "Constant pose dimensions"). A resumed run reads the mask from its checkpoint.
void hold_constant_dimensions(model::GestureModel& net, const std::vector<TrainingClip>& clips, int64_t pose_dim) {
  torch::NoGradGuard no_grad;
  // The normalised value is 0 for a constant dimension under standardisation and -1 under
  // min-max (core/motion/normalizer.h): the range over all clips tells, and the held value is it.
  auto lo = torch::full({pose_dim}, std::numeric_limits<float>::infinity());
  auto hi = torch::full({pose_dim}, -std::numeric_limits<float>::infinity());
  for (const auto& c : clips) {   // one clip at a time (read from the cache)
    if (c.frames() == 0) continue;
    const auto p = c.pose.all();
    lo = torch::minimum(lo, std::get<0>(p.min(0)));
    hi = torch::maximum(hi, std::get<0>(p.max(0)));
  }
  const auto moving = (hi - lo).gt(kConstantTolerance);
  net->output_mask.copy_(moving.to(torch::kFloat32));
  net->output_hold.copy_(torch::where(moving, torch::zeros_like(lo), lo));
  spdlog::info("pose: {} of {} dimensions vary in the training data; the others are held constant",
               moving.sum().item<int64_t>(), pose_dim);
}

// loss.* with, for loss.scale: static, each term's value for a still mean pose (written to
// loss_scales.json by a new run's rank 0).
LossWeights resolve_loss_weights(const config::Config& cfg, const TrainingData& trn, const motion::PoseLayout& layout,
                                 int64_t seg_len, const torch::Device& device, torch::ScalarType dtype,
                                 const fs::path* write_to) {
  LossWeights weights = LossWeights::from_config(cfg);
  if (weights.energy > 0 && weights.energy_per_bone) {
    // The same sampled windows as the static scales (one segment in ten), from the data alone:
    // every rank of a data-parallel run gets the same divisors as one process would.
    std::vector<torch::Tensor> targets;
    for (const auto& c : trn.clips)
      for (int64_t lo = 0; lo + 3 <= c.frames(); lo += 10 * seg_len) targets.push_back(c.pose.read(lo, std::min(c.frames(), lo + seg_len)));
    weights.bone_energy_rms = GestureLoss(trn.skeleton, layout, trn.normalizer, weights).bone_energy_rms(targets);
    if (!weights.bone_energy_rms.empty()) {
      const auto& r = weights.bone_energy_rms.front();
      spdlog::info("loss.energy_per_bone: RMS target energy per bone on the training clips: {:.3g} to {:.3g}",
                   *std::min_element(r.begin(), r.end()), *std::max_element(r.begin(), r.end()));
    }
  }
  if (!weights.scale_by_static) return weights;
  weights.static_scale =
      static_term_values(GestureLoss(trn.skeleton, layout, trn.normalizer, weights), trn.clips, seg_len, device, dtype);
  std::string line;
  for (const auto& [k, v] : weights.static_scale) line += fmt::format("{}{} {:.4g}", line.empty() ? "" : ", ", k, v);
  spdlog::info("loss.scale static: a still mean pose's terms on the training clips: {}", line);
  if (write_to) fs_util::write_file_atomic(*write_to, nlohmann::json(weights.static_scale).dump(1) + "\n");
  return weights;
}

// The training stream of this rank's shard, and a validation stream over the val clips in order
// (its batch a multiple of the world size, at most train.batch, at most the frames allow).
struct TrainingStreams {
  StreamIterator train;
  std::optional<StreamIterator> val;
};

TrainingStreams make_streams(RunData& data, const TrainOptions& opt, const model::ModelConfig& mcfg,
                             const DistributedConfig& dist) {
  IteratorOptions io;
  io.batch = opt.batch;
  io.segment = mcfg.seg_len;
  io.seed = opt.seed;
  io.shuffle = opt.shuffle;
  io.drop_last = opt.drop_last_segment;
  io.use_audio = mcfg.uses_audio();
  io.use_text = mcfg.uses_text();
  io.shard = dist.rank;
  io.shards = dist.world_size;
  StreamIterator it(std::move(data.trn.clips), io);
  std::optional<StreamIterator> val_it;
  if (data.val) {
    IteratorOptions vo = io;
    vo.shuffle = false;
    int64_t frames = 0;
    for (const auto& c : data.val->clips) frames += c.frames();
    vo.batch = std::max<int64_t>(1, std::min<int64_t>(opt.batch, frames / mcfg.seg_len));
    vo.batch = std::max<int64_t>(dist.world_size, vo.batch / dist.world_size * dist.world_size);
    val_it.emplace(std::move(data.val->clips), vo);
  }
  return {std::move(it), std::move(val_it)};
}

// What one invocation of train() works under, shared by the resume, the epoch loop and the end
// of the run.
struct RunScope {
  const TrainOptions& opt;
  const TrainRequest& req;   // req.run_dir is the run directory
  int64_t seg_len;           // model.seg_len: the frames of one step of each stream
  int64_t world_size;        // data-parallel processes
  bool main_rank;            // rank 0, the one that writes the run directory
  std::string config_hash;   // of this invocation's config (state.json's config_hash)
};

// The epochs of one invocation: optimiser steps with the schedule's learning rate, a
// metrics.jsonl line every train.log_every steps and at each epoch's end, validation every
// train.val_every epochs, checkpoints (the selected one as `best`), and an early stop when asked.
class EpochLoop {
 public:
  EpochLoop(Trainer& trainer, TrainingStreams& streams, TrainingState& st, const RunScope& scope)
      : trainer_(trainer), it_(streams.train), val_it_(streams.val), st_(st), opt_(scope.opt), seg_len_(scope.seg_len),
        req_(scope.req), run_dir_(scope.req.run_dir), ckpt_dir_(scope.req.run_dir / "checkpoints"),
        main_rank_(scope.main_rank), tty_(scope.main_rank && scope.req.progress && ::isatty(STDERR_FILENO)),
        total_steps_(opt_.max_steps > 0 ? std::min(opt_.max_steps, opt_.epochs * it_.steps_per_epoch())
                                        : opt_.epochs * it_.steps_per_epoch()) {
    if (main_rank_) {
      metrics_.open(run_dir_ / "metrics.jsonl", std::ios::app);
      if (!metrics_) fail(run_dir_ / "metrics.jsonl", "cannot open for writing");
    }
  }

  // Trains until the last epoch or train.max_steps (or req.stop_after_steps); fills the loss
  // fields of `report`.
  void run(TrainReport& report) {
    window_t0_ = Clock::now();
    while (!opt_.finished(it_.epoch(), st_.global_step)) {
      if (it_.at_epoch_start()) trainer_.start_epoch();
      Batch b = it_.next();
      const double lr = opt_.lr_at(st_.global_step, total_steps_);
      const StepResult r = step(b, lr);
      ++st_.global_step;
      ++steps_;
      window_frames_ += r.frames;
      total_frames_ += r.frames;
      report.last_loss = r.loss;
      const bool epoch_done = it_.at_epoch_start();
      if (main_rank_ && (st_.global_step % opt_.log_every == 0 || epoch_done)) log_step(b, r, lr);
      if (epoch_done) end_epoch(report);
      else if (opt_.val_every_steps > 0 && st_.global_step % opt_.val_every_steps == 0) mid_epoch_validation(report);
      if (!epoch_done && opt_.finished(it_.epoch(), st_.global_step)) {   // train.max_steps, mid-epoch
        const fs::path dir = save(/*with_memory=*/true);
        if (main_rank_ && opt_.select.is_last()) set_checkpoint_pointer(run_dir_, "best", dir);
        spdlog::info("train.max_steps: the run ends after {} steps (epoch {}, step {})", st_.global_step,
                     it_.epoch() + 1, it_.step());
        break;
      }
      if (req_.stop_after_steps && steps_ >= *req_.stop_after_steps && !opt_.finished(it_.epoch(), st_.global_step)) {
        save(/*with_memory=*/!it_.at_epoch_start());
        if (tty_) std::fprintf(stderr, "\n");
        spdlog::info("stopped after {} steps as asked; resume with `llanim train --resume {}`", steps_,
                     run_dir_.string());
        break;
      }
    }
    if (tty_) std::fprintf(stderr, "\n");
  }

  int64_t steps() const { return steps_; }
  double frames() const { return total_frames_; }

 private:
  // One optimiser step; a non-finite loss or gradient stops the run naming the step and the last
  // good checkpoint.
  StepResult step(Batch& b, double lr) {
    try {
      return trainer_.step(b, lr);
    } catch (const NonFiniteStep& e) {
      const std::string last_good = fs::exists(ckpt_dir_ / "last")
                                        ? "; the last good checkpoint is " + resolve_checkpoint(run_dir_, "last").string()
                                        : std::string("; no checkpoint was written yet");
      throw Error(run_dir_.string() + ": step " + std::to_string(st_.global_step + 1) + " (epoch " +
                  std::to_string(b.epoch + 1) + "): " + e.what() + last_good);
    }
  }

  // A metrics.jsonl line and the progress line (rank 0 only).
  void log_step(const Batch& b, const StepResult& r, double lr) {
    const double fps = window_frames_ / std::max(1e-9, seconds_since(window_t0_));
    nlohmann::json j;
    j["step"] = st_.global_step;
    j["epoch"] = b.epoch + 1;
    j["loss"] = r.loss;
    for (const auto& [k, v] : r.parts) j[k] = v;
    j["lr"] = lr;
    j["grad_norm"] = r.grad_norm;
    j["frames_per_s"] = fps;
    metrics_ << j.dump() << "\n" << std::flush;
    const double eta = (total_steps_ - st_.global_step) * (opt_.batch * seg_len_) / std::max(fps, 1e-9);
    char line[256];
    std::snprintf(line, sizeof line, "epoch %lld/%lld step %lld/%lld loss %.4f %.0f frames/s ETA %s",
                  (long long)(b.epoch + 1), (long long)opt_.epochs, (long long)st_.global_step, (long long)total_steps_,
                  r.loss, fps, format_duration(eta).c_str());
    if (tty_) std::fprintf(stderr, "\r%s\033[K", line);
    else if (req_.progress) spdlog::info("{}", line);
    window_frames_ = 0.0;
    window_t0_ = Clock::now();
  }

  // One validation pass, logged (metrics.jsonl, the log) and into `report`; returns
  // {validation loss, the value train.select ranks by}.
  std::pair<double, std::optional<double>> validate(TrainReport& report, const std::string& when) {
    const ValResult v = trainer_.validate(*val_it_);
    report.val_loss = v.loss;
    report.val_rot = v.parts.at("rot");
    report.static_loss = v.static_loss;
    report.static_rot = v.static_parts.at("rot");
    report.movement_by_part = v.movement_by_part;
    nlohmann::json j;
    j["step"] = st_.global_step;
    j["epoch"] = it_.epoch();
    j["val_loss"] = v.loss;
    for (const auto& [k, x] : v.parts) j["val_" + k] = x;
    j["static_loss"] = v.static_loss;
    for (const auto& [k, x] : v.static_parts) j["static_" + k] = x;
    for (const auto& [k, x] : v.movement_by_part) j["movement_" + k] = x;
    if (main_rank_) metrics_ << j.dump() << "\n" << std::flush;
    if (tty_) std::fprintf(stderr, "\n");
    spdlog::info("{}: validation loss {:.5f} (rot {:.4f}; a static mean pose: {:.5f}, rot {:.4f})", when, v.loss,
                 v.parts.at("rot"), v.static_loss, v.static_parts.at("rot"));
    return {v.loss, selection_value(opt_.select, v)};
  }

  // train.val_every_steps: a validation inside the epoch, and a checkpoint (with the memory, to
  // resume mid-epoch) when the selected value improved.
  void mid_epoch_validation(TrainReport& report) {
    if (!val_it_) return;
    const auto [loss, selected] = validate(report, "step " + std::to_string(st_.global_step));
    st_.val = loss;
    if (!selected || !(*selected < st_.best_val)) return;
    st_.best_val = *selected;
    const fs::path dir = save(/*with_memory=*/true);
    if (main_rank_) {
      set_checkpoint_pointer(run_dir_, "best", dir);
      prune_checkpoints(run_dir_, opt_.keep_checkpoints);
    }
  }

  // Validation when due, then a checkpoint when the selected value improved, every
  // train.checkpoint_every epochs, and after the last epoch.
  void end_epoch(TrainReport& report) {
    const int64_t done = it_.epoch();  // epochs completed
    std::optional<double> val_loss, selected;
    if (val_it_ && ((opt_.val_every > 0 && done % opt_.val_every == 0) || done == opt_.epochs)) {
      const auto [loss, sel] = validate(report, "epoch " + std::to_string(done));
      val_loss = loss;
      selected = sel;
    }
    // With train.select: last, every checkpoint becomes the selected one.
    const bool improved = opt_.select.is_last() || (selected && *selected < st_.best_val);
    if (improved && selected) st_.best_val = *selected;
    st_.val = val_loss;
    if ((improved && selected) || done % std::max<int64_t>(1, opt_.checkpoint_every) == 0 || done == opt_.epochs) {
      const fs::path dir = save(false);
      if (main_rank_) {
        if (improved) set_checkpoint_pointer(run_dir_, "best", dir);
        prune_checkpoints(run_dir_, opt_.keep_checkpoints);
      }
    }
  }

  // Every rank calls it (the memory is gathered); rank 0 writes.
  fs::path save(bool with_memory) {
    TrainingState s = st_;
    s.epoch = it_.epoch();
    s.step = it_.step();
    const fs::path dir = ckpt_dir_ / step_name(st_.global_step);
    trainer_.save(dir, s, with_memory);
    if (main_rank_) set_checkpoint_pointer(run_dir_, "last", dir);
    return dir;
  }

  Trainer& trainer_;
  StreamIterator& it_;
  std::optional<StreamIterator>& val_it_;
  TrainingState& st_;
  const TrainOptions& opt_;
  const int64_t seg_len_;
  const TrainRequest& req_;
  const fs::path run_dir_, ckpt_dir_;
  const bool main_rank_, tty_;
  const int64_t total_steps_;
  std::ofstream metrics_;
  Clock::time_point window_t0_;
  double window_frames_ = 0.0, total_frames_ = 0.0;
  int64_t steps_ = 0;
};

// A resume: weights, optimiser, RNG and the iterator position from checkpoints/last into `st`,
// the lines of metrics.jsonl after it dropped. A world size other than the checkpoint's is an
// error, a config other than its a warning; `st` keeps this invocation's config hash. Returns true
// when the run had already done all its epochs (the iterator then stays where it is).
bool restore_run(Trainer& trainer, StreamIterator& it, TrainingState& st, const RunScope& scope) {
  const TrainOptions& opt = scope.opt;
  const fs::path& run_dir = scope.req.run_dir;
  const std::string& config_hash = scope.config_hash;
  const int64_t world_size = scope.world_size;
  const fs::path last = resolve_checkpoint(run_dir, "last");
  st = trainer.restore(last);
  if (st.world_size != world_size)
    fail(last, "was trained by " + std::to_string(st.world_size) + " process(es); resume it with the same world size, not " +
                   std::to_string(world_size));
  if (!st.config_hash.empty() && st.config_hash != config_hash)
    spdlog::warn("{}: the config differs from the one this checkpoint was trained with; the run will "
                 "not match an uninterrupted one", (run_dir / "config.yaml").string());
  st.config_hash = config_hash;
  // What a resume cannot change, said against the files a user edits (config.yaml, state.json),
  // before the trainer or the iterator meets it as a shape it cannot use.
  if (const int64_t streams = trainer.memory_streams(); streams > 0 && streams != it.local_batch())
    fail(run_dir / "config.yaml", "train.batch is " + std::to_string(opt.batch) + ", but " + last.string() +
                                      " was trained with " + std::to_string(streams * world_size) +
                                      " streams: set train.batch back to " + std::to_string(streams * world_size) +
                                      " to resume (the segment memory holds one row per stream), or start a new run");
  const bool finished = opt.finished(st.epoch, st.global_step);
  if (!finished && st.step >= it.steps_per_epoch())
    fail(last / "state.json", "step " + std::to_string(st.step) + " is past the end of an epoch (" +
                                  std::to_string(it.steps_per_epoch()) + " steps per epoch with this config and corpus): "
                                  "the file was edited, or train.batch or train.segment changed since the checkpoint");
  if (!finished) it.seek(st.epoch, st.step);
  if (scope.main_rank) truncate_metrics_log(run_dir / "metrics.jsonl", st.global_step);
  spdlog::info("resuming {} from {} (epoch {}, step {}, global step {})", run_dir.string(), last.string(), st.epoch,
               st.step, st.global_step);
  return finished;
}

// The end of an invocation: without validation data the last checkpoint of a finished run is also
// its best one; a fit check says how far below a still mean pose the model got; the report gets
// the run's position.
void finish_run(TrainReport& report, const TrainingState& st, int64_t epochs_done, const RunScope& scope) {
  const TrainOptions& opt = scope.opt;
  const fs::path& run_dir = scope.req.run_dir;
  const bool main_rank = scope.main_rank;
  const fs::path ckpt_dir = run_dir / "checkpoints";
  const bool finished = opt.finished(epochs_done, st.global_step);
  if (main_rank && !fs::exists(ckpt_dir / "best") && fs::exists(ckpt_dir / "last") && finished)
    set_checkpoint_pointer(run_dir, "best", resolve_checkpoint(run_dir, "last"));
  if (opt.overfit_clips > 0 && report.val_rot && main_rank)
    spdlog::info("fit check: on the training clips the model's loss is {:.4f} ({:.0f}% of a static mean pose's {:.4f}), "
                 "rot {:.4f} ({:.0f}% of {:.4f})", *report.val_loss, 100.0 * *report.val_loss / *report.static_loss,
                 *report.static_loss, *report.val_rot, 100.0 * *report.val_rot / *report.static_rot, *report.static_rot);
  if (opt.overfit_clips > 0 && !report.movement_by_part.empty() && main_rank) {
    std::string parts;
    for (const auto& [part, m] : report.movement_by_part) parts += fmt::format("{}{} {:.2f}", parts.empty() ? "" : ", ", part, m);
    spdlog::info("fit check: movement per body part (predicted / training motion): {}", parts);
  }
  report.main_rank = main_rank;
  report.global_step = st.global_step;
  report.epoch = epochs_done;
  report.finished = finished;
  if (std::isfinite(st.best_val)) report.best_val = st.best_val;
}

}  // namespace


config::Config load_run_config(const fs::path& run_dir, const std::vector<std::string>& overrides) {
  const fs::path file = run_dir / "config.yaml";
  if (!fs::exists(file)) fail(run_dir, "is not a run directory (no config.yaml)");
  return config::Config::load(file, overrides);
}

TrainReport train(config::Config cfg, const TrainRequest& req) {
  model::tune_cpu_runtime(model::CpuRuntimeOptions::from_config(cfg));  // caching allocator + flush-to-zero (core/model/cpu_runtime.h)
  const TrainOptions opt = TrainOptions::from_config(cfg);
  const model::Variant variant = model::parse_variant(cfg.get_string("model.variant"));
  DataSources sources = resolve_sources(cfg, req, variant);
  const fs::path& run_dir = req.run_dir;
  const fs::path ckpt_dir = run_dir / "checkpoints";
  // A run is started once it has a checkpoint. `--resume` of a run that stopped before its first
  // one starts it again from its own config, as a rerun with --out would.
  const bool resume = req.resume && fs::exists(ckpt_dir / "last");
  if (req.resume && !resume) {
    if (!fs::exists(run_dir / "config.yaml")) fail(run_dir, "is not a run directory (no config.yaml)");
    spdlog::warn("{}: no checkpoint yet (the run stopped before its first one); starting it from the beginning",
                 run_dir.string());
  }
  resolve_standardisation(cfg, sources, resume, run_dir);

  // Data-parallel ranks meet first; from here on every rank runs the same steps, and only rank 0
  // writes the run directory. A rank that fails closes its connections, and the others fail at
  // their next collective with an error saying so.
  const DistributedConfig dist = DistributedConfig::from_config(cfg);
  const torch::Device device = runtime_device(cfg, dist);
  const torch::ScalarType dtype = runtime_dtype(cfg);
  // runtime.precision: bf16 products with float32 master weights where the processor has them
  // (core/model/precision.h), for as long as this run trains.
  const model::PrecisionChoice precision = model::choose_precision(cfg);
  const model::PrecisionScope precision_scope(device.is_cpu() ? precision.precision : model::Precision::Float32);
  ProcessGroup group(dist, device);
  const bool main_rank = group.is_main();
  if (opt.batch % dist.world_size != 0)
    fail_config("train.batch", std::to_string(opt.batch) + " cannot be split evenly over " +
                                   std::to_string(dist.world_size) + " processes (make it a multiple of the world size)");
  if (dist.enabled()) {
    if (!main_rank) spdlog::set_level(spdlog::level::warn);   // rank 0 speaks for the run
    spdlog::info("data-parallel training: {} processes ({}), {} streams each", dist.world_size, group.backend(),
                 opt.batch / dist.world_size);
  }
  if (!resume && main_rank) {
    if (fs::exists(ckpt_dir / "last"))
      fail(run_dir, "already holds a run (use --resume to continue it, or choose another --out)");
    clear_unstarted_run(run_dir);
  }

  // Data first: a missing feature cache fails before anything is written.
  check_text_settings(cfg, sources);
  resolve_normaliser(cfg, sources, resume, run_dir);
  const model::ModelConfig mcfg = resolve_model_config(cfg, sources);
  RunData data = load_run_data(sources, opt);
  check_speakers(mcfg, data.trn, sources);
  std::optional<RunLog> log;
  if (main_rank) {
    fs::create_directories(ckpt_dir);
    if (!resume) write_run_start(run_dir, data.trn, sources, cfg);
    log.emplace(run_dir / "train.log");
  }
  spdlog::info("{}", precision.reason);

  torch::manual_seed(opt.seed);
  model::GestureModel net(mcfg);
  if (!resume && mcfg.hold_constant) hold_constant_dimensions(net, data.trn.clips, mcfg.pose_dim);
  net->to(device, dtype);
  const motion::PoseLayout layout = motion::PoseLayout::from(data.trn.skeleton);
  const fs::path scales_file = run_dir / "loss_scales.json";
  const LossWeights weights = resolve_loss_weights(cfg, data.trn, layout, mcfg.seg_len, device, dtype,
                                                   main_rank && !resume ? &scales_file : nullptr);
  Trainer trainer(net, GestureLoss(data.trn.skeleton, layout, data.trn.normalizer, weights), opt, group, device, dtype);
  TrainingStreams streams = make_streams(data, opt, mcfg, dist);
  StreamIterator& it = streams.train;

  const RunScope scope{opt, req, mcfg.seg_len, dist.world_size, main_rank, fs_util::hash_bytes(cfg.to_yaml())};
  TrainingState st;
  st.config_hash = scope.config_hash;
  st.world_size = dist.world_size;
  bool already_finished = false;   // a resume of a run that has done all its epochs
  if (resume) {
    already_finished = restore_run(trainer, it, st, scope);
  } else {
    spdlog::info("{}", describe_departures(cfg));
    int64_t n_params = 0;
    for (const auto& p : net->parameters()) n_params += p.numel();
    spdlog::info("training {} ({} variant, {} parameters) on {} examples, {} frames per epoch, {} steps per epoch",
                 run_dir.string(), model::variant_name(mcfg.variant), n_params, it.clips().size(),
                 it.frames_per_epoch(), it.steps_per_epoch());
  }

  // Every rank starts from rank 0's weights and draws its own dropout masks.
  trainer.broadcast_from_main();
  if (dist.enabled()) torch::manual_seed(rank_seed(opt.seed, dist.rank, st.global_step));

  TrainReport report;
  EpochLoop loop(trainer, streams, st, scope);
  net->train();
  const auto loop_t0 = Clock::now();
  if (!already_finished) loop.run(report);
  else if (main_rank && req.progress && ::isatty(STDERR_FILENO)) std::fprintf(stderr, "\n");

  const int64_t epochs_done = already_finished ? st.epoch : it.epoch();
  finish_run(report, st, epochs_done, scope);
  report.seconds = seconds_since(loop_t0);
  report.frames_per_s = loop.frames() / std::max(1e-9, report.seconds);
  spdlog::info("{} {} steps in {:.1f} s ({:.0f} frames/s){}", report.finished ? "finished:" : "paused:",
               loop.steps(), report.seconds, report.frames_per_s,
               report.best_val ? fmt::format(", best validation loss {:.5f}", *report.best_val) : "");
  spdlog::info("memory: {}", model::memory_summary());
  return report;
}

}  // namespace llanim::train
