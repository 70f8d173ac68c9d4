// train::Trainer (train/trainer.h), the one training step of `llanim train`, `bench train` and the
// sweep: three steps against the same steps written out by hand with LibTorch's AdamW (memory
// carried, seam frames prepended), and a non-finite loss that leaves everything as it was.
#include <cmath>
#include <optional>

#include "core/model/gesture_model.h"
#include "core/motion/bvh.h"
#include "core/motion/pose.h"
#include "data/synth/genea_skeleton.h"
#include "tests/test_util.h"
#include "train/distributed.h"
#include "train/loss.h"
#include "train/trainer.h"

namespace llanim::train {
namespace {

struct Tiny {
  motion::Skeleton skeleton = data::synth::genea2023_skeleton();
  motion::PoseLayout layout = motion::PoseLayout::from(skeleton);
  model::ModelConfig mc;
  motion::Normalizer norm;
  Batch batch;
  static constexpr int64_t B = 2, W = 6;

  Tiny() {
    mc.variant = model::Variant::Concat;
    mc.text_dim = 8;
    mc.audio_dim = 6;
    mc.pose_dim = layout.dim();
    mc.n_speakers = 2;
    mc.d_model = 16;
    mc.n_head = 2;
    mc.d_head = 8;
    mc.d_inner = 32;
    mc.n_self_layers = 1;
    mc.n_cross_layers = 1;
    mc.dropout = 0.0;
    mc.seg_len = W;
    mc.mem_len = W;
    // Smooth motion: every channel a slow sinusoid (rotations in degrees, positions in cm).
    motion::BvhMotion m;
    m.skeleton = skeleton;
    m.num_frames = B * W;
    m.frame_time = 1.0 / 30.0;
    m.values.resize(static_cast<size_t>(m.num_frames * skeleton.num_channels));
    for (int64_t f = 0; f < m.num_frames; ++f)
      for (int c = 0; c < skeleton.num_channels; ++c)
        m.values[static_cast<size_t>(f * skeleton.num_channels + c)] = 10.0 * std::sin(0.2 * double(f) + 0.7 * c);
    const auto pose = motion::bvh_to_pose(m);
    norm = motion::Normalizer::fit(motion::Normalizer::Kind::Standard, pose.to(torch::kFloat64));
    torch::manual_seed(3);
    batch.target = norm.normalize(pose).view({B, W, layout.dim()}).contiguous();
    batch.main_text = torch::randn({B, W, mc.text_dim});
    batch.inter_text = torch::randn({B, W, mc.text_dim});
    batch.main_audio = torch::randn({B, W, mc.audio_dim});
    batch.inter_audio = torch::randn({B, W, mc.audio_dim});
    batch.main_speaker = torch::tensor({0, 1}, torch::kInt64).unsqueeze(1).expand({B, W}).contiguous();
    batch.inter_speaker = torch::tensor({1, 0}, torch::kInt64).unsqueeze(1).expand({B, W}).contiguous();
    batch.clip_ids = torch::arange(B, torch::kInt64).unsqueeze(1).expand({B, W}).contiguous();
    batch.valid = torch::ones({B, W}, torch::kBool);
  }
  GestureLoss loss() const {
    LossWeights w;
    w.seams = true;
    return GestureLoss(skeleton, layout, norm, w);
  }
  TrainOptions options() const {
    TrainOptions o;
    o.lr = 1e-2;
    o.weight_decay = 0.01;
    o.eps = 1e-7;
    return o;
  }
};

model::SpeakerInputs speaker(const torch::Tensor& audio, const torch::Tensor& text, const torch::Tensor& id) {
  model::SpeakerInputs in;
  in.audio = audio;
  in.text = text;
  in.speaker = id;
  return in;
}

TEST(Trainer, StepsEqualTheStepsWrittenOutWithLibTorchsAdamW) {
  Tiny t;
  ProcessGroup single(DistributedConfig{});
  torch::manual_seed(11);
  model::GestureModel net(t.mc);
  torch::manual_seed(11);
  model::GestureModel ref(t.mc);
  // In float64: Adam divides by sqrt(v) + eps, so a gradient element near eps carries the last
  // bits of the weights (which the two optimisers round differently) into its update, times
  // lr / eps; in float32 that alone moves a few weights by 1e-4 after three steps.
  net->to(torch::kFloat64);
  ref->to(torch::kFloat64);
  Trainer trainer(net, t.loss(), t.options(), single, torch::kCPU, torch::kFloat64);
  const auto o = t.options();
  torch::optim::AdamW adamw(ref->parameters(),
                            torch::optim::AdamWOptions(o.lr).betas({o.beta1, o.beta2}).weight_decay(o.weight_decay).eps(o.eps));
  const GestureLoss loss = t.loss();
  model::Memory memory;
  torch::Tensor seam_pred, seam_target;
  const double lrs[] = {1e-2, 5e-3, 2e-3};
  for (int s = 0; s < std::atoi(std::getenv("NSTEPS") ? std::getenv("NSTEPS") : "3"); ++s) {
    Batch b = t.batch;
    const StepResult r = trainer.step(b, lrs[s]);
    // The same step by hand.
    for (auto& g : adamw.param_groups()) static_cast<torch::optim::AdamWOptions&>(g.options()).lr(lrs[s]);
    Batch x = t.batch;
    for (auto* v : {&x.main_audio, &x.main_text, &x.inter_audio, &x.inter_text, &x.target}) *v = v->to(torch::kFloat64);
    auto out = ref->forward(speaker(x.main_audio, x.main_text, x.main_speaker),
                            speaker(x.inter_audio, x.inter_text, x.inter_speaker), x.clip_ids, memory);
    GestureLoss::Terms terms;
    if (s == 0) {
      terms = loss(out.pose, x.target, x.valid, 0, x.clip_ids);
    } else {
      terms = loss(torch::cat({seam_pred, out.pose}, 1), torch::cat({seam_target, x.target}, 1),
                   torch::ones({Tiny::B, Tiny::W + 2}, torch::kBool), 2,
                   torch::cat({x.clip_ids.narrow(1, 0, 2), x.clip_ids}, 1));
    }
    adamw.zero_grad();
    terms.total.backward();
    adamw.step();
    memory = out.memory;
    seam_pred = out.pose.detach().narrow(1, Tiny::W - 2, 2);
    seam_target = x.target.narrow(1, Tiny::W - 2, 2);
    EXPECT_NEAR(r.loss, terms.total.item<double>(), 1e-9 * (1 + std::abs(r.loss))) << "step " << s;
    EXPECT_EQ(r.frames, static_cast<double>(Tiny::B * Tiny::W));
    EXPECT_GT(r.grad_norm, 0.0);
    EXPECT_GE(r.times.total, r.times.forward);
  }
  EXPECT_EQ(trainer.memory_length(), Tiny::W);
  const auto a = trainer.model()->named_parameters(), b = ref->named_parameters();
  for (const auto& kv : a) {
    SCOPED_TRACE(kv.key());
    EXPECT_TENSOR_NEAR(kv.value(), b[kv.key()], 1e-9);
  }
}

TEST(Trainer, ZeroClipBoundaryIsTheAuthorsTrainPy) {
  // train.clip_boundary: zero. Step 1 on clips (0, 1); step 2 where stream 0 has moved on to clip
  // 2 and stream 1 is still in clip 1: stream 0's memory and seam target frames become zeros,
  // the model sees one clip everywhere and the loss's differences are not cut at clips. With lr 0
  // the weights stay, so the trainer's second loss must equal the same computation by hand.
  Tiny t;
  ProcessGroup single(DistributedConfig{});
  TrainOptions o = t.options();
  o.clip_boundary = TrainOptions::ClipBoundary::Zero;
  o.weight_decay = 0.0;
  torch::manual_seed(5);
  model::GestureModel net(t.mc);
  Trainer trainer(net, t.loss(), o, single, torch::kCPU, torch::kFloat32);
  Batch first = t.batch;
  trainer.step(first, 0.0);
  Batch second = t.batch;
  second.target = t.batch.target.flip(1).contiguous();
  second.clip_ids = torch::tensor({2, 1}, torch::kInt64).unsqueeze(1).expand({Tiny::B, Tiny::W}).contiguous();
  second.clip_ids[1].narrow(0, 3, 3).fill_(3);   // stream 1 changes clip mid-segment: nothing masked
  const double got = trainer.step(second, 0.0).loss;

  std::optional<torch::NoGradGuard> no_grad(std::in_place);
  net->train();   // dropout 0: train mode changes nothing but the key/value cache
  const auto zeros = torch::zeros({Tiny::B, Tiny::W}, torch::kInt64);
  auto in = [&](const Batch& b, bool main) {
    return main ? speaker(b.main_audio, b.main_text, b.main_speaker) : speaker(b.inter_audio, b.inter_text, b.inter_speaker);
  };
  auto out1 = net->forward(in(t.batch, true), in(t.batch, false), zeros, model::Memory{});
  model::Memory mem = out1.memory;
  for (auto& h : mem.hidden) h = h.clone(), h[0].zero_();
  const auto out2 = net->forward(in(second, true), in(second, false), zeros, mem);
  auto seam_target = t.batch.target.narrow(1, Tiny::W - 2, 2).clone();
  seam_target[0].zero_();
  const auto pred = torch::cat({out1.pose.narrow(1, Tiny::W - 2, 2), out2.pose}, 1);
  const auto target = torch::cat({seam_target, second.target}, 1);
  const auto want = t.loss()(pred, target, torch::ones({Tiny::B, Tiny::W + 2}, torch::kBool), 2).total.item<double>();
  EXPECT_NEAR(got, want, 1e-5 * std::abs(want));
  no_grad.reset();
  // With the mask (the default) the same two steps from the same weights give another loss.
  EXPECT_EQ(TrainOptions{}.clip_boundary, TrainOptions::ClipBoundary::Mask);
  torch::manual_seed(5);
  TrainOptions mo = o;
  mo.clip_boundary = TrainOptions::ClipBoundary::Mask;
  Trainer masked(model::GestureModel(t.mc), t.loss(), mo, single, torch::kCPU, torch::kFloat32);
  Batch a = t.batch, b = second;
  masked.step(a, 0.0);
  EXPECT_GT(std::abs(masked.step(b, 0.0).loss - got), 1e-4 * std::abs(got));
}

TEST(Trainer, NonFiniteLossThrowsAndChangesNothing) {
  Tiny t;
  ProcessGroup single(DistributedConfig{});
  torch::manual_seed(5);
  Trainer trainer(model::GestureModel(t.mc), t.loss(), t.options(), single, torch::kCPU, torch::kFloat32);
  Batch good = t.batch;
  trainer.step(good, 1e-2);
  std::vector<torch::Tensor> before;
  for (const auto& p : trainer.model()->parameters()) before.push_back(p.detach().clone());
  Batch bad = t.batch;
  bad.target = bad.target.clone();
  bad.target[0][3][0] = std::nan("");
  EXPECT_THROW(trainer.step(bad, 1e-2), NonFiniteStep);
  const auto after = trainer.model()->parameters();
  for (size_t i = 0; i < before.size(); ++i) EXPECT_TRUE(torch::equal(before[i], after[i])) << i;
  EXPECT_EQ(trainer.memory_length(), Tiny::W);   // the memory of the good step, not of the bad one
}

}  // namespace
}  // namespace llanim::train
