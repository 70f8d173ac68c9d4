// Process-wide CPU settings for training and generation with LibTorch on this machine.
//
// Caching allocator: LibTorch's CPU allocator hands every tensor to malloc and back; for the
// multi-megabyte activations of a training step glibc returns the pages to the system, and on this
// machine touching fresh pages costs about 8 ms per MB (docs/platform.md's sandbox; a 470 MB temporary takes
// 3 s to first touch, an AdamW step over the paper model 7 s instead of 0.5 s). The caching
// allocator keeps freed blocks of 64 KB and more in size classes (1/8 of a power of two apart) and
// reuses them, so after the first step a training or generation loop allocates no fresh pages.
// Cached free memory is capped (default: a third of physical memory); beyond the cap blocks go
// back to the system. Smaller blocks stay with glibc, told (mallopt) to keep freed heap memory
// rather than trimming it and to serve blocks up to 32 MB from the heap.
//
// Flush-to-zero: denormal floats are 10-100x slower on x86; LibTorch's setFlushDenormal only sets
// the calling thread, so it is set on every thread of the intra-op pool as well.
#pragma once

#include <cstddef>
#include <cstdint>
#include <string>

namespace llanim::config {
class Config;
}

namespace llanim::model {

struct CpuRuntimeOptions {
  bool caching_allocator = true;
  size_t max_cached_bytes = 0;   // 0 = a third of physical memory
  bool flush_denormal = true;
  // runtime.allocator_cache_mb (0 = a third of physical memory).
  static CpuRuntimeOptions from_config(const config::Config& cfg);
};

// Installs the settings (idempotent; call after the thread count is set, before the models).
void tune_cpu_runtime(const CpuRuntimeOptions& options = {});

// Statistics of the caching allocator (zeros before it is installed).
struct CachingAllocatorStats {
  size_t cached_bytes = 0;      // free, held for reuse
  size_t allocated_bytes = 0;   // handed out, in blocks of the cached sizes
  int64_t hits = 0, misses = 0; // large allocations served from the cache / from the system
};
CachingAllocatorStats caching_allocator_stats();

// "peak resident X GB; the caching allocator holds Y GB in use and Z GB free for reuse": what a
// command logs at its end (train, generate), so that a run's memory is on record.
std::string memory_summary();

}  // namespace llanim::model
