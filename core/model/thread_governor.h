// The intra-op thread count of LibTorch (and of OpenBLAS, which follows OpenMP's) on a shared
// machine. With `runtime.threads: 0` a job uses as many threads as there are cores that other
// processes leave free, measured when it starts and again every few seconds while it runs, so a
// training run next to another job neither starves nor fights it. An OpenMP team of two threads
// on a 2-core machine with one core busy waits at every operator's barrier for its descheduled
// thread: it keeps about 30% of its idle speed, where one thread on the free core keeps about 80%
// (docs/performance.md "Shared machines").
#pragma once

namespace llanim::model {

// The thread count for `cores` usable cores of which `other_busy` cores' worth are used by other
// processes: the free cores, rounded to the nearest whole core, within [1, max_threads].
int threads_for_free_cores(double other_busy, int cores, int max_threads);

// Exactly `n` threads from now on (--threads N, runtime.threads: N); adapt_threads() changes nothing.
void use_fixed_threads(int n);
// runtime.threads: 0: measures the free cores for `probe_s` seconds now and sets the thread count;
// from then on adapt_threads() re-measures every `interval_s` seconds.
void use_adaptive_threads(double probe_s = 0.1, double interval_s = 2.0);
bool adaptive_threads();

// Called by long loops (training steps, generation windows, embedding batches): in adaptive mode,
// once the interval has passed, re-measures over the time since the last check and changes the
// thread count when the free cores changed. A clock read otherwise. Returns the thread count.
// Call it from the thread that runs the work (OpenMP's thread count is per calling thread).
int adapt_threads();

// Sets the LibTorch thread count and keeps flush-to-zero on every thread of the pool
// (cpu_runtime.h).
void set_threads(int n);

}  // namespace llanim::model
