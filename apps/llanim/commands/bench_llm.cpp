// `llanim bench llm --shape 7b --layers 2`: speed and memory of layer-by-layer Llama evaluation.
// Writes a random model of the chosen shape (only --layers decoder layers) as bfloat16
// safetensors to a temporary directory, evaluates a batch of sequences through it the way
// embed-text does for a model too big for memory (one layer at a time), in each precision of
// --precision one after the other (float32: each layer converted to float32; bf16-mixed: the
// stored bf16 weights used as they are), and prints tokens/s, achieved GFLOP/s against this
// machine's measured matrix-product peak of that precision, the peak resident memory of the
// evaluation, and the ratio between the precisions.
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <fstream>
#include <string>

#include "apps/llanim/commands/bench.h"
#include "core/llm/llama.h"
#include "core/model/bf16_gemm.h"
#include "core/util/dtype.h"
#include "core/util/error.h"
#include "core/util/system_info.h"

namespace llanim::cli::bench {
namespace {

namespace fs = std::filesystem;

llm::LlamaConfig shape_config(const std::string& shape) {
  llm::LlamaConfig c;
  c.vocab_size = 32000;
  c.max_seq_len = 4096;
  c.rms_eps = 1e-5;
  if (shape == "7b") {  // Llama-2-7B (docs/formats.md)
    c.dim = 4096, c.hidden_dim = 11008, c.n_layers = 32, c.n_heads = 32, c.n_kv_heads = 32;
  } else if (shape == "1b") {  // a TinyLlama-1.1B-like shape with grouped-query attention
    c.dim = 2048, c.hidden_dim = 5632, c.n_layers = 22, c.n_heads = 32, c.n_kv_heads = 4;
  } else if (shape == "tiny") {
    c.dim = 256, c.hidden_dim = 688, c.n_layers = 4, c.n_heads = 8, c.n_kv_heads = 4, c.vocab_size = 4096;
  } else {
    throw Error("bench llm: --shape must be 7b, 1b or tiny, got " + shape);
  }
  c.head_dim = c.dim / c.n_heads;
  return c;
}

// Peak resident set size (VmHWM) in bytes; reset_peak() starts a new measurement.
int64_t peak_rss() {
  std::ifstream in("/proc/self/status");
  for (std::string line; std::getline(in, line);)
    if (line.rfind("VmHWM:", 0) == 0) return std::stoll(line.substr(6)) * 1024;
  return -1;
}
void reset_peak() { std::ofstream("/proc/self/clear_refs") << "5"; }

BenchRegistrar reg("llm", "Layer-by-layer Llama evaluation: tokens/s, GFLOP/s vs the GEMM peak, peak RSS", [](CLI::App& sub) {
  auto shape = std::make_shared<std::string>("7b");
  auto layers = std::make_shared<int64_t>(2);
  auto tokens = std::make_shared<int64_t>(8192);  // = llm.batch_tokens: what embed-text pushes through each layer read
  auto seq = std::make_shared<int64_t>(512);
  auto dtype = std::make_shared<std::string>("bfloat16");
  auto keep = std::make_shared<bool>(false);
  sub.add_option("--shape", *shape, "model shape: 7b (Llama-2-7B), 1b, tiny")->capture_default_str();
  sub.add_option("--layers", *layers, "decoder layers written and evaluated")->check(CLI::PositiveNumber)->capture_default_str();
  sub.add_option("--tokens", *tokens, "tokens in the evaluated batch (one forward pass)")->check(CLI::PositiveNumber)->capture_default_str();
  sub.add_option("--seq", *seq, "tokens per sequence (the batch is split into such sequences)")->check(CLI::PositiveNumber)->capture_default_str();
  sub.add_option("--dtype", *dtype, "stored weights: bfloat16, float16, float32")->capture_default_str();
  sub.add_flag("--keep", *keep, "keep the temporary model directory");
  auto contend = std::make_shared<int>(0);
  sub.add_option("--contend", *contend, "then time the forward again next to K busy processes")
      ->check(CLI::NonNegativeNumber);
  auto precision_names = std::make_shared<std::vector<std::string>>();
  add_precision_option(sub, *precision_names);
  auto resident_mb = std::make_shared<int64_t>(0);
  sub.add_option("--resident-mb", *resident_mb,
                 "llm.resident_mb for the evaluation (default 0: layer by layer, as for a model that does not fit)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  sub.callback([=] {
    llm::LlamaConfig c = shape_config(*shape);
    const int64_t full_layers = c.n_layers;
    c.n_layers = *layers;
    const auto parsed = parse_float_dtype(*dtype);
    if (!parsed || *parsed == torch::kFloat64) throw Error("bench llm: --dtype must be bfloat16, float16 or float32, not " + *dtype);
    const torch::Dtype dt = *parsed;
    const fs::path dir = fs::temp_directory_path() / ("llanim-bench-llm-" + std::to_string(::getpid()));
    using clock = std::chrono::steady_clock;
    const auto secs = [](clock::time_point a, clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
    std::printf("model        %s shape, %lld of %lld layers: %s\n", shape->c_str(), static_cast<long long>(*layers),
                static_cast<long long>(full_layers), c.describe().c_str());
    const auto w0 = clock::now();
    llm::write_random_llama(dir, c, dt, 1);
    const auto w1 = clock::now();
    std::printf("written      %s (%.2f GB %s) in %.1f s\n", dir.c_str(),
                static_cast<double>(fs::file_size(dir / "model.safetensors")) / 1e9, dtype->c_str(), secs(w0, w1));
    try {
      std::vector<std::vector<int64_t>> batch;
      int64_t left = *tokens, id = 7;
      while (left > 0) {
        const int64_t n = std::min(left, std::min(*seq, c.max_seq_len));
        std::vector<int64_t> s{1};
        for (int64_t i = 1; i < n; ++i) s.push_back((id = (id * 1103515245 + 12345) % 2147483648) % c.vocab_size);
        batch.push_back(s);
        left -= n;
      }
      std::printf("threads      %d\n", torch::get_num_threads());
      std::printf("batch        %lld tokens in %zu sequences of <= %lld\n", static_cast<long long>(*tokens), batch.size(),
                  static_cast<long long>(*seq));
      // Each precision in turn on the same file: float32 converts each layer's stored weights,
      // bf16-mixed uses a bf16 file's bytes as stored (core/llm/llama.h).
      const auto precisions = bench_precisions(*precision_names);
      std::vector<double> rates;
      std::shared_ptr<llm::LlamaModel> last_model;
      for (const auto precision : precisions) {
        const bool bf16 = precision == model::Precision::BF16Mixed;
        // The peak: the best of the doctor's product and one of this model's feed-forward shape,
        // in the precision's own products.
        const auto peak_of = [&](int64_t m, int64_t k, int64_t n, int reps) {
          return bf16 ? model::measure_bf16_gemm_gflops(m, k, n, reps) : sysinfo::measure_matmul_gflops(m, k, n, reps);
        };
        const double peak_gemm = std::max(peak_of(720, 1024, 4096, 5), peak_of(2048, c.dim, c.hidden_dim, 2));
        llm::LlamaOptions opts;
        opts.resident_mb = *resident_mb;   // 0: layer by layer, as for a model that does not fit in memory
        opts.bf16 = bf16;
        const auto llama = llm::LlamaModel::open(dir, opts);
        llama->hidden_states({{1, 2, 3}});  // warm-up: thread pools, page cache
        reset_peak();
        const auto tm0 = llama->timing();
        const int64_t rss0 = peak_rss();
        const auto t0 = clock::now();
        const auto out = llama->hidden_states(batch);
        const auto t1 = clock::now();
        const int64_t rss = peak_rss();
        const auto tm1 = llama->timing();
        const double s = secs(t0, t1);
        const double flops = c.flops_per_token(std::min(*seq, c.max_seq_len)) * static_cast<double>(*tokens);
        const double gflops = flops / s / 1e9;
        rates.push_back(static_cast<double>(*tokens) / s);
        std::printf("\n== precision %s (%s)\n", model::precision_name(precision),
                    bf16 ? "bf16 weights as stored, bf16 products with float32 sums" : "weights converted to float32");
        std::printf("forward      %.2f s: %.1f tokens/s through %lld layers (%.2f tokens/s for all %lld layers); %s\n", s,
                    static_cast<double>(*tokens) / s, static_cast<long long>(*layers),
                    static_cast<double>(*tokens) / s * static_cast<double>(*layers) / static_cast<double>(full_layers),
                    static_cast<long long>(full_layers), llama->resident() ? "resident" : "layer by layer");
        std::printf("split        %.2f s reading%s weights, %.2f s computing (%.1f GFLOP/s while computing)\n",
                    tm1.weights_seconds - tm0.weights_seconds, bf16 ? "" : " + converting",
                    tm1.compute_seconds - tm0.compute_seconds, flops / (tm1.compute_seconds - tm0.compute_seconds) / 1e9);
        std::printf("compute      %.1f GFLOP/s = %.0f%% of the measured %s GEMM peak %.1f GFLOP/s (target 70%%)\n", gflops,
                    100.0 * gflops / peak_gemm, bf16 ? "bf16" : "float32", peak_gemm);
        std::printf("peak RSS     %.2f GB during the forward pass (%.2f GB before it; limit 8 GB for the 7B shape)\n",
                    static_cast<double>(rss) / 1e9, static_cast<double>(rss0) / 1e9);
        if (!torch::isfinite(out.front()).all().item<bool>()) throw Error("bench llm: non-finite hidden states");
        last_model = llama;
      }
      if (rates.size() > 1) {
        std::printf("\n");
        for (size_t i = 1; i < rates.size(); ++i)
          std::printf("ratio        %s: %.2fx the %s tokens/s of the same run (target 2.5x for bf16-mixed)\n",
                      model::precision_name(precisions[i]), rates[i] / rates[0], model::precision_name(precisions[0]));
      }
      const model::PrecisionScope default_precision(precisions.back());
      report_contention(*contend, "tokens/s", rates.back(), [&] {
        const auto a = clock::now();
        last_model->hidden_states(batch);
        return static_cast<double>(*tokens) / secs(a, clock::now());
      });
    } catch (...) {
      std::error_code ec;
      if (!*keep) fs::remove_all(dir, ec);
      throw;
    }
    std::error_code ec;
    if (!*keep) fs::remove_all(dir, ec);
  });
});

}  // namespace
}  // namespace llanim::cli::bench
