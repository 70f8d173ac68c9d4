// librosa-compatible onset detection (see onset.h) in float64 on plain vectors, with a small
// radix-2 real FFT: no LibTorch here, so clips can be analysed on worker threads without nesting
// LibTorch's OpenMP pool.
#include "eval/onset.h"

#include <algorithm>
#include <cfloat>
#include <cmath>
#include <limits>

#include "core/util/error.h"

namespace llanim::eval {

PadMode parse_pad_mode(const std::string& text) {
  if (text == "constant") return PadMode::Constant;
  if (text == "reflect") return PadMode::Reflect;
  throw Error("pad mode must be constant or reflect, got '" + text + "'");
}

Backtrack parse_backtrack(const std::string& text) {
  if (text == "none") return Backtrack::None;
  if (text == "rms") return Backtrack::Rms;
  if (text == "envelope") return Backtrack::Envelope;
  throw Error("backtrack must be none, rms or envelope, got '" + text + "'");
}

const char* backtrack_name(Backtrack b) {
  switch (b) {
    case Backtrack::None: return "none";
    case Backtrack::Rms: return "rms";
    case Backtrack::Envelope: return "envelope";
  }
  return "none";
}

namespace {

constexpr double kMinLogHz = 1000.0;
constexpr double kFsp = 200.0 / 3.0;
const double kMinLogMel = kMinLogHz / kFsp;  // 15
const double kLogStep = std::log(6.4) / 27.0;

int frames_of(double seconds, int sr, int hop) {
  // numpy: `seconds * sr // hop` on floats.
  return static_cast<int>(std::floor((seconds * sr) / hop));
}

// Power spectrum of a real signal of length n (a power of two) by one complex FFT of n / 2
// points (iterative radix 2) and the usual split into even and odd parts.
class RealFft {
 public:
  explicit RealFft(int64_t n)
      : n_(n), h_(n / 2), rev_(static_cast<size_t>(h_)), re_(static_cast<size_t>(h_)), im_(static_cast<size_t>(h_)) {
    int bits = 0;
    while ((int64_t(1) << bits) < h_) ++bits;
    for (int64_t i = 0; i < h_; ++i) {
      int64_t r = 0;
      for (int b = 0; b < bits; ++b) r |= ((i >> b) & 1) << (bits - 1 - b);
      rev_[static_cast<size_t>(i)] = r;
    }
    for (int64_t j = 0; j <= h_ / 2; ++j) {
      twr_.push_back(std::cos(-2.0 * M_PI * double(j) / double(h_)));
      twi_.push_back(std::sin(-2.0 * M_PI * double(j) / double(h_)));
    }
    for (int64_t k = 0; k <= h_; ++k) {
      postr_.push_back(std::cos(-2.0 * M_PI * double(k) / double(n_)));
      posti_.push_back(std::sin(-2.0 * M_PI * double(k) / double(n_)));
    }
  }

  // x: n samples -> out: n / 2 + 1 values |X_k|^2. Complex products are written out in reals
  // (std::complex multiplication checks for NaN/inf through a library call).
  void power(const double* x, double* out) const {
    double* re = re_.data();
    double* im = im_.data();
    for (int64_t i = 0; i < h_; ++i) {
      const auto r = static_cast<size_t>(rev_[static_cast<size_t>(i)]);
      re[r] = x[2 * i];
      im[r] = x[2 * i + 1];
    }
    for (int64_t len = 2; len <= h_; len <<= 1) {
      const int64_t half = len / 2, step = h_ / len;
      for (int64_t s = 0; s < h_; s += len)
        for (int64_t j = 0; j < half; ++j) {
          const double wr = twr_[static_cast<size_t>(j * step)], wi = twi_[static_cast<size_t>(j * step)];
          const int64_t a = s + j, b = a + half;
          const double br = wr * re[b] - wi * im[b], bi = wr * im[b] + wi * re[b];
          re[b] = re[a] - br;
          im[b] = im[a] - bi;
          re[a] += br;
          im[a] += bi;
        }
    }
    for (int64_t k = 0; k <= h_; ++k) {
      const int64_t p = k % h_, q = (h_ - k) % h_;
      // even = (Z_k + conj Z_{h-k}) / 2, odd = (Z_k - conj Z_{h-k}) / (2i), X_k = even + w^k odd
      const double er = 0.5 * (re[p] + re[q]), ei = 0.5 * (im[p] - im[q]);
      const double orr = 0.5 * (im[p] + im[q]), oi = -0.5 * (re[p] - re[q]);
      const double pr = postr_[static_cast<size_t>(k)], pi = posti_[static_cast<size_t>(k)];
      const double xr = er + pr * orr - pi * oi, xi = ei + pr * oi + pi * orr;
      out[k] = xr * xr + xi * xi;
    }
  }

 private:
  int64_t n_, h_;
  std::vector<int64_t> rev_;
  std::vector<double> twr_, twi_, postr_, posti_;
  mutable std::vector<double> re_, im_;
};

}  // namespace

double hz_to_mel(double hz) {
  if (hz >= kMinLogHz) return kMinLogMel + std::log(hz / kMinLogHz) / kLogStep;
  return hz / kFsp;
}

double mel_to_hz(double mel) {
  if (mel >= kMinLogMel) return kMinLogHz * std::exp(kLogStep * (mel - kMinLogMel));
  return kFsp * mel;
}

std::vector<double> mel_filterbank(int sr, int n_fft, int n_mels, double fmin, double fmax) {
  if (sr <= 0 || n_fft <= 0 || n_mels <= 0) throw Error("mel filterbank: bad sizes");
  if (fmax <= 0) fmax = sr / 2.0;
  const int bins = 1 + n_fft / 2;
  // mel_frequencies(n_mels + 2, fmin, fmax): numpy.linspace on the mel scale, back to Hz.
  const int m = n_mels + 2;
  const double lo = hz_to_mel(fmin), hi = hz_to_mel(fmax);
  std::vector<double> mel_f(m);
  const double step = (hi - lo) / (m - 1);
  for (int i = 0; i < m; ++i) mel_f[i] = mel_to_hz(i == m - 1 ? hi : lo + i * step);
  std::vector<double> w(static_cast<size_t>(n_mels) * bins, 0.0);
  for (int i = 0; i < n_mels; ++i) {
    const double d0 = mel_f[i + 1] - mel_f[i], d1 = mel_f[i + 2] - mel_f[i + 1];
    const double enorm = 2.0 / (mel_f[i + 2] - mel_f[i]);
    for (int k = 0; k < bins; ++k) {
      const double f = double(k) * sr / n_fft;  // fft_frequencies
      const double lower = -(mel_f[i] - f) / d0, upper = (mel_f[i + 2] - f) / d1;
      // librosa keeps the weights in float32: the triangle is stored, then scaled in place.
      const float tri = static_cast<float>(std::max(0.0, std::min(lower, upper)));
      w[static_cast<size_t>(i) * bins + k] = static_cast<float>(double(tri) * enorm);
    }
  }
  return w;
}

PeakPickFrames peak_pick_frames(const OnsetOptions& o, int sr, int hop) {
  return {frames_of(o.pre_max, sr, hop), frames_of(o.post_max, sr, hop) + 1,
          frames_of(o.pre_avg, sr, hop), frames_of(o.post_avg, sr, hop) + 1,
          frames_of(o.wait, sr, hop)};
}

std::vector<int64_t> peak_pick(const std::vector<double>& x, int pre_max, int post_max, int pre_avg,
                               int post_avg, double delta, int wait) {
  if (pre_max < 0 || pre_avg < 0 || wait < 0 || post_max <= 0 || post_avg <= 0 || delta < 0)
    throw Error("peak_pick: pre_max, pre_avg, wait must be >= 0, post_max, post_avg > 0, delta >= 0");
  const int64_t n = static_cast<int64_t>(x.size());
  std::vector<int64_t> peaks;
  if (n == 0) return peaks;
  const auto max_of = [&](int64_t a, int64_t b) {
    return *std::max_element(x.begin() + std::max<int64_t>(0, a), x.begin() + std::min(b, n));
  };
  const auto mean_of = [&](int64_t a, int64_t b) {
    a = std::max<int64_t>(0, a);
    b = std::min(b, n);
    double s = 0;
    for (int64_t i = a; i < b; ++i) s += x[static_cast<size_t>(i)];
    return s / double(b - a);
  };
  // The first frame is special-cased in librosa: only the post windows apply.
  int64_t i = 1;
  if (x[0] >= max_of(0, post_max) && x[0] >= mean_of(0, post_avg) + delta) {
    peaks.push_back(0);
    i = wait + 1;
  }
  while (i < n) {
    const double v = x[static_cast<size_t>(i)];
    if (v != max_of(i - pre_max, i + post_max) || v < mean_of(i - pre_avg, i + post_avg) + delta) {
      ++i;
      continue;
    }
    peaks.push_back(i);
    i += wait + 1;
  }
  return peaks;
}

std::vector<int64_t> onset_backtrack(const std::vector<int64_t>& events, const std::vector<double>& e) {
  std::vector<int64_t> minima{0};
  for (size_t i = 1; i + 1 < e.size(); ++i)
    if (e[i] <= e[i - 1] && e[i] < e[i + 1]) minima.push_back(static_cast<int64_t>(i));
  std::vector<int64_t> out;
  out.reserve(events.size());
  for (const int64_t ev : events) {
    const auto it = std::upper_bound(minima.begin(), minima.end(), ev);
    out.push_back(*(it - 1));  // minima[0] == 0 <= ev
  }
  return out;
}

std::vector<double> OnsetAnalysis::onset_times() const {
  std::vector<double> t;
  t.reserve(onsets.size());
  for (const int64_t f : onsets) t.push_back(frame_time(f));
  return t;
}

namespace {

void check_onset_input(const std::vector<double>& y, int sr, const SpectralOptions& s, const OnsetOptions& o) {
  if (y.empty()) throw Error("onset detection: empty signal");
  if (sr <= 0 || s.hop_length < 1 || s.n_mels < 1 || o.lag < 1 || o.max_size < 1)
    throw Error("onset detection: bad parameters (sample rate, n_fft, hop_length, n_mels, lag, max_size)");
  const int64_t n = static_cast<int64_t>(y.size()), N = s.n_fft;
  if (N < 4 || (N & (N - 1)) != 0) throw Error("onset detection: n_fft must be a power of two, got " + std::to_string(N));
  const int64_t p = s.center ? N / 2 : 0;
  if (!s.center && n < N) throw Error("onset detection: uncentred frames need at least n_fft samples");
  if (s.center && s.pad_mode == PadMode::Reflect && n <= p)
    throw Error("onset detection: reflect padding needs more than " + std::to_string(p) + " samples, got " +
                std::to_string(n));
}

// Centred frames: n_fft / 2 samples of padding on both sides (zeros, or numpy's 'reflect').
std::vector<double> padded_signal(const std::vector<double>& y, const SpectralOptions& s) {
  const int64_t n = static_cast<int64_t>(y.size()), N = s.n_fft;
  const int64_t p = s.center ? N / 2 : 0;
  std::vector<double> xp(static_cast<size_t>(n + 2 * p), 0.0);
  std::copy(y.begin(), y.end(), xp.begin() + p);
  if (s.center && s.pad_mode == PadMode::Reflect)
    for (int64_t i = 1; i <= p; ++i) {
      xp[static_cast<size_t>(p - i)] = y[static_cast<size_t>(i)];
      xp[static_cast<size_t>(p + n - 1 + i)] = y[static_cast<size_t>(n - 1 - i)];
    }
  return xp;
}

// Row-major (T, width) values per frame: a power spectrum (width n_fft / 2 + 1) or a log-mel
// spectrogram (width n_mels).
struct FrameMatrix {
  int64_t T = 0, width = 0;
  std::vector<double> v;
};

// Power spectrum |X|^2 of every periodic-Hann-windowed frame of xp, (T, n_fft / 2 + 1).
FrameMatrix power_spectrogram(const std::vector<double>& xp, const SpectralOptions& s) {
  const int64_t N = s.n_fft, hop = s.hop_length;
  const int64_t T = 1 + (static_cast<int64_t>(xp.size()) - N) / hop;
  const int64_t bins = N / 2 + 1;
  std::vector<double> window(static_cast<size_t>(N));
  for (int64_t k = 0; k < N; ++k) window[static_cast<size_t>(k)] = 0.5 - 0.5 * std::cos(2.0 * M_PI * double(k) / double(N));
  FrameMatrix power{T, bins, std::vector<double>(static_cast<size_t>(T * bins))};
  const RealFft fft(N);
  std::vector<double> frame(static_cast<size_t>(N));
  for (int64_t t = 0; t < T; ++t) {
    const double* src = xp.data() + t * hop;
    for (int64_t k = 0; k < N; ++k) frame[static_cast<size_t>(k)] = src[k] * window[static_cast<size_t>(k)];
    fft.power(frame.data(), power.v.data() + t * bins);
  }
  return power;
}

// Each mel filter's nonzero bins [lo, hi), so the projection skips the zeros.
struct FilterSupport {
  std::vector<int64_t> lo, hi;
};

FilterSupport filter_support(const std::vector<double>& fb, int64_t M, int64_t bins) {
  FilterSupport sup{std::vector<int64_t>(static_cast<size_t>(M), 0), std::vector<int64_t>(static_cast<size_t>(M), 0)};
  for (int64_t m = 0; m < M; ++m) {
    const double* w = fb.data() + m * bins;
    int64_t a = 0, b = bins;
    while (a < bins && w[a] == 0.0) ++a;
    while (b > a && w[b - 1] == 0.0) --b;
    sup.lo[static_cast<size_t>(m)] = a;
    sup.hi[static_cast<size_t>(m)] = b;
  }
  return sup;
}

// Mel projection of the power spectrum, then power_to_db(ref=1, amin, top_db): (T, n_mels).
FrameMatrix log_mel_spectrogram(const FrameMatrix& power, int sr, const SpectralOptions& s) {
  const int64_t T = power.T, bins = power.width, M = s.n_mels;
  const std::vector<double> fb = mel_filterbank(sr, s.n_fft, s.n_mels, s.fmin, s.fmax);
  const FilterSupport sup = filter_support(fb, M, bins);
  FrameMatrix db{T, M, std::vector<double>(static_cast<size_t>(T * M))};
  std::vector<double>& dbv = db.v;
  const double ref_db = 10.0 * std::log10(std::max(s.amin, 1.0));
  double db_max = -std::numeric_limits<double>::infinity();
  for (int64_t t = 0; t < T; ++t) {
    const double* p = power.v.data() + t * bins;
    for (int64_t m = 0; m < M; ++m) {
      const double* w = fb.data() + m * bins;
      double v = 0;
      for (int64_t k = sup.lo[static_cast<size_t>(m)]; k < sup.hi[static_cast<size_t>(m)]; ++k) v += w[k] * p[k];
      const double d = 10.0 * std::log10(std::max(v, s.amin)) - ref_db;
      dbv[static_cast<size_t>(t * M + m)] = d;
      db_max = std::max(db_max, d);
    }
  }
  if (s.top_db > 0)
    for (double& d : dbv) d = std::max(d, db_max - s.top_db);
  return db;
}

// scipy.ndimage.maximum_filter1d(S, max_size, axis=bands), mode 'reflect': (T, n_mels).
std::vector<double> max_filter_bands(const FrameMatrix& S, int max_size) {
  const int64_t T = S.T, M = S.width;
  std::vector<double> ref(static_cast<size_t>(T * M));
  const int64_t half = max_size / 2;
  for (int64_t t = 0; t < T; ++t)
    for (int64_t m = 0; m < M; ++m) {
      double best = -std::numeric_limits<double>::infinity();
      for (int64_t j = m - half; j < m - half + max_size; ++j) {
        int64_t r = j;
        while (r < 0 || r >= M) r = r < 0 ? -r - 1 : 2 * M - r - 1;
        best = std::max(best, S.v[static_cast<size_t>(t * M + r)]);
      }
      ref[static_cast<size_t>(t * M + m)] = best;
    }
  return ref;
}

// Onset strength: positive flux against the (max-filtered) previous frame, mean over bands,
// shifted right by lag (+ n_fft / (2 hop) for centred frames). (T).
std::vector<double> onset_envelope(const FrameMatrix& mel_db, const SpectralOptions& s, const OnsetOptions& o) {
  const int64_t T = mel_db.T, M = mel_db.width, N = s.n_fft, hop = s.hop_length;
  const double* S = mel_db.v.data();
  std::vector<double> ref;
  const double* R = S;
  if (o.max_size > 1) {
    ref = max_filter_bands(mel_db, o.max_size);
    R = ref.data();
  }
  const int64_t lag = o.lag;
  const int64_t pad = lag + (s.center ? N / (2 * hop) : 0);
  std::vector<double> envelope(static_cast<size_t>(T), 0.0);
  for (int64_t t = pad; t < T; ++t) {
    const int64_t a = t - pad;  // flux between frames a and a + lag
    if (a + lag >= T) break;
    double sum = 0;
    for (int64_t m = 0; m < M; ++m) sum += std::max(0.0, S[(a + lag) * M + m] - R[a * M + m]);
    envelope[static_cast<size_t>(t)] = sum / double(M);
  }
  return envelope;
}

// Frame RMS from the magnitude spectrum (librosa.feature.rms(S=|STFT|, frame_length=n_fft)):
// the DC and (even n_fft) Nyquist bins count half. (T).
std::vector<double> frame_rms(const FrameMatrix& power, int64_t N) {
  const int64_t T = power.T, bins = power.width;
  std::vector<double> rms(static_cast<size_t>(T));
  for (int64_t t = 0; t < T; ++t) {
    const double* p = power.v.data() + t * bins;
    double sum = 0;
    for (int64_t k = 0; k < bins; ++k) sum += p[k];
    sum -= 0.5 * p[0];
    if (N % 2 == 0) sum -= 0.5 * p[bins - 1];
    rms[static_cast<size_t>(t)] = std::sqrt(2.0 * sum / double(N * N));
  }
  return rms;
}

// onset_detect on out.envelope: normalise, peak-pick, backtrack (sets out.peaks, out.onsets).
void pick_onsets(OnsetAnalysis& out, const OnsetOptions& o) {
  std::vector<double> env = out.envelope;
  const double lo = *std::min_element(env.begin(), env.end());
  for (double& v : env) v -= lo;
  const double hi = *std::max_element(env.begin(), env.end());
  const bool finite = std::all_of(env.begin(), env.end(), [](double v) { return std::isfinite(v); });
  if (hi > 0 && finite) {
    for (double& v : env) v /= hi + DBL_MIN;
    const PeakPickFrames w = peak_pick_frames(o, out.sample_rate, out.hop_length);
    out.peaks = peak_pick(env, w.pre_max, w.post_max, w.pre_avg, w.post_avg, o.delta, w.wait);
  }
  switch (o.backtrack) {
    case Backtrack::None: out.onsets = out.peaks; break;
    case Backtrack::Rms: out.onsets = onset_backtrack(out.peaks, out.rms); break;
    case Backtrack::Envelope: out.onsets = onset_backtrack(out.peaks, env); break;
  }
}

}  // namespace

OnsetAnalysis detect_onsets(const std::vector<double>& y, int sr, const SpectralOptions& s,
                            const OnsetOptions& o, bool keep_spectrogram) {
  check_onset_input(y, sr, s, o);
  const FrameMatrix power = power_spectrogram(padded_signal(y, s), s);
  const FrameMatrix mel_db = log_mel_spectrogram(power, sr, s);
  OnsetAnalysis out;
  out.sample_rate = sr;
  out.hop_length = s.hop_length;
  out.frames = static_cast<int>(power.T);
  out.n_mels = s.n_mels;
  out.envelope = onset_envelope(mel_db, s, o);
  out.rms = frame_rms(power, s.n_fft);
  pick_onsets(out, o);
  if (keep_spectrogram) out.mel_db.assign(mel_db.v.begin(), mel_db.v.end());
  return out;
}

}  // namespace llanim::eval
