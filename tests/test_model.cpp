// The gesture model (core/model): the relative shift against its definition, the fused attention
// kernel against the plain-tensor reference (values and gradients), the attention mask, and the
// model's causality, clip boundaries, memory span, shapes, memory carrying and key/value cache,
// parameter names, configs and FLOP count.
#include <algorithm>
#include <cmath>
#include <vector>

#include "core/config/config.h"
#include "core/model/attention_kernel.h"
#include "core/model/cpu_runtime.h"
#include "core/model/dropout.h"
#include "core/model/gesture_model.h"
#include "core/model/positional_embedding.h"
#include "core/model/relative_attention.h"
#include "core/util/error.h"
#include "tests/test_util.h"

namespace llanim::model {
namespace {

using ::llanim::testing::max_abs_diff;

TEST(RelShift, MatchesNaiveIndexing) {
  torch::manual_seed(1);
  const int64_t Q = 4, K = 7;
  const auto x = torch::randn({2, 3, Q, K + 1}, torch::kFloat64);
  const auto y = rel_shift(x);
  ASSERT_EQ(y.sizes(), torch::IntArrayRef({2, 3, Q, K}));
  for (int64_t i = 0; i < Q; ++i)
    for (int64_t j = 0; j <= std::min(K - 1, K - Q + i + 1); ++j)
      EXPECT_EQ(y.index({torch::indexing::Ellipsis, i, j}).equal(x.index({torch::indexing::Ellipsis, i, Q - 1 - i + j})),
                true)
          << i << "," << j;
}

TEST(RelShift, GivesTheScoreOfEachDistance) {
  // Raw scores against the distance table of relative_distances: entry (i, m) = f(i, distance m).
  const int64_t Q = 5, K = 9;
  const auto dist = relative_distances(K, torch::kFloat64);   // K-1 .. -1
  ASSERT_EQ(dist.size(0), K + 1);
  EXPECT_EQ(dist[0].item<double>(), K - 1);
  EXPECT_EQ(dist[K].item<double>(), -1);
  const auto rows = torch::arange(Q, torch::kFloat64).unsqueeze(1);
  const auto raw = rows * 100 + dist.unsqueeze(0);            // f(i, d) = 100 i + d
  const auto shifted = rel_shift(raw);
  for (int64_t i = 0; i < Q; ++i)
    for (int64_t j = 0; j <= K - Q + i; ++j)
      EXPECT_EQ(shifted[i][j].item<double>(), 100.0 * i + (K - Q + i - j)) << i << "," << j;
}

TEST(AttentionMask, CausalWindowAndClips) {
  // Memory of 3 frames (clip 5, 5, 7) and 4 current frames (clip 7, 7, 8, 8), mem_len 2.
  const auto qc = torch::tensor({7, 7, 8, 8}, torch::kInt64).unsqueeze(0);
  const auto kc = torch::tensor({5, 5, 7, 7, 7, 8, 8}, torch::kInt64).unsqueeze(0);
  const auto m = attention_mask(qc, kc, 2)[0];
  for (int64_t i = 0; i < 4; ++i)
    for (int64_t j = 0; j < 7; ++j) {
      const int64_t pos = 3 + i;
      const bool expect = j <= pos && pos - j <= 2 && kc[0][j].item<int64_t>() == qc[0][i].item<int64_t>();
      EXPECT_EQ(m[i][j].item<bool>(), expect) << i << "," << j;
    }
}

TEST(AttentionMask, TransformerXLSpanSeesTheWholeMemory) {
  // Transformer-XL's span (window -1): with M = 4 memory frames and Q = 3 queries, every query
  // sees every memory frame of its clip and the segment up to itself: triu(ones(Q, K), 1 + M)
  // masked. The sliding window of mem_len = 4 hides the oldest memory frames from later queries.
  const int64_t M = 4, Q = 3, K = M + Q;
  const auto clips = torch::zeros({1, K}, torch::kInt64);
  const auto xl = attention_mask(clips.narrow(1, M, Q), clips, -1)[0];
  const auto expected = torch::ones({Q, K}, torch::kBool).triu(1 + M).logical_not();
  EXPECT_TRUE(xl.equal(expected));
  const auto window = attention_mask(clips.narrow(1, M, Q), clips, M)[0];
  EXPECT_TRUE(window[0][0].item<bool>());
  EXPECT_FALSE(window[1][0].item<bool>());    // distance 5 > mem_len 4
  EXPECT_FALSE(window[2][1].item<bool>());
  EXPECT_TRUE(xl[2][0].item<bool>());
}

struct AttnInputs {
  torch::Tensor q, k, v, r, rw, rr, mask;
};

AttnInputs random_attention(torch::ScalarType dt, int64_t B, int64_t Q, int64_t M, int64_t H, int64_t D,
                            int64_t mem_len) {
  const int64_t K = M + Q;
  const auto o = torch::TensorOptions().dtype(dt);
  AttnInputs a;
  // q, k, v as views into fused projections (strided rows), as the layers pass them.
  const auto qkv = torch::randn({B, K, 3 * H * D}, o);
  a.q = qkv.narrow(1, M, Q).narrow(2, 0, H * D).view({B, Q, H, D});
  a.k = qkv.narrow(2, H * D, H * D).view({B, K, H, D});
  a.v = qkv.narrow(2, 2 * H * D, H * D).view({B, K, H, D});
  a.r = torch::randn({K + 1, H, D}, o);
  a.rw = torch::randn({H, D}, o) * 0.5;
  a.rr = torch::randn({H, D}, o) * 0.5;
  auto kc = torch::zeros({B, K}, torch::kInt64);
  kc[0].narrow(0, 0, 2).fill_(3);       // memory of another clip in sequence 0
  if (B > 1) kc[1].narrow(0, M + Q / 2, Q - Q / 2).fill_(1);   // a clip boundary mid-segment in sequence 1
  a.mask = attention_mask(kc.narrow(1, M, Q), kc, mem_len);
  return a;
}

TEST(FusedAttention, MatchesReferenceForwardAndBackward) {
  torch::manual_seed(2);
  const int64_t B = 2, Q = 5, M = 4, H = 3, D = 4;
  auto a = random_attention(torch::kFloat64, B, Q, M, H, D, 6);
  std::vector<torch::Tensor> leaves = {a.q.contiguous(), a.k.contiguous(), a.v.contiguous(), a.r, a.rw, a.rr};
  for (auto& t : leaves) t = t.detach().requires_grad_(true);
  const double scale = 1.0 / std::sqrt(static_cast<double>(D));
  const auto out = fused_relative_attention(leaves[0], leaves[1], leaves[2], leaves[3], leaves[4], leaves[5], a.mask,
                                            scale, 0.0, true);
  const auto ref = relative_attention_reference(leaves[0], leaves[1], leaves[2], leaves[3], leaves[4], leaves[5],
                                                a.mask, scale, 0.0, true);
  EXPECT_TENSOR_NEAR(out, ref, 1e-12);
  const auto g = torch::randn_like(out);
  const auto grads = torch::autograd::grad({out}, leaves, {g});
  const auto grads_ref = torch::autograd::grad({ref}, leaves, {g});
  for (size_t i = 0; i < leaves.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_TENSOR_NEAR(grads[i], grads_ref[i], 1e-11);
  }
  // The masked rows really differ from an unmasked attention (the test can fail).
  const auto unmasked = relative_attention_reference(leaves[0], leaves[1], leaves[2], leaves[3], leaves[4], leaves[5],
                                                     torch::ones_like(a.mask), scale, 0.0, true);
  EXPECT_GT(max_abs_diff(out, unmasked), 1e-3);
}

TEST(FusedAttention, Float32StridedViewsAndNoGrad) {
  torch::manual_seed(3);
  const auto a = random_attention(torch::kFloat32, 3, 9, 6, 4, 8, 12);
  const double scale = 0.35;
  const auto ref = relative_attention_reference(a.q, a.k, a.v, a.r, a.rw, a.rr, a.mask, scale, 0.0, false);
  torch::NoGradGuard no_grad;
  const auto out = fused_relative_attention(a.q, a.k, a.v, a.r, a.rw, a.rr, a.mask, scale, 0.0, false);
  EXPECT_TENSOR_NEAR(out, ref, 2e-5);
}

TEST(FusedAttention, AttentionDropoutGradientMatchesFiniteDifferences) {
  const int64_t B = 1, Q = 3, M = 2, H = 2, D = 3;
  torch::manual_seed(4);
  auto a = random_attention(torch::kFloat64, B, Q, M, H, D, 8);
  auto q = a.q.contiguous().detach().requires_grad_(true);
  auto k = a.k.contiguous().detach().requires_grad_(true);
  const auto G = torch::randn({B, Q, H, D}, torch::kFloat64);
  const auto loss = [&](const torch::Tensor& qq, const torch::Tensor& kk) {
    torch::manual_seed(99);   // the same dropout mask in every evaluation
    return (fused_relative_attention(qq, kk, a.v, a.r, a.rw, a.rr, a.mask, 0.5, 0.3, true) * G).sum();
  };
  const auto grads = torch::autograd::grad({loss(q, k)}, {q, k});
  torch::NoGradGuard no_grad;
  const double eps = 1e-6;
  for (int which = 0; which < 2; ++which) {
    const auto& x = which == 0 ? q : k;
    for (int64_t n = 0; n < x.numel(); n += 3) {
      auto plus = x.detach().clone(), minus = x.detach().clone();
      plus.view(-1)[n] += eps;
      minus.view(-1)[n] -= eps;
      const double num = ((which == 0 ? loss(plus, k) : loss(q, plus)) - (which == 0 ? loss(minus, k) : loss(q, minus)))
                             .item<double>() / (2 * eps);
      EXPECT_NEAR(grads[which].view(-1)[n].item<double>(), num, 1e-6) << which << " " << n;
    }
  }
  // Dropout is active: without it the output differs.
  const auto kept = fused_relative_attention(q, k, a.v, a.r, a.rw, a.rr, a.mask, 0.5, 0.0, true);
  torch::manual_seed(99);
  const auto dropped = fused_relative_attention(q, k, a.v, a.r, a.rw, a.rr, a.mask, 0.5, 0.3, true);
  EXPECT_GT(max_abs_diff(kept, dropped), 1e-6);
}

TEST(Dropout, ReproducibleRateAndGradient) {
  torch::manual_seed(5);
  const auto x = torch::ones({1000, 100}).requires_grad_(true);
  torch::manual_seed(6);
  const auto y1 = model::dropout(x, 0.25, true);
  torch::manual_seed(6);
  const auto y2 = model::dropout(x, 0.25, true);
  EXPECT_TRUE(y1.equal(y2));
  const double kept = (y1 > 0).to(torch::kFloat64).mean().item<double>();
  EXPECT_NEAR(kept, 0.75, 0.005);
  EXPECT_NEAR(y1.max().item<float>(), 1.0f / 0.75f, 1e-6);
  const auto g = torch::autograd::grad({y1.sum()}, {x})[0];
  EXPECT_TRUE(g.equal(y1.detach()));   // gradient of x * mask / (1 - p) with ones: the output itself
  EXPECT_TRUE(model::dropout(x, 0.25, false).equal(x));
  // relu_dropout and dropout_add agree with their definitions under the same seed.
  const auto z = torch::randn({64, 33}, torch::kFloat64).requires_grad_(true);
  torch::manual_seed(7);
  const auto rd = relu_dropout(z, 0.5, true);
  torch::manual_seed(7);
  const auto d = model::dropout(torch::relu(z), 0.5, true);
  EXPECT_TENSOR_NEAR(rd, d, 0.0);
  const auto gz = torch::autograd::grad({(rd * rd).sum()}, {z})[0];
  const auto gz_ref = torch::autograd::grad({(d * d).sum()}, {z})[0];
  EXPECT_TENSOR_NEAR(gz, gz_ref, 1e-12);
  const auto res = torch::randn({64, 33}, torch::kFloat64);
  torch::manual_seed(8);
  const auto da = dropout_add(res, z, 0.5, true);
  torch::manual_seed(8);
  EXPECT_TENSOR_NEAR(da, res + model::dropout(z, 0.5, true), 1e-15);
}

ModelConfig tiny_config(const std::string& variant) {
  ModelConfig c;
  c.variant = parse_variant(variant);
  c.text_dim = 12;
  c.audio_dim = 10;
  c.pose_dim = 9;
  c.n_speakers = 3;
  c.speaker_dim = 8;
  c.d_model = 16;
  c.n_head = 2;
  c.d_head = 8;
  c.d_inner = 32;
  c.n_self_layers = 2;
  c.n_cross_layers = 1;
  c.dropout = 0.1;
  c.seg_len = 6;
  c.mem_len = 8;
  return c;
}

struct Segment {
  SpeakerInputs main, inter;
  torch::Tensor clip_ids;
};

Segment random_segment(const ModelConfig& c, int64_t B, int64_t W, int64_t clip = 0) {
  Segment s;
  for (auto* in : {&s.main, &s.inter}) {
    if (c.uses_text()) in->text = torch::randn({B, W, c.text_dim});
    if (c.uses_audio()) in->audio = torch::randn({B, W, c.audio_dim});
    in->speaker = torch::randint(0, c.n_speakers, {B}, torch::kInt64);
  }
  s.clip_ids = torch::full({B, W}, clip, torch::kInt64);
  return s;
}

// Adds noise to every input of both speakers at frames [from, to).
void perturb(Segment& s, int64_t from, int64_t to) {
  for (auto* in : {&s.main, &s.inter})
    for (auto* t : {&in->text, &in->audio})
      if (t->defined()) {
        *t = t->clone();
        t->narrow(1, from, to - from).add_(torch::randn_like(t->narrow(1, from, to - from)));
      }
}

TEST(GestureModel, NoAttentionToFutureFrames) {
  for (const std::string variant : {"audio", "text", "concat", "cross"}) {
    SCOPED_TRACE(variant);
    torch::manual_seed(10);
    GestureModel model(tiny_config(variant));
    model->eval();
    auto seg = random_segment(model->config(), 2, 6);
    const auto base = model->forward(seg.main, seg.inter, seg.clip_ids, {}).pose;
    perturb(seg, 4, 5);
    const auto out = model->forward(seg.main, seg.inter, seg.clip_ids, {}).pose;
    EXPECT_TENSOR_NEAR(out.narrow(1, 0, 4), base.narrow(1, 0, 4), 1e-6);
    EXPECT_GT(max_abs_diff(out.narrow(1, 4, 2), base.narrow(1, 4, 2)), 1e-4) << variant;
  }
}

TEST(GestureModel, NoAttentionAcrossClipBoundaries) {
  for (const std::string variant : {"text", "cross"}) {
    SCOPED_TRACE(variant);
    torch::manual_seed(11);
    GestureModel model(tiny_config(variant));
    model->eval();
    const auto& c = model->config();
    // A first segment of clip 4 builds a memory; the next segment switches to clip 9 at frame 3.
    auto first = random_segment(c, 1, 6, 4);
    const auto mem = model->forward(first.main, first.inter, first.clip_ids, {}).memory;
    auto seg = random_segment(c, 1, 6, 4);
    seg.clip_ids.narrow(1, 3, 3).fill_(9);
    const auto base = model->forward(seg.main, seg.inter, seg.clip_ids, mem).pose;
    // Earlier frames of the other clip, in the segment and in the memory, do not reach clip 9.
    perturb(seg, 0, 3);
    Memory noisy = mem;
    for (auto& h : noisy.hidden) h = h + torch::randn_like(h);
    const auto out = model->forward(seg.main, seg.inter, seg.clip_ids, noisy).pose;
    EXPECT_TENSOR_NEAR(out.narrow(1, 3, 3), base.narrow(1, 3, 3), 1e-6);
    EXPECT_GT(max_abs_diff(out.narrow(1, 0, 3), base.narrow(1, 0, 3)), 1e-4) << variant;
    // Memory of the same clip is seen.
    auto same = random_segment(c, 1, 6, 4);
    const auto a = model->forward(same.main, same.inter, same.clip_ids, mem).pose;
    const auto b = model->forward(same.main, same.inter, same.clip_ids, noisy).pose;
    EXPECT_GT(max_abs_diff(a, b), 1e-4) << variant;
  }
}

// A one-layer text model (no path through later frames of the segment) with the given span, run
// on a segment of 6 frames after a full memory of mem_len = 8 frames, once as it is and once with
// memory frame 0 changed: (pose, pose with the oldest memory frame changed).
std::pair<torch::Tensor, torch::Tensor> oldest_memory_frame_changed(ModelConfig::AttentionSpan span) {
  auto c = tiny_config("text");
  c.n_self_layers = 1;
  c.n_cross_layers = 0;
  c.attention_span = span;
  torch::manual_seed(12);
  GestureModel model(c);
  model->eval();
  auto seg = random_segment(c, 2, 6);
  Memory mem;
  mem.hidden = {torch::randn({2, 8, c.d_model})};
  mem.clip_ids = torch::zeros({2, 8}, torch::kInt64);
  const auto base = model->forward(seg.main, seg.inter, seg.clip_ids, mem).pose;
  Memory noisy = mem;
  noisy.hidden[0] = mem.hidden[0].clone();
  noisy.hidden[0].narrow(1, 0, 1).add_(5.0);
  return {base, model->forward(seg.main, seg.inter, seg.clip_ids, noisy).pose};
}

TEST(GestureModel, TransformerXLSpanSeesTheOldestMemoryFrame) {
  EXPECT_EQ(ModelConfig{}.attention_span, ModelConfig::AttentionSpan::TransformerXL);   // the default
  // Every query of the segment sees memory frame 0, also the last one (distance 13 > mem_len).
  const auto [base, out] = oldest_memory_frame_changed(ModelConfig::AttentionSpan::TransformerXL);
  for (int64_t q = 0; q < 6; ++q) EXPECT_GT(max_abs_diff(out.narrow(1, q, 1), base.narrow(1, q, 1)), 1e-4) << q;
}

TEST(GestureModel, MemoryBeyondMemLenIsInvisibleInTheSlidingWindow) {
  // Query 0 (key position 8) reaches memory frame 0 (distance 8 = mem_len), query 1 does not.
  const auto [base, out] = oldest_memory_frame_changed(ModelConfig::AttentionSpan::SlidingWindow);
  EXPECT_GT(max_abs_diff(out.narrow(1, 0, 1), base.narrow(1, 0, 1)), 1e-4);
  EXPECT_TENSOR_NEAR(out.narrow(1, 1, 5), base.narrow(1, 1, 5), 1e-6);
}

TEST(GestureModel, SameLengthSpanSeesExactlyMemLenKeys) {
  // The authors' mask: every query sees itself and mem_len - 1 = 7 frames back, so already query
  // 0 (key position 8) misses memory frame 0 (distance 8).
  const auto [base, out] = oldest_memory_frame_changed(ModelConfig::AttentionSpan::SameLength);
  EXPECT_TENSOR_NEAR(out, base, 1e-6);
  ModelConfig c;
  c.mem_len = 180;
  c.attention_span = ModelConfig::AttentionSpan::SameLength;
  EXPECT_EQ(c.attention_window(), 179);
  const auto clips = torch::zeros({1, 270}, torch::kInt64);
  const auto mask = attention_mask(clips.narrow(1, 180, 90), clips, c.attention_window())[0];
  for (int64_t i = 0; i < 90; ++i) EXPECT_EQ(mask[i].sum().item<int64_t>(), 180) << i;
  c.mem_len = 0;
  EXPECT_THROW(c.validate(), Error);
}

TEST(FeatureFusion, FeatureAxisIsAPerFrameAttentionOverFeatures) {
  // model.fusion_axis: feature: per frame, out_k = sum_l softmax_l(X_a,k X_t,l / sqrt(d)) X_t,l.
  // The chunked kernel with its own backward against the formula written out with autograd.
  auto c = tiny_config("cross");
  c.fusion_axis = ModelConfig::FusionAxis::Feature;
  torch::manual_seed(21);
  FeatureFusion fusion(c);
  fusion->to(torch::kFloat64);
  const int64_t B = 2, W = 5, d = c.d_model;
  const auto o = torch::TensorOptions().dtype(torch::kFloat64);
  const auto audio = torch::randn({B, W, c.audio_dim}, o), text = torch::randn({B, W, c.text_dim}, o);
  const auto spk = torch::randn({B, W, c.speaker_dim}, o);
  const auto clips = torch::zeros({B, W}, torch::kInt64);
  const auto out = fusion->forward(audio, text, spk, clips);
  const auto xa = fusion->audio_projection(torch::cat({audio, spk}, -1));
  const auto xt = fusion->text_projection(torch::cat({text, spk}, -1));
  const auto p = torch::softmax(xa.unsqueeze(-1) * xt.unsqueeze(-2) / std::sqrt(double(d)), -1);   // (B, W, d, d)
  const auto want = (p * xt.unsqueeze(-2)).sum(-1);
  EXPECT_TENSOR_NEAR(out, want, 1e-12);
  // Gradients of a weighted sum, for every parameter.
  const auto w = torch::randn({B, W, d}, o);
  const auto params = fusion->parameters();
  const auto g_kernel = torch::autograd::grad({(out * w).sum()}, params);
  const auto g_naive = torch::autograd::grad({(want * w).sum()}, params);
  for (size_t i = 0; i < params.size(); ++i) EXPECT_TENSOR_NEAR(g_kernel[i], g_naive[i], 1e-10);
  // Each frame depends on itself only.
  auto later = text.clone();
  later.narrow(1, 3, 2).add_(1.0);
  EXPECT_TENSOR_NEAR(fusion->forward(audio, later, spk, clips).narrow(1, 0, 3), out.narrow(1, 0, 3), 1e-12);
}

TEST(GestureModel, ShapesOfEveryVariant) {
  for (const std::string variant : {"audio", "text", "concat", "cross"}) {
    SCOPED_TRACE(variant);
    torch::manual_seed(13);
    GestureModel model(tiny_config(variant));
    const auto& c = model->config();
    auto seg = random_segment(c, 3, 6);
    auto out = model->forward(seg.main, seg.inter, seg.clip_ids, {});
    EXPECT_EQ(out.pose.sizes(), torch::IntArrayRef({3, 6, c.pose_dim})) << variant;
    ASSERT_EQ(static_cast<int64_t>(out.memory.hidden.size()), c.n_layers());
    for (const auto& h : out.memory.hidden) {
      EXPECT_EQ(h.sizes(), torch::IntArrayRef({3, 6, c.d_model}));
      EXPECT_FALSE(h.requires_grad());
    }
    EXPECT_EQ(out.memory.clip_ids.sizes(), torch::IntArrayRef({3, 6}));
    // With memory the memory grows to mem_len; a shorter last window works; gradients flow.
    out = model->forward(seg.main, seg.inter, seg.clip_ids, out.memory);
    EXPECT_EQ(out.memory.hidden[0].size(1), c.mem_len);
    auto tail = random_segment(c, 3, 4);
    out = model->forward(tail.main, tail.inter, tail.clip_ids, out.memory);
    EXPECT_EQ(out.pose.sizes(), torch::IntArrayRef({3, 4, c.pose_dim}));
    out.pose.sum().backward();
    for (const auto& p : model->named_parameters())
      EXPECT_TRUE(p.value().grad().defined() && p.value().grad().abs().sum().item<double>() > 0)
          << variant << " " << p.key();
    // Missing features are reported.
    auto bad = random_segment(c, 3, 6);
    (c.uses_text() ? bad.main.text : bad.main.audio) = torch::Tensor();
    EXPECT_THROW(model->forward(bad.main, bad.inter, bad.clip_ids, {}), Error);
  }
}

TEST(GestureModel, SegmentsWithMemoryEqualOneLongSegment) {
  // With the interlocutor's own history as the cross memory, memory carries exactly the context
  // a longer segment would see (mem_len >= W).
  auto c = tiny_config("concat");
  c.cross_memory = ModelConfig::CrossMemory::Interlocutor;
  torch::manual_seed(14);
  GestureModel model(c);
  model->eval();
  auto seg = random_segment(c, 2, 12);
  const auto whole = model->forward(seg.main, seg.inter, seg.clip_ids, {}).pose;
  const auto part = [&](const SpeakerInputs& in, int64_t from) {
    SpeakerInputs s = in;
    for (auto* t : {&s.text, &s.audio})
      if (t->defined()) *t = t->narrow(1, from, 6);
    return s;
  };
  const auto first = model->forward(part(seg.main, 0), part(seg.inter, 0), seg.clip_ids.narrow(1, 0, 6), {});
  const auto second = model->forward(part(seg.main, 6), part(seg.inter, 6), seg.clip_ids.narrow(1, 6, 6), first.memory);
  EXPECT_TENSOR_NEAR(first.pose, whole.narrow(1, 0, 6), 1e-5);
  EXPECT_TENSOR_NEAR(second.pose, whole.narrow(1, 6, 6), 1e-5);
}

TEST(GestureModel, KeyValueCacheGivesTheSameOutputs) {
  for (const auto mode : {ModelConfig::CrossMemory::Main, ModelConfig::CrossMemory::Interlocutor}) {
    SCOPED_TRACE(mode == ModelConfig::CrossMemory::Main ? "main" : "interlocutor");
    auto c = tiny_config("cross");
    c.cross_memory = mode;
    torch::manual_seed(15);
    GestureModel model(c);
    model->eval();
    std::vector<Segment> segs;
    for (int i = 0; i < 3; ++i) segs.push_back(random_segment(c, 2, 6));
    Memory cached, plain;
    for (const auto& s : segs) {
      SegmentOutput a, b;
      {
        torch::NoGradGuard no_grad;   // inference: keys/values cached
        a = model->forward(s.main, s.inter, s.clip_ids, cached);
      }
      b = model->forward(s.main, s.inter, s.clip_ids, plain);   // gradient mode: no cache
      EXPECT_FALSE(a.memory.kv.empty());
      EXPECT_TRUE(b.memory.kv.empty());
      EXPECT_TENSOR_NEAR(a.pose, b.pose.detach(), 1e-5);
      cached = a.memory;
      plain = b.memory;
    }
    // Cached positional keys follow an in-place weight update (the optimiser's, or loading).
    {
      torch::NoGradGuard no_grad;
      model->named_parameters()["transformer.self_layers.0.attention.r_net.weight"].add_(0.5);
      model->named_parameters()["transformer.cross_layers.0.attention.r_net.weight"].add_(0.5);
    }
    SegmentOutput a;
    {
      torch::NoGradGuard no_grad;
      a = model->forward(segs[0].main, segs[0].inter, segs[0].clip_ids, cached);
    }
    const auto b = model->forward(segs[0].main, segs[0].inter, segs[0].clip_ids, plain);
    EXPECT_TENSOR_NEAR(a.pose, b.pose.detach(), 1e-5);
  }
}

TEST(GestureModel, ParameterNamesAndInit) {
  auto c = tiny_config("cross");
  c.n_head = 8;
  c.d_head = 16;
  torch::manual_seed(16);
  GestureModel model(c);
  const auto params = model->named_parameters();
  for (const char* name :
       {"speaker_embedding.weight", "fusion.audio_projection.weight", "fusion.text_projection.bias",
        "transformer.r_w_bias", "transformer.r_r_bias", "transformer.self_layers.0.attention.qkv_net.weight",
        "transformer.self_layers.1.attention.r_net.weight", "transformer.self_layers.1.attention.o_net.weight",
        "transformer.self_layers.0.attention.layer_norm.weight", "transformer.self_layers.0.feed_forward.linear1.weight",
        "transformer.self_layers.0.feed_forward.linear2.bias", "transformer.cross_layers.0.attention.q_net.weight",
        "transformer.cross_layers.0.attention.kv_net.weight", "transformer.cross_layers.0.feed_forward.layer_norm.bias",
        "head.weight", "head.bias"})
    EXPECT_TRUE(params.contains(name)) << name;
  EXPECT_FALSE(params.contains("transformer.self_layers.0.attention.qkv_net.bias"));
  EXPECT_EQ(params["transformer.self_layers.0.attention.qkv_net.weight"].sizes(), torch::IntArrayRef({3 * 128, 16}));
  for (const char* name : {"transformer.r_w_bias", "transformer.r_r_bias"}) {
    const auto& p = params[name];
    EXPECT_EQ(p.sizes(), torch::IntArrayRef({8, 16}));
    EXPECT_NEAR(p.std().item<double>(), 0.02, 0.005);
    EXPECT_NEAR(p.mean().item<double>(), 0.0, 0.005);
  }
}

TEST(ModelConfig, DefaultsAndShippedConfigs) {
  const auto d = ModelConfig::from_config(config::Config::defaults());
  EXPECT_EQ(d.d_model, 1024);
  EXPECT_EQ(d.n_self_layers, 6);
  EXPECT_EQ(d.n_cross_layers, 2);
  const std::filesystem::path dir = std::filesystem::path(LLANIM_SOURCE_DIR) / "configs";
  for (const std::string v : {"audio", "text", "concat", "cross"}) {
    const auto cfg = config::Config::load(dir / ("llanimation_" + v + ".yaml"));
    const auto m = ModelConfig::from_config(cfg);
    EXPECT_STREQ(variant_name(m.variant), v.c_str());
    EXPECT_EQ(m.d_model, 1024);
    EXPECT_EQ(m.n_head * m.d_head, 1024);
    EXPECT_EQ(m.d_inner, 4096);
    EXPECT_EQ(m.n_self_layers + m.n_cross_layers, 8);
    EXPECT_EQ(m.seg_len, 90);
    EXPECT_EQ(m.mem_len, 180);
    EXPECT_DOUBLE_EQ(m.dropout, 0.2);
    EXPECT_EQ(cfg.get_int("train.batch"), 32);
    EXPECT_DOUBLE_EQ(cfg.get_double("train.lr"), 1e-5);
    EXPECT_EQ(cfg.get_int("train.epochs"), 1300);
    const auto demo = ModelConfig::from_config(config::Config::load(dir / ("demo_" + v + ".yaml")));
    EXPECT_STREQ(variant_name(demo.variant), v.c_str());
    EXPECT_EQ(demo.d_model, 128);
    EXPECT_EQ(demo.seg_len, 30);
  }
  EXPECT_THROW(ModelConfig::from_config(config::Config::load(std::nullopt, {"model.variant=both"})), Error);
  EXPECT_THROW(ModelConfig::from_config(config::Config::load(std::nullopt, {"model.cross_memory=nobody"})), Error);
}

TEST(ModelConfig, FlopsPerFrameAtThePaperSize) {
  // docs/performance.md: about 0.8 GFLOP per training frame at the LLAnimation shape.
  ModelConfig c;
  c.variant = Variant::Text;
  const double train = flops_per_frame(c, true, 4), infer = flops_per_frame(c, false, 4);
  EXPECT_GT(train, 0.7e9);
  EXPECT_LT(train, 0.95e9);
  EXPECT_GT(train / infer, 2.5);
  EXPECT_LT(train / infer, 3.0);
}

TEST(CpuRuntime, CachingAllocatorReusesLargeBlocks) {
  tune_cpu_runtime();
  const auto before = caching_allocator_stats();
  for (int i = 0; i < 4; ++i) {
    auto t = torch::empty({1 << 18});   // 1 MB
    t.fill_(static_cast<float>(i));
    EXPECT_EQ(t[12345].item<float>(), static_cast<float>(i));
  }
  const auto after = caching_allocator_stats();
  EXPECT_GE(after.hits - before.hits, 3);
  EXPECT_GT(after.cached_bytes, size_t(0));
  // Small tensors and models still work as usual.
  EXPECT_EQ(torch::arange(10).sum().item<int64_t>(), 45);
}

}  // namespace
}  // namespace llanim::model
