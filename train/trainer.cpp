// The training loop of `llanim train` (see trainer.h).
#include "train/trainer.h"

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
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/audio_cache.h"
#include "data/feature_stats.h"
#include "train/checkpoint.h"
#include "train/distributed.h"
#include "train/loss.h"
#include "train/stream_iterator.h"
#include "train/training_data.h"

namespace llanim::train {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_since(Clock::time_point t0) {
  return std::chrono::duration<double>(Clock::now() - t0).count();
}

std::string format_duration(double s) {
  if (!std::isfinite(s) || s < 0) return "?";
  char buf[32];
  const auto total = static_cast<int64_t>(s + 0.5);
  if (total >= 3600) std::snprintf(buf, sizeof buf, "%lldh%02lldm", (long long)(total / 3600), (long long)(total / 60 % 60));
  else std::snprintf(buf, sizeof buf, "%lldm%02llds", (long long)(total / 60), (long long)(total % 60));
  return buf;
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

// The segment's tensors on the training device and in its floating-point type (a no-op for
// float32 on CPU).
void to_device(Batch& b, const torch::Device& device, torch::ScalarType dtype) {
  for (auto* t : {&b.main_audio, &b.main_text, &b.inter_audio, &b.inter_text, &b.target})
    if (t->defined() && (t->device() != device || t->scalar_type() != dtype)) *t = t->to(device, dtype);
  if (device.is_cpu()) return;
  for (auto* t : {&b.main_speaker, &b.inter_speaker, &b.clip_ids, &b.valid})
    if (t->defined()) *t = t->to(device, /*non_blocking=*/true);
}

model::SpeakerInputs inputs(const torch::Tensor& audio, const torch::Tensor& text, const torch::Tensor& speaker) {
  model::SpeakerInputs in;
  in.audio = audio;
  in.text = text;
  in.speaker = speaker;
  return in;
}

// Memory <-> named tensors, to checkpoint mid-epoch.
std::map<std::string, torch::Tensor> memory_tensors(const model::Memory& m) {
  std::map<std::string, torch::Tensor> out;
  if (m.empty()) return out;
  for (size_t i = 0; i < m.hidden.size(); ++i) out["memory.hidden." + std::to_string(i)] = m.hidden[i];
  out["memory.clip_ids"] = m.clip_ids;
  return out;
}

model::Memory memory_from(const std::map<std::string, torch::Tensor>& t) {
  model::Memory m;
  auto it = t.find("memory.clip_ids");
  if (it == t.end()) return m;
  m.clip_ids = it->second;
  for (size_t i = 0;; ++i) {
    auto h = t.find("memory.hidden." + std::to_string(i));
    if (h == t.end()) break;
    m.hidden.push_back(h->second);
  }
  return m;
}

// The last frames of every stream's previous segment (prediction detached), prepended to the next
// segment's loss so that velocity and acceleration across the seam count, as the UEA train.py does
// (docs/method.md "Loss"). Empty at the start of an epoch.
struct Seam {
  static constexpr int64_t kFrames = 2;   // enough for a second difference
  torch::Tensor pred, target, valid, clip_ids;   // (B, 2, P), (B, 2, P), (B, 2), (B, 2)
  bool empty() const { return !pred.defined(); }
  static Seam of(const torch::Tensor& pred, const Batch& b) {
    const int64_t W = pred.size(1), n = std::min<int64_t>(kFrames, W);
    return {pred.detach().narrow(1, W - n, n).contiguous(), b.target.narrow(1, W - n, n).contiguous(),
            b.valid.narrow(1, W - n, n).contiguous(), b.clip_ids.narrow(1, W - n, n).contiguous()};
  }
};

// The loss of one segment, with the previous segment's seam frames as context when there are any.
GestureLoss::Terms segment_loss(const GestureLoss& loss, const torch::Tensor& pred, const Batch& b, const Seam& seam) {
  if (seam.empty()) return loss(pred, b.target, b.valid, 0, b.clip_ids);
  return loss(torch::cat({seam.pred, pred}, 1), torch::cat({seam.target, b.target}, 1),
              torch::cat({seam.valid.to(b.valid.scalar_type()), b.valid}, 1), seam.pred.size(1),
              torch::cat({seam.clip_ids, b.clip_ids}, 1));
}

std::map<std::string, torch::Tensor> seam_tensors(const Seam& s) {
  if (s.empty()) return {};
  return {{"seam.pred", s.pred}, {"seam.target", s.target}, {"seam.valid", s.valid}, {"seam.clip_ids", s.clip_ids}};
}

Seam seam_from(const std::map<std::string, torch::Tensor>& t) {
  Seam s;
  if (!t.count("seam.pred")) return s;
  s.pred = t.at("seam.pred");
  s.target = t.at("seam.target");
  s.valid = t.at("seam.valid");
  s.clip_ids = t.at("seam.clip_ids");
  return s;
}

// Data-parallel ranks each hold the memory of their own streams; a checkpoint holds the memory
// of all B streams in the single-process layout (ranks' blocks in rank order), so it reads the
// same whatever the world size.
model::Memory gather_memory(const model::Memory& m, ProcessGroup& group) {
  if (group.world_size() == 1 || m.empty()) return m;
  model::Memory all;
  for (const auto& h : m.hidden) all.hidden.push_back(group.all_gather_cat(h.detach(), "gathering the segment memory"));
  all.clip_ids = group.all_gather_cat(m.clip_ids, "gathering the segment memory");
  return all;
}

Seam gather_seam(const Seam& s, ProcessGroup& group) {
  if (group.world_size() == 1 || s.empty()) return s;
  const std::string what = "gathering the seam frames";
  return {group.all_gather_cat(s.pred, what), group.all_gather_cat(s.target, what),
          group.all_gather_cat(s.valid.to(torch::kFloat32), what).to(torch::kBool), group.all_gather_cat(s.clip_ids, what)};
}

Seam seam_of_shard(const Seam& s, int64_t shard, int64_t shards, const fs::path& checkpoint) {
  if (shards == 1 || s.empty()) return s;
  const int64_t B = s.pred.size(0);
  if (B % shards != 0) fail(checkpoint, "its seam frames of " + std::to_string(B) + " streams cannot be split over " +
                                            std::to_string(shards) + " processes");
  const int64_t b = B / shards;
  const auto part = [&](const torch::Tensor& t) { return t.slice(0, shard * b, (shard + 1) * b).contiguous(); };
  return {part(s.pred), part(s.target), part(s.valid), part(s.clip_ids)};
}

model::Memory memory_of_shard(const model::Memory& m, int64_t shard, int64_t shards, const fs::path& checkpoint) {
  if (shards == 1 || m.empty()) return m;
  const int64_t B = m.clip_ids.size(0);
  if (B % shards != 0) fail(checkpoint, "its segment memory of " + std::to_string(B) + " streams cannot be split over " +
                                            std::to_string(shards) + " processes");
  const int64_t b = B / shards;
  model::Memory out;
  for (const auto& h : m.hidden) out.hidden.push_back(h.slice(0, shard * b, (shard + 1) * b).contiguous());
  out.clip_ids = m.clip_ids.slice(0, shard * b, (shard + 1) * b).contiguous();
  return out;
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

// Keeps metrics.jsonl lines up to `global_step` (a resumed run rewrites what came after).
void truncate_metrics(const fs::path& file, int64_t global_step) {
  if (!fs::exists(file)) return;
  std::istringstream in(fs_util::read_file(file));
  std::string line, kept;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    try {
      const auto j = nlohmann::json::parse(line);
      if (j.value("step", int64_t{0}) > global_step) continue;
    } catch (const nlohmann::json::exception&) {
      continue;  // a line cut by the interruption
    }
    kept += line + "\n";
  }
  fs_util::write_file_atomic(file, kept);
}

struct ValResult {
  double loss = 0.0;
  std::map<std::string, double> parts;
  // The same terms for a static mean pose (the normalised prediction 0 = the training mean): the
  // level a model that does not move reaches, logged as static_* (docs/training.md "Fit check").
  double static_loss = 0.0;
  std::map<std::string, double> static_parts;
};

// Mean validation loss over one pass of the val streams (eval mode, memory carried); with
// data-parallel ranks each takes its shard of the streams and the sums are all-reduced.
ValResult validate(model::GestureModel& net, const GestureLoss& loss, StreamIterator& it, ProcessGroup& group,
                   const torch::Device& device, torch::ScalarType dtype, bool seams) {
  torch::NoGradGuard no_grad;
  net->eval();
  it.seek(0, 0);
  model::Memory mem;
  Seam seam, static_seam;
  ValResult r;
  double weight = 0.0;
  for (int64_t s = 0; s < it.steps_per_epoch(); ++s) {
    Batch b = it.next();
    to_device(b, device, dtype);
    auto out = net->forward(inputs(b.main_audio, b.main_text, b.main_speaker),
                            inputs(b.inter_audio, b.inter_text, b.inter_speaker), b.clip_ids, mem);
    mem = out.memory;
    const auto still = torch::zeros_like(out.pose);
    const auto terms = segment_loss(loss, out.pose, b, seam);
    const auto static_terms = segment_loss(loss, still, b, static_seam);
    if (seams) {
      seam = Seam::of(out.pose, b);
      static_seam = Seam::of(still, b);
    }
    const double w = b.valid.sum().item<double>();
    r.loss += terms.total.item<double>() * w;
    for (const auto& [k, v] : terms.parts) r.parts[k] += v.item<double>() * w;
    r.static_loss += static_terms.total.item<double>() * w;
    for (const auto& [k, v] : static_terms.parts) r.static_parts[k] += v.item<double>() * w;
    weight += w;
  }
  net->train();
  if (group.world_size() > 1) {
    std::vector<double> sums{r.loss, r.static_loss, weight};
    for (const auto& kv : r.parts) sums.push_back(kv.second);
    for (const auto& kv : r.static_parts) sums.push_back(kv.second);
    sums = group.all_reduce_sum(sums, "all-reduce of the validation loss");
    r.loss = sums[0];
    r.static_loss = sums[1];
    weight = sums[2];
    size_t k = 3;
    for (auto& kv : r.parts) kv.second = sums[k++];
    for (auto& kv : r.static_parts) kv.second = sums[k++];
  }
  if (weight > 0) {
    r.loss /= weight;
    r.static_loss /= weight;
    for (auto& kv : r.parts) kv.second /= weight;
    for (auto& kv : r.static_parts) kv.second /= weight;
  }
  return r;
}

// The validation number train.select ranks checkpoints by (lower is better), or nullopt for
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

std::string step_name(int64_t global_step) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "step-%08lld", static_cast<long long>(global_step));
  return buf;
}

}  // namespace

TrainOptions TrainOptions::from_config(const config::Config& cfg) {
  TrainOptions o;
  o.batch = cfg.get_int("train.batch");
  o.epochs = cfg.get_int("train.epochs");
  o.lr = cfg.get_double("train.lr");
  o.weight_decay = cfg.get_double("train.weight_decay");
  const auto betas = cfg.get_doubles("train.betas");
  if (betas.size() != 2) throw Error("config: train.betas must be [beta1, beta2]");
  o.beta1 = betas[0];
  o.beta2 = betas[1];
  o.eps = cfg.get_double("train.eps");
  o.grad_clip = cfg.get_double("train.grad_clip");
  o.schedule = cfg.get_string("train.schedule");
  if (o.schedule != "constant" && o.schedule != "cosine")
    throw Error("config: train.schedule must be constant or cosine, not '" + o.schedule + "'");
  o.warmup_steps = cfg.get_int("train.warmup");
  o.val_every = cfg.get_int("train.val_every");
  o.checkpoint_every = cfg.get_int("train.checkpoint_every");
  o.keep_checkpoints = cfg.get_int("train.keep_checkpoints");
  o.log_every = std::max<int64_t>(1, cfg.get_int("train.log_every"));
  o.select = cfg.get_string("train.select");
  o.overfit_clips = cfg.get_int("train.overfit_clips");
  if (o.overfit_clips < 0) throw Error("config key 'train.overfit_clips': must be >= 0, got " + std::to_string(o.overfit_clips));
  static const std::set<std::string> selectable = {"last",       "val_loss",     "val_rot", "val_pos",    "val_root_pos",
                                                   "val_vel",    "val_root_vel", "val_acc", "val_kinetic"};
  if (!selectable.count(o.select))
    throw Error("config key 'train.select': expected last, val_loss or val_<term> (rot, pos, root_pos, vel, root_vel, "
                "acc, kinetic), got '" + o.select + "'");
  o.seed = static_cast<uint64_t>(cfg.get_int("runtime.seed"));
  if (o.batch < 1 || o.epochs < 1) throw Error("config: train.batch and train.epochs must be positive");
  return o;
}

double TrainOptions::lr_at(int64_t step, int64_t total_steps) const {
  if (warmup_steps > 0 && step < warmup_steps) return lr * static_cast<double>(step + 1) / static_cast<double>(warmup_steps);
  if (schedule == "constant") return lr;
  const double span = std::max<int64_t>(1, total_steps - warmup_steps);
  const double t = std::min(1.0, static_cast<double>(step - warmup_steps) / span);
  return 0.5 * lr * (1.0 + std::cos(M_PI * t));
}

config::Config load_run_config(const fs::path& run_dir, const std::vector<std::string>& overrides) {
  const fs::path file = run_dir / "config.yaml";
  if (!fs::exists(file)) fail(run_dir, "is not a run directory (no config.yaml)");
  return config::Config::load(file, overrides);
}

TrainReport train(config::Config cfg, const TrainRequest& req) {
  model::tune_cpu_runtime();  // caching allocator + flush-to-zero (core/model/cpu_runtime.h)
  const TrainOptions opt = TrainOptions::from_config(cfg);
  const std::string variant = cfg.get_string("model.variant");
  const bool use_audio = variant != "text", use_text = variant != "audio";
  DataSources sources = DataSources::from_config(cfg, use_audio, use_text);
  const fs::path& run_dir = req.run_dir;
  // Input standardisation (data/feature_stats.h): a new run resolves features.*_standardize and
  // takes the statistics from the caches (the run keeps copies); a resumed run reads its copies.
  if (req.resume) {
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
  const fs::path ckpt_dir = run_dir / "checkpoints";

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

  if (req.resume) {
    if (!fs::exists(ckpt_dir / "last")) fail(run_dir, "has no checkpoint to resume from (checkpoints/last)");
  } else if (main_rank) {
    if (fs::exists(run_dir / "config.yaml") || fs::exists(ckpt_dir))
      fail(run_dir, "already holds a run (use --resume to continue it, or choose another --out)");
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
  if (!req.resume) {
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
  if (!req.resume) {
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
    if (main_rank && !req.resume) {
      nlohmann::json j(weights.static_scale);
      fs_util::write_file_atomic(run_dir / "loss_scales.json", j.dump(1) + "\n");
    }
  }
  const GestureLoss loss(trn.skeleton, layout, trn.normalizer, weights);
  torch::optim::AdamW optimizer(net->parameters(), torch::optim::AdamWOptions(opt.lr)
                                                       .betas({opt.beta1, opt.beta2})
                                                       .weight_decay(opt.weight_decay)
                                                       .eps(opt.eps));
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
  model::Memory mem;
  Seam seam;
  const bool seams = loss.weights().seams;
  st.config_hash = config_hash;
  st.world_size = dist.world_size;
  if (req.resume) {
    const fs::path last = resolve_checkpoint(run_dir, "last");
    st = load_checkpoint(last, *net, &optimizer);
    if (st.world_size != dist.world_size)
      fail(last, "was trained by " + std::to_string(st.world_size) + " process(es); resume it with the same world size, not " +
                     std::to_string(dist.world_size));
    if (!st.config_hash.empty() && st.config_hash != config_hash)
      spdlog::warn("{}: the config differs from the one this checkpoint was trained with; the run will "
                   "not match an uninterrupted one", (run_dir / "config.yaml").string());
    st.config_hash = config_hash;
    mem = memory_of_shard(memory_from(st.extra), dist.rank, dist.world_size, last);
    for (auto& h : mem.hidden) h = h.to(device);
    if (mem.clip_ids.defined()) mem.clip_ids = mem.clip_ids.to(device);
    seam = seam_of_shard(seam_from(st.extra), dist.rank, dist.world_size, last);
    for (auto* t : {&seam.pred, &seam.target, &seam.valid, &seam.clip_ids})
      if (t->defined()) *t = t->to(device);
    st.extra.clear();
    if (st.epoch < opt.epochs) it.seek(st.epoch, st.step);
    else already_finished = true;   // nothing left to train: the iterator stays where it is
    if (main_rank) truncate_metrics(run_dir / "metrics.jsonl", st.global_step);
    spdlog::info("resuming {} from {} (epoch {}, step {}, global step {})", run_dir.string(), last.string(),
                 st.epoch, st.step, st.global_step);
  } else {
    spdlog::info("training {} ({} variant, {} parameters) on {} examples, {} frames per epoch, {} steps per epoch",
                 run_dir.string(), mcfg.variant, [&] {
                   int64_t n = 0;
                   for (const auto& p : net->parameters()) n += p.numel();
                   return n;
                 }(), it.clips().size(), it.frames_per_epoch(), it.steps_per_epoch());
  }

  // Every rank starts from rank 0's weights (the same seed gives the same ones, but a rank must
  // not depend on that), and draws its own dropout masks.
  {
    torch::NoGradGuard no_grad;
    std::vector<torch::Tensor> state;
    for (const auto& p : net->parameters()) state.push_back(p);
    for (const auto& b : net->buffers()) state.push_back(b);
    group.broadcast(state, 0, "broadcast of the parameters from rank 0");
  }
  if (dist.enabled()) torch::manual_seed(rank_seed(opt.seed, dist.rank, st.global_step));
  GradientAverager averager(net->parameters(), group);

  std::ofstream metrics;
  if (main_rank) {
    metrics.open(run_dir / "metrics.jsonl", std::ios::app);
    if (!metrics) fail(run_dir / "metrics.jsonl", "cannot open for writing");
  }
  const int64_t total_steps = opt.epochs * it.steps_per_epoch();
  std::vector<torch::Tensor> params = net->parameters();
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
    if (with_memory) {
      s.extra = memory_tensors(gather_memory(mem, group));
      for (auto& [k, v] : seam_tensors(gather_seam(seam, group))) s.extra[k] = v;
    }
    const fs::path dir = ckpt_dir / step_name(st.global_step);
    if (main_rank) {
      save_checkpoint(dir, *net, &optimizer, s);
      set_checkpoint_pointer(run_dir, "last", dir);
    }
    return dir;
  };

  while (!already_finished && it.epoch() < opt.epochs) {
    if (it.at_epoch_start()) {
      mem = model::Memory{};
      seam = Seam{};
    }
    Batch b = it.next();
    to_device(b, device, dtype);
    const double lr = opt.lr_at(st.global_step, total_steps);
    for (auto& group : optimizer.param_groups())
      static_cast<torch::optim::AdamWOptions&>(group.options()).lr(lr);
    auto out = net->forward(inputs(b.main_audio, b.main_text, b.main_speaker),
                            inputs(b.inter_audio, b.inter_text, b.inter_speaker), b.clip_ids, mem);
    mem = out.memory;
    const auto terms = segment_loss(loss, out.pose, b, seam);
    if (seams) seam = Seam::of(out.pose, b);
    // The loss of the whole global batch: the mean over ranks of their means (every rank's
    // streams have the same number of valid frames). Every rank sees the same values, so a NaN
    // stops all of them alike.
    double total_value = terms.total.item<double>();
    std::map<std::string, double> part_values;
    for (const auto& [k, v] : terms.parts) part_values[k] = v.item<double>();
    if (dist.enabled()) {
      std::vector<double> v{total_value};
      for (const auto& kv : part_values) v.push_back(kv.second);
      v = group.all_reduce_sum(v, "all-reduce of the loss");
      total_value = v[0] / dist.world_size;
      size_t k = 1;
      for (auto& kv : part_values) kv.second = v[k++] / dist.world_size;
    }
    auto where = [&] {
      return "step " + std::to_string(st.global_step + 1) + " (epoch " + std::to_string(b.epoch + 1) + ")";
    };
    auto last_good = [&] {
      return fs::exists(ckpt_dir / "last") ? "; the last good checkpoint is " + resolve_checkpoint(run_dir, "last").string()
                                           : std::string("; no checkpoint was written yet");
    };
    for (const auto& [name, v] : part_values)
      if (!std::isfinite(v))
        throw Error(run_dir.string() + ": " + where() + ": loss term '" + name + "' is " + (std::isnan(v) ? "NaN" : "Inf") +
                    last_good());
    optimizer.zero_grad();
    terms.total.backward();
    averager.average();
    const double max_norm = opt.grad_clip > 0 ? opt.grad_clip : std::numeric_limits<double>::infinity();
    const double grad_norm = torch::nn::utils::clip_grad_norm_(params, max_norm);
    if (!std::isfinite(grad_norm))
      throw Error(run_dir.string() + ": " + where() + ": the gradient norm is " + (std::isnan(grad_norm) ? "NaN" : "Inf") +
                  " (loss " + std::to_string(total_value) + ")" + last_good());
    optimizer.step();
    ++st.global_step;
    ++steps_this_run;
    const double frames = b.valid.sum().item<double>() * static_cast<double>(dist.world_size);
    window_frames += frames;
    total_frames += frames;
    report.last_loss = total_value;
    const bool epoch_done = it.at_epoch_start();

    if (main_rank && (st.global_step % opt.log_every == 0 || epoch_done)) {
      const double fps = window_frames / std::max(1e-9, seconds_since(window_t0));
      nlohmann::json j;
      j["step"] = st.global_step;
      j["epoch"] = b.epoch + 1;
      j["loss"] = report.last_loss;
      for (const auto& [k, v] : part_values) j[k] = v;
      j["lr"] = lr;
      j["grad_norm"] = grad_norm;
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
        const ValResult v = validate(net, loss, *val_it, group, device, dtype, seams);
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
