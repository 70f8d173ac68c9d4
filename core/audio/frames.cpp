// Frame alignment rules between audio and 30 fps motion; see frames.h.
#include "core/audio/frames.h"

#include <cmath>

#include "core/util/error.h"

namespace llanim::audio {

int64_t frame_start_sample(int64_t t, double rate, double fps) {
  // The small epsilon keeps exact products (t = 3, 1600.0) from flooring to one less.
  return static_cast<int64_t>(std::floor(static_cast<double>(t) * rate / fps + 1e-9));
}

int64_t frame_window_samples(double rate, double fps) {
  return static_cast<int64_t>(std::floor(rate / fps + 1e-9)) + 1;
}

int64_t frames_for_duration(int64_t samples, double rate, double fps) {
  return std::llround(static_cast<double>(samples) * fps / rate);
}

torch::Tensor fit_frame_count(const torch::Tensor& feats, int64_t n, int64_t tolerance,
                              const std::filesystem::path& file, const std::string& reference) {
  if (feats.dim() != 2) fail(file, "expected a 2-D array (frames, features), got " + std::to_string(feats.dim()) + "-D");
  const int64_t m = feats.size(0);
  if (m < 1) fail(file, "no feature frames");
  if (std::llabs(m - n) > tolerance)
    fail(file, std::to_string(m) + " feature frames, but " + reference + " has " + std::to_string(n) +
                   " frames (they may differ by at most audio.frame_tolerance = " + std::to_string(tolerance) + ")");
  if (m == n) return feats;
  if (m > n) return feats.narrow(0, 0, n);
  const torch::Tensor pad = feats.narrow(0, m - 1, 1).expand({n - m, feats.size(1)});
  return torch::cat({feats, pad}, 0);
}

torch::Tensor to_motion_rate(const torch::Tensor& feats, double seconds, int64_t n, double fps, int64_t stack) {
  if (feats.dim() != 2 || feats.size(0) < 1) throw Error("to_motion_rate: feats must be (T, D) with T >= 1");
  if (!(stack >= 1 && n >= 0 && seconds > 0 && fps > 0))
    throw Error("to_motion_rate: needs stack >= 1, n >= 0, seconds > 0 and fps > 0");
  const int64_t T = feats.size(0), D = feats.size(1);
  const torch::Tensor f = feats.to(torch::kFloat64);
  const int64_t J = n * stack;
  // Continuous source index of each sub-frame centre.
  const torch::Tensor centre = (torch::arange(J, torch::kFloat64) + 0.5) / (fps * stack);
  torch::Tensor s = (centre * (static_cast<double>(T) / seconds) - 0.5).clamp(0.0, static_cast<double>(T - 1));
  // Snap indices that are whole numbers up to rounding, so that matching rates regroup exactly.
  const torch::Tensor r = s.round();
  s = torch::where((s - r).abs() < 1e-9, r, s);
  torch::Tensor i0 = s.floor();
  const torch::Tensor w = (s - i0).unsqueeze(1);
  i0 = i0.to(torch::kLong);
  const torch::Tensor i1 = (i0 + 1).clamp_max(T - 1);
  const torch::Tensor out = f.index_select(0, i0) * (1.0 - w) + f.index_select(0, i1) * w;
  return out.reshape({n, stack * D}).to(torch::kFloat32);
}

}  // namespace llanim::audio
