// runtime.precision (core/model/precision.h) and the bf16 paths: the choice and its errors, bf16
// rounding, oneDNN's bf16 product, the mixed linear layer (forward and backward against float64 on
// the same rounded operands), the projection of frames and memory in one node in both precisions, the bf16 weight cache and FusedAdamW's refresh of it, the attention
// kernel's bf16 products against the float64 reference, and the whole gesture model in bf16
// against float32. Tests of bf16 arithmetic skip on a processor without bf16 products.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>

#include "core/config/config.h"
#include "core/llm/llama.h"
#include "core/model/attention_kernel.h"
#include "core/model/bf16_gemm.h"
#include "core/model/gesture_model.h"
#include "core/model/mixed_linear.h"
#include "core/model/precision.h"
#include "core/model/relative_attention.h"
#include "core/util/error.h"
#include "test_util.h"
#include "train/fused_adamw.h"

namespace llanim {
namespace {

using model::Precision;
using testing::max_abs_diff;

#define SKIP_WITHOUT_BF16()                                                                              \
  if (!model::bf16_support().usable()) GTEST_SKIP() << "no bf16 products here: " << model::bf16_support().missing()

using ::llanim::testing::error_of;

model::Bf16Support with_bf16() {
  model::Bf16Support s;
  s.avx512_bf16 = true;
  s.gemm = true;
  return s;
}

TEST(Precision, NamesAndTheAutomaticChoice) {
  const auto yes = with_bf16();
  const model::Bf16Support no{};
  for (const char* n : {"32", "32-true", "fp32", "float32"}) {
    EXPECT_EQ(model::choose_precision(n, false, yes).precision, Precision::Float32) << n;
    EXPECT_EQ(model::choose_precision(n, false, no).precision, Precision::Float32) << n;
  }
  for (const char* n : {"bf16", "bf16-mixed"}) EXPECT_EQ(model::choose_precision(n, false, yes).precision, Precision::BF16Mixed) << n;
  EXPECT_EQ(model::choose_precision("auto", false, yes).precision, Precision::BF16Mixed);
  // Without bf16 hardware auto is float32, and its one line says why.
  const auto fallback = model::choose_precision("auto", false, no);
  EXPECT_EQ(fallback.precision, Precision::Float32);
  EXPECT_NE(fallback.reason.find("AVX512_BF16"), std::string::npos) << fallback.reason;
  // float64 runs are reference checks: no bf16.
  EXPECT_EQ(model::choose_precision("auto", true, yes).precision, Precision::Float32);
  EXPECT_STREQ(model::precision_name(Precision::BF16Mixed), "bf16-mixed");
  EXPECT_STREQ(model::precision_name(Precision::Float32), "32");
}

TEST(Precision, BadNamesAndMissingHardwareAreErrorsNamingTheKey) {
  const std::string unknown = error_of([] { model::choose_precision("fp16", false, with_bf16()); });
  EXPECT_NE(unknown.find("'runtime.precision'"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("fp16"), std::string::npos) << unknown;
  EXPECT_NE(unknown.find("bf16-mixed"), std::string::npos) << unknown;   // lists the valid names
  EXPECT_NE(unknown.find("32"), std::string::npos) << unknown;
  const std::string no_hw = error_of([] { model::choose_precision("bf16-mixed", false, model::Bf16Support{}); });
  EXPECT_NE(no_hw.find("'runtime.precision'"), std::string::npos) << no_hw;
  EXPECT_NE(no_hw.find("AVX512_BF16"), std::string::npos) << no_hw;
  EXPECT_NE(no_hw.find("AMX-BF16"), std::string::npos) << no_hw;
  model::Bf16Support no_gemm = with_bf16();
  no_gemm.gemm = false;
  EXPECT_NE(error_of([&] { model::choose_precision("bf16", false, no_gemm); }).find("dnnl_gemm_bf16bf16f32"),
            std::string::npos);
  EXPECT_NE(error_of([] { model::choose_precision("bf16", true, with_bf16()); }).find("float64"), std::string::npos);
  // The config path reads runtime.precision and checks it against the schema.
  const auto cfg = config::Config::load(std::nullopt, {"runtime.precision=half"});
  EXPECT_NE(error_of([&] { model::choose_precision(cfg); }).find("'runtime.precision'"), std::string::npos);
  EXPECT_EQ(model::choose_precision(config::Config::load(std::nullopt, {"runtime.precision=32"})).precision,
            Precision::Float32);
}

TEST(Precision, ScopeSetsAndRestores) {
  ASSERT_EQ(model::compute_precision(), Precision::Float32);
  {
    const model::PrecisionScope s(Precision::BF16Mixed);
    EXPECT_TRUE(model::bf16_products());
    {
      const model::PrecisionScope inner(Precision::Float32);
      EXPECT_FALSE(model::bf16_products());
    }
    EXPECT_TRUE(model::bf16_products());
  }
  EXPECT_EQ(model::compute_precision(), Precision::Float32);
}

TEST(Bf16, RoundsToNearestEvenAsLibTorch) {
  torch::manual_seed(5);
  auto x = torch::randn({100003}) * torch::exp(torch::randn({100003}) * 8);
  const float specials[] = {1.0f, 1.00390625f /* 1 + 2^-8: a tie, to even (1) */, 1.01171875f /* 1 + 3 * 2^-8: a tie, up */,
                            -0.0f, std::numeric_limits<float>::infinity(), -std::numeric_limits<float>::infinity(),
                            std::numeric_limits<float>::max(), 1e-40f};
  for (size_t i = 0; i < std::size(specials); ++i) x[static_cast<int64_t>(i)] = specials[i];
  const auto ours = model::to_bf16(x), theirs = x.to(torch::kBFloat16);
  EXPECT_TRUE(torch::equal(ours.view(torch::kInt16), theirs.view(torch::kInt16)));
  EXPECT_EQ(ours[1].item<float>(), 1.0f);
  EXPECT_EQ(ours[2].item<float>(), 1.015625f);
  // A NaN stays a NaN (LibTorch agrees on that, not necessarily on its payload).
  const auto nan = model::to_bf16(torch::full({3}, std::numeric_limits<float>::quiet_NaN()));
  EXPECT_TRUE(torch::isnan(nan.to(torch::kFloat32)).all().item<bool>());
}

// float64 product of the bf16-rounded operands: what a bf16 product with float32 sums must equal
// to float32 rounding.
torch::Tensor rounded(const torch::Tensor& x) { return x.to(torch::kBFloat16).to(torch::kFloat64); }

TEST(Bf16, GemmEqualsTheProductOfRoundedOperands) {
  SKIP_WITHOUT_BF16();
  torch::manual_seed(6);
  const int64_t m = 37, n = 29, k = 70;
  for (bool ta : {false, true})
    for (bool tb : {false, true}) {
      SCOPED_TRACE(std::to_string(ta) + std::to_string(tb));
      // Stored with a leading dimension wider than the matrix.
      const auto A = torch::randn({ta ? k : m, (ta ? m : k) + 3}).narrow(1, 0, ta ? m : k);
      const auto B = torch::randn({tb ? n : k, (tb ? k : n) + 5}).narrow(1, 0, tb ? k : n);
      auto Ab = torch::empty({A.size(0), A.size(1) + 3}, torch::kBFloat16), Bb = torch::empty({B.size(0), B.size(1) + 5}, torch::kBFloat16);
      Ab.narrow(1, 0, A.size(1)).copy_(A);
      Bb.narrow(1, 0, B.size(1)).copy_(B);
      auto C = torch::randn({m, n + 2});
      const auto C0 = C.clone();
      model::gemm_bf16(ta, tb, m, n, k, 0.5f, Ab.data_ptr<at::BFloat16>(), Ab.size(1), Bb.data_ptr<at::BFloat16>(),
                       Bb.size(1), 2.0f, C.data_ptr<float>(), C.size(1));
      const auto opA = ta ? rounded(A).t() : rounded(A), opB = tb ? rounded(B).t() : rounded(B);
      const auto want = 0.5 * torch::mm(opA, opB) + 2.0 * C0.narrow(1, 0, n).to(torch::kFloat64);
      EXPECT_LT(max_abs_diff(C.narrow(1, 0, n).to(torch::kFloat64), want), 2e-5);
      EXPECT_TRUE(torch::equal(C.narrow(1, n, 2), C0.narrow(1, n, 2)));   // outside the matrix: untouched
    }
}

TEST(MixedLinear, ForwardAndBackwardInFloat32SumsOfBf16Operands) {
  SKIP_WITHOUT_BF16();
  torch::manual_seed(7);
  const auto x = torch::randn({3, 11, 40}).requires_grad_(true);
  const auto w = (torch::randn({24, 40}) * 0.2).requires_grad_(true);
  const auto b = torch::randn({24}).requires_grad_(true);
  const auto g = torch::randn({3, 11, 24});
  torch::Tensor y;
  {
    const model::PrecisionScope bf16(Precision::BF16Mixed);
    y = model::mixed_linear(x, w, b);
  }
  EXPECT_EQ(y.scalar_type(), torch::kFloat32);
  const auto want = torch::matmul(rounded(x), rounded(w).t()) + b.detach().to(torch::kFloat64);
  EXPECT_LT(max_abs_diff(y.to(torch::kFloat64), want), 1e-5);
  // It is not the float32 product: the operands really were rounded.
  EXPECT_GT(max_abs_diff(y, torch::nn::functional::linear(x, w, b)), 1e-4);
  const auto grads = torch::autograd::grad({y}, {x, w, b}, {g});
  const auto gd = rounded(g);
  EXPECT_LT(max_abs_diff(grads[0].to(torch::kFloat64), torch::matmul(gd, rounded(w))), 1e-5);
  EXPECT_LT(max_abs_diff(grads[1].to(torch::kFloat64), torch::matmul(gd.reshape({-1, 24}).t(), rounded(x).reshape({-1, 40}))), 1e-4);
  EXPECT_LT(max_abs_diff(grads[2], g.sum(std::vector<int64_t>{0, 1})), 1e-4);
  for (const auto& t : grads) EXPECT_EQ(t.scalar_type(), torch::kFloat32);
  // In float32 it is LibTorch's linear, exactly.
  EXPECT_TRUE(torch::equal(model::mixed_linear(x, w, b), torch::nn::functional::linear(x, w, b)));
}

TEST(MixedLinear, WeightCopiesFollowTheWeightAndFusedAdamWRefreshesThem) {
  SKIP_WITHOUT_BF16();
  torch::manual_seed(8);
  auto& cache = model::bf16_weights();
  auto w = torch::randn({16, 8}).requires_grad_(true);
  const auto c1 = cache.get(w);
  EXPECT_EQ(cache.get(w).data_ptr(), c1.data_ptr());   // cached
  EXPECT_TRUE(torch::equal(c1.view(torch::kInt16), w.detach().to(torch::kBFloat16).view(torch::kInt16)));
  {
    torch::NoGradGuard no_grad;
    w.mul_(2.0);   // an in-place change bumps the version: a new copy
  }
  EXPECT_TRUE(torch::equal(cache.get(w).to(torch::kFloat32), w.detach().to(torch::kBFloat16).to(torch::kFloat32)));
  // A view (rows of a fused projection) has a copy of its own.
  const auto rows = w.narrow(0, 4, 8);
  EXPECT_TRUE(torch::equal(cache.get(rows).to(torch::kFloat32), rows.detach().to(torch::kBFloat16).to(torch::kFloat32)));
  // FusedAdamW writes the new weight's bf16 copy in its own pass; the cache then hands it out
  // without converting again, and it equals the rounded new weight.
  train::FusedAdamW opt({w}, torch::optim::AdamWOptions(0.1));
  w.mutable_grad() = torch::randn({16, 8});
  const auto before = cache.get(w);
  opt.step();
  const auto after = cache.get(w);
  EXPECT_EQ(after.data_ptr(), before.data_ptr());
  EXPECT_TRUE(torch::equal(after.view(torch::kInt16), w.detach().to(torch::kBFloat16).view(torch::kInt16)));
  // The view's copy is stale now (the version moved) and is converted again.
  EXPECT_TRUE(torch::equal(cache.get(w.narrow(0, 4, 8)).to(torch::kFloat32),
                           w.detach().narrow(0, 4, 8).to(torch::kBFloat16).to(torch::kFloat32)));
}

// The attention layers' projection of the current frames and the memory in one node
// (mixed_linear_with_memory): outputs and all three gradients against float64 LibTorch products
// of the same operands (in bf16-mixed: of the bf16-rounded operands, gradients included), for the
// self-attention layout (memory from row hd of a 3 hd projection) and the cross-attention one (all
// rows), with the memory's gradient needed or not, and with only one output used.
TEST(MixedLinear, WithMemoryEqualsTwoProductsInBothPrecisions) {
  torch::manual_seed(12);
  const int64_t B = 2, Q = 7, M = 5, in = 24, hd = 8;
  std::vector<Precision> precisions = {Precision::Float32};
  if (model::bf16_support().usable()) precisions.push_back(Precision::BF16Mixed);
  for (const auto precision : precisions)
    for (const int64_t row0 : {hd, int64_t{0}})
      for (const bool mem_grad : {false, true})
        for (const bool both_used : {true, false}) {
          SCOPED_TRACE(std::string(model::precision_name(precision)) + " row0 " + std::to_string(row0) + " mem_grad " +
                       std::to_string(mem_grad) + " both " + std::to_string(both_used));
          const bool bf16 = precision == Precision::BF16Mixed;
          const int64_t out = row0 + 2 * hd;
          const auto x = torch::randn({B, Q, in}).requires_grad_(true);
          const auto mem = torch::randn({B, M, in}).requires_grad_(mem_grad);
          const auto w = (torch::randn({out, in}) * 0.3).requires_grad_(true);
          const auto g = torch::randn({B, Q, out}), gm = torch::randn({B, M, out - row0});
          torch::Tensor y, ym;
          {
            const model::PrecisionScope scope(precision);
            std::tie(y, ym) = model::mixed_linear_with_memory(x, mem, w, row0);
          }
          ASSERT_EQ(y.sizes(), (std::vector<int64_t>{B, Q, out}));
          ASSERT_EQ(ym.sizes(), (std::vector<int64_t>{B, M, out - row0}));
          EXPECT_EQ(y.scalar_type(), torch::kFloat32);
          EXPECT_EQ(ym.scalar_type(), torch::kFloat32);
          // float64 reference: the same operands, rounded to bf16 where the product takes bf16.
          const auto op = [&](const torch::Tensor& t) { return bf16 ? rounded(t.detach()) : t.detach().to(torch::kFloat64); };
          const auto xr = op(x).requires_grad_(true), mr = op(mem).requires_grad_(true), wr = op(w).requires_grad_(true);
          const auto yr = torch::matmul(xr, wr.t()), ymr = torch::matmul(mr, wr.narrow(0, row0, out - row0).t());
          EXPECT_LT(max_abs_diff(y.to(torch::kFloat64), yr), 1e-5);
          EXPECT_LT(max_abs_diff(ym.to(torch::kFloat64), ymr), 1e-5);
          if (bf16) {
            EXPECT_GT(max_abs_diff(y, torch::matmul(x, w.t())), 1e-4);   // the operands were rounded
          }
          // Gradients: the float32 path sums dY^T X in float32 (tolerance for sums over B*Q rows);
          // bf16 rounds dY as well.
          torch::Tensor loss = (y * g).sum(), loss_r = (yr * op(g)).sum();
          if (both_used) {
            loss = loss + (ym * gm).sum();
            loss_r = loss_r + (ymr * op(gm)).sum();
          }
          std::vector<torch::Tensor> leaves = {x, w}, leaves_r = {xr, wr};
          if (mem_grad) {
            leaves.push_back(mem);
            leaves_r.push_back(mr);
          }
          const auto grads = torch::autograd::grad({loss}, leaves, {}, c10::nullopt, false, /*allow_unused=*/true);
          const auto grads_r = torch::autograd::grad({loss_r}, leaves_r, {}, c10::nullopt, false, true);
          for (size_t i = 0; i < leaves.size(); ++i) {
            SCOPED_TRACE("gradient " + std::to_string(i));
            const auto want = grads_r[i].defined() ? grads_r[i] : torch::zeros_like(leaves_r[i]);
            ASSERT_TRUE(grads[i].defined() || !grads_r[i].defined());
            const auto got = grads[i].defined() ? grads[i].to(torch::kFloat64) : torch::zeros_like(want);
            EXPECT_EQ(got.sizes(), want.sizes());
            EXPECT_LT(max_abs_diff(got, want), 1e-4);
            if (grads[i].defined()) {
              EXPECT_EQ(grads[i].scalar_type(), torch::kFloat32);
            }
          }
        }
  // Shapes that do not fit are an error naming them.
  const std::string bad = error_of([] { model::mixed_linear_with_memory(torch::randn({1, 2, 4}), torch::randn({1, 3, 5}), torch::randn({6, 4}), 2); });
  EXPECT_NE(bad.find("mixed_linear_with_memory"), std::string::npos) << bad;
  EXPECT_NE(error_of([] { model::mixed_linear_with_memory(torch::randn({1, 2, 4}), torch::randn({1, 3, 4}), torch::randn({6, 4}), 6); }),
            "");
}

// The fused attention's bf16 products against the float64 reference: within bf16's rounding of
// the operands, and clearly not the float32 result.
TEST(FusedAttention, Bf16ProductsMatchTheReferenceWithinBf16Rounding) {
  SKIP_WITHOUT_BF16();
  torch::manual_seed(9);
  const int64_t B = 2, Q = 9, M = 6, H = 3, D = 16, K = M + Q;
  const auto qkv = torch::randn({B, K, 3 * H * D});
  std::vector<torch::Tensor> leaves = {qkv.narrow(1, M, Q).narrow(2, 0, H * D).reshape({B, Q, H, D}),
                                       qkv.narrow(2, H * D, H * D).reshape({B, K, H, D}),
                                       qkv.narrow(2, 2 * H * D, H * D).reshape({B, K, H, D}),
                                       torch::randn({K + 1, H, D}), torch::randn({H, D}) * 0.5, torch::randn({H, D}) * 0.5};
  for (auto& t : leaves) t = t.detach().requires_grad_(true);
  auto kc = torch::zeros({B, K}, torch::kInt64);
  kc[0].narrow(0, 0, 2).fill_(3);
  const auto mask = model::attention_mask(kc.narrow(1, M, Q), kc, 12);
  const double scale = 1.0 / std::sqrt(static_cast<double>(D));
  torch::Tensor out;
  {
    const model::PrecisionScope bf16(Precision::BF16Mixed);
    out = model::fused_relative_attention(leaves[0], leaves[1], leaves[2], leaves[3], leaves[4], leaves[5], mask, scale,
                                          0.0, true);
  }
  std::vector<torch::Tensor> ref_leaves;
  for (const auto& t : leaves) ref_leaves.push_back(t.detach().to(torch::kFloat64).requires_grad_(true));
  const auto ref = model::relative_attention_reference(ref_leaves[0], ref_leaves[1], ref_leaves[2], ref_leaves[3],
                                                       ref_leaves[4], ref_leaves[5], mask, scale, 0.0, true);
  const auto f32 = model::fused_relative_attention(leaves[0], leaves[1], leaves[2], leaves[3], leaves[4], leaves[5], mask,
                                                   scale, 0.0, true);
  const double err = max_abs_diff(out.to(torch::kFloat64), ref) / ref.abs().max().item<double>();
  EXPECT_LT(err, 2e-2);
  EXPECT_GT(max_abs_diff(out, f32), 1e-5);   // the bf16 path ran
  const auto g = torch::randn_like(out);
  const auto grads = torch::autograd::grad({out}, leaves, {g});
  const auto grads_ref = torch::autograd::grad({ref}, ref_leaves, {g.to(torch::kFloat64)});
  for (size_t i = 0; i < leaves.size(); ++i) {
    SCOPED_TRACE(i);
    const double scale_i = grads_ref[i].abs().max().item<double>();
    EXPECT_LT(max_abs_diff(grads[i].to(torch::kFloat64), grads_ref[i]) / scale_i, 3e-2);
    EXPECT_EQ(grads[i].scalar_type(), torch::kFloat32);
  }
}

// With attention dropout the bf16 path drops the same probabilities as the float32 path (the same
// counter-based masks from the same seed), forward and backward.
TEST(FusedAttention, Bf16AttentionDropoutDropsWhatFloat32Drops) {
  SKIP_WITHOUT_BF16();
  torch::manual_seed(11);
  const int64_t B = 2, Q = 7, M = 5, H = 2, D = 16, K = M + Q;
  std::vector<torch::Tensor> leaves = {torch::randn({B, Q, H, D}), torch::randn({B, K, H, D}), torch::randn({B, K, H, D}),
                                       torch::randn({K + 1, H, D}), torch::randn({H, D}), torch::randn({H, D})};
  for (auto& t : leaves) t.requires_grad_(true);
  const auto kc = torch::zeros({B, K}, torch::kInt64);
  const auto mask = model::attention_mask(kc.narrow(1, M, Q), kc, -1);
  const auto run = [&](Precision p) {
    const model::PrecisionScope scope(p);
    torch::manual_seed(12);   // the dropout seed
    const auto out = model::fused_relative_attention(leaves[0], leaves[1], leaves[2], leaves[3], leaves[4], leaves[5],
                                                     mask, 0.25, 0.4, true);
    auto grads = torch::autograd::grad({out}, leaves, {torch::ones_like(out)});
    grads.insert(grads.begin(), out);
    return grads;
  };
  const auto a = run(Precision::Float32), b = run(Precision::BF16Mixed);
  for (size_t i = 0; i < a.size(); ++i) {
    SCOPED_TRACE(i);
    EXPECT_LT(max_abs_diff(a[i], b[i]) / a[i].abs().max().item<double>(), 3e-2);
  }
  // A different seed drops other probabilities: the outputs differ by far more.
  torch::manual_seed(13);
  const auto other = model::fused_relative_attention(leaves[0], leaves[1], leaves[2], leaves[3], leaves[4], leaves[5], mask,
                                                     0.25, 0.4, true);
  EXPECT_GT(max_abs_diff(other, a[0]) / a[0].abs().max().item<double>(), 0.1);
}

// The whole model in bf16-mixed against float32, same weights and inputs: outputs and gradients
// agree to bf16's rounding.
TEST(GestureModel, Bf16MixedAgreesWithFloat32) {
  SKIP_WITHOUT_BF16();
  torch::manual_seed(10);
  model::ModelConfig cfg;
  cfg.variant = model::Variant::Cross;
  cfg.text_dim = 24;
  cfg.audio_dim = 20;
  cfg.pose_dim = 15;
  cfg.n_speakers = 3;
  cfg.d_model = 64;
  cfg.n_head = 4;
  cfg.d_head = 16;
  cfg.d_inner = 128;
  cfg.n_self_layers = 2;
  cfg.n_cross_layers = 1;
  cfg.dropout = 0.0;
  cfg.seg_len = 8;
  cfg.mem_len = 8;
  model::GestureModel net(cfg);
  net->train();
  const int64_t B = 3, W = cfg.seg_len;
  model::SpeakerInputs main, inter;
  for (auto* in : {&main, &inter}) {
    in->audio = torch::randn({B, W, cfg.audio_dim});
    in->text = torch::randn({B, W, cfg.text_dim});
    in->speaker = torch::randint(0, cfg.n_speakers, {B}, torch::kInt64);
  }
  const auto clips = torch::arange(B, torch::kInt64).unsqueeze(1).expand({B, W}).contiguous();
  const auto run = [&](Precision p) {
    const model::PrecisionScope scope(p);
    net->zero_grad();
    const auto first = net->forward(main, inter, clips, {});   // fills the memory
    const auto out = net->forward(main, inter, clips, first.memory);
    out.pose.square().mean().backward();
    std::vector<torch::Tensor> grads;
    for (const auto& p : net->parameters()) grads.push_back(p.grad().clone());
    return std::make_pair(out.pose.detach(), grads);
  };
  const auto [y32, g32] = run(Precision::Float32);
  const auto [y16, g16] = run(Precision::BF16Mixed);
  const double rel = max_abs_diff(y16, y32) / y32.abs().max().item<double>();
  EXPECT_LT(rel, 3e-2);
  EXPECT_GT(rel, 1e-6);   // bf16 products really ran
  // Gradients: the whole set points the same way and has the same size.
  torch::Tensor a = torch::cat([&] { std::vector<torch::Tensor> v; for (auto& t : g32) v.push_back(t.flatten()); return v; }());
  torch::Tensor b = torch::cat([&] { std::vector<torch::Tensor> v; for (auto& t : g16) v.push_back(t.flatten()); return v; }());
  const double cosine = (a * b).sum().item<double>() / (a.norm().item<double>() * b.norm().item<double>());
  EXPECT_GT(cosine, 0.995);
  EXPECT_NEAR(b.norm().item<double>() / a.norm().item<double>(), 1.0, 0.03);
}

// stories260K (a real trained Llama) in bf16-mixed against float32: every layer's hidden states
// within the stated tolerance (relative RMS error below 1% and a per-token cosine above 0.9999;
// docs/performance.md "bfloat16" has the measured values), and its documented greedy story
// unchanged.
TEST(LlmModel, Stories260KInBf16MatchesFloat32WithinTheStatedTolerance) {
  SKIP_WITHOUT_BF16();
  LLANIM_ASSET_OR_SKIP(hf, "stories260K/hf");
  const std::vector<int64_t> ids = {1, 403, 407, 261, 378, 432, 383, 286, 261, 376, 298, 315, 421, 395, 317, 426};
  llm::LlamaOptions bf16_opts;
  bf16_opts.bf16 = true;
  const auto f32 = llm::LlamaModel::open(hf), b16 = llm::LlamaModel::open(hf, bf16_opts);
  ASSERT_FALSE(f32->bf16());
  ASSERT_TRUE(b16->bf16());
  for (int64_t l = 1; l <= f32->config().n_layers; ++l) {
    SCOPED_TRACE(l);
    const auto a = f32->hidden_states({ids}, l).front(), b = b16->hidden_states({ids}, l).front();
    const double rel = (a - b).norm().item<double>() / a.norm().item<double>();
    EXPECT_LT(rel, 1e-2);
    EXPECT_GT(rel, 1e-5);   // the products really were bf16
    const auto cos = torch::nn::functional::cosine_similarity(a, b, torch::nn::functional::CosineSimilarityFuncOptions().dim(1));
    EXPECT_GT(cos.min().item<double>(), 0.9999);
    std::printf("stories260K layer %lld: bf16 against float32 relative RMS error %.2e, lowest per-token cosine %.6f\n",
                static_cast<long long>(l), rel, cos.min().item<double>());
  }
  EXPECT_EQ(b16->generate_greedy({1}, 30), f32->generate_greedy({1}, 30));
}

}  // namespace
}  // namespace llanim
