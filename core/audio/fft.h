// A small real-input FFT (power of two sizes) for the built-in audio encoder: the power spectrum
// of one windowed analysis frame. Written here rather than taken from LibTorch because the encoder
// analyses one short frame at a time on one thread, where a plain radix-2 transform with
// precomputed tables is several times faster than a batched torch::fft call with its overheads.
#pragma once

#include <vector>

namespace llanim::audio {

class RealFft {
 public:
  // n: transform size, a power of two >= 4. Error otherwise.
  explicit RealFft(int n);
  int size() const { return n_; }
  int bins() const { return n_ / 2 + 1; }
  // power[k] = |X[k]|^2 for k = 0..n/2, X = DFT of the n real values in `x`
  // (X[k] = sum_j x[j] exp(-2 pi i j k / n)). `scratch` must hold n floats.
  void power(const float* x, float* power, float* scratch) const;

 private:
  int n_, m_;                      // m = n / 2: the complex transform size
  std::vector<int> bitrev_;        // (m) bit-reversal permutation
  std::vector<float> tw_re_, tw_im_;      // (m / 2) exp(-2 pi i j / m)
  std::vector<float> post_re_, post_im_;  // (m + 1) exp(-2 pi i k / n), for splitting the halves
};

}  // namespace llanim::audio
