// `llanim bench train`: training speed of the gesture model: random features of the config's
// dimensions and random smooth motion on the GENEA skeleton as targets, fed to train::Trainer's
// step (train/trainer.h), the step `llanim train` runs: forward with the memory carried, the loss
// with the seam frames, backward, gradient norm, FusedAdamW. Prints training frames/s and the
// achieved GFLOP/s from the model's FLOP count, against the Python reference (120 frames/s at
// batch 4, docs/performance.md) and the matrix-product roofline (the float32 GEMM rate measured
// here, in the same process, before and after the steps).
// `--contend K` then starts K busy processes and times the same steps again: the fraction of the
// idle throughput a run keeps on a shared machine (docs/performance.md "Shared machines").
// `--processes 1,2` also times the same global batch data-parallel (train/distributed.h): P local
// processes with threads/P LibTorch threads each, Gloo on loopback, gradients averaged every step.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <ctime>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <unistd.h>

#include <nlohmann/json.hpp>

#include "apps/llanim/commands/bench.h"
#include "core/model/attention_kernel.h"
#include "core/model/cpu_runtime.h"
#include "core/model/gesture_model.h"
#include "core/model/thread_governor.h"
#include "core/motion/bvh.h"
#include "core/motion/pose.h"
#include "core/util/cpu_load.h"
#include "core/util/error.h"
#include "core/util/median.h"
#include "core/util/system_info.h"
#include "data/synth/genea_skeleton.h"
#include "data/synth/random_motion.h"
#include "train/distributed.h"
#include "train/loss.h"
#include "train/trainer.h"

namespace llanim::cli::bench {
namespace {

namespace fs = std::filesystem;
constexpr double kPythonTrainFps = 120.0;      // docs/performance.md: PyTorch at the LLAnimation shape, batch 4, 2 threads

// Smooth random motion: every channel a sinusoid around a random offset (rotations within about
// +-35 degrees, the root wandering some tens of cm).
motion::BvhMotion random_motion(const motion::Skeleton& sk, int64_t frames, uint32_t seed) {
  return data::synth::random_smooth_motion(sk, frames, seed);
}

// The benchmark's workload: random features of the config's dimensions, smooth random motion on
// the skeleton as targets, and the trainer (model, loss, optimiser). With a data-parallel `group`
// this process holds its shard [rank * B / P, (rank + 1) * B / P) of the global batch of B.
struct Workload {
  model::ModelConfig mc;
  motion::Skeleton skeleton;
  fs::path header_path;
  int64_t layout_dim = 0;
  train::Batch batch;
  double lr = 0;
  int64_t n_params = 0;
  std::unique_ptr<train::Trainer> trainer;

  Workload(const config::Config& cfg, const std::string& header, int64_t B, train::ProcessGroup& group) {
    header_path = header.empty() ? find_asset("genea2023/skeleton_header.bvh") : fs::path(header);
    skeleton = header_path.empty() ? data::synth::genea2023_skeleton() : motion::read_bvh_skeleton(header_path);
    const auto layout = motion::PoseLayout::from(skeleton);
    layout_dim = layout.dim();
    mc = model::ModelConfig::from_config(cfg);
    mc.pose_dim = layout.dim();
    const int64_t W = mc.seg_len;
    torch::manual_seed(cfg.get_int("runtime.seed"));
    const auto pose = motion::bvh_to_pose(random_motion(skeleton, B * W, 1));
    const auto norm = motion::Normalizer::fit(motion::Normalizer::Kind::Standard, pose.to(torch::kFloat64));
    const int64_t shards = group.world_size(), b = B / shards, lo = group.rank() * b;
    const auto part = [&](const torch::Tensor& t) { return t.slice(0, lo, lo + b).contiguous(); };
    batch.target = part(norm.normalize(pose).view({B, W, layout.dim()}));
    for (auto [audio, text, speaker] : {std::tie(batch.main_audio, batch.main_text, batch.main_speaker),
                                        std::tie(batch.inter_audio, batch.inter_text, batch.inter_speaker)}) {
      if (mc.uses_text()) text = part(torch::randn({B, W, mc.text_dim}));
      if (mc.uses_audio()) audio = part(torch::randn({B, W, mc.audio_dim}));
      speaker = part(torch::randint(0, mc.n_speakers, {B, 1}, torch::kInt64).expand({B, W}));
    }
    batch.clip_ids = torch::arange(lo, lo + b, torch::kInt64).unsqueeze(1).expand({b, W}).contiguous();
    batch.valid = torch::ones({b, W}, torch::kBool);
    model::GestureModel net(mc);
    for (const auto& p : net->parameters()) n_params += p.numel();
    const auto options = train::TrainOptions::from_config(cfg);
    lr = options.lr;
    trainer = std::make_unique<train::Trainer>(
        net, train::GestureLoss(skeleton, layout, norm, train::LossWeights::from_config(cfg)), options, group,
        torch::kCPU, torch::kFloat32);
  }
};

struct StepTimes {
  std::vector<double> fwd, loss, bwd, comm, opt, step, cpu;
  double last_loss = 0;
  int64_t memory = 0;
  int threads = 0;   // the thread count at the last step
};

// `warmup` untimed steps (and more until `settle_s` seconds have passed: the thread governor
// re-measures every 2 s) and `steps` timed training steps of the trainer.
StepTimes run_steps(Workload& w, int warmup, int steps, double settle_s = 0.0, const std::string& profile_trace = "",
                    GemmRateSamples* gemm = nullptr) {
  StepTimes t;
  std::ostringstream trace;
  const auto start = std::chrono::steady_clock::now();
  const auto settled = [&] { return std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() >= settle_s; };
  for (int s = 0, timed = 0; timed < steps; ++s) {
    const bool timing = s >= warmup && settled();
    std::optional<OperatorProfile> recorder;
    if (timing && !profile_trace.empty() && timed == steps - 1) recorder.emplace();
    if (timing && gemm) gemm->sample();
    const std::clock_t cpu0 = std::clock();
    const train::StepResult r = w.trainer->step(w.batch, w.lr);
    t.last_loss = r.loss;
    if (recorder) trace << recorder->finish();
    if (!timing) continue;
    ++timed;
    t.fwd.push_back(r.times.forward);
    t.loss.push_back(r.times.loss);
    t.bwd.push_back(r.times.backward);
    t.comm.push_back(r.times.all_reduce);
    t.opt.push_back(r.times.optimizer);
    t.step.push_back(r.times.total);
    t.cpu.push_back(static_cast<double>(std::clock() - cpu0) / CLOCKS_PER_SEC);
  }
  t.memory = w.trainer->memory_length();
  t.threads = torch::get_num_threads();
  if (!profile_trace.empty()) {
    std::ofstream(profile_trace) << trace.str();
    print_profile(trace.str(), 25, "one step");
  }
  return t;
}

std::string shell_quoted(const std::string& s) {
  std::string q = "'";
  for (char c : s) q += c == '\'' ? std::string("'\\''") : std::string(1, c);
  return q + "'";
}

// Median step time of P worker processes of this executable (`bench train` with
// LLANIM_BENCH_WORKER set), each with `threads` threads, on the global batch: the slowest rank's.
std::pair<double, double> time_processes(int64_t P, int64_t threads, const std::string& worker_args) {
  char exe[4096];
  const ssize_t n = ::readlink("/proc/self/exe", exe, sizeof exe - 1);
  if (n <= 0) throw Error("bench train: cannot find this executable (/proc/self/exe) to start workers");
  exe[n] = '\0';
  const int port = train::free_loopback_port();
  std::vector<FILE*> pipes;
  for (int64_t r = 0; r < P; ++r) {
    const std::string cmd = "LLANIM_BENCH_WORKER=1 RANK=" + std::to_string(r) + " WORLD_SIZE=" + std::to_string(P) +
                            " MASTER_ADDR=127.0.0.1 MASTER_PORT=" + std::to_string(port) + " " + shell_quoted(exe) +
                            " --threads " + std::to_string(threads) + " bench train " + worker_args + " 2>&1";
    FILE* f = ::popen(cmd.c_str(), "r");
    if (!f) throw Error("bench train: cannot start worker " + std::to_string(r));
    pipes.push_back(f);
  }
  double step = 0, comm = 0;
  std::string failures;
  for (int64_t r = 0; r < P; ++r) {
    std::string out;
    char buf[4096];
    size_t k;
    while ((k = std::fread(buf, 1, sizeof buf, pipes[static_cast<size_t>(r)])) > 0) out.append(buf, k);
    const int st = ::pclose(pipes[static_cast<size_t>(r)]);
    const auto at = out.rfind("worker-result ");
    if (st != 0 || at == std::string::npos) {
      failures += "\n  rank " + std::to_string(r) + ": " + out;
      continue;
    }
    const auto j = nlohmann::json::parse(out.substr(at + 14));
    step = std::max(step, j.at("step_s").get<double>());
    comm = std::max(comm, j.at("comm_s").get<double>());
  }
  if (!failures.empty()) throw Error("bench train: a data-parallel worker failed:" + failures);
  return {step, comm};
}

// Training frames/s of scripts/python_reference_train.py (docs/performance.md "Reference figures")
// run by `python` at the same batch, threads and step counts; bf16-mixed runs it under
// torch.autocast("cpu", dtype=torch.bfloat16).
double run_python_reference(const std::string& python, int64_t batch, int threads, int steps, int warmup,
                            model::Precision precision) {
  std::vector<fs::path> candidates{fs::current_path() / "scripts" / "python_reference_train.py"};
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) candidates.push_back(exe.parent_path().parent_path() / "scripts" / "python_reference_train.py");
  fs::path script;
  for (const auto& c : candidates)
    if (fs::is_regular_file(c, ec)) {
      script = c;
      break;
    }
  if (script.empty()) throw Error("bench train: --python-reference: scripts/python_reference_train.py not found "
                                  "(run from the repository root)");
  const std::string cmd = shell_quoted(python) + " " + shell_quoted(script.string()) + " --batch " + std::to_string(batch) +
                          " --threads " + std::to_string(threads) + " --steps " + std::to_string(steps) + " --warmup " +
                          std::to_string(warmup) + " --precision " +
                          (precision == model::Precision::BF16Mixed ? "bf16" : "32") + " 2>&1";
  std::fflush(stdout);
  FILE* f = ::popen(cmd.c_str(), "r");
  if (!f) throw Error("bench train: cannot start " + python);
  std::string out;
  char buf[4096];
  size_t k;
  while ((k = std::fread(buf, 1, sizeof buf, f)) > 0) out.append(buf, k);
  const int status = ::pclose(f);
  const auto at = out.find(" training frames/s");
  if (status != 0 || at == std::string::npos)
    throw Error("bench train: the Python reference failed (" + cmd + "):\n" + out);
  std::printf("%s", out.c_str());
  const auto from = out.rfind(' ', at - 1);
  return std::stod(out.substr(from + 1, at - from - 1));
}

// The options of `bench train`.
struct TrainBenchArgs {
  ConfigOptions config;
  int64_t batch = 8;
  int steps = 5;
  int warmup = 2;
  std::string header;
  int contend = 0;
  bool plain_runtime = false;
  std::string profile;
  std::vector<int64_t> processes{1, 2};
  std::vector<std::string> precision_names;
  std::string python_reference;
};

// A data-parallel worker started by time_processes: time its shard, print one line.
void run_worker(const TrainBenchArgs& a, const config::Config& cfg) {
  const int64_t B = a.batch;
  const auto dist = train::DistributedConfig::from_config(cfg);
  train::ProcessGroup group(dist);
  if (B % dist.world_size != 0)
    throw Error("bench train: --batch " + std::to_string(B) + " cannot be split over " +
                std::to_string(dist.world_size) + " processes");
  const model::PrecisionScope scope(bench_precisions(a.precision_names).back());
  Workload w(cfg, a.header, B, group);
  w.trainer->broadcast_from_main();
  const StepTimes t = run_steps(w, a.warmup, a.steps);
  std::printf("worker-result {\"step_s\": %.6f, \"comm_s\": %.6f}\n", median(t.step), median(t.comm));
}

// What the timed runs of one benchmark share: its options and config, the single-process
// workload and the model's FLOPs per training frame (forward + backward products).
struct TrainBench {
  const TrainBenchArgs& a;
  const config::Config& cfg;
  Workload& w;
  double flops = 0;
};

// One precision's training frames/s and its roofline (the frames/s its mean GEMM rate allows).
struct Measured {
  model::Precision precision;
  double fps, roofline;
};

void print_model(const TrainBench& b) {
  const auto& mc = b.w.mc;
  const int64_t W = mc.seg_len;
  std::printf("model        %s variant: %lld self + %lld cross layers, d_model %lld, %lld x %lld heads, d_inner %lld, "
              "W %lld, memory %lld; %.1f M parameters\n",
              model::variant_name(mc.variant), static_cast<long long>(mc.n_self_layers), static_cast<long long>(mc.n_cross_layers),
              static_cast<long long>(mc.d_model), static_cast<long long>(mc.n_head), static_cast<long long>(mc.d_head),
              static_cast<long long>(mc.d_inner), static_cast<long long>(W), static_cast<long long>(mc.mem_len),
              static_cast<double>(b.w.n_params) / 1e6);
  std::printf("FLOPs        %.3f GFLOP per training frame (forward + backward products)\n", b.flops / 1e9);
}

// The first precision's "data" line: the batch, the features and the memory the steps carried.
void print_data(const TrainBench& b, const StepTimes& t) {
  const auto& mc = b.w.mc;
  const int64_t B = b.a.batch, W = mc.seg_len;
  std::printf("data         batch %lld x %lld frames, text %lld / audio %lld features, pose %lld (%s), memory %lld frames\n",
              static_cast<long long>(B), static_cast<long long>(W), static_cast<long long>(mc.uses_text() ? mc.text_dim : 0),
              static_cast<long long>(mc.uses_audio() ? mc.audio_dim : 0), static_cast<long long>(b.w.layout_dim),
              b.w.header_path.empty() ? "built-in GENEA skeleton" : b.w.header_path.string().c_str(),
              static_cast<long long>(t.memory));
}

// The timed steps at one precision on the benchmark's trainer, the GEMM rate of that precision
// sampled before every timed step and after the last (bench.h, GemmRateSamples): its mean is the
// roofline. The last precision also writes the --profile trace. Prints the precision's figures;
// `t` gets its step times.
Measured time_precision(TrainBench& b, model::Precision precision, bool first, bool last, StepTimes& t) {
  const TrainBenchArgs& a = b.a;
  const int64_t B = a.batch, W = b.w.mc.seg_len;
  const model::PrecisionScope scope(precision);
  GemmRateSamples gemm_samples(precision);
  t = run_steps(b.w, a.warmup, a.steps, 0.0, last ? a.profile : std::string(), &gemm_samples);
  gemm_samples.sample();
  const double gemm = gemm_samples.mean();
  const double step = median(t.step), fps = static_cast<double>(B * W) / step;
  const double gflops = fps * b.flops / 1e9;
  const double roofline = gemm * 1e9 / b.flops;
  std::printf("\n== precision %s\n", model::precision_name(precision));
  if (first) print_data(b, t);
  std::printf("runtime      %d threads (%s); attention products on %s; %s allocator; train::Trainer::step with "
              "FusedAdamW; median of %d steps after %d warm-up; loss %.4f\n",
              t.threads, model::adaptive_threads() ? "runtime.threads 0: the free cores" : "fixed",
              model::attention_gemm_library(),
              a.plain_runtime ? "LibTorch's" : "caching", a.steps, a.warmup, t.last_loss);
  std::printf("step         %8.1f ms  (forward %.1f, loss %.1f, backward %.1f, gradient norm + AdamW %.1f)\n", 1e3 * step,
              1e3 * median(t.fwd), 1e3 * median(t.loss), 1e3 * median(t.bwd), 1e3 * median(t.opt));
  // On a shared machine the wall time includes time the threads spent descheduled; the process
  // CPU time per step (all threads) shows how much of the machine the run actually had.
  const double cpu = median(t.cpu), threads = static_cast<double>(torch::get_num_threads());
  std::printf("CPU time     %8.1f ms per step = %.0f%% of %d thread(s) x wall time; %.1f frames per CPU-second\n",
              1e3 * cpu, 100.0 * cpu / (step * threads), torch::get_num_threads(), static_cast<double>(B * W) / cpu);
  std::printf("GEMM         %.1f GFLOP/s %s (720x1024 * 1024x4096; mean of %zu samples between the steps, %.1f-%.1f) "
              "-> roofline %.0f frames/s\n",
              gemm, gemm_samples.kind(), gemm_samples.count(), gemm_samples.min(), gemm_samples.max(), roofline);
  std::printf("training     %8.1f frames/s  %6.1f GFLOP/s  = %.0f%% of the measured %s roofline (target %s), %.2fx the "
              "Python reference of the reference day (%.0f frames/s, float32; --python-reference measures today's)\n",
              fps, gflops, 100.0 * fps / roofline, gemm_samples.kind(),
              precision == model::Precision::BF16Mixed ? "60%" : "75%", fps / kPythonTrainFps, kPythonTrainFps);
  return {precision, fps, roofline};
}

void print_precision_ratios(const std::vector<Measured>& measured) {
  if (measured.size() <= 1) return;
  std::printf("\n");
  for (size_t i = 1; i < measured.size(); ++i)
    std::printf("ratio        %s: %.2fx the %s frames/s of the same run (target 2.5x for bf16-mixed), %.0f%% of its own "
                "roofline\n",
                model::precision_name(measured[i].precision), measured[i].fps / measured[0].fps,
                model::precision_name(measured[0].precision), 100.0 * measured[i].fps / measured[i].roofline);
}

// The Python reference in the same run, each precision with its PyTorch counterpart (float32;
// torch.autocast("cpu", dtype=torch.bfloat16) for bf16-mixed), at the thread count of the steps.
void compare_python_reference(const TrainBench& b, const std::vector<Measured>& measured, int threads) {
  const TrainBenchArgs& a = b.a;
  for (const auto& m : measured) {
    const double peer = run_python_reference(a.python_reference, a.batch, threads, a.steps, a.warmup, m.precision);
    std::printf("python       %s: llanim %.1f frames/s = %.2fx the Python reference's %.1f frames/s in this run "
                "(target 1.5x)\n",
                model::precision_name(m.precision), m.fps, m.fps / peer, peer);
  }
}

// The same steps next to K busy processes, after the thread governor has had time to look;
// `idle` is the run above at the machine's default precision.
void time_contended(TrainBench& b, const Measured& idle) {
  const TrainBenchArgs& a = b.a;
  const int64_t B = a.batch, W = b.w.mc.seg_len;
  const double fps = idle.fps;
  BusyProcesses busy(a.contend);
  const StepTimes c = run_steps(b.w, a.warmup, a.steps, /*settle_s=*/5.0);
  const double cfps = static_cast<double>(B * W) / median(c.step);
  std::printf("contended    %d busy process(es) on %d core(s): %8.1f frames/s with %d thread(s) = %.0f%% of the "
              "idle %.1f frames/s (target 60%%; precision %s); step %.1f ms\n",
              a.contend, sysinfo::usable_cores(), cfps, c.threads, 100.0 * cfps / fps, fps,
              model::precision_name(idle.precision), 1e3 * median(c.step));
}

// The command line of a data-parallel worker: this run's batch, steps, config and precision.
std::string worker_args(const TrainBenchArgs& a, model::Precision precision) {
  std::string args = "--batch " + std::to_string(a.batch) + " --steps " + std::to_string(a.steps) + " --warmup " +
                     std::to_string(a.warmup);
  if (!a.config.file.empty()) args += " --config " + shell_quoted(a.config.file);
  for (const auto& o : a.config.overrides) args += " --set " + shell_quoted(o);
  if (!a.header.empty()) args += " --header " + shell_quoted(a.header);
  if (a.plain_runtime) args += " --plain-runtime";
  args += std::string(" --precision ") + model::precision_name(precision);
  return args;
}

// Data-parallel scaling at the same global batch: P processes x threads/P threads, against the
// one-process run `idle` with `threads_total` threads.
void time_data_parallel(const TrainBench& b, const Measured& idle, int64_t threads_total) {
  const TrainBenchArgs& a = b.a;
  const int64_t B = a.batch, W = b.w.mc.seg_len;
  const double fps = idle.fps;
  std::vector<int64_t> multi;
  for (int64_t P : a.processes)
    if (P > 1) multi.push_back(P);
  if (multi.empty()) return;
  const std::string args = worker_args(a, idle.precision);
  std::printf("processes    global batch %lld; gradients averaged over Gloo on loopback (%.1f M parameters, "
              "%.0f MB per all-reduce)\n",
              static_cast<long long>(B), static_cast<double>(b.w.n_params) / 1e6, 4.0 * static_cast<double>(b.w.n_params) / 1e6);
  std::printf("  1 process  x %lld thread(s): %8.1f frames/s (the run above)\n", static_cast<long long>(threads_total), fps);
  for (int64_t P : multi) {
    if (B % P != 0) {
      std::printf("  %lld processes: skipped, batch %lld does not split evenly\n", static_cast<long long>(P),
                  static_cast<long long>(B));
      continue;
    }
    const int64_t th = std::max<int64_t>(1, threads_total / P);
    const auto [pstep, pcomm] = time_processes(P, th, args);
    const double pfps = static_cast<double>(B * W) / pstep;
    // Per-thread efficiency: frames/s per thread against the one-process run's (with
    // `--threads 1` the data-parallel efficiency of P processes of one thread each).
    const double eff = (pfps / static_cast<double>(P * th)) / (fps / static_cast<double>(threads_total));
    std::printf("  %lld processes x %lld thread(s): %8.1f frames/s = %.2fx, %.0f%% per-thread efficiency; step "
                "%.1f ms of which %.1f ms (%.1f%%) waiting for the gradient all-reduce after backward "
                "(distributed.overlap %s)\n",
                static_cast<long long>(P), static_cast<long long>(th), pfps, pfps / fps, 100.0 * eff, 1e3 * pstep,
                1e3 * pcomm, 100.0 * pcomm / pstep, b.cfg.get_bool("distributed.overlap") ? "on" : "off");
  }
}

void run_train_bench(const TrainBenchArgs& a) {
  const auto cfg = a.config.resolve();
  model::CpuRuntimeOptions rt;
  rt.caching_allocator = !a.plain_runtime;
  model::tune_cpu_runtime(rt);
  if (std::getenv("LLANIM_BENCH_WORKER")) {
    run_worker(a, cfg);
    return;
  }

  train::ProcessGroup single(train::DistributedConfig{});
  Workload w(cfg, a.header, a.batch, single);
  TrainBench b{a, cfg, w};
  b.flops = w.trainer->model()->flops_per_frame(true, a.batch);
  print_model(b);
  // Each precision in turn on the same trainer.
  const auto precisions = bench_precisions(a.precision_names);
  std::vector<Measured> measured;
  StepTimes t;
  for (size_t i = 0; i < precisions.size(); ++i)
    measured.push_back(time_precision(b, precisions[i], i == 0, i + 1 == precisions.size(), t));
  print_precision_ratios(measured);
  if (!a.python_reference.empty()) compare_python_reference(b, measured, t.threads);

  const model::PrecisionScope default_precision(measured.back().precision);
  if (a.contend > 0) time_contended(b, measured.back());
  time_data_parallel(b, measured.back(), t.threads);
}

BenchRegistrar reg("train", "Training frames/s and GFLOP/s of the gesture model (AdamW steps on random data)", [](CLI::App& sub) {
  auto a = std::make_shared<TrainBenchArgs>();
  a->config.deterministic_by_default = false;  // the benchmark measures the adaptive thread count
  add_config_options(sub, a->config);
  add_precision_option(sub, a->precision_names);
  sub.add_option("--python-reference", a->python_reference,
                 "also time scripts/python_reference_train.py with this Python (e.g. /usr/bin/python3) in the same run, "
                 "each precision with its PyTorch counterpart (float32; torch.autocast bf16)");
  sub.add_option("--batch", a->batch, "streams per step (B)")->check(CLI::PositiveNumber);
  sub.add_option("--steps", a->steps, "timed steps (the median is reported)")->check(CLI::PositiveNumber);
  sub.add_option("--warmup", a->warmup, "untimed steps first (2 fill the memory to mem_len at the paper's sizes)")
      ->check(CLI::NonNegativeNumber);
  sub.add_option("--header", a->header, "BVH file whose skeleton to use (default: the GENEA header from the assets)");
  sub.add_option("--contend", a->contend,
                 "then start K busy processes and time the steps again: the fraction of the idle throughput kept")
      ->check(CLI::NonNegativeNumber);
  sub.add_flag("--plain-runtime", a->plain_runtime, "keep LibTorch's allocator (no caching allocator, cpu_runtime.h)");
  sub.add_option("--profile", a->profile, "write a chrome trace of the last step to FILE and print the top operators");
  sub.add_option("--processes", a->processes,
                 "process counts to time the global batch with, each process with threads/P threads (default 1,2; "
                 "1 alone skips the data-parallel runs)")
      ->delimiter(',')
      ->check(CLI::PositiveNumber);
  sub.callback([a] { run_train_bench(*a); });
});

}  // namespace
}  // namespace llanim::cli::bench
