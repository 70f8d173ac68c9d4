// Thread count from the free cores (thread_governor.h).
#include "core/model/thread_governor.h"

#include <ATen/Parallel.h>
#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <thread>
#if defined(__x86_64__)
#include <xmmintrin.h>
#endif

#include "core/util/cpu_load.h"

namespace llanim::model {

namespace {

struct Governor {
  bool adaptive = false;
  double interval_s = 2.0;
  sysinfo::CpuSample last;
};

Governor& governor() {
  static Governor g;
  return g;
}

double seconds_between(std::chrono::steady_clock::time_point a, std::chrono::steady_clock::time_point b) {
  return std::chrono::duration<double>(b - a).count();
}

// Measures the other processes' use since the last sample and applies the thread count it gives.
void apply_measurement(Governor& g, const sysinfo::CpuSample& now) {
  const int cores = sysinfo::usable_cores();
  const double others = sysinfo::other_busy_cores(g.last, now);
  g.last = now;
  const int want = threads_for_free_cores(others, cores, cores), have = at::get_num_threads();
  if (want == have) return;
  spdlog::info("threads: {} -> {} ({:.1f} of {} cores busy with other processes; runtime.threads 0)", have, want, others,
               cores);
  set_threads(want);
}

}  // namespace

int threads_for_free_cores(double other_busy, int cores, int max_threads) {
  const double free = static_cast<double>(cores) - std::max(0.0, other_busy);
  const int n = static_cast<int>(std::floor(free + 0.5));
  return std::clamp(n, 1, std::max(1, max_threads));
}

void set_threads(int n) {
  n = std::max(1, n);
  at::set_num_threads(n);
  // Threads the pool adds start in the default floating-point mode: give them this thread's
  // flush-to-zero setting (tune_cpu_runtime sets it).
#if defined(__x86_64__)
  if (_mm_getcsr() & 0x8000)
    at::parallel_for(0, n, 1, [](int64_t, int64_t) { at::globalContext().setFlushDenormal(true); });
#endif
}

void use_fixed_threads(int n) {
  governor().adaptive = false;
  set_threads(n);
}

void use_adaptive_threads(double probe_s, double interval_s) {
  auto& g = governor();
  g.adaptive = true;
  g.interval_s = interval_s;
  g.last = sysinfo::sample_cpu();
  if (!g.last.ok) {
    set_threads(sysinfo::usable_cores());
    return;
  }
  std::this_thread::sleep_for(std::chrono::duration<double>(probe_s));
  at::set_num_threads(sysinfo::usable_cores());
  apply_measurement(g, sysinfo::sample_cpu());
}

bool adaptive_threads() { return governor().adaptive; }

int adapt_threads() {
  auto& g = governor();
  if (g.adaptive && g.last.ok && seconds_between(g.last.at, std::chrono::steady_clock::now()) >= g.interval_s)
    apply_measurement(g, sysinfo::sample_cpu());
  return at::get_num_threads();
}

}  // namespace llanim::model
