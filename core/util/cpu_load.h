// How busy the machine's cores are with other processes: samples of the kernel's CPU counters
// (/proc/stat for the whole machine, /proc/self/stat for this process), so that a job can size
// its thread pool to the cores actually free (core/model/thread_governor.h; docs/performance.md
// "Shared machines").
#pragma once

#include <chrono>
#include <cstdint>

namespace llanim::sysinfo {

struct CpuSample {
  bool ok = false;            // false where /proc is not readable (then nothing is adapted)
  int cpus = 0;               // cores /proc/stat counts
  int64_t total = 0;          // all cores' ticks (user .. steal) since boot
  int64_t busy = 0;           // ticks not idle or waiting for I/O (steal counts: the core was not ours)
  int64_t self = 0;           // this process's user + system ticks, all its threads
  std::chrono::steady_clock::time_point at;
};

CpuSample sample_cpu();

// Cores' worth of CPU time that other processes (and the hypervisor) used between two samples
// of this process, in [0, cpus]; 0 when either sample failed or no tick passed.
double other_busy_cores(const CpuSample& before, const CpuSample& after);

// Cores this process may run on (its affinity mask), at least 1.
int usable_cores();

}  // namespace llanim::sysinfo
