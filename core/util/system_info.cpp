// System information for `llanim doctor` (see system_info.h).
#include "core/util/system_info.h"

#include <link.h>

#include <algorithm>
#include <chrono>
#include <climits>
#include <cstdlib>

#include <torch/torch.h>

namespace llanim::sysinfo {

std::string torch_version() {
#ifdef TORCH_VERSION
  return TORCH_VERSION;
#else
  return std::to_string(TORCH_VERSION_MAJOR) + "." + std::to_string(TORCH_VERSION_MINOR) + "." +
         std::to_string(TORCH_VERSION_PATCH);
#endif
}

std::vector<std::string> loaded_blas_libraries() {
  std::vector<std::string> out;
  dl_iterate_phdr(
      [](struct dl_phdr_info* info, size_t, void* data) {
        auto* v = static_cast<std::vector<std::string>*>(data);
        const std::string name = info->dlpi_name ? info->dlpi_name : "";
        if (name.find("blas") != std::string::npos || name.find("lapack") != std::string::npos) {
          char buf[PATH_MAX];
          const char* real = ::realpath(name.c_str(), buf);
          const std::string r = real ? real : name;
          if (std::find(v->begin(), v->end(), r) == v->end()) v->push_back(r);
        }
        return 0;
      },
      &out);
  return out;
}

double measure_matmul_gflops(int64_t m, int64_t k, int64_t n, int reps) {
  torch::NoGradGuard no_grad;
  auto a = torch::randn({m, k});
  auto b = torch::randn({k, n});
  auto c = torch::mm(a, b);  // warm-up: thread pool start, BLAS initialisation
  double best = 1e30;
  for (int r = 0; r < reps; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    c = torch::mm(a, b);
    const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    best = std::min(best, s);
  }
  return 2.0 * static_cast<double>(m) * k * n / best / 1e9;
}

}  // namespace llanim::sysinfo
