// CPU counters of /proc (cpu_load.h).
#include "core/util/cpu_load.h"

#include <sched.h>

#include <algorithm>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>

namespace llanim::sysinfo {

CpuSample sample_cpu() {
  CpuSample s;
  s.at = std::chrono::steady_clock::now();
  std::ifstream stat("/proc/stat");
  std::string cpu;
  int64_t user = 0, nice = 0, system = 0, idle = 0, iowait = 0, irq = 0, softirq = 0, steal = 0;
  if (!(stat >> cpu >> user >> nice >> system >> idle >> iowait >> irq >> softirq >> steal) || cpu != "cpu") return s;
  s.busy = user + nice + system + irq + softirq + steal;
  s.total = s.busy + idle + iowait;
  std::string line;
  std::getline(stat, line);   // the rest of the summary line
  while (std::getline(stat, line) && line.rfind("cpu", 0) == 0) ++s.cpus;
  if (s.cpus == 0) return s;
  // /proc/self/stat: fields 14 and 15 are utime and stime; field 2, the command name in
  // parentheses, may hold spaces, so count from the last ')'.
  std::ifstream self("/proc/self/stat");
  if (!std::getline(self, line)) return s;
  const auto close = line.rfind(')');
  if (close == std::string::npos) return s;
  std::istringstream rest(line.substr(close + 2));
  std::string field;
  for (int i = 3; i <= 13 && rest >> field; ++i) {
  }
  int64_t utime = 0, stime = 0;
  if (!(rest >> utime >> stime)) return s;
  s.self = utime + stime;
  s.ok = true;
  return s;
}

double other_busy_cores(const CpuSample& a, const CpuSample& b) {
  if (!a.ok || !b.ok || b.total <= a.total || a.cpus != b.cpus) return 0.0;
  const double per_core = static_cast<double>(b.total - a.total) / static_cast<double>(b.cpus);
  const double others = static_cast<double>((b.busy - a.busy) - (b.self - a.self)) / per_core;
  return std::clamp(others, 0.0, static_cast<double>(b.cpus));
}

int usable_cores() {
  cpu_set_t set;
  CPU_ZERO(&set);
  if (sched_getaffinity(0, sizeof set, &set) == 0) return std::max(1, CPU_COUNT(&set));
  return std::max(1, static_cast<int>(std::thread::hardware_concurrency()));
}

}  // namespace llanim::sysinfo
