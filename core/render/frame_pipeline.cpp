// The render-thread pool and its ring of frame buffers.
#include "core/render/frame_pipeline.h"

#include <algorithm>
#include <time.h>

#include <chrono>
#include <condition_variable>
#include <exception>
#include <mutex>
#include <thread>
#include <vector>

namespace llanim::render {

namespace {
using Clock = std::chrono::steady_clock;
double since(Clock::time_point t) { return std::chrono::duration<double>(Clock::now() - t).count(); }
double thread_cpu_seconds() {
  timespec ts{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
  return static_cast<double>(ts.tv_sec) + 1e-9 * static_cast<double>(ts.tv_nsec);
}
}  // namespace

PipelineTimes run_frame_pipeline(int64_t frames, int threads, size_t frame_bytes,
                                 const std::function<void(int64_t, uint8_t*, int)>& render,
                                 const std::function<void(int64_t, const uint8_t*)>& consume) {
  threads = std::max(1, threads);
  const int64_t slots = 2 * threads + 2;
  std::vector<std::vector<uint8_t>> buffers(static_cast<size_t>(slots), std::vector<uint8_t>(frame_bytes));
  std::vector<int64_t> ready(static_cast<size_t>(slots), -1);  // the frame each slot holds, -1: none
  std::mutex mu;
  std::condition_variable cv;
  int64_t next = 0, consumed = 0;
  bool stop = false;
  std::exception_ptr error;
  std::vector<double> render_seconds(static_cast<size_t>(threads), 0.0), render_cpu(static_cast<size_t>(threads), 0.0);

  const auto worker = [&](int w) {
    for (;;) {
      int64_t f;
      {
        std::unique_lock<std::mutex> lock(mu);
        if (stop || next >= frames) return;
        f = next++;
        cv.wait(lock, [&] { return stop || f - consumed < slots; });
        if (stop) return;
      }
      const size_t slot = static_cast<size_t>(f % slots);
      try {
        const auto t0 = Clock::now();
        const double c0 = thread_cpu_seconds();
        render(f, buffers[slot].data(), w);
        render_seconds[static_cast<size_t>(w)] += since(t0);
        render_cpu[static_cast<size_t>(w)] += thread_cpu_seconds() - c0;
      } catch (...) {
        std::lock_guard<std::mutex> lock(mu);
        if (!error) error = std::current_exception();
        stop = true;
        cv.notify_all();
        return;
      }
      std::lock_guard<std::mutex> lock(mu);
      ready[slot] = f;
      cv.notify_all();
    }
  };
  std::vector<std::thread> pool;
  for (int w = 0; w < threads; ++w) pool.emplace_back(worker, w);

  PipelineTimes times;
  try {
    for (int64_t f = 0; f < frames; ++f) {
      const size_t slot = static_cast<size_t>(f % slots);
      {
        const auto t0 = Clock::now();
        std::unique_lock<std::mutex> lock(mu);
        cv.wait(lock, [&] { return stop || ready[slot] == f; });
        times.wait += since(t0);
        if (stop) break;
      }
      const auto t1 = Clock::now();
      consume(f, buffers[slot].data());
      times.consume += since(t1);
      std::lock_guard<std::mutex> lock(mu);
      ready[slot] = -1;
      consumed = f + 1;
      cv.notify_all();
    }
  } catch (...) {
    std::lock_guard<std::mutex> lock(mu);
    if (!error) error = std::current_exception();
    stop = true;
    cv.notify_all();
  }
  for (auto& t : pool) t.join();
  if (error) std::rethrow_exception(error);
  for (const double s : render_seconds) times.render += s;
  for (const double s : render_cpu) times.render_cpu += s;
  return times;
}

}  // namespace llanim::render
