// Real FFT via a complex FFT of half the size (see fft.h): the even and odd samples are packed as
// real and imaginary parts, transformed with an iterative radix-2 FFT, and the two interleaved
// spectra are separated with one more twiddle per bin.
#include "core/audio/fft.h"

#include <cmath>
#include <string>

#include "core/util/error.h"

namespace llanim::audio {

RealFft::RealFft(int n) : n_(n), m_(n / 2) {
  if (n < 4 || (n & (n - 1)) != 0) throw Error("FFT size must be a power of two >= 4, got " + std::to_string(n));
  int bits = 0;
  while ((1 << bits) < m_) ++bits;
  bitrev_.resize(m_);
  for (int i = 0; i < m_; ++i) {
    int r = 0;
    for (int b = 0; b < bits; ++b)
      if (i & (1 << b)) r |= 1 << (bits - 1 - b);
    bitrev_[i] = r;
  }
  tw_re_.resize(m_ / 2);
  tw_im_.resize(m_ / 2);
  for (int j = 0; j < m_ / 2; ++j) {
    const double a = -2.0 * M_PI * j / m_;
    tw_re_[j] = static_cast<float>(std::cos(a));
    tw_im_[j] = static_cast<float>(std::sin(a));
  }
  post_re_.resize(m_ + 1);
  post_im_.resize(m_ + 1);
  for (int k = 0; k <= m_; ++k) {
    const double a = -2.0 * M_PI * k / n_;
    post_re_[k] = static_cast<float>(std::cos(a));
    post_im_[k] = static_cast<float>(std::sin(a));
  }
}

void RealFft::power(const float* x, float* power, float* scratch) const {
  float* re = scratch;
  float* im = scratch + m_;
  // z[k] = x[2k] + i x[2k+1], stored in bit-reversed order.
  for (int k = 0; k < m_; ++k) {
    const int r = bitrev_[k];
    re[r] = x[2 * k];
    im[r] = x[2 * k + 1];
  }
  for (int len = 2; len <= m_; len <<= 1) {
    const int half = len / 2, step = m_ / len;
    for (int i = 0; i < m_; i += len) {
      float* ar = re + i;
      float* ai = im + i;
      float* br = ar + half;
      float* bi = ai + half;
      for (int j = 0; j < half; ++j) {
        const float wr = tw_re_[j * step], wi = tw_im_[j * step];
        const float tr = br[j] * wr - bi[j] * wi;
        const float ti = br[j] * wi + bi[j] * wr;
        br[j] = ar[j] - tr;
        bi[j] = ai[j] - ti;
        ar[j] += tr;
        ai[j] += ti;
      }
    }
  }
  // X[k] = E[k] + W^k O[k], E = (Z[k] + conj Z[m-k]) / 2, O = -i (Z[k] - conj Z[m-k]) / 2.
  for (int k = 0; k <= m_; ++k) {
    const int a = k == m_ ? 0 : k, b = k == 0 ? 0 : m_ - k;
    const float zr = re[a], zi = im[a], cr = re[b], ci = -im[b];
    const float er = 0.5f * (zr + cr), ei = 0.5f * (zi + ci);
    const float dr = 0.5f * (zr - cr), di = 0.5f * (zi - ci);
    const float orr = di, oi = -dr;  // -i * d
    const float wr = post_re_[k], wi = post_im_[k];
    const float xr = er + wr * orr - wi * oi;
    const float xi = ei + wr * oi + wi * orr;
    power[k] = xr * xr + xi * xi;
  }
}

}  // namespace llanim::audio
