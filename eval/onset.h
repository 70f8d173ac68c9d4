// Audio onset detection as librosa computes it (librosa 0.10 defaults), for beat alignment:
//
//   1. STFT: periodic Hann window of n_fft (2048) samples, hop (512), centred frames (the signal
//      padded by n_fft/2 on both sides: zeros = librosa >= 0.10's pad_mode 'constant', or
//      'reflect' as librosa < 0.10), T = 1 + n / hop frames; power spectrum |X|^2.
//   2. Mel spectrogram: n_mels (128) Slaney-style triangular filters (htk=False, norm='slaney',
//      fmin 0, fmax sr/2; weights rounded to float32 as librosa stores them) applied to the power
//      spectrum; log power power_to_db(ref=1, amin=1e-10, top_db=80).
//   3. onset_strength: spectral flux with lag (1) against a reference that is the log-mel
//      spectrogram itself (max_size 1) or its maximum filter over max_size mel bands;
//      env[t'] = mean over bands of max(0, S[t'+lag] - ref[t']); then shifted right by
//      lag + n_fft / (2 hop) frames (zeros in front, centred framing) and cut to T frames.
//   4. onset_detect: the envelope normalised to [0, 1] (minus min, over max), then peak_pick with
//      windows given in seconds and converted as librosa does, floor(s * sr / hop) frames:
//      pre_max 0.03 s, post_max 0.00 s + 1, pre_avg 0.10 s, post_avg 0.10 s + 1, wait 0.03 s,
//      delta 0.07 (at 22050 Hz: 1, 1, 4, 5, 1 frames). Frame n is a peak when
//      x[n] == max(x[n - pre_max : n + post_max]) and x[n] >= mean(x[n - pre_avg : n + post_avg])
//      + delta (windows truncated at the ends); after a peak the next `wait` frames are skipped.
//   5. Optional backtracking (onset_backtrack): every peak moves to the nearest preceding local
//      minimum (e[i] <= e[i-1] and e[i] < e[i+1], or frame 0) of an energy curve: the frame RMS
//      (librosa.feature.rms(S=|STFT|): sqrt(2 sum_k w_k |X_k|^2) / n_fft with the DC and Nyquist
//      bins weighted 1/2) or the onset envelope.
//
// Onset times are frame * hop / sr. Everything is float64 (librosa works in float32, so values
// agree to about 1e-6 relative; a peak decided by a tie could differ). n_fft must be a power of
// two (librosa's 2048 is). Torch-free and thread-safe.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

namespace llanim::eval {

enum class PadMode { Constant, Reflect };
enum class Backtrack { None, Rms, Envelope };
PadMode parse_pad_mode(const std::string& text);      // "constant" | "reflect"
Backtrack parse_backtrack(const std::string& text);   // "none" | "rms" | "envelope"
const char* backtrack_name(Backtrack b);

struct SpectralOptions {
  int n_fft = 2048;
  int hop_length = 512;
  int n_mels = 128;
  double fmin = 0.0;
  double fmax = 0.0;          // <= 0: sr / 2
  bool center = true;
  PadMode pad_mode = PadMode::Constant;
  double amin = 1e-10;        // power_to_db
  double top_db = 80.0;       // power_to_db; <= 0: no floor
};

struct OnsetOptions {
  int lag = 1;
  int max_size = 1;
  // Peak picking, in seconds (converted to frames as described above).
  double pre_max = 0.03, post_max = 0.0, pre_avg = 0.10, post_avg = 0.10, wait = 0.03;
  double delta = 0.07;
  Backtrack backtrack = Backtrack::Rms;
};

// Peak-picking windows in frames, as librosa.onset.onset_detect derives them.
struct PeakPickFrames {
  int pre_max, post_max, pre_avg, post_avg, wait;
};
PeakPickFrames peak_pick_frames(const OnsetOptions& o, int sample_rate, int hop_length);

struct OnsetAnalysis {
  int sample_rate = 0, hop_length = 0, frames = 0, n_mels = 0;
  std::vector<double> envelope;   // (T) onset strength, not normalised
  std::vector<double> rms;        // (T) frame RMS
  std::vector<int64_t> peaks;     // onset frames before backtracking
  std::vector<int64_t> onsets;    // onset frames after backtracking (== peaks without)
  std::vector<float> mel_db;      // (T, n_mels) row-major, only when asked for (figures)

  double frame_time(int64_t frame) const { return double(frame) * hop_length / sample_rate; }
  std::vector<double> onset_times() const;
};

// The whole chain on mono samples at `sample_rate`. Error when the signal is empty (or, with
// reflect padding, shorter than n_fft / 2 + 1 samples).
OnsetAnalysis detect_onsets(const std::vector<double>& y, int sample_rate, const SpectralOptions& s,
                            const OnsetOptions& o, bool keep_spectrogram = false);

// --- building blocks (exposed for tests) ---

// Slaney mel scale (librosa.hz_to_mel / mel_to_hz with htk=False).
double hz_to_mel(double hz);
double mel_to_hz(double mel);
// (n_mels, 1 + n_fft / 2) row-major filter weights, librosa.filters.mel(norm='slaney').
std::vector<double> mel_filterbank(int sample_rate, int n_fft, int n_mels, double fmin, double fmax);

// librosa.util.peak_pick (0.10) on x with windows in frames.
std::vector<int64_t> peak_pick(const std::vector<double>& x, int pre_max, int post_max, int pre_avg,
                               int post_avg, double delta, int wait);
// librosa.onset.onset_backtrack.
std::vector<int64_t> onset_backtrack(const std::vector<int64_t>& events, const std::vector<double>& energy);

}  // namespace llanim::eval
