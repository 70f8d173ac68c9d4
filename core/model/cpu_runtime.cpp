// CPU runtime settings (cpu_runtime.h): the caching allocator and flush-to-zero on all threads.
#include "core/model/cpu_runtime.h"

#include <ATen/Parallel.h>
#include <c10/core/CPUAllocator.h>
#include <malloc.h>

#include <cstdlib>
#include <map>
#include <mutex>
#include <new>
#include <unordered_map>

#include <fmt/format.h>

#include "core/config/config.h"
#include "core/util/error.h"
#include "core/util/memory_usage.h"
#include <vector>

#include <torch/torch.h>

namespace llanim::model {

namespace {

constexpr size_t kAlignment = 64;           // c10's CPU alignment
constexpr size_t kCachedMin = 64 << 10;     // smaller blocks go straight to malloc

// Size class of a large request: rounded up to 1/8 of its power of two (at most 12.5% waste).
size_t size_class(size_t n) {
  size_t p = kCachedMin;
  while (p * 2 <= n) p *= 2;
  const size_t step = p / 8;
  return (n + step - 1) / step * step;
}

class CachingCpuAllocator final : public c10::Allocator {
 public:
  explicit CachingCpuAllocator(size_t cap) : cap_(cap) {}

  c10::DataPtr allocate(size_t nbytes) const override {
    if (nbytes == 0) return {nullptr, nullptr, &release, c10::Device(c10::DeviceType::CPU)};
    const bool cached = nbytes >= kCachedMin;
    const size_t bytes = cached ? size_class(nbytes) : nbytes;
    void* p = nullptr;
    if (cached) {
      std::lock_guard<std::mutex> lock(mutex_);
      auto it = free_.find(bytes);
      if (it != free_.end() && !it->second.empty()) {
        p = it->second.back();
        it->second.pop_back();
        cached_bytes_ -= bytes;
        allocated_bytes_ += bytes;
        ++hits_;
        live_[p] = bytes;
        return {p, p, &release, c10::Device(c10::DeviceType::CPU)};
      }
    }
    if (posix_memalign(&p, kAlignment, bytes) != 0 || !p) throw std::bad_alloc();
    if (cached) {
      std::lock_guard<std::mutex> lock(mutex_);
      live_[p] = bytes;
      allocated_bytes_ += bytes;
      ++misses_;
    }
    return {p, p, &release, c10::Device(c10::DeviceType::CPU)};
  }

  c10::DeleterFnPtr raw_deleter() const override { return &release; }

  static void release(void* p) {
    if (!p) return;
    instance()->give_back(p);
  }

  void give_back(void* p) const {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      auto it = live_.find(p);
      if (it != live_.end()) {
        const size_t bytes = it->second;
        live_.erase(it);
        allocated_bytes_ -= bytes;
        if (cached_bytes_ + bytes <= cap_) {
          free_[bytes].push_back(p);
          cached_bytes_ += bytes;
          return;
        }
      }
    }
    std::free(p);
  }

  CachingAllocatorStats stats() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return {cached_bytes_, allocated_bytes_, hits_, misses_};
  }

  // The one instance, created on first use and never destroyed: tensors may be freed during
  // static destruction, after any ordinary static would be gone.
  static CachingCpuAllocator* instance(size_t cap = 0) {
    static CachingCpuAllocator* self = new CachingCpuAllocator(cap);
    return self;
  }

 private:
  size_t cap_;
  mutable std::mutex mutex_;
  mutable std::unordered_map<void*, size_t> live_;       // blocks handed out, by size class
  mutable std::map<size_t, std::vector<void*>> free_;    // cached free blocks per size class
  mutable size_t cached_bytes_ = 0, allocated_bytes_ = 0;
  mutable int64_t hits_ = 0, misses_ = 0;
};

bool g_installed = false;

size_t default_cap() {
  const int64_t bytes = sysinfo::physical_memory_bytes();
  if (bytes <= 0) return size_t(4) << 30;
  return static_cast<size_t>(bytes) / 3;
}

}  // namespace

void tune_cpu_runtime(const CpuRuntimeOptions& options) {
  if (options.caching_allocator && !g_installed) {
    // The blocks below the cache's threshold (and other libraries' buffers) stay with glibc:
    // keep its freed memory instead of trimming it back, and serve up to 32 MB from the heap.
    mallopt(M_TRIM_THRESHOLD, 1 << 30);
    mallopt(M_MMAP_THRESHOLD, 32 << 20);
    auto* alloc = CachingCpuAllocator::instance(options.max_cached_bytes ? options.max_cached_bytes : default_cap());
    c10::SetCPUAllocator(alloc, /*priority=*/100);
    g_installed = true;
  }
  if (options.flush_denormal) {
    at::globalContext().setFlushDenormal(true);
    const int64_t n = at::get_num_threads();
    at::parallel_for(0, n, 1, [](int64_t, int64_t) { at::globalContext().setFlushDenormal(true); });
  }
}

CachingAllocatorStats caching_allocator_stats() {
  return g_installed ? CachingCpuAllocator::instance()->stats() : CachingAllocatorStats{};
}

CpuRuntimeOptions CpuRuntimeOptions::from_config(const config::Config& cfg) {
  CpuRuntimeOptions o;
  const int64_t mb = cfg.get_int("runtime.allocator_cache_mb");
  if (mb < 0) fail_config("runtime.allocator_cache_mb", "must be >= 0 (0: a third of physical memory), got " + std::to_string(mb));
  o.max_cached_bytes = static_cast<size_t>(mb) << 20;
  return o;
}

std::string memory_summary() {
  const CachingAllocatorStats mem = caching_allocator_stats();
  return fmt::format("peak resident {:.2f} GB; the caching allocator holds {:.2f} GB in use and {:.2f} GB free for reuse",
                     static_cast<double>(sysinfo::peak_rss_bytes()) / 1e9, static_cast<double>(mem.allocated_bytes) / 1e9,
                     static_cast<double>(mem.cached_bytes) / 1e9);
}

}  // namespace llanim::model
