// run_indexed(): a fixed set of std::threads working through the indices [0, n), for the
// torch-free parts of the pipelines (rendering synthetic clips, encoding audio tracks, parsing
// BVH files in evaluate). LibTorch work belongs on LibTorch's own intra-op pool instead: an OpenMP
// region started from several of these threads at once oversubscribes the cores.
#pragma once

#include <algorithm>
#include <atomic>
#include <cstddef>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace llanim {

// Calls fn(i) for every i in [0, n) on up to `threads` threads, the calling thread among them.
// Once a call throws no new index is started; when every thread has finished, the exception of
// the lowest failing index is rethrown, so the error a user sees does not depend on timing.
template <class Fn>
void run_indexed(size_t n, int threads, Fn&& fn) {
  std::atomic<size_t> next{0};
  std::atomic<bool> failed{false};
  std::mutex mu;
  std::exception_ptr error;
  size_t error_index = n;
  auto worker = [&] {
    while (!failed) {
      const size_t i = next++;
      if (i >= n) break;
      try {
        fn(i);
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (i < error_index) {
          error_index = i;
          error = std::current_exception();
        }
        failed = true;
      }
    }
  };
  const size_t nt = std::max<size_t>(1, std::min<size_t>(static_cast<size_t>(std::max(threads, 1)), n));
  std::vector<std::thread> pool;
  for (size_t k = 1; k < nt; ++k) pool.emplace_back(worker);
  worker();
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
}

}  // namespace llanim
