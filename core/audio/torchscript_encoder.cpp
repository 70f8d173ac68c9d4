// TorchScript audio encoders; see torchscript_encoder.h.
#include "core/audio/torchscript_encoder.h"

#include <torch/script.h>

#include "core/audio/audio_io.h"
#include "core/audio/frames.h"
#include "core/util/error.h"

namespace llanim::audio {

namespace {

// The first line of a LibTorch message (they carry long C++ backtraces after it).
std::string first_line(const std::string& s) {
  const auto nl = s.find('\n');
  return nl == std::string::npos ? s : s.substr(0, nl);
}

std::string shape_text(const torch::Tensor& t) {
  std::string s = "(";
  for (int64_t i = 0; i < t.dim(); ++i) s += (i ? ", " : "") + std::to_string(t.size(i));
  return s + ")";
}

}  // namespace

struct TorchScriptEncoder::Impl {
  torch::jit::Module module;
};

TorchScriptEncoder::TorchScriptEncoder(const std::filesystem::path& path, int64_t stack, double fps)
    : impl_(std::make_unique<Impl>()), path_(path), stack_(stack), fps_(fps) {
  if (stack < 1) fail_config("audio.torchscript.stack", "must be >= 1, got " + std::to_string(stack));
  if (!std::filesystem::is_regular_file(path)) fail(path, "no such TorchScript module");
  try {
    impl_->module = torch::jit::load(path.string(), torch::kCPU);
  } catch (const std::exception& e) {
    fail(path, "not a loadable TorchScript module: " + first_line(e.what()));
  }
  impl_->module.eval();
  const torch::Tensor probe = run(torch::zeros({1, kEncoderRate}), "one second of silence");
  module_dim_ = probe.size(1);
  module_fps_ = static_cast<double>(probe.size(0));
}

TorchScriptEncoder::~TorchScriptEncoder() = default;
TorchScriptEncoder::TorchScriptEncoder(TorchScriptEncoder&&) noexcept = default;

torch::Tensor TorchScriptEncoder::run(const torch::Tensor& wave, const std::string& name) const {
  torch::NoGradGuard no_grad;
  torch::jit::IValue result;
  try {
    result = impl_->module.forward({wave});
  } catch (const std::exception& e) {
    fail(path_, "forward on " + name + " failed: " + first_line(e.what()));
  }
  if (!result.isTensor()) fail(path_, "forward must return a tensor (1, T, D), got " + result.tagKind());
  torch::Tensor y = result.toTensor();
  if (y.dim() != 3 || y.size(0) != 1 || y.size(1) < 1 || y.size(2) < 1)
    fail(path_, "forward must return (1, T, D) with T, D >= 1, got " + shape_text(y) + " for " + name);
  if (!y.is_floating_point()) fail(path_, "forward must return floating-point features");
  y = y[0].to(torch::kCPU, torch::kFloat32).contiguous();
  if (!torch::isfinite(y).all().item<bool>()) fail(path_, "forward returned NaN or Inf for " + name);
  if (module_dim_ > 0 && y.size(1) != module_dim_)
    fail(path_, "forward returned " + std::to_string(y.size(1)) + " features per frame for " + name + ", " +
                    std::to_string(module_dim_) + " for the probe");
  return y;
}

torch::Tensor TorchScriptEncoder::encode(const std::vector<float>& x, int64_t frames, const std::string& name) const {
  if (x.empty()) fail(name, "no audio samples");
  const torch::Tensor wave =
      torch::from_blob(const_cast<float*>(x.data()), {1, static_cast<int64_t>(x.size())}, torch::kFloat32).clone();
  const torch::Tensor y = run(wave, name);
  const double seconds = static_cast<double>(x.size()) / kEncoderRate;
  return to_motion_rate(y, seconds, frames, fps_, stack_);
}

}  // namespace llanim::audio
