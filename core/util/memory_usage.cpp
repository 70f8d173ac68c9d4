// /proc/self/status readings and the machine's physical memory (memory_usage.h).
#include "core/util/memory_usage.h"

#include <unistd.h>

#include <fstream>
#include <string>

namespace llanim::sysinfo {

namespace {

int64_t status_kb(const char* field) {
  std::ifstream in("/proc/self/status");
  const std::string key = std::string(field) + ":";
  for (std::string line; std::getline(in, line);)
    if (line.rfind(key, 0) == 0) return std::stoll(line.substr(key.size())) * 1024;
  return -1;
}

}  // namespace

int64_t peak_rss_bytes() { return status_kb("VmHWM"); }
int64_t current_rss_bytes() { return status_kb("VmRSS"); }

int64_t physical_memory_bytes() {
  const long pages = sysconf(_SC_PHYS_PAGES), page = sysconf(_SC_PAGESIZE);
  if (pages <= 0 || page <= 0) return -1;
  return static_cast<int64_t>(pages) * static_cast<int64_t>(page);
}

}  // namespace llanim::sysinfo
