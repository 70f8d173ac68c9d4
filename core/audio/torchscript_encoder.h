// `audio.encoder: torchscript:PATH`: any audio model exported as TorchScript. The module's
// forward maps a (1, samples) float32 waveform at 16 kHz to (1, T, D) features; its frame rate is
// whatever T / duration is, and the features are brought to the motion's fps by linear
// interpolation in time with `audio.torchscript.stack` sub-frames per motion frame
// (frames.h: to_motion_rate), giving stack * D values per frame. The module runs in eval mode
// without gradients on LibTorch's intra-op threads.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include <torch/torch.h>

namespace llanim::audio {

class TorchScriptEncoder {
 public:
  // Loads the module and probes it on one second of silence to learn D and check the output's
  // shape. Error naming the file: not loadable, forward fails, output not (1, T, D), non-finite.
  TorchScriptEncoder(const std::filesystem::path& path, int64_t stack, double fps = 30.0);
  ~TorchScriptEncoder();
  TorchScriptEncoder(TorchScriptEncoder&&) noexcept;

  const std::filesystem::path& path() const { return path_; }
  int64_t stack() const { return stack_; }
  int64_t module_dim() const { return module_dim_; }   // D
  int64_t dim() const { return stack_ * module_dim_; } // per motion frame
  // The module's frame rate measured on the probe (T frames per second of audio).
  double module_fps() const { return module_fps_; }

  // x: samples at 16 kHz. Returns (frames, dim()) float32. `name` names the audio in errors.
  torch::Tensor encode(const std::vector<float>& x, int64_t frames, const std::string& name) const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::filesystem::path path_;
  int64_t stack_;
  double fps_;
  int64_t module_dim_ = 0;
  double module_fps_ = 0.0;
  // forward on (1, n) -> (T, D) float32, checked.
  torch::Tensor run(const torch::Tensor& wave, const std::string& name) const;
};

}  // namespace llanim::audio
