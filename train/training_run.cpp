// A training run of `llanim train` (training_run.h).
#include "train/training_run.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <unistd.h>

#include <nlohmann/json.hpp>
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/spdlog.h>

#include "core/config/config.h"
#include "core/model/cpu_runtime.h"
#include "core/model/gesture_model.h"
#include "core/motion/bvh.h"
#include "core/motion/pose.h"
#include "core/util/duration.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/audio_cache.h"
#include "data/feature_stats.h"
#include "train/checkpoint.h"
#include "train/distributed.h"
#include "train/loss.h"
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
  if (d != "cuda") throw Error("config: runtime.device must be cpu or cuda, not '" + d + "'");
  if (!torch::cuda::is_available())
    throw Error("config: runtime.device is cuda, but this LibTorch sees no CUDA device (Debian's libtorch is "
                "CPU-only; README \"Scaling out\" says how to build llanim against a CUDA LibTorch)");
  if (dist.local_rank >= static_cast<int64_t>(torch::cuda::device_count()))
    throw Error("distributed: local rank " + std::to_string(dist.local_rank) + " has no GPU (this machine has " +
                std::to_string(torch::cuda::device_count()) + ")");
  return torch::Device(torch::kCUDA, static_cast<c10::DeviceIndex>(dist.local_rank));
}

// runtime.dtype: the floating-point type of the weights, features and targets.
torch::ScalarType runtime_dtype(const config::Config& cfg) {
  const std::string t = cfg.get_string("runtime.dtype");
  if (t == "float32") return torch::kFloat32;
  if (t == "float64") return torch::kFloat64;
  throw Error("config: runtime.dtype must be float32 or float64, not '" + t + "'");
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
std::optional<double> selection_value(const std::string& select, const ValResult& v) {
  if (select == "last") return std::nullopt;
  if (select == "val_loss") return v.loss;
  return v.parts.at(select.substr(4));
}

// A normalised pose dimension whose training values all lie within this of 0 is constant.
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
      const auto target = c.pose.slice(0, lo, hi).unsqueeze(0).to(device, dtype);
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

}  // namespace


config::Config load_run_config(const fs::path& run_dir, const std::vector<std::string>& overrides) {
  const fs::path file = run_dir / "config.yaml";
  if (!fs::exists(file)) fail(run_dir, "is not a run directory (no config.yaml)");
  return config::Config::load(file, overrides);
}

TrainReport train(config::Config cfg, const TrainRequest& req) {
  model::tune_cpu_runtime();  // caching allocator + flush-to-zero (core/model/cpu_runtime.h)
  const TrainOptions opt = TrainOptions::from_config(cfg);
  const model::Variant variant = model::parse_variant(cfg.get_string("model.variant"));
  const bool use_audio = variant != model::Variant::Text, use_text = variant != model::Variant::Audio;
  DataSources sources = DataSources::from_config(cfg, use_audio, use_text);
  const fs::path& run_dir = req.run_dir;
  if (!req.resume) {
    // The run records where its caches are as absolute paths: generate and animate then work
    // from any directory (train/training_data.h, locate_run_caches).
    // An unset feature cache is the motion cache (train.audio_cache / train.text_cache: null).
    const auto absolute = [&](const char* key, fs::path& dir) {
      if (cfg.is_null(key)) return false;
      dir = fs::absolute(dir).lexically_normal();
      cfg.set_string(key, dir.string());
      return true;
    };
    absolute("train.cache", sources.motion_cache);
    if (!absolute("train.audio_cache", sources.audio_cache)) sources.audio_cache = sources.motion_cache;
    if (!absolute("train.text_cache", sources.text_cache)) sources.text_cache = sources.motion_cache;
  } else {
    locate_run_caches(sources, run_dir, /*need_motion=*/true);
  }
  const fs::path ckpt_dir = run_dir / "checkpoints";
  // A run is started once it has a checkpoint. `--resume` of a run that stopped before its first
  // one starts it again from its own config, as a rerun with --out would.
  const bool resume = req.resume && fs::exists(ckpt_dir / "last");
  if (req.resume && !resume) {
    if (!fs::exists(run_dir / "config.yaml")) fail(run_dir, "is not a run directory (no config.yaml)");
    spdlog::warn("{}: no checkpoint yet (the run stopped before its first one); starting it from the beginning",
                 run_dir.string());
  }
  // Input standardisation (data/feature_stats.h): a new run resolves features.*_standardize and
  // takes the statistics from the caches (the run keeps copies); a resumed run reads its copies.
  if (resume) {
    load_run_standardisation(sources, cfg, run_dir);
  } else {
    const std::string encoder = use_audio ? data::AudioFeatureCache::open(sources.audio_cache).encoder() : "";
    const auto standardise = data::Standardisation::from_config(cfg, encoder);
    cfg.set(std::string("features.audio_standardize=") + (standardise.audio && use_audio ? "true" : "false"));
    cfg.set(std::string("features.text_standardize=") + (standardise.text && use_text ? "true" : "false"));
    if (standardise.audio && use_audio)
      sources.audio_stats = data::read_feature_stats(
          data::feature_stats_stem(sources.audio_cache, data::FeatureKind::Audio),
          "run `llanim embed-audio` on this cache again: it writes them, or set features.audio_standardize: false");
    if (standardise.text && use_text)
      sources.text_stats = data::read_feature_stats(
          data::feature_stats_stem(sources.text_cache, data::FeatureKind::Text),
          "run `llanim embed-text` on this cache again: it writes them, or set features.text_standardize: false");
  }

  // Data-parallel ranks meet first; from here on every rank runs the same steps, and only rank 0
  // writes the run directory. A rank that fails closes its connections, and the others fail at
  // their next collective with an error saying so.
  const DistributedConfig dist = DistributedConfig::from_config(cfg);
  const torch::Device device = runtime_device(cfg, dist);
  const torch::ScalarType dtype = runtime_dtype(cfg);
  ProcessGroup group(dist, device);
  const bool main_rank = group.is_main();
  if (opt.batch % dist.world_size != 0)
    throw Error("config: train.batch " + std::to_string(opt.batch) + " cannot be split evenly over " +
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
  TrainingData trn = load_training_data(sources, "trn", sources.swap_roles);
  std::optional<TrainingData> val;
  if (opt.overfit_clips > 0) {
    if (static_cast<int64_t>(trn.clips.size()) > opt.overfit_clips) trn.clips.resize(static_cast<size_t>(opt.overfit_clips));
    val = trn;   // the same clips (tensors are shared, never written)
    std::string names;
    for (const auto& c : trn.clips) names += (names.empty() ? "" : ", ") + c.name;
    spdlog::info("fit check: training and validating on {} clip(s): {}", trn.clips.size(), names);
  } else if (opt.val_every > 0) {
    try {
      val = load_training_data(sources, "val", false);
    } catch (const Error& e) {
      spdlog::warn("no validation data ({}); validation loss is skipped", e.what());
    }
  }
  // Feature dims: 0 in the config takes the cache's; any other value must agree with it.
  auto take_dim = [&](const char* key, int64_t cache_dim, const fs::path& cache) {
    const int64_t dim = cfg.get_int(key);
    if (dim == 0) cfg.set(std::string(key) + "=" + std::to_string(cache_dim));
    else if (dim != cache_dim)
      throw Error(std::string("config: ") + key + " is " + std::to_string(dim) + " but " + cache.string() +
                  " holds " + std::to_string(cache_dim) + "-d features (set it to 0 to take the cache's)");
  };
  if (use_audio) take_dim("model.audio_dim", trn.audio_dim, sources.audio_cache);
  if (use_text) take_dim("model.text_dim", trn.text_dim, sources.text_cache);
  take_dim("model.pose_dim", trn.pose_dim, sources.motion_cache);
  const model::ModelConfig mcfg = model::ModelConfig::from_config(cfg);
  if (trn.max_speaker >= mcfg.n_speakers)
    throw Error("config: model.n_speakers is " + std::to_string(mcfg.n_speakers) + " but the data has speaker index " +
                std::to_string(trn.max_speaker) + " (metadata id " + std::to_string(trn.max_speaker + sources.speaker_id_offset) +
                " - data.speaker_id_offset " + std::to_string(sources.speaker_id_offset) + ")");

  std::optional<RunLog> log;
  if (main_rank) {
  fs::create_directories(ckpt_dir);
  if (!resume) {
    // The run is self-contained: the dims actually used, the normaliser and the skeleton are saved
    // with it, so generation and animation need no access to the training cache.
    trn.normalizer.save(run_dir / "normalizer");
    if (sources.audio_stats) sources.audio_stats->save(data::feature_stats_stem(run_dir, data::FeatureKind::Audio));
    if (sources.text_stats) sources.text_stats->save(data::feature_stats_stem(run_dir, data::FeatureKind::Text));
    fs_util::write_file_atomic(run_dir / "skeleton.bvh", motion::format_bvh_header(trn.skeleton));
    cfg.save(run_dir / "config.yaml");
  }
  log.emplace(run_dir / "train.log");
  }
  const std::string config_hash = fs_util::hash_bytes(cfg.to_yaml());

  torch::manual_seed(opt.seed);
  model::GestureModel net(mcfg);
  if (!resume) {
    // Pose dimensions that never vary in the training data (legs of a seated corpus, joints the
    // capture does not track) are not predicted: the model's output there is held at the training
    // value, so that no noise of the network moves a joint that never moves (docs/method.md
    // "Constant pose dimensions"). A resumed run reads the mask from its checkpoint.
    torch::NoGradGuard no_grad;
    auto moving = torch::zeros({mcfg.pose_dim}, torch::kBool);
    for (const auto& c : trn.clips) moving.logical_or_(std::get<0>(c.pose.abs().max(0)).gt(kConstantTolerance));
    net->output_mask.copy_(moving.to(torch::kFloat32));
    spdlog::info("pose: {} of {} dimensions vary in the training data; the others are held constant",
                 moving.sum().item<int64_t>(), mcfg.pose_dim);
  }
  net->to(device, dtype);
  const motion::PoseLayout layout = motion::PoseLayout::from(trn.skeleton);
  LossWeights weights = LossWeights::from_config(cfg);
  if (weights.scale_by_static) {
    weights.static_scale = static_term_values(GestureLoss(trn.skeleton, layout, trn.normalizer, weights), trn.clips,
                                              mcfg.seg_len, device, dtype);
    std::string line;
    for (const auto& [k, v] : weights.static_scale) line += fmt::format("{}{} {:.4g}", line.empty() ? "" : ", ", k, v);
    spdlog::info("loss.scale static: a still mean pose's terms on the training clips: {}", line);
    if (main_rank && !resume) {
      nlohmann::json j(weights.static_scale);
      fs_util::write_file_atomic(run_dir / "loss_scales.json", j.dump(1) + "\n");
    }
  }
  Trainer trainer(net, GestureLoss(trn.skeleton, layout, trn.normalizer, weights), opt, group, device, dtype);
  IteratorOptions io;
  io.batch = opt.batch;
  io.segment = mcfg.seg_len;
  io.seed = opt.seed;
  io.use_audio = mcfg.uses_audio();
  io.use_text = mcfg.uses_text();
  io.shard = dist.rank;
  io.shards = dist.world_size;
  StreamIterator it(std::move(trn.clips), io);
  std::optional<StreamIterator> val_it;
  if (val) {
    IteratorOptions vo = io;
    vo.shuffle = false;
    int64_t frames = 0;
    for (const auto& c : val->clips) frames += c.frames();
    vo.batch = std::max<int64_t>(1, std::min<int64_t>(opt.batch, frames / mcfg.seg_len));
    vo.batch = std::max<int64_t>(dist.world_size, vo.batch / dist.world_size * dist.world_size);
    val_it.emplace(std::move(val->clips), vo);
  }

  TrainingState st;
  bool already_finished = false;   // a resume of a run that has done all its epochs
  st.config_hash = config_hash;
  st.world_size = dist.world_size;
  if (resume) {
    const fs::path last = resolve_checkpoint(run_dir, "last");
    st = trainer.restore(last);
    if (st.world_size != dist.world_size)
      fail(last, "was trained by " + std::to_string(st.world_size) + " process(es); resume it with the same world size, not " +
                     std::to_string(dist.world_size));
    if (!st.config_hash.empty() && st.config_hash != config_hash)
      spdlog::warn("{}: the config differs from the one this checkpoint was trained with; the run will "
                   "not match an uninterrupted one", (run_dir / "config.yaml").string());
    st.config_hash = config_hash;
    if (st.epoch < opt.epochs) it.seek(st.epoch, st.step);
    else already_finished = true;   // nothing left to train: the iterator stays where it is
    if (main_rank) truncate_metrics_log(run_dir / "metrics.jsonl", st.global_step);
    spdlog::info("resuming {} from {} (epoch {}, step {}, global step {})", run_dir.string(), last.string(),
                 st.epoch, st.step, st.global_step);
  } else {
    spdlog::info("training {} ({} variant, {} parameters) on {} examples, {} frames per epoch, {} steps per epoch",
                 run_dir.string(), model::variant_name(mcfg.variant), [&] {
                   int64_t n = 0;
                   for (const auto& p : net->parameters()) n += p.numel();
                   return n;
                 }(), it.clips().size(), it.frames_per_epoch(), it.steps_per_epoch());
  }

  // Every rank starts from rank 0's weights and draws its own dropout masks.
  trainer.broadcast_from_main();
  if (dist.enabled()) torch::manual_seed(rank_seed(opt.seed, dist.rank, st.global_step));

  std::ofstream metrics;
  if (main_rank) {
    metrics.open(run_dir / "metrics.jsonl", std::ios::app);
    if (!metrics) fail(run_dir / "metrics.jsonl", "cannot open for writing");
  }
  const int64_t total_steps = opt.epochs * it.steps_per_epoch();
  TrainReport report;
  const auto t0 = Clock::now();
  auto window_t0 = Clock::now();
  double window_frames = 0.0, total_frames = 0.0;
  const bool tty = main_rank && req.progress && ::isatty(STDERR_FILENO);
  int64_t steps_this_run = 0;
  net->train();

  // Every rank calls it (the memory is gathered); rank 0 writes.
  auto save = [&](bool with_memory) {
    TrainingState s = st;
    s.epoch = it.epoch();
    s.step = it.step();
    const fs::path dir = ckpt_dir / step_name(st.global_step);
    trainer.save(dir, s, with_memory);
    if (main_rank) set_checkpoint_pointer(run_dir, "last", dir);
    return dir;
  };

  while (!already_finished && it.epoch() < opt.epochs) {
    if (it.at_epoch_start()) trainer.start_epoch();
    Batch b = it.next();
    const double lr = opt.lr_at(st.global_step, total_steps);
    StepResult r;
    try {
      r = trainer.step(b, lr);
    } catch (const NonFiniteStep& e) {
      const std::string last_good = fs::exists(ckpt_dir / "last")
                                        ? "; the last good checkpoint is " + resolve_checkpoint(run_dir, "last").string()
                                        : std::string("; no checkpoint was written yet");
      throw Error(run_dir.string() + ": step " + std::to_string(st.global_step + 1) + " (epoch " +
                  std::to_string(b.epoch + 1) + "): " + e.what() + last_good);
    }
    ++st.global_step;
    ++steps_this_run;
    window_frames += r.frames;
    total_frames += r.frames;
    report.last_loss = r.loss;
    const bool epoch_done = it.at_epoch_start();

    if (main_rank && (st.global_step % opt.log_every == 0 || epoch_done)) {
      const double fps = window_frames / std::max(1e-9, seconds_since(window_t0));
      nlohmann::json j;
      j["step"] = st.global_step;
      j["epoch"] = b.epoch + 1;
      j["loss"] = report.last_loss;
      for (const auto& [k, v] : r.parts) j[k] = v;
      j["lr"] = lr;
      j["grad_norm"] = r.grad_norm;
      j["frames_per_s"] = fps;
      metrics << j.dump() << "\n" << std::flush;
      const double eta = (total_steps - st.global_step) * (opt.batch * mcfg.seg_len) / std::max(fps, 1e-9);
      char line[256];
      std::snprintf(line, sizeof line, "epoch %lld/%lld step %lld/%lld loss %.4f %.0f frames/s ETA %s",
                    (long long)(b.epoch + 1), (long long)opt.epochs, (long long)st.global_step, (long long)total_steps,
                    report.last_loss, fps, format_duration(eta).c_str());
      if (tty) std::fprintf(stderr, "\r%s\033[K", line);
      else if (req.progress) spdlog::info("{}", line);
      window_frames = 0.0;
      window_t0 = Clock::now();
    }

    if (epoch_done) {
      const int64_t done = it.epoch();  // epochs completed
      std::optional<double> val_loss, selected;
      if (val_it && (done % opt.val_every == 0 || done == opt.epochs)) {
        const ValResult v = trainer.validate(*val_it);
        val_loss = v.loss;
        report.val_loss = v.loss;
        report.val_rot = v.parts.at("rot");
        report.static_loss = v.static_loss;
        report.static_rot = v.static_parts.at("rot");
        selected = selection_value(opt.select, v);
        nlohmann::json j;
        j["step"] = st.global_step;
        j["epoch"] = done;
        j["val_loss"] = v.loss;
        for (const auto& [k, x] : v.parts) j["val_" + k] = x;
        j["static_loss"] = v.static_loss;
        for (const auto& [k, x] : v.static_parts) j["static_" + k] = x;
        if (main_rank) metrics << j.dump() << "\n" << std::flush;
        if (tty) std::fprintf(stderr, "\n");
        spdlog::info("epoch {}: validation loss {:.5f} (rot {:.4f}; a static mean pose: {:.5f}, rot {:.4f})", done,
                     v.loss, v.parts.at("rot"), v.static_loss, v.static_parts.at("rot"));
      }
      // With train.select: last, every checkpoint becomes the selected one.
      const bool improved = opt.select == "last" || (selected && *selected < st.best_val);
      if (improved && selected) st.best_val = *selected;
      st.val = val_loss;
      if ((improved && selected) || done % std::max<int64_t>(1, opt.checkpoint_every) == 0 || done == opt.epochs) {
        const fs::path dir = save(false);
        if (main_rank) {
          if (improved) set_checkpoint_pointer(run_dir, "best", dir);
          prune_checkpoints(run_dir, opt.keep_checkpoints);
        }
      }
    }
    if (req.stop_after_steps && steps_this_run >= *req.stop_after_steps && it.epoch() < opt.epochs) {
      save(/*with_memory=*/!it.at_epoch_start());
      if (tty) std::fprintf(stderr, "\n");
      spdlog::info("stopped after {} steps as asked; resume with `llanim train --resume {}`", steps_this_run,
                   run_dir.string());
      break;
    }
  }
  if (tty) std::fprintf(stderr, "\n");
  // Without validation data the last checkpoint is also the best one.
  const int64_t epochs_done = already_finished ? st.epoch : it.epoch();
  if (main_rank && !fs::exists(ckpt_dir / "best") && fs::exists(ckpt_dir / "last") && epochs_done >= opt.epochs)
    set_checkpoint_pointer(run_dir, "best", resolve_checkpoint(run_dir, "last"));
  if (opt.overfit_clips > 0 && report.val_rot && main_rank)
    spdlog::info("fit check: on the training clips the model's loss is {:.4f} ({:.0f}% of a static mean pose's {:.4f}), "
                 "rot {:.4f} ({:.0f}% of {:.4f})", *report.val_loss, 100.0 * *report.val_loss / *report.static_loss,
                 *report.static_loss, *report.val_rot, 100.0 * *report.val_rot / *report.static_rot, *report.static_rot);
  report.main_rank = main_rank;
  report.global_step = st.global_step;
  report.epoch = epochs_done;
  report.finished = epochs_done >= opt.epochs;
  if (std::isfinite(st.best_val)) report.best_val = st.best_val;
  report.seconds = seconds_since(t0);
  report.frames_per_s = total_frames / std::max(1e-9, report.seconds);
  spdlog::info("{} {} steps in {:.1f} s ({:.0f} frames/s){}", report.finished ? "finished:" : "paused:",
               steps_this_run, report.seconds, report.frames_per_s,
               report.best_val ? fmt::format(", best validation loss {:.5f}", *report.best_val) : "");
  return report;
}

}  // namespace llanim::train
