// The thread count on a shared machine (core/model/thread_governor.h, core/util/cpu_load.h): the
// rule from free cores to threads, the CPU counters seeing a busy process, and the governor
// following the cores it measures.
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <thread>

#include <ATen/Parallel.h>

#include "core/model/thread_governor.h"
#include "core/util/cpu_load.h"
#include "tests/test_util.h"

namespace llanim::model {
namespace {

TEST(ThreadGovernor, ThreadsFollowTheFreeCores) {
  EXPECT_EQ(threads_for_free_cores(0.0, 2, 2), 2);
  EXPECT_EQ(threads_for_free_cores(0.3, 2, 2), 2);    // a little background work: keep both
  EXPECT_EQ(threads_for_free_cores(0.67, 2, 2), 1);   // a busy loop sharing with our two threads
  EXPECT_EQ(threads_for_free_cores(1.0, 2, 2), 1);
  EXPECT_EQ(threads_for_free_cores(2.0, 2, 2), 1);    // never fewer than one
  EXPECT_EQ(threads_for_free_cores(1.2, 8, 8), 7);
  EXPECT_EQ(threads_for_free_cores(0.0, 8, 4), 4);    // never more than asked for
  EXPECT_EQ(threads_for_free_cores(-1.0, 2, 2), 2);
}

// A spinning child process shows up as about one core busy with another process.
TEST(ThreadGovernor, CpuCountersSeeABusyProcess) {
  const auto before = sysinfo::sample_cpu();
  if (!before.ok) GTEST_SKIP() << "/proc/stat is not readable here";
  EXPECT_GE(before.cpus, 1);
  EXPECT_GE(sysinfo::usable_cores(), 1);
  const pid_t pid = ::fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    volatile unsigned long spin = 0;
    for (;;) spin = spin + 1;
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(600));
  const auto after = sysinfo::sample_cpu();
  ::kill(pid, SIGKILL);
  ::waitpid(pid, nullptr, 0);
  const double others = sysinfo::other_busy_cores(before, after);
  // The spinner gets at least a share of a core even next to a parallel test run.
  EXPECT_GE(others, 0.4);
  EXPECT_LE(others, static_cast<double>(after.cpus));
  EXPECT_EQ(sysinfo::other_busy_cores(after, before), 0.0);   // no time passed forwards
}

TEST(ThreadGovernor, FixedThreadsStayAndAdaptiveThreadsAreWithinTheCores) {
  const int before = at::get_num_threads();
  use_fixed_threads(1);
  EXPECT_FALSE(adaptive_threads());
  EXPECT_EQ(adapt_threads(), 1);
  use_adaptive_threads(/*probe_s=*/0.05, /*interval_s=*/0.0);
  EXPECT_TRUE(adaptive_threads());
  const int n = adapt_threads();
  EXPECT_GE(n, 1);
  EXPECT_LE(n, sysinfo::usable_cores());
  use_fixed_threads(before);
  EXPECT_EQ(at::get_num_threads(), before);
}

}  // namespace
}  // namespace llanim::model
