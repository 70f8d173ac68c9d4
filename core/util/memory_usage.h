// This process's memory, as the kernel counts it (/proc/self/status): the peak resident set
// (VmHWM) and the current one (VmRSS), for the logs of long stages and the rehearsal
// (docs/performance.md "Memory at GENEA size"). -1 where /proc is not there. And the machine's
// physical memory, which the memory caps that scale with the machine are fractions of (the
// caching allocator's, core/model/cpu_runtime.h; llm.resident_mb: auto, core/llm/llama.h).
#pragma once

#include <cstdint>

namespace llanim::sysinfo {

int64_t peak_rss_bytes();
int64_t current_rss_bytes();
// Physical memory in bytes (sysconf); -1 where the system does not say.
int64_t physical_memory_bytes();

}  // namespace llanim::sysinfo
