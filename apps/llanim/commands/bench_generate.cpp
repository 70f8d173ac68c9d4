// `llanim bench generate`: generation speed of the gesture model: windows of W frames for a batch
// of clips, forward only without gradients, the memory (and its cached keys/values) carried from
// window to window as `llanim generate` does. Prints generated frames/s and the real-time factor
// against the target of 25x real time (750 frames/s at 30 fps) on 2 cores.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>
#include <fstream>
#include <optional>

#include "apps/llanim/commands/bench.h"
#include "core/model/attention_kernel.h"
#include "core/model/cpu_runtime.h"
#include "core/model/gesture_model.h"

namespace llanim::cli::bench {
namespace {

constexpr double kTargetFps = 750.0;

// The options of `bench generate`.
struct GenerateBenchArgs {
  ConfigOptions config;
  int64_t batch = 16;
  int windows = 8;
  int warmup = 2;
  int contend = 0;
  std::string profile;
  std::vector<std::string> precision_names;
};

// The benchmark's workload: the model in evaluation mode and random features of the config's
// dimensions for a batch of B clips, one window of W frames (the same window again and again),
// and what the last pass of windows measured.
struct GenerateBench {
  const GenerateBenchArgs& a;
  const model::ModelConfig mc;
  const int64_t B, W;
  model::GestureModel net{nullptr};
  model::SpeakerInputs main, inter;
  torch::Tensor clips;
  // The GEMM rate sampled before and after every timed window (bench.h, GemmRateSamples): its
  // mean is the roofline the achieved rate is compared with.
  GemmRateSamples* sampling = nullptr;
  bool profile_pass = false;
  std::vector<double> times;   // wall seconds of each timed window
  double cpu = 0;              // process CPU seconds of the timed windows
  std::string trace;

  GenerateBench(const GenerateBenchArgs& args, const config::Config& cfg)
      : a(args), mc(model::ModelConfig::from_config(cfg)), B(args.batch), W(mc.seg_len) {
    torch::manual_seed(cfg.get_int("runtime.seed"));
    net = model::GestureModel(mc);
    net->eval();
    for (auto* in : {&main, &inter}) {
      if (mc.uses_text()) in->text = torch::randn({B, W, mc.text_dim});
      if (mc.uses_audio()) in->audio = torch::randn({B, W, mc.audio_dim});
      in->speaker = torch::randint(0, mc.n_speakers, {B}, torch::kInt64);
    }
    clips = torch::arange(B, torch::kInt64).unsqueeze(1).expand({B, W}).contiguous();
  }
};

// One pass: `warmup` untimed and `windows` timed windows, the memory carried from a fresh start;
// returns the generated frames/s.
double run_windows(GenerateBench& g) {
  using clock = std::chrono::steady_clock;
  const int warmup = g.a.warmup, windows = g.a.windows;
  model::Memory memory;
  g.times.clear();
  g.cpu = 0;
  // With --profile, one more window after the timed ones (once per run) is recorded.
  const int extra = g.profile_pass && g.trace.empty() ? 1 : 0;
  for (int s = 0; s < warmup + windows + extra; ++s) {
    std::optional<OperatorProfile> recorder;
    if (s == warmup + windows) recorder.emplace();
    if (g.sampling && s >= warmup && s < warmup + windows) g.sampling->sample();
    const std::clock_t cpu0 = std::clock();
    const auto a = clock::now();
    auto out = g.net->forward(g.main, g.inter, g.clips, memory);
    memory = std::move(out.memory);
    const double t = std::chrono::duration<double>(clock::now() - a).count();
    if (recorder) g.trace = recorder->finish();
    if (s >= warmup && !recorder) {
      g.times.push_back(t);
      g.cpu += static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
    }
  }
  double total = 0;
  for (double t : g.times) total += t;
  return static_cast<double>(g.B * g.W) * static_cast<double>(g.times.size()) / total;
}

// FLOPs per generated frame with the caches (transformer_xl.h, relative_attention.h), from
// `flops`, the count without them: no layer projects its memory or the position table again; the
// UEA form of the first cross layer instead projects the current encoder output once more for
// its cache.
double cached_flops(const model::ModelConfig& mc, double flops, int64_t B) {
  const int64_t W = mc.seg_len;
  const double d = static_cast<double>(mc.d_model), hd = static_cast<double>(mc.n_head * mc.d_head);
  const double memory_kv = (static_cast<double>(mc.mem_len) / static_cast<double>(W)) * 2.0 * d * 2.0 * hd;
  const double positions = static_cast<double>(mc.mem_len + W + 1) / static_cast<double>(W * B) * 2.0 * d * hd;
  const double extra = (mc.n_cross_layers > 0 && mc.cross_memory == model::ModelConfig::CrossMemory::Main) ? 2.0 * d * 2.0 * hd : 0.0;
  return flops - static_cast<double>(mc.n_layers()) * (memory_kv + positions) + extra;
}

// One precision's pass on the same model and inputs, its own GEMM rate sampled between the
// windows (the roofline of that precision); the last precision also runs the --profile window.
// Prints the precision's figures and returns its frames/s; `done` is cached_flops.
double time_precision(GenerateBench& g, model::Precision precision, bool last, double done) {
  const GenerateBenchArgs& a = g.a;
  const int64_t B = g.B, W = g.W;
  const model::PrecisionScope scope(precision);
  GemmRateSamples gemm(precision);
  g.sampling = &gemm;
  if (!last) g.profile_pass = false;
  else g.profile_pass = !a.profile.empty();
  run_windows(g);
  gemm.sample();
  g.sampling = nullptr;   // the contention pass compares with the idle frames/s only
  double total = 0;
  for (double t : g.times) total += t;
  const double fps = static_cast<double>(B * W) * static_cast<double>(g.times.size()) / total;
  const int threads = torch::get_num_threads();
  std::printf("\n== precision %s\n", model::precision_name(precision));
  std::printf("threads      %d; attention products on %s; %lld clips x %d windows after %d warm-up\n",
              threads, model::attention_gemm_library(),
              static_cast<long long>(B), a.windows, a.warmup);
  std::printf("window       %8.1f ms per batch of %lld x %lld frames; CPU time %.0f%% of %d thread(s) x wall time, "
              "%.1f frames per CPU-second\n",
              1e3 * total / static_cast<double>(g.times.size()), static_cast<long long>(B), static_cast<long long>(W),
              100.0 * g.cpu / (total * threads), threads,
              static_cast<double>(B * W) * static_cast<double>(g.times.size()) / g.cpu);
  std::printf("GEMM         %.1f GFLOP/s %s (720x1024 * 1024x4096; mean of %zu samples between the windows, %.1f-%.1f) "
              "-> roofline %.0f frames/s\n",
              gemm.mean(), gemm.kind(), gemm.count(), gemm.min(), gemm.max(), gemm.mean() * 1e9 / done);
  std::printf("generation   %8.1f frames/s  %6.1f GFLOP/s  = %.1fx real time at 30 fps (target %.0f frames/s = 25x), "
              "%.0f%% of the %s roofline\n",
              fps, fps * done / 1e9, fps / 30.0, kTargetFps, 100.0 * fps * done / 1e9 / gemm.mean(), gemm.kind());
  if (!a.profile.empty() && last) {
    std::ofstream(a.profile) << g.trace;
    print_profile(g.trace, 25, "one window (profiled, so slower)");
  }
  return fps;
}

void print_precision_ratios(const std::vector<model::Precision>& precisions, const std::vector<double>& rates) {
  if (rates.size() <= 1) return;
  std::printf("\n");
  for (size_t i = 1; i < rates.size(); ++i)
    std::printf("ratio        %s: %.2fx the %s frames/s of the same run (target 2.5x for bf16-mixed)\n",
                model::precision_name(precisions[i]), rates[i] / rates[0], model::precision_name(precisions[0]));
}

void run_generate_bench(const GenerateBenchArgs& a) {
  const auto cfg = a.config.resolve();
  model::tune_cpu_runtime();
  GenerateBench g(a, cfg);
  const model::ModelConfig& mc = g.mc;
  torch::NoGradGuard no_grad;
  std::printf("model        %s variant: %lld self + %lld cross layers, d_model %lld, W %lld, memory %lld (keys/values cached)\n",
              model::variant_name(mc.variant), static_cast<long long>(mc.n_self_layers), static_cast<long long>(mc.n_cross_layers),
              static_cast<long long>(mc.d_model), static_cast<long long>(g.W), static_cast<long long>(mc.mem_len));
  const double flops = g.net->flops_per_frame(false, g.B);
  const double done = cached_flops(mc, flops, g.B);
  std::printf("FLOPs        %.3f GFLOP per generated frame (%.3f without the key/value and position caches)\n",
              done / 1e9, flops / 1e9);
  // Each precision in turn on the same model and inputs.
  const auto precisions = bench_precisions(a.precision_names);
  std::vector<double> rates;
  double fps = 0;
  for (size_t i = 0; i < precisions.size(); ++i) {
    fps = time_precision(g, precisions[i], i + 1 == precisions.size(), done);
    rates.push_back(fps);
  }
  print_precision_ratios(precisions, rates);
  const model::PrecisionScope default_precision(precisions.back());
  report_contention(a.contend, "frames/s", fps, [&g] { return run_windows(g); });
}

BenchRegistrar reg("generate", "Generated frames/s of the gesture model (forward only, memory carried)", [](CLI::App& sub) {
  auto a = std::make_shared<GenerateBenchArgs>();
  a->config.deterministic_by_default = false;  // the benchmark measures the adaptive thread count
  add_config_options(sub, a->config);
  sub.add_option("--profile", a->profile, "write a chrome trace of the last window to FILE and print the top operators");
  sub.add_option("--contend", a->contend, "then time it again next to K busy processes (fraction of the idle figure)")
      ->check(CLI::NonNegativeNumber);
  sub.add_option("--batch", a->batch, "clips generated together")->check(CLI::PositiveNumber);
  sub.add_option("--windows", a->windows, "timed windows of W frames per clip")->check(CLI::PositiveNumber);
  sub.add_option("--warmup", a->warmup, "untimed windows first (fill the memory)")->check(CLI::NonNegativeNumber);
  add_precision_option(sub, a->precision_names);
  sub.callback([a] { run_generate_bench(*a); });
});

}  // namespace
}  // namespace llanim::cli::bench
