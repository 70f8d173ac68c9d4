// This process's memory, as the kernel counts it (/proc/self/status): the peak resident set
// (VmHWM) and the current one (VmRSS), for the logs of long stages and the rehearsal
// (docs/performance.md "Memory at GENEA size"). -1 where /proc is not there.
#pragma once

#include <cstdint>

namespace llanim::sysinfo {

int64_t peak_rss_bytes();
int64_t current_rss_bytes();

}  // namespace llanim::sysinfo
