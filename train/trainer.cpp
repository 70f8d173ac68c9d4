// One training step, validation and checkpoints of the step's state (trainer.h).
#include "train/trainer.h"

#include <chrono>
#include <cmath>
#include <limits>
#include <set>
#include <sstream>

#include "core/config/config.h"
#include "core/util/error.h"
#include "train/distributed.h"
#include "train/fused_adamw.h"

namespace llanim::train {

namespace {

using Clock = std::chrono::steady_clock;

double seconds_between(Clock::time_point a, Clock::time_point b) { return std::chrono::duration<double>(b - a).count(); }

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
}  // namespace

struct Trainer::Seam {
  static constexpr int64_t kFrames = 2;   // enough for a second difference
  torch::Tensor pred, target, valid, clip_ids;   // (B, 2, P), (B, 2, P), (B, 2), (B, 2)
  bool empty() const { return !pred.defined(); }
  static Seam of(const torch::Tensor& pred, const Batch& b) {
    const int64_t W = pred.size(1), n = std::min<int64_t>(kFrames, W);
    return {pred.detach().narrow(1, W - n, n).contiguous(), b.target.narrow(1, W - n, n).contiguous(),
            b.valid.narrow(1, W - n, n).contiguous(), b.clip_ids.narrow(1, W - n, n).contiguous()};
  }
};

namespace {

using Seam = Trainer::Seam;

// The loss of one segment, with the previous segment's seam frames as context when there are any.
// `clip_aware`: differences never span two clips (train.clip_boundary: mask).
GestureLoss::Terms segment_loss(const GestureLoss& loss, const torch::Tensor& pred, const Batch& b, const Seam& seam,
                                bool clip_aware) {
  if (seam.empty()) return loss(pred, b.target, b.valid, 0, clip_aware ? b.clip_ids : torch::Tensor());
  return loss(torch::cat({seam.pred, pred}, 1), torch::cat({seam.target, b.target}, 1),
              torch::cat({seam.valid.to(b.valid.scalar_type()), b.valid}, 1), seam.pred.size(1),
              clip_aware ? torch::cat({seam.clip_ids, b.clip_ids}, 1) : torch::Tensor());
}

// What the model and the loss see of a segment's clip boundaries (TrainOptions::ClipBoundary).
struct SegmentContext {
  model::Memory memory;      // the memory the model is given
  Seam seam;                 // the seam frames the loss is given
  torch::Tensor clip_ids;    // the clip ids the model is given: (B, W)
  torch::Tensor first_clip;  // (B,) each stream's first-frame clip, for the next step (zero mode)
  bool clip_aware = true;    // the loss's differences stop at clip boundaries
};

// mask: everything as it is (the model masks by clip id). zero (the authors' train.py): streams
// whose first frame's clip differs from the previous step's get zero memory and zero seam targets
// (their seam predictions stay, as train.py leaves them), and the model sees one clip everywhere.
// Copies, never changes, `memory` and `seam`, so that a step that throws leaves them as they were.
SegmentContext segment_context(TrainOptions::ClipBoundary mode, const Batch& b, const model::Memory& memory,
                               const Seam& seam, const torch::Tensor& prev_first) {
  SegmentContext c{memory, seam, b.clip_ids, torch::Tensor(), true};
  if (mode == TrainOptions::ClipBoundary::Mask) return c;
  c.clip_aware = false;
  c.clip_ids = torch::zeros_like(b.clip_ids);
  c.first_clip = b.clip_ids.select(1, 0).contiguous();
  if (!prev_first.defined() || prev_first.sizes() != c.first_clip.sizes()) return c;
  const auto changed = c.first_clip.ne(prev_first);
  if (!changed.any().item<bool>()) return c;
  const auto keep = changed.logical_not();
  if (!c.memory.empty()) {
    for (auto& h : c.memory.hidden) h = h * keep.view({-1, 1, 1}).to(h.scalar_type());
    c.memory.clip_ids = torch::zeros_like(c.memory.clip_ids);
    c.memory.kv.clear();   // cached keys/values of the old memory no longer hold
  }
  if (!c.seam.empty()) c.seam.target = c.seam.target * keep.view({-1, 1, 1}).to(c.seam.target.scalar_type());
  return c;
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

}  // namespace

CheckpointSelection CheckpointSelection::parse(const std::string& text) {
  static const std::set<std::string> terms = {"rot", "pos", "root_pos", "vel", "root_vel", "acc", "kinetic"};
  CheckpointSelection s;
  if (text == "last") return s;
  if (text == "val_loss") {
    s.kind = Kind::ValLoss;
    return s;
  }
  if (text.rfind("val_", 0) == 0 && terms.count(text.substr(4))) {
    s.kind = Kind::ValTerm;
    s.term = text.substr(4);
    return s;
  }
  fail_config("train.select", "expected last, val_loss or val_<term> (rot, pos, root_pos, vel, root_vel, acc, "
                              "kinetic), got '" + text + "'");
}

std::string CheckpointSelection::name() const {
  switch (kind) {
    case Kind::Last: return "last";
    case Kind::ValLoss: return "val_loss";
    case Kind::ValTerm: return "val_" + term;
  }
  return "last";
}

TrainOptions TrainOptions::from_config(const config::Config& cfg) {
  TrainOptions o;
  o.batch = cfg.get_int("train.batch");
  o.epochs = cfg.get_int("train.epochs");
  o.max_steps = cfg.get_int("train.max_steps");
  if (o.max_steps < 0) fail_config("train.max_steps", "must be >= 0 (0: no limit), got " + std::to_string(o.max_steps));
  o.lr = cfg.get_double("train.lr");
  o.weight_decay = cfg.get_double("train.weight_decay");
  const auto betas = cfg.get_doubles("train.betas");
  if (betas.size() != 2) fail_config("train.betas", "must be [beta1, beta2]");
  o.beta1 = betas[0];
  o.beta2 = betas[1];
  o.eps = cfg.get_double("train.eps");
  o.grad_clip = cfg.get_double("train.grad_clip");
  const std::string schedule = cfg.get_string("train.schedule");
  if (schedule == "constant") o.schedule = Schedule::Constant;
  else if (schedule == "cosine") o.schedule = Schedule::Cosine;
  else fail_config("train.schedule", "expected constant or cosine, got '" + schedule + "'");
  o.warmup_steps = cfg.get_int("train.warmup");
  o.val_every = cfg.get_int("train.val_every");
  if (o.val_every < 0) fail_config("train.val_every", "must be >= 0 (0: never), got " + std::to_string(o.val_every));
  o.val_every_steps = cfg.get_int("train.val_every_steps");
  if (o.val_every_steps < 0)
    fail_config("train.val_every_steps", "must be >= 0 (0: only at epoch ends), got " + std::to_string(o.val_every_steps));
  o.checkpoint_every = cfg.get_int("train.checkpoint_every");
  o.keep_checkpoints = cfg.get_int("train.keep_checkpoints");
  o.log_every = std::max<int64_t>(1, cfg.get_int("train.log_every"));
  o.select = CheckpointSelection::parse(cfg.get_string("train.select"));
  o.overfit_clips = cfg.get_int("train.overfit_clips");
  o.shuffle = cfg.get_bool("train.shuffle");
  const std::string last = cfg.get_string("train.last_segment");
  if (last == "drop") o.drop_last_segment = true;
  else if (last != "pad") fail_config("train.last_segment", "expected pad or drop, got '" + last + "'");
  const std::string boundary = cfg.get_string("train.clip_boundary");
  if (boundary == "mask") o.clip_boundary = ClipBoundary::Mask;
  else if (boundary == "zero") o.clip_boundary = ClipBoundary::Zero;
  else fail_config("train.clip_boundary", "expected mask or zero, got '" + boundary + "'");
  if (o.overfit_clips < 0) fail_config("train.overfit_clips", "must be >= 0, got " + std::to_string(o.overfit_clips));
  o.seed = static_cast<uint64_t>(cfg.get_int("runtime.seed"));
  if (o.batch < 1) fail_config("train.batch", "must be positive, got " + std::to_string(o.batch));
  if (o.epochs < 1) fail_config("train.epochs", "must be positive, got " + std::to_string(o.epochs));
  // AdamW's own checks would come only when the optimiser is built, after the run directory is
  // written, and without naming the key.
  const auto in_range = [](double v, double lo, double hi) { return std::isfinite(v) && v >= lo && v < hi; };
  const auto bad = [](const char* key, double v, const char* need) {
    std::ostringstream got;
    got << v;
    return Error(config_message(key, std::string(need) + ", got " + got.str()));
  };
  if (!in_range(o.lr, 0.0, std::numeric_limits<double>::infinity())) throw bad("train.lr", o.lr, "must be a finite number >= 0");
  if (!in_range(o.beta1, 0.0, 1.0)) throw bad("train.betas", o.beta1, "beta1 must be in [0, 1)");
  if (!in_range(o.beta2, 0.0, 1.0)) throw bad("train.betas", o.beta2, "beta2 must be in [0, 1)");
  if (!(std::isfinite(o.eps) && o.eps > 0.0)) throw bad("train.eps", o.eps, "must be a finite number > 0");
  if (!in_range(o.weight_decay, 0.0, std::numeric_limits<double>::infinity()))
    throw bad("train.weight_decay", o.weight_decay, "must be a finite number >= 0");
  if (!(std::isfinite(o.grad_clip) && o.grad_clip >= 0.0))
    throw bad("train.grad_clip", o.grad_clip, "must be a finite number >= 0 (0: no clipping)");
  if (o.warmup_steps < 0) throw bad("train.warmup", static_cast<double>(o.warmup_steps), "must be >= 0");
  return o;
}

double TrainOptions::lr_at(int64_t step, int64_t total_steps) const {
  if (warmup_steps > 0 && step < warmup_steps) return lr * static_cast<double>(step + 1) / static_cast<double>(warmup_steps);
  if (schedule == Schedule::Constant) return lr;
  const double span = std::max<int64_t>(1, total_steps - warmup_steps);
  const double t = std::min(1.0, static_cast<double>(step - warmup_steps) / span);
  return 0.5 * lr * (1.0 + std::cos(M_PI * t));
}

Trainer::Trainer(model::GestureModel net, GestureLoss loss, const TrainOptions& options, ProcessGroup& group,
                 torch::Device device, torch::ScalarType dtype)
    : net_(std::move(net)),
      loss_(std::move(loss)),
      options_(options),
      group_(group),
      device_(device),
      dtype_(dtype),
      params_(net_->parameters()),
      seam_(std::make_unique<Seam>()) {
  optimizer_ = std::make_unique<FusedAdamW>(params_, torch::optim::AdamWOptions(options.lr)
                                                         .betas({options.beta1, options.beta2})
                                                         .weight_decay(options.weight_decay)
                                                         .eps(options.eps));
  averager_ = std::make_unique<GradientAverager>(params_, group_, group_.config().overlap);
  net_->train();
}

Trainer::~Trainer() = default;

void Trainer::start_epoch() {
  memory_ = model::Memory{};
  *seam_ = Seam{};
  first_clip_ = torch::Tensor();
}

StepResult Trainer::step(Batch& b, double lr) {
  const auto t0 = Clock::now();
  to_device(b, device_, dtype_);
  for (auto& g : optimizer_->param_groups()) static_cast<torch::optim::AdamWOptions&>(g.options()).lr(lr);
  const SegmentContext ctx = segment_context(options_.clip_boundary, b, memory_, *seam_, first_clip_);
  auto out = net_->forward(inputs(b.main_audio, b.main_text, b.main_speaker),
                           inputs(b.inter_audio, b.inter_text, b.inter_speaker), ctx.clip_ids, ctx.memory);
  const auto t1 = Clock::now();
  const auto terms = segment_loss(loss_, out.pose, b, ctx.seam, ctx.clip_aware);
  // The loss of the whole global batch: the mean over ranks of their means (every rank's streams
  // have the same number of valid frames). Every rank sees the same values, so a NaN stops all
  // of them alike.
  StepResult r;
  r.loss = terms.total.item<double>();
  for (const auto& [k, v] : terms.parts) r.parts[k] = v.item<double>();
  const int64_t world = group_.world_size();
  if (world > 1) {
    std::vector<double> v{r.loss};
    for (const auto& kv : r.parts) v.push_back(kv.second);
    v = group_.all_reduce_sum(v, "all-reduce of the loss");
    r.loss = v[0] / static_cast<double>(world);
    size_t k = 1;
    for (auto& kv : r.parts) kv.second = v[k++] / static_cast<double>(world);
  }
  for (const auto& [name, v] : r.parts)
    if (!std::isfinite(v)) throw NonFiniteStep("loss term '" + name + "' is " + (std::isnan(v) ? "NaN" : "Inf"));
  const auto t2 = Clock::now();
  for (auto& p : params_) p.mutable_grad() = torch::Tensor();   // set to none: backward writes them fresh
  averager_->arm();   // buckets may start their all-reduce during backward
  terms.total.backward();
  const auto t3 = Clock::now();
  averager_->average();
  const auto t4 = Clock::now();
  const double max_norm = options_.grad_clip > 0 ? options_.grad_clip : std::numeric_limits<double>::infinity();
  r.grad_norm = torch::nn::utils::clip_grad_norm_(params_, max_norm);
  if (!std::isfinite(r.grad_norm))
    throw NonFiniteStep(std::string("the gradient norm is ") + (std::isnan(r.grad_norm) ? "NaN" : "Inf") + " (loss " +
                        std::to_string(r.loss) + ")");
  optimizer_->step();
  // The memory and seam move on only once the step is taken: a step that threw leaves them as
  // they were.
  memory_ = std::move(out.memory);
  if (loss_.weights().seams) *seam_ = Seam::of(out.pose, b);
  first_clip_ = ctx.first_clip;
  r.frames = b.valid.sum().item<double>() * static_cast<double>(world);
  const auto t5 = Clock::now();
  r.times = {seconds_between(t0, t1), seconds_between(t1, t2), seconds_between(t2, t3), seconds_between(t3, t4),
             seconds_between(t4, t5), seconds_between(t0, t5)};
  return r;
}

namespace {

// moments: (4, D) sums over n frames of prediction, its square, target, its square -> per body
// part, the predicted temporal std summed over the part's moving dimensions (target std above a
// thousandth of the normalised unit) over the targets'.
std::map<std::string, double> movement_by_part(const torch::Tensor& moments, double n, const std::vector<std::string>& parts) {
  const auto var = [&](int64_t i) { return (moments[i + 1] / n - (moments[i] / n).square()).clamp_min(0.0).sqrt(); };
  const auto sp = var(0), st = var(2);
  std::map<std::string, std::pair<double, double>> sum;
  const auto* p = sp.data_ptr<double>();
  const auto* t = st.data_ptr<double>();
  for (size_t d = 0; d < parts.size() && d < static_cast<size_t>(sp.numel()); ++d)
    if (!parts[d].empty() && t[d] > 1e-3) sum[parts[d]].first += p[d], sum[parts[d]].second += t[d];
  std::map<std::string, double> out;
  for (const auto& [part, s] : sum) out[part] = s.first / s.second;
  return out;
}

}  // namespace

// Mean validation loss over one pass of the val streams (eval mode, memory carried); with
// data-parallel ranks each takes its shard of the streams and the sums are all-reduced.
ValResult Trainer::validate(StreamIterator& it) {
  auto& net = net_;
  auto& group = group_;
  const auto& loss = loss_;
  const bool seams = loss_.weights().seams;
  torch::NoGradGuard no_grad;
  net->eval();
  it.seek(0, 0);
  model::Memory mem;
  Seam seam, static_seam;
  torch::Tensor first_clip;
  ValResult r;
  double weight = 0.0;
  // Per pose dimension over the valid frames: sum and sum of squares of prediction and target.
  torch::Tensor moments;   // (4, D) float64
  for (int64_t s = 0; s < it.steps_per_epoch(); ++s) {
    Batch b = it.next();
    to_device(b, device_, dtype_);
    const SegmentContext ctx = segment_context(options_.clip_boundary, b, mem, seam, first_clip);
    const SegmentContext static_ctx = segment_context(options_.clip_boundary, b, mem, static_seam, first_clip);
    auto out = net->forward(inputs(b.main_audio, b.main_text, b.main_speaker),
                            inputs(b.inter_audio, b.inter_text, b.inter_speaker), ctx.clip_ids, ctx.memory);
    mem = out.memory;
    first_clip = ctx.first_clip;
    const auto still = torch::zeros_like(out.pose);
    const auto terms = segment_loss(loss, out.pose, b, ctx.seam, ctx.clip_aware);
    const auto static_terms = segment_loss(loss, still, b, static_ctx.seam, static_ctx.clip_aware);
    if (seams) {
      seam = Seam::of(out.pose, b);
      static_seam = Seam::of(still, b);
    }
    {
      const auto m = b.valid.to(torch::kFloat64).unsqueeze(-1);   // (B, W, 1)
      const auto p = out.pose.to(torch::kFloat64) * m, t = b.target.to(torch::kFloat64) * m;
      const std::vector<int64_t> bw = {0, 1};
      // On the host: the all-reduce and movement_by_part read the values directly.
      const auto sums = torch::stack({p.sum(bw), p.square().sum(bw), t.sum(bw), t.square().sum(bw)}).cpu();
      moments = moments.defined() ? moments + sums : sums;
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
    const size_t first_moment = sums.size();
    if (moments.defined()) {
      const auto flat = moments.contiguous().view(-1);
      sums.insert(sums.end(), flat.data_ptr<double>(), flat.data_ptr<double>() + flat.numel());
    }
    sums = group.all_reduce_sum(sums, "all-reduce of the validation loss");
    r.loss = sums[0];
    r.static_loss = sums[1];
    weight = sums[2];
    size_t k = 3;
    for (auto& kv : r.parts) kv.second = sums[k++];
    for (auto& kv : r.static_parts) kv.second = sums[k++];
    if (moments.defined())
      moments = torch::tensor(std::vector<double>(sums.begin() + static_cast<std::ptrdiff_t>(first_moment), sums.end()),
                              torch::kFloat64).view({4, -1});
  }
  if (moments.defined() && weight > 0) r.movement_by_part = movement_by_part(moments, weight, loss.dimension_parts());
  if (weight > 0) {
    r.loss /= weight;
    r.static_loss /= weight;
    for (auto& kv : r.parts) kv.second /= weight;
    for (auto& kv : r.static_parts) kv.second /= weight;
  }
  return r;
}

// The validation number train.select ranks checkpoints by (lower is better), or nullopt for

void Trainer::save(const fs::path& dir, TrainingState s, bool with_memory) {
  if (with_memory) {
    s.extra = memory_tensors(gather_memory(memory_, group_));
    for (auto& [k, v] : seam_tensors(gather_seam(*seam_, group_))) s.extra[k] = v;
    if (first_clip_.defined())
      s.extra["clip_boundary.first_clip"] =
          group_.world_size() == 1 ? first_clip_ : group_.all_gather_cat(first_clip_, "gathering the first-frame clips");
  }
  if (group_.is_main()) save_checkpoint(dir, *net_, optimizer_.get(), s);
}

TrainingState Trainer::restore(const fs::path& dir) {
  TrainingState st = load_checkpoint(dir, *net_, optimizer_.get());
  const int64_t rank = group_.rank(), world = group_.world_size();
  memory_ = memory_of_shard(memory_from(st.extra), rank, world, dir);
  for (auto& h : memory_.hidden) h = h.to(device_);
  if (memory_.clip_ids.defined()) memory_.clip_ids = memory_.clip_ids.to(device_);
  *seam_ = seam_of_shard(seam_from(st.extra), rank, world, dir);
  for (auto* t : {&seam_->pred, &seam_->target, &seam_->valid, &seam_->clip_ids})
    if (t->defined()) *t = t->to(device_);
  first_clip_ = torch::Tensor();
  if (const auto f = st.extra.find("clip_boundary.first_clip"); f != st.extra.end()) {
    const int64_t B = f->second.size(0);
    if (B % world != 0) fail(dir, "its first-frame clips of " + std::to_string(B) + " streams cannot be split over " +
                                      std::to_string(world) + " processes");
    first_clip_ = f->second.slice(0, rank * (B / world), (rank + 1) * (B / world)).contiguous().to(device_);
  }
  st.extra.clear();
  return st;
}

void Trainer::broadcast_from_main() {
  // Every rank starts from rank 0's weights (the same seed gives the same ones, but a rank must
  // not depend on that).
  torch::NoGradGuard no_grad;
  std::vector<torch::Tensor> state = params_;
  for (const auto& b : net_->buffers()) state.push_back(b);
  group_.broadcast(state, 0, "broadcast of the parameters from rank 0");
}

}  // namespace llanim::train
