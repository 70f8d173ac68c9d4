// `llanim bench train`: training speed of the gesture model: random features of the config's
// dimensions and random smooth motion on the GENEA skeleton as targets, one AdamW step per
// segment (forward with the memory carried, the full loss, backward, optimiser step), as the
// trainer runs it. Prints training frames/s and the achieved GFLOP/s from the model's FLOP count,
// against the Python reference (120 frames/s at batch 4, SPEC 7) and the matrix-product roofline
// (the float32 GEMM rate measured here, in the same process, just before).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <map>
#include <random>
#include <sstream>

#include <nlohmann/json.hpp>
#include <torch/csrc/autograd/profiler_legacy.h>

#include "apps/llanim/commands/bench.h"
#include "core/model/attention_kernel.h"
#include "core/model/cpu_runtime.h"
#include "core/model/gesture_model.h"
#include "core/motion/bvh.h"
#include "core/motion/pose.h"
#include "core/util/error.h"
#include "core/util/system_info.h"
#include "data/synth/genea_skeleton.h"
#include "train/fused_adamw.h"
#include "train/loss.h"

namespace llanim::cli::bench {
namespace {

namespace fs = std::filesystem;
constexpr double kPythonTrainFps = 120.0;      // SPEC 7: PyTorch at the LLAnimation shape, batch 4, 2 threads
constexpr double kSpecRooflineFps = 230.0;     // SPEC 7: the GEMM roofline of that work on two threads

// Smooth random motion: every channel a sinusoid around a random offset (rotations within about
// +-35 degrees, the root wandering some tens of cm).
motion::BvhMotion random_motion(const motion::Skeleton& sk, int64_t frames, uint32_t seed) {
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  motion::BvhMotion m;
  m.skeleton = sk;
  m.num_frames = frames;
  m.frame_time = 1.0 / 30.0;
  m.values.assign(static_cast<size_t>(frames * sk.num_channels), 0.0);
  for (const auto& j : sk.joints)
    for (size_t k = 0; k < j.channels.size(); ++k) {
      const bool rot = motion::is_rotation(j.channels[k]);
      const double off = rot ? 30.0 * (u(rng) - 0.5) : 20.0 * (u(rng) - 0.5), amp = rot ? 20.0 * u(rng) : 15.0 * u(rng);
      const double freq = 0.1 + 1.4 * u(rng), phase = 6.2832 * u(rng);
      for (int64_t f = 0; f < frames; ++f)
        m.values[static_cast<size_t>(f * sk.num_channels + j.first_channel + static_cast<int>(k))] =
            off + amp * std::sin(6.2832 * freq * static_cast<double>(f) / 30.0 + phase);
    }
  return m;
}

// Totals of the operators in a chrome trace written by the legacy autograd profiler (inclusive
// times: nested operators count in their callers too), largest first.
void print_profile(const std::string& trace, int top) {
  const auto events = nlohmann::json::parse(trace);
  std::map<std::string, std::pair<double, int64_t>> total;   // name -> (microseconds, calls)
  for (const auto& e : events) {
    if (!e.is_object() || e.value("ph", "") != "X") continue;
    auto& t = total[e.value("name", "?")];
    t.first += e.value("dur", 0.0);
    t.second += 1;
  }
  std::vector<std::pair<std::string, std::pair<double, int64_t>>> rows(total.begin(), total.end());
  std::sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) { return a.second.first > b.second.first; });
  std::printf("profile      one step, inclusive times of the %d largest operators:\n", top);
  for (int i = 0; i < top && i < static_cast<int>(rows.size()); ++i)
    std::printf("  %10.1f ms %6lld x  %s\n", rows[i].second.first / 1e3, static_cast<long long>(rows[i].second.second),
                rows[i].first.c_str());
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v[v.size() / 2];
}

BenchRegistrar reg("train", "Training frames/s and GFLOP/s of the gesture model (AdamW steps on random data)", [](CLI::App& sub) {
  auto opts = std::make_shared<ConfigOptions>();
  auto batch = std::make_shared<int64_t>(8);
  auto steps = std::make_shared<int>(5);
  auto warmup = std::make_shared<int>(2);
  auto header = std::make_shared<std::string>();
  auto torch_adamw = std::make_shared<bool>(false);
  auto plain_runtime = std::make_shared<bool>(false);
  auto profile = std::make_shared<std::string>();
  add_config_options(sub, *opts);
  sub.add_option("--batch", *batch, "streams per step (B)")->check(CLI::PositiveNumber);
  sub.add_option("--steps", *steps, "timed steps (the median is reported)")->check(CLI::PositiveNumber);
  sub.add_option("--warmup", *warmup, "untimed steps first (2 fill the memory to mem_len at the paper's sizes)")
      ->check(CLI::NonNegativeNumber);
  sub.add_option("--header", *header, "BVH file whose skeleton to use (default: the GENEA header from the assets)");
  sub.add_flag("--torch-adamw", *torch_adamw, "use LibTorch's AdamW instead of the one-pass FusedAdamW");
  sub.add_flag("--plain-runtime", *plain_runtime, "keep LibTorch's allocator (no caching allocator, cpu_runtime.h)");
  sub.add_option("--profile", *profile, "write a chrome trace of the last step to FILE and print the top operators");
  sub.callback([opts, batch, steps, warmup, header, torch_adamw, plain_runtime, profile] {
    const auto cfg = opts->resolve();
    model::CpuRuntimeOptions rt;
    rt.caching_allocator = !*plain_runtime;
    model::tune_cpu_runtime(rt);
    const fs::path header_path = header->empty() ? find_asset("genea2023/skeleton_header.bvh") : fs::path(*header);
    const motion::Skeleton skeleton =
        header_path.empty() ? data::synth::genea2023_skeleton() : motion::read_bvh_skeleton(header_path);
    const auto layout = motion::PoseLayout::from(skeleton);
    model::ModelConfig mc = model::ModelConfig::from_config(cfg);
    mc.pose_dim = layout.dim();
    const int64_t B = *batch, W = mc.seg_len;

    // Targets: smooth random motion, normalised with its own statistics; features: Gaussian noise.
    torch::manual_seed(cfg.get_int("runtime.seed"));
    const auto pose = motion::bvh_to_pose(random_motion(skeleton, B * W, 1));
    const auto norm = motion::Normalizer::fit(motion::Normalizer::Kind::Standard, pose.to(torch::kFloat64));
    const auto target = norm.normalize(pose).view({B, W, layout.dim()}).contiguous();
    model::SpeakerInputs main, inter;
    for (auto* in : {&main, &inter}) {
      if (mc.uses_text()) in->text = torch::randn({B, W, mc.text_dim});
      if (mc.uses_audio()) in->audio = torch::randn({B, W, mc.audio_dim});
      in->speaker = torch::randint(0, mc.n_speakers, {B}, torch::kInt64);
    }
    const auto clips = torch::arange(B, torch::kInt64).unsqueeze(1).expand({B, W}).contiguous();
    const auto valid = torch::ones({B, W});

    model::GestureModel net(mc);
    net->train();
    int64_t n_params = 0;
    for (const auto& p : net->parameters()) n_params += p.numel();
    const train::GestureLoss loss(skeleton, layout, norm, train::LossWeights::from_config(cfg));
    const auto betas = cfg.get_doubles("train.betas");
    if (betas.size() != 2) throw Error("config key 'train.betas': expected two numbers");
    const auto adamw = torch::optim::AdamWOptions(cfg.get_double("train.lr"))
                           .weight_decay(cfg.get_double("train.weight_decay"))
                           .betas({betas[0], betas[1]});
    std::unique_ptr<torch::optim::Optimizer> opt_ptr;
    if (*torch_adamw)
      opt_ptr = std::make_unique<torch::optim::AdamW>(net->parameters(), adamw);
    else
      opt_ptr = std::make_unique<train::FusedAdamW>(net->parameters(), adamw);
    auto& opt = *opt_ptr;
    const double clip_norm = cfg.get_double("train.grad_clip");

    // The GEMM rate before and after the timed steps (the machine may be shared): their mean is
    // the roofline the achieved rate is compared with.
    const double gemm_before = sysinfo::measure_matmul_gflops(720, 1024, 4096);
    using clock = std::chrono::steady_clock;
    const auto secs = [](clock::time_point a, clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
    std::vector<double> t_fwd, t_loss, t_bwd, t_opt, t_step, t_cpu;
    model::Memory memory;
    double last_loss = 0;
    std::ostringstream trace;
    for (int s = 0; s < *warmup + *steps; ++s) {
      std::unique_ptr<torch::autograd::profiler::RecordProfile> recorder;
      if (!profile->empty() && s == *warmup + *steps - 1)
        recorder = std::make_unique<torch::autograd::profiler::RecordProfile>(trace);
      const std::clock_t cpu0 = std::clock();
      const auto a = clock::now();
      auto out = net->forward(main, inter, clips, memory);
      const auto b = clock::now();
      const auto terms = loss(out.pose, target, valid);
      const auto c = clock::now();
      for (auto& p : net->parameters()) p.mutable_grad() = torch::Tensor();   // set to none: no zeroing pass
      terms.total.backward();
      const auto d = clock::now();
      if (clip_norm > 0) torch::nn::utils::clip_grad_norm_(net->parameters(), clip_norm);
      opt.step();
      const auto e = clock::now();
      memory = std::move(out.memory);
      last_loss = terms.total.item<double>();
      recorder.reset();
      if (s < *warmup) continue;
      t_fwd.push_back(secs(a, b));
      t_loss.push_back(secs(b, c));
      t_bwd.push_back(secs(c, d));
      t_opt.push_back(secs(d, e));
      t_step.push_back(secs(a, e));
      t_cpu.push_back(static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC);
    }
    const double gemm_after = sysinfo::measure_matmul_gflops(720, 1024, 4096), gemm = 0.5 * (gemm_before + gemm_after);
    const double step = median(t_step), fps = static_cast<double>(B * W) / step;
    const double flops = net->flops_per_frame(true, B);
    const double gflops = fps * flops / 1e9;
    const double roofline = gemm * 1e9 / flops;
    std::printf("model        %s variant: %lld self + %lld cross layers, d_model %lld, %lld x %lld heads, d_inner %lld, "
                "W %lld, memory %lld; %.1f M parameters\n",
                mc.variant.c_str(), static_cast<long long>(mc.n_self_layers), static_cast<long long>(mc.n_cross_layers),
                static_cast<long long>(mc.d_model), static_cast<long long>(mc.n_head), static_cast<long long>(mc.d_head),
                static_cast<long long>(mc.d_inner), static_cast<long long>(W), static_cast<long long>(mc.mem_len),
                static_cast<double>(n_params) / 1e6);
    std::printf("data         batch %lld x %lld frames, text %lld / audio %lld features, pose %lld (%s), memory %lld frames\n",
                static_cast<long long>(B), static_cast<long long>(W), static_cast<long long>(mc.uses_text() ? mc.text_dim : 0),
                static_cast<long long>(mc.uses_audio() ? mc.audio_dim : 0), static_cast<long long>(layout.dim()),
                header_path.empty() ? "built-in GENEA skeleton" : header_path.string().c_str(),
                static_cast<long long>(memory.length()));
    std::printf("runtime      %d threads; BLAS attention kernel %s; %s allocator; %s; median of %d steps after %d "
                "warm-up; loss %.4f\n",
                torch::get_num_threads(), model::attention_blas_available() ? "yes" : "no (LibTorch fallback)",
                *plain_runtime ? "LibTorch's" : "caching", *torch_adamw ? "LibTorch AdamW" : "FusedAdamW", *steps,
                *warmup, last_loss);
    std::printf("step         %8.1f ms  (forward %.1f, loss %.1f, backward %.1f, AdamW %.1f)\n", 1e3 * step,
                1e3 * median(t_fwd), 1e3 * median(t_loss), 1e3 * median(t_bwd), 1e3 * median(t_opt));
    // On a shared machine the wall time includes time the threads spent descheduled; the process
    // CPU time per step (all threads) shows how much of the machine the run actually had.
    const double cpu = median(t_cpu), threads = static_cast<double>(torch::get_num_threads());
    std::printf("CPU time     %8.1f ms per step = %.0f%% of %d thread(s) x wall time; %.1f frames per CPU-second\n",
                1e3 * cpu, 100.0 * cpu / (step * threads), torch::get_num_threads(), static_cast<double>(B * W) / cpu);
    std::printf("FLOPs        %.3f GFLOP per training frame (forward + backward products)\n", flops / 1e9);
    std::printf("GEMM         %.1f GFLOP/s (720x1024 * 1024x4096; %.1f before, %.1f after the steps) -> roofline %.0f frames/s\n",
                gemm, gemm_before, gemm_after, roofline);
    std::printf("training     %8.1f frames/s  %6.1f GFLOP/s  = %.2fx the Python reference (%.0f frames/s; target 1.5x), "
                "%.0f%% of the measured roofline, %.0f%% of SPEC's %.0f frames/s (target 75%%)\n",
                fps, gflops, fps / kPythonTrainFps, kPythonTrainFps, 100.0 * fps / roofline,
                100.0 * fps / kSpecRooflineFps, kSpecRooflineFps);
    if (!profile->empty()) {
      std::ofstream(*profile) << trace.str();
      print_profile(trace.str(), 25);
    }
  });
});

}  // namespace
}  // namespace llanim::cli::bench
