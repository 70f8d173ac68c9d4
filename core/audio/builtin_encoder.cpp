// The built-in speech feature encoder (log-mel, energy, YIN F0 and voicing); see builtin_encoder.h.
// Plain single-threaded C++ on one analysis frame at a time: the whole clip is padded with zeros
// once, so that every frame reads its samples directly, and the 4 kHz signal for the coarse F0
// search is made once per clip.
#include "core/audio/builtin_encoder.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/audio/frames.h"
#include "core/config/config.h"
#include "core/util/error.h"

namespace llanim::audio {

namespace {

constexpr int kDecimation = 4;           // 16 kHz -> 4 kHz for the coarse F0 search
constexpr int kLowpassTaps = 65;         // anti-alias FIR before decimation (Hamming-windowed sinc)
constexpr double kLowpassCutoff = 1200.0;  // Hz: keeps F0 up to the 1 kHz limit of f0_max
constexpr int kAlgorithmVersion = 1;     // bump when the features change for the same settings

// Slaney's mel scale (librosa's default, htk=False): linear below 1 kHz, logarithmic above.
constexpr double kMelLinearHz = 200.0 / 3.0;
constexpr double kMelBreakHz = 1000.0;
constexpr double kMelBreak = kMelBreakHz / kMelLinearHz;  // 15
const double kMelLogStep = std::log(6.4) / 27.0;

double hz_to_mel(double f) {
  return f < kMelBreakHz ? f / kMelLinearHz : kMelBreak + std::log(f / kMelBreakHz) / kMelLogStep;
}
double mel_to_hz(double m) {
  return m < kMelBreak ? m * kMelLinearHz : kMelBreakHz * std::exp(kMelLogStep * (m - kMelBreak));
}

// sum_j (a[j] - b[j])^2 with 8 independent partial sums (vectorisable without -ffast-math).
inline float sum_sq_diff(const float* a, const float* b, int n) {
  float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  int j = 0;
  for (; j + 8 <= n; j += 8)
    for (int l = 0; l < 8; ++l) {
      const float d = a[j + l] - b[j + l];
      acc[l] += d * d;
    }
  float s = 0.0f;
  for (; j < n; ++j) s += (a[j] - b[j]) * (a[j] - b[j]);
  for (int l = 0; l < 8; ++l) s += acc[l];
  return s;
}

inline float sum_sq(const float* a, int n) {
  float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
  int j = 0;
  for (; j + 8 <= n; j += 8)
    for (int l = 0; l < 8; ++l) acc[l] += a[j + l] * a[j + l];
  float s = 0.0f;
  for (; j < n; ++j) s += a[j] * a[j];
  for (int l = 0; l < 8; ++l) s += acc[l];
  return s;
}

// Vertex offset of the parabola through (-1, ym), (0, y0), (1, yp), within [-1, 1].
inline double parabolic_offset(double ym, double y0, double yp) {
  const double denom = ym - 2.0 * y0 + yp;
  if (!(denom > 0.0)) return 0.0;
  return std::clamp(0.5 * (ym - yp) / denom, -1.0, 1.0);
}

const BuiltinOptions& validated(const BuiltinOptions& o) {
  o.validate();
  return o;
}

}  // namespace

BuiltinOptions BuiltinOptions::from_config(const config::Config& cfg) {
  BuiltinOptions o;
  o.mel_bands = cfg.get_int("audio.builtin.mel_bands");
  o.window_ms = cfg.get_double("audio.builtin.window_ms");
  o.hop_ms = cfg.get_double("audio.builtin.hop_ms");
  o.vectors_per_frame = cfg.get_int("audio.builtin.vectors_per_frame");
  o.fft_size = cfg.get_int("audio.builtin.fft_size");
  o.fmin = cfg.get_double("audio.builtin.fmin");
  o.fmax = cfg.get_double("audio.builtin.fmax");
  o.f0_min = cfg.get_double("audio.builtin.f0_min");
  o.f0_max = cfg.get_double("audio.builtin.f0_max");
  o.yin_threshold = cfg.get_double("audio.builtin.yin_threshold");
  o.log_floor = cfg.get_double("audio.builtin.log_floor");
  o.validate();
  return o;
}

void BuiltinOptions::validate() const {
  const auto bad = [](const std::string& key, const std::string& what) {
    fail_config("audio.builtin." + key, what);
  };
  const double rate = BuiltinEncoder::kRate;
  if (fft_size < 16 || fft_size > 65536 || (fft_size & (fft_size - 1)) != 0)
    bad("fft_size", "must be a power of two between 16 and 65536, got " + std::to_string(fft_size));
  const double win = window_ms * rate / 1000.0;
  if (!(win >= 16.0)) bad("window_ms", "must be at least 1 ms");
  if (std::lround(win) > fft_size)
    bad("window_ms", "the window (" + std::to_string(std::lround(win)) + " samples) is longer than fft_size " +
                         std::to_string(fft_size));
  if (!(hop_ms * rate / 1000.0 >= 1.0)) bad("hop_ms", "must be positive (at least one sample)");
  if (vectors_per_frame < 1 || vectors_per_frame > 64) bad("vectors_per_frame", "must be between 1 and 64");
  if (mel_bands < 1 || mel_bands > fft_size / 2) bad("mel_bands", "must be between 1 and fft_size / 2");
  if (!(fmin >= 0.0)) bad("fmin", "must be >= 0");
  if (!(fmax > fmin && fmax <= rate / 2)) bad("fmax", "must be above fmin and at most 8000 Hz (16 kHz audio)");
  if (!(f0_max > 0.0 && f0_max <= 1000.0)) bad("f0_max", "must be in (0, 1000] Hz");
  if (!(f0_min > 0.0 && f0_min < f0_max)) bad("f0_min", "must be positive and below f0_max");
  if (!(f0_min >= 1000.0 / window_ms))
    bad("f0_min", "the longest period (1 / f0_min) must fit the analysis window: at least " +
                      std::to_string(1000.0 / window_ms) + " Hz for window_ms " + std::to_string(window_ms));
  if (!(yin_threshold > 0.0 && yin_threshold < 1.0)) bad("yin_threshold", "must be in (0, 1)");
  if (!(log_floor > 0.0 && log_floor < 1.0)) bad("log_floor", "must be in (0, 1)");
}

std::string BuiltinOptions::key() const {
  char buf[512];
  std::snprintf(buf, sizeof buf,
                "builtin-v%d mel=%lld window_ms=%.17g hop_ms=%.17g vectors=%lld fft=%lld fmin=%.17g fmax=%.17g "
                "f0=%.17g-%.17g yin=%.17g floor=%.17g",
                kAlgorithmVersion, static_cast<long long>(mel_bands), window_ms, hop_ms,
                static_cast<long long>(vectors_per_frame), static_cast<long long>(fft_size), fmin, fmax, f0_min,
                f0_max, yin_threshold, log_floor);
  return buf;
}

BuiltinEncoder::BuiltinEncoder(const BuiltinOptions& options, double fps)
    : opt_(validated(options)),
      fps_(fps),
      win_(static_cast<int>(std::lround(options.window_ms * kRate / 1000.0))),
      hop_(static_cast<int>(std::lround(options.hop_ms * kRate / 1000.0))),
      fft_(static_cast<int>(options.fft_size)) {
  if (!(fps > 0)) throw Error("builtin audio encoder: fps must be positive");
  hann_.resize(win_);
  for (int i = 0; i < win_; ++i) hann_[i] = static_cast<float>(0.5 - 0.5 * std::cos(2.0 * M_PI * i / win_));

  // Mel filters: triangles between consecutive edges evenly spaced on the mel scale.
  const int nbins = fft_.bins();
  const int B = static_cast<int>(opt_.mel_bands);
  const double mlo = hz_to_mel(opt_.fmin), mhi = hz_to_mel(opt_.fmax);
  std::vector<double> edge(B + 2);
  for (int i = 0; i < B + 2; ++i) edge[i] = mel_to_hz(mlo + (mhi - mlo) * i / (B + 1));
  for (int b = 0; b < B; ++b) {
    const double lo = edge[b], ce = edge[b + 1], hi = edge[b + 2];
    Band band{-1, {}};
    for (int k = 0; k < nbins; ++k) {
      const double f = static_cast<double>(k) * kRate / opt_.fft_size;
      const double w = f <= ce ? (f - lo) / (ce - lo) : (hi - f) / (hi - ce);
      if (w <= 0.0) {
        if (band.first_bin >= 0) break;
        continue;
      }
      if (band.first_bin < 0) band.first_bin = k;
      band.weights.push_back(static_cast<float>(w));
    }
    if (band.first_bin < 0) {
      // A band narrower than one FFT bin: take the bin nearest its centre, so no filter is empty.
      band.first_bin = std::clamp(static_cast<int>(std::lround(ce * opt_.fft_size / kRate)), 0, nbins - 1);
      band.weights = {1.0f};
    }
    bands_.push_back(std::move(band));
  }

  // Low-pass for decimation: windowed sinc, unit gain at DC.
  lowpass_.resize(kLowpassTaps);
  const double fc = kLowpassCutoff / kRate;  // cycles per sample
  const int mid = (kLowpassTaps - 1) / 2;
  double sum = 0.0;
  for (int k = 0; k < kLowpassTaps; ++k) {
    const int x = k - mid;
    const double sinc = x == 0 ? 2.0 * fc : std::sin(2.0 * M_PI * fc * x) / (M_PI * x);
    const double hamming = 0.54 - 0.46 * std::cos(2.0 * M_PI * k / (kLowpassTaps - 1));
    lowpass_[k] = static_cast<float>(sinc * hamming);
    sum += sinc * hamming;
  }
  for (auto& h : lowpass_) h = static_cast<float>(h / sum);

  const double rate4 = static_cast<double>(kRate) / kDecimation;
  tau4_min_ = std::max(2, static_cast<int>(std::floor(rate4 / opt_.f0_max)));
  tau4_max_ = static_cast<int>(std::ceil(rate4 / opt_.f0_min));
  w4_ = std::max(8, win_ / kDecimation);
  tau16_max_ = kDecimation * tau4_max_ + 8;
}

int64_t BuiltinEncoder::centre_sample(int64_t t, int64_t k) const {
  return frame_start_sample(t, kRate, fps_) + hop_ * k + hop_ / 2;
}

std::vector<float> BuiltinEncoder::encode(const float* x, int64_t n, int64_t frames) const {
  const int64_t V = opt_.vectors_per_frame, vdim = opt_.vector_dim(), D = dim();
  const int B = static_cast<int>(opt_.mel_bands);
  std::vector<float> out(static_cast<size_t>(std::max<int64_t>(frames, 0) * D));
  if (frames <= 0) return out;

  // Zero-padded copy: every analysis of every frame reads inside it. `pad` covers the widest
  // reach of one analysis around its centre (the YIN spans, the decimation filter).
  const int64_t reach16 = std::max<int64_t>(win_ / 2 + 1, (win_ + tau16_max_) / 2 + 2);
  const int64_t reach4 = kDecimation * ((w4_ + tau4_max_) / 2 + 4) + kLowpassTaps;
  int64_t pad = std::max(reach16, reach4) + 16;
  pad = (pad + kDecimation - 1) / kDecimation * kDecimation;
  const int64_t last_centre = centre_sample(frames - 1, V - 1);
  const int64_t span = std::max<int64_t>(n, last_centre + 1);
  int64_t total = pad + span + pad;
  total = (total + kDecimation - 1) / kDecimation * kDecimation;
  std::vector<float> xp(static_cast<size_t>(total), 0.0f);
  if (n > 0) std::copy(x, x + n, xp.begin() + pad);

  // The 4 kHz signal: d[m] = sum_k h[k] xp[4m + k - mid] (zero-phase), where the taps fit.
  const int64_t n4 = total / kDecimation;
  const int mid = (kLowpassTaps - 1) / 2;
  std::vector<float> d4(static_cast<size_t>(n4), 0.0f);
  for (int64_t m = 0; m < n4; ++m) {
    const int64_t base = kDecimation * m - mid;
    if (base < 0 || base + kLowpassTaps > total) continue;
    const float* s = xp.data() + base;
    float acc[8] = {0, 0, 0, 0, 0, 0, 0, 0};
    int k = 0;
    for (; k + 8 <= kLowpassTaps; k += 8)
      for (int l = 0; l < 8; ++l) acc[l] += lowpass_[k + l] * s[k + l];
    float v = 0.0f;
    for (; k < kLowpassTaps; ++k) v += lowpass_[k] * s[k];
    for (int l = 0; l < 8; ++l) v += acc[l];
    d4[static_cast<size_t>(m)] = v;
  }

  const int nfft = fft_.size();
  std::vector<float> frame(nfft, 0.0f), scratch(nfft), power(fft_.bins());
  std::vector<float> diff(tau4_max_ + 2), cmnd(tau4_max_ + 2);
  std::vector<float> diff16(tau16_max_ + 2);
  const float floor = static_cast<float>(opt_.log_floor);
  const float threshold = static_cast<float>(opt_.yin_threshold);
  const int span4 = w4_ + tau4_max_;

  for (int64_t t = 0; t < frames; ++t) {
    for (int64_t k = 0; k < V; ++k) {
      float* v = out.data() + t * D + k * vdim;
      const int64_t c = centre_sample(t, k) + pad;  // centre in xp

      // Log mel power and log energy of the Hann-windowed frame.
      const float* seg = xp.data() + (c - win_ / 2);
      float sumsq = 0.0f;
      for (int i = 0; i < win_; ++i) {
        sumsq += seg[i] * seg[i];
        frame[i] = seg[i] * hann_[i];
      }
      fft_.power(frame.data(), power.data(), scratch.data());
      for (int b = 0; b < B; ++b) {
        const Band& band = bands_[b];
        const float* p = power.data() + band.first_bin;
        float acc = 0.0f;
        for (size_t i = 0; i < band.weights.size(); ++i) acc += band.weights[i] * p[i];
        v[b] = std::log(std::max(acc, floor));
      }
      v[B] = std::log(std::max(sumsq / static_cast<float>(win_), floor));

      // YIN on the 4 kHz signal around the centre.
      float log_f0 = 0.0f, voicing = 0.0f;
      const int64_t c4 = c / kDecimation;
      const float* y = d4.data() + (c4 - span4 / 2);
      if (sum_sq(y, span4 + 1) / static_cast<float>(span4 + 1) >= floor) {
        float cum = 0.0f;
        int best = -1;
        for (int tau = 1; tau <= tau4_max_; ++tau) {
          diff[tau] = sum_sq_diff(y, y + tau, w4_);
          cum += diff[tau];
          cmnd[tau] = cum > 0.0f ? diff[tau] * static_cast<float>(tau) / cum : 1.0f;
        }
        for (int tau = tau4_min_; tau <= tau4_max_; ++tau)
          if (cmnd[tau] < threshold) {
            while (tau + 1 <= tau4_max_ && cmnd[tau + 1] < cmnd[tau]) ++tau;
            best = tau;
            break;
          }
        bool voiced = best > 0;
        if (!voiced) {
          best = tau4_min_;
          for (int tau = tau4_min_ + 1; tau <= tau4_max_; ++tau)
            if (cmnd[tau] < cmnd[best]) best = tau;
        }
        voicing = std::clamp(1.0f - cmnd[best], 0.0f, 1.0f);
        if (voiced) {
          // Refine the lag on the 16 kHz difference function around 4x the coarse lag.
          const double off = best > 1 && best < tau4_max_
                                 ? parabolic_offset(cmnd[best - 1], cmnd[best], cmnd[best + 1])
                                 : 0.0;
          const double coarse = kDecimation * (best + off);
          const int lo = std::max(2, static_cast<int>(std::floor(coarse)) - 3);
          const int hi = std::min(tau16_max_ - 1, static_cast<int>(std::ceil(coarse)) + 3);
          const float* z = xp.data() + (c - (win_ + tau16_max_) / 2);
          for (int tau = lo - 1; tau <= hi + 1; ++tau) diff16[tau] = sum_sq_diff(z, z + tau, win_);
          int b16 = lo;
          for (int tau = lo + 1; tau <= hi; ++tau)
            if (diff16[tau] < diff16[b16]) b16 = tau;
          const double lag = b16 + parabolic_offset(diff16[b16 - 1], diff16[b16], diff16[b16 + 1]);
          log_f0 = static_cast<float>(std::log(kRate / lag));
        }
      }
      v[B + 1] = log_f0;
      v[B + 2] = voicing;
    }
  }
  return out;
}

torch::Tensor BuiltinEncoder::encode_tensor(const std::vector<float>& x, int64_t frames) const {
  std::vector<float> f = encode(x.data(), static_cast<int64_t>(x.size()), frames);
  return torch::from_blob(f.data(), {frames, dim()}, torch::kFloat32).clone();
}

}  // namespace llanim::audio
