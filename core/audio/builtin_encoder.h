// The built-in speech feature encoder, the default when no external model is given (the demo uses
// it). It needs no weights and runs at well over 500x real time on one thread.
//
// Every 10 ms sub-frame yields one vector of mel_bands + 3 values:
//   [0, mel_bands)   log mel power: Hann-windowed 25 ms frame, |FFT|^2 (fft_size points), Slaney
//                    mel filters (librosa's default scale, triangles of peak 1) from fmin to fmax,
//                    natural log of max(power, log_floor)
//   mel_bands        log energy: ln(max(mean square of the 25 ms frame, log_floor))
//   mel_bands + 1    log F0: ln(F0 in Hz) when voiced, 0 when unvoiced
//   mel_bands + 2    voicing: 1 - d'(tau) of YIN (Cheveigne & Kawahara 2002) at the chosen lag,
//                    in [0, 1]; a frame is voiced when d'(tau) < yin_threshold, i.e. voicing >
//                    1 - yin_threshold, and its mean square is above log_floor
// and `vectors_per_frame` consecutive vectors are concatenated per motion frame, like PASE+'s
// 3 x 256 = 768 layout (docs/method.md): motion frame t starts at sample s = floor(t * 16000 / fps)
// (frames.h) and its vector k is centred at s + hop * k + hop / 2. With the defaults (80 bands,
// 3 vectors) the dimension is 3 * 83 = 249.
//
// F0: YIN's cumulative mean normalised difference on the audio low-passed and decimated to 4 kHz
// (lags f0_max..f0_min, absolute threshold, first dip), then the lag refined on the 16 kHz
// difference function around 4x the coarse lag with parabolic interpolation. Censored (all-zero)
// audio gives log_floor values, F0 0 and voicing 0: finite everywhere.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/audio/fft.h"

namespace llanim::config {
class Config;
}

namespace llanim::audio {

struct BuiltinOptions {
  int64_t mel_bands = 80;          // audio.builtin.mel_bands
  double window_ms = 25.0;         // audio.builtin.window_ms
  double hop_ms = 10.0;            // audio.builtin.hop_ms: spacing of the vectors inside a frame
  int64_t vectors_per_frame = 3;   // audio.builtin.vectors_per_frame
  int64_t fft_size = 512;          // audio.builtin.fft_size (power of two >= the window)
  double fmin = 0.0, fmax = 8000.0;       // audio.builtin.fmin / fmax, Hz
  double f0_min = 50.0, f0_max = 500.0;   // audio.builtin.f0_min / f0_max, Hz
  double yin_threshold = 0.15;     // audio.builtin.yin_threshold
  double log_floor = 1e-10;        // audio.builtin.log_floor

  static BuiltinOptions from_config(const config::Config& cfg);
  // Error naming the audio.builtin key that is out of range.
  void validate() const;
  int64_t vector_dim() const { return mel_bands + 3; }
  int64_t dim() const { return vector_dim() * vectors_per_frame; }
  // Canonical text of every setting and the algorithm version, for cache keys.
  std::string key() const;
};

class BuiltinEncoder {
 public:
  static constexpr int kRate = 16000;  // input sample rate

  explicit BuiltinEncoder(const BuiltinOptions& options, double fps = 30.0);

  const BuiltinOptions& options() const { return opt_; }
  int64_t dim() const { return opt_.dim(); }
  // Columns inside one sub-frame vector.
  int64_t energy_column() const { return opt_.mel_bands; }
  int64_t f0_column() const { return opt_.mel_bands + 1; }
  int64_t voicing_column() const { return opt_.mel_bands + 2; }

  // x: n samples at 16 kHz (zeros are assumed outside). Returns (frames, dim()) row-major.
  // Thread-safe (const, no shared scratch).
  std::vector<float> encode(const float* x, int64_t n, int64_t frames) const;
  // The same as a (frames, dim()) float32 tensor.
  torch::Tensor encode_tensor(const std::vector<float>& x, int64_t frames) const;

  // Centre sample (16 kHz) of vector k of motion frame t.
  int64_t centre_sample(int64_t t, int64_t k) const;

 private:
  struct Band {
    int first_bin;
    std::vector<float> weights;
  };
  BuiltinOptions opt_;
  double fps_;
  int win_, hop_;
  RealFft fft_;
  std::vector<float> hann_;
  std::vector<Band> bands_;
  std::vector<float> lowpass_;   // FIR taps of the anti-alias filter before decimation to 4 kHz
  int tau4_min_, tau4_max_, w4_; // YIN lags and integration window at 4 kHz
  int tau16_max_;                // largest lag of the 16 kHz refinement
};

}  // namespace llanim::audio
