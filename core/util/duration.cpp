// format_duration(): the compact h/m/s form of the progress lines.
#include "core/util/duration.h"

#include <cmath>
#include <cstdint>
#include <cstdio>

namespace llanim {

std::string format_duration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const auto t = static_cast<int64_t>(std::llround(seconds));
  char buf[48];
  if (t >= 3600) std::snprintf(buf, sizeof buf, "%lldh%02lldm", (long long)(t / 3600), (long long)(t / 60 % 60));
  else if (t >= 60) std::snprintf(buf, sizeof buf, "%lldm%02llds", (long long)(t / 60), (long long)(t % 60));
  else std::snprintf(buf, sizeof buf, "%llds", (long long)t);
  return buf;
}

}  // namespace llanim
