// `llanim bench generate`: generation speed of the gesture model: windows of W frames for a batch
// of clips, forward only without gradients, the memory (and its cached keys/values) carried from
// window to window as `llanim generate` does. Prints generated frames/s and the real-time factor
// against the target of 25x real time (750 frames/s at 30 fps) on 2 cores.
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <ctime>

#include "apps/llanim/commands/bench.h"
#include "core/model/attention_kernel.h"
#include "core/model/cpu_runtime.h"
#include "core/model/gesture_model.h"
#include "core/util/system_info.h"

namespace llanim::cli::bench {
namespace {

constexpr double kTargetFps = 750.0;

BenchRegistrar reg("generate", "Generated frames/s of the gesture model (forward only, memory carried)", [](CLI::App& sub) {
  auto opts = std::make_shared<ConfigOptions>();
  auto batch = std::make_shared<int64_t>(16);
  auto windows = std::make_shared<int>(8);
  auto warmup = std::make_shared<int>(2);
  auto contend = std::make_shared<int>(0);
  add_config_options(sub, *opts);
  sub.add_option("--contend", *contend, "then time it again next to K busy processes (fraction of the idle figure)")
      ->check(CLI::NonNegativeNumber);
  sub.add_option("--batch", *batch, "clips generated together")->check(CLI::PositiveNumber);
  sub.add_option("--windows", *windows, "timed windows of W frames per clip")->check(CLI::PositiveNumber);
  sub.add_option("--warmup", *warmup, "untimed windows first (fill the memory)")->check(CLI::NonNegativeNumber);
  sub.callback([opts, batch, windows, warmup, contend] {
    const auto cfg = opts->resolve();
    model::tune_cpu_runtime();
    const model::ModelConfig mc = model::ModelConfig::from_config(cfg);
    const int64_t B = *batch, W = mc.seg_len;
    torch::manual_seed(cfg.get_int("runtime.seed"));
    model::GestureModel net(mc);
    net->eval();
    model::SpeakerInputs main, inter;
    for (auto* in : {&main, &inter}) {
      if (mc.uses_text()) in->text = torch::randn({B, W, mc.text_dim});
      if (mc.uses_audio()) in->audio = torch::randn({B, W, mc.audio_dim});
      in->speaker = torch::randint(0, mc.n_speakers, {B}, torch::kInt64);
    }
    const auto clips = torch::arange(B, torch::kInt64).unsqueeze(1).expand({B, W}).contiguous();
    // The GEMM rate before and after the timed steps (the machine may be shared): their mean is
    // the roofline the achieved rate is compared with.
    const double gemm_before = sysinfo::measure_matmul_gflops(720, 1024, 4096);

    torch::NoGradGuard no_grad;
    using clock = std::chrono::steady_clock;
    std::vector<double> times;
    double cpu = 0;
    // One pass: `warmup` untimed and `windows` timed windows, the memory carried from a fresh start.
    const auto run_windows = [&] {
      model::Memory memory;
      times.clear();
      cpu = 0;
      for (int s = 0; s < *warmup + *windows; ++s) {
        const std::clock_t cpu0 = std::clock();
        const auto a = clock::now();
        auto out = net->forward(main, inter, clips, memory);
        memory = std::move(out.memory);
        const double t = std::chrono::duration<double>(clock::now() - a).count();
        if (s >= *warmup) {
          times.push_back(t);
          cpu += static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC;
        }
      }
      double total = 0;
      for (double t : times) total += t;
      return static_cast<double>(B * W) * static_cast<double>(times.size()) / total;
    };
    run_windows();
    const double gemm_after = sysinfo::measure_matmul_gflops(720, 1024, 4096), gemm = 0.5 * (gemm_before + gemm_after);
    double total = 0;
    for (double t : times) total += t;
    const double fps = static_cast<double>(B * W) * static_cast<double>(times.size()) / total;
    const int threads = torch::get_num_threads();
    const double flops = net->flops_per_frame(false, B);
    std::printf("model        %s variant: %lld self + %lld cross layers, d_model %lld, W %lld, memory %lld (keys/values cached)\n",
                mc.variant.c_str(), static_cast<long long>(mc.n_self_layers), static_cast<long long>(mc.n_cross_layers),
                static_cast<long long>(mc.d_model), static_cast<long long>(W), static_cast<long long>(mc.mem_len));
    std::printf("threads      %d; attention products on %s; %lld clips x %d windows after %d warm-up\n",
                threads, model::attention_gemm_library(),
                static_cast<long long>(B), *windows, *warmup);
    std::printf("window       %8.1f ms per batch of %lld x %lld frames; CPU time %.0f%% of %d thread(s) x wall time, "
                "%.1f frames per CPU-second\n",
                1e3 * total / static_cast<double>(times.size()), static_cast<long long>(B), static_cast<long long>(W),
                100.0 * cpu / (total * threads), threads,
                static_cast<double>(B * W) * static_cast<double>(times.size()) / cpu);
    // With the caches (transformer_xl.h, relative_attention.h) no layer projects its memory or the
    // position table again; the UEA form of the first cross layer instead projects the current
    // encoder output once more for its cache.
    const double d = static_cast<double>(mc.d_model), hd = static_cast<double>(mc.n_head * mc.d_head);
    const double memory_kv = (static_cast<double>(mc.mem_len) / static_cast<double>(W)) * 2.0 * d * 2.0 * hd;
    const double positions = static_cast<double>(mc.mem_len + W + 1) / static_cast<double>(W * B) * 2.0 * d * hd;
    const double extra = (mc.n_cross_layers > 0 && mc.cross_memory == "main") ? 2.0 * d * 2.0 * hd : 0.0;
    const double done = flops - static_cast<double>(mc.n_layers()) * (memory_kv + positions) + extra;
    std::printf("FLOPs        %.3f GFLOP per generated frame (%.3f without the key/value and position caches)\n",
                done / 1e9, flops / 1e9);
    std::printf("GEMM         %.1f GFLOP/s (720x1024 * 1024x4096; %.1f before, %.1f after) -> roofline %.0f frames/s\n", gemm,
                gemm_before, gemm_after, gemm * 1e9 / done);
    std::printf("generation   %8.1f frames/s  %6.1f GFLOP/s  = %.1fx real time at 30 fps (target %.0f frames/s = 25x), "
                "%.0f%% of the roofline\n",
                fps, fps * done / 1e9, fps / 30.0, kTargetFps, 100.0 * fps * done / 1e9 / gemm);
    report_contention(*contend, "frames/s", fps, run_windows);
  });
});

}  // namespace
}  // namespace llanim::cli::bench
