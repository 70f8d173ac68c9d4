// Speech-like audio for the synthetic corpus (see audio_synth.h). Each word is a voiced carrier
// (Rosenberg glottal pulses, F0 contour, three cascaded Klatt formant resonators per vowel),
// normalised to unit RMS and shaped by an energy envelope; the shape of the first milliseconds
// is what marks a stressed word (6 ms attack + burst) against a plain one (35 ms attack).
#include "data/synth/audio_synth.h"

#include <algorithm>
#include <cmath>

#include <sndfile.h>

#include "core/util/error.h"
#include "data/synth/rng.h"

namespace llanim::data::synth {
namespace {

constexpr double kTwoPi = 6.283185307179586;
constexpr double kPi = 3.141592653589793;
constexpr double kLevel = 0.12;        // RMS of a word's carrier at envelope 1
constexpr double kNoiseFloor = 0.001;  // peak of the uniform background noise (about -63 dBFS RMS)

struct Vowel {
  double f1, f2, f3;
};
// Average adult formants of /a/ /e/ /i/ /o/ /u/ (Peterson & Barney style values), Hz.
constexpr Vowel kVowels[] = {{730, 1090, 2440}, {530, 1840, 2480}, {270, 2290, 3010},
                             {570, 840, 2410}, {300, 870, 2240}};
constexpr double kBandwidth[3] = {80, 100, 150};

// Second-order resonator with unit gain at DC (Klatt 1980).
struct Resonator {
  double a = 1, b = 0, c = 0, y1 = 0, y2 = 0;
  void tune(double freq, double bw, double fs) {
    const double r = std::exp(-kPi * bw / fs);
    b = 2 * r * std::cos(kTwoPi * freq / fs);
    c = -r * r;
    a = 1 - b - c;
  }
  double operator()(double x) {
    const double y = a * x + b * y1 + c * y2;
    y2 = y1;
    y1 = y;
    return y;
  }
};

// Rosenberg glottal flow over one period, phase in [0, 1).
double glottal_flow(double p) {
  constexpr double tp = 0.4, tn = 0.16;
  if (p < tp) return 0.5 - 0.5 * std::cos(kPi * p / tp);
  if (p < tp + tn) return std::cos(kPi * (p - tp) / (2 * tn));
  return 0;
}

double rise(double x) { return x <= 0 ? 0 : x >= 1 ? 1 : 0.5 - 0.5 * std::cos(kPi * x); }

// Voiced carrier of n samples with unit RMS: pulses at f0(t) (falling over the word, with an
// accent at the start), vowels changing per syllable, some aspiration noise.
std::vector<double> voiced_carrier(int64_t n, int fs, double f0, double accent, int syllables,
                                   double formant_scale, double noise_mix, Rng& rng) {
  std::vector<double> y(static_cast<size_t>(n));
  int vowel[16];
  for (int i = 0; i < 16; ++i) vowel[i] = rng.below(5);
  Resonator res[3];
  double F[3] = {kVowels[vowel[0]].f1 * formant_scale, kVowels[vowel[0]].f2 * formant_scale,
                 kVowels[vowel[0]].f3 * formant_scale};
  const double alpha = 1.0 - std::exp(-1.0 / (0.015 * fs));  // formant glide, 15 ms
  double phase = 0, prev_flow = 0;
  for (int64_t i = 0; i < n; ++i) {
    const double x = static_cast<double>(i) / static_cast<double>(n);
    const double tt = static_cast<double>(i) / fs;
    const double f = f0 * (1.0 - 0.1 * x) * (1.0 + accent * std::exp(-tt / 0.12)) *
                     (1.0 + 0.015 * std::sin(kTwoPi * 5.5 * tt));
    phase += f / fs;
    if (phase >= 1.0) phase -= 1.0;
    const double flow = glottal_flow(phase);
    double src = (flow - prev_flow) * fs / f;  // flow derivative, about unit scale per period
    prev_flow = flow;
    src += noise_mix * (2.0 * rng.uniform() - 1.0);
    const int syl = std::min(std::min(syllables, 16) - 1, static_cast<int>(x * syllables));
    const Vowel& v = kVowels[vowel[syl]];
    const double target[3] = {v.f1 * formant_scale, v.f2 * formant_scale, v.f3 * formant_scale};
    if (i % 8 == 0) {
      for (int k = 0; k < 3; ++k) res[k].tune(F[k], kBandwidth[k], fs);
    }
    for (int k = 0; k < 3; ++k) F[k] += (target[k] - F[k]) * alpha;
    y[static_cast<size_t>(i)] = res[2](res[1](res[0](src)));
  }
  double ss = 0;
  for (double s : y) ss += s * s;
  const double rms = std::sqrt(ss / std::max<int64_t>(1, n));
  if (rms > 0)
    for (double& s : y) s /= rms;
  return y;
}

}  // namespace

std::vector<int16_t> synthesize_audio(const RolePlan& plan, int64_t samples, int fs, uint64_t seed) {
  Rng rng(seed);
  const SpeakerStyle& st = plan.style;
  std::vector<double> x(static_cast<size_t>(samples));
  for (double& s : x) s = kNoiseFloor * (2.0 * rng.uniform() - 1.0);
  auto sample_of = [&](int64_t ms) { return std::clamp<int64_t>(ms * fs / 1000, 0, samples); };

  for (const Word& w : plan.words) {
    const int64_t s0 = sample_of(w.start_ms), s1 = sample_of(w.end_ms), n = s1 - s0;
    if (n <= 0) continue;
    const double dur = static_cast<double>(n) / fs;
    if (w.text == "###") {
      // Laughter: "ha" bursts at 4.5 Hz, breathy voice at a raised pitch.
      const auto voiced = voiced_carrier(n, fs, st.f0 * 1.5, 0.0, 1, st.formant_scale, 0.0, rng);
      for (int64_t i = 0; i < n; ++i) {
        const double tt = static_cast<double>(i) / fs;
        const double ph = std::fmod(tt * 4.5, 1.0);
        const double burst = ph < 0.6 ? std::sin(kPi * ph / 0.6) : 0.0;
        const double edge = std::min(rise(tt / 0.05), rise((dur - tt) / 0.08));
        const double noise = 1.7 * (2.0 * rng.uniform() - 1.0);  // unit RMS
        x[static_cast<size_t>(s0 + i)] +=
            kLevel * 0.9 * edge * burst * burst * (0.6 * voiced[static_cast<size_t>(i)] + 0.5 * noise);
      }
      continue;
    }
    const int syllables = std::max(1, static_cast<int>(std::lround(dur / 0.18)));
    const double f0 = st.f0 * rng.uniform(0.95, 1.05) * (w.stressed ? 1.1 : 1.0);
    const double accent = w.stressed ? 0.18 : 0.05;
    const auto carrier = voiced_carrier(n, fs, f0, accent, syllables, st.formant_scale, 0.3, rng);
    const double attack = w.stressed ? 0.006 : w.trigger ? 0.02 : 0.035;
    const double peak = (w.stressed ? 1.0 : w.trigger ? 0.75 : 0.55) * rng.uniform(0.85, 1.0);
    for (int64_t i = 0; i < n; ++i) {
      const double tt = static_cast<double>(i) / fs;
      const double env = peak * std::min(rise(tt / attack), rise((dur - tt) / 0.05));
      const double syl = 0.7 + 0.3 * std::cos(kTwoPi * syllables * tt / dur);
      double v = kLevel * env * syl * carrier[static_cast<size_t>(i)];
      if (w.stressed && tt < 0.012) v += 0.15 * (1.0 - tt / 0.012) * (2.0 * rng.uniform() - 1.0);
      x[static_cast<size_t>(s0 + i)] += v;
    }
  }
  for (const auto& [a, b] : plan.censored)
    std::fill(x.begin() + sample_of(a), x.begin() + sample_of(b), 0.0);

  std::vector<int16_t> pcm(x.size());
  for (size_t i = 0; i < x.size(); ++i)
    pcm[i] = static_cast<int16_t>(std::lround(std::clamp(x[i], -1.0, 1.0) * 32767.0));
  return pcm;
}

void write_wav_pcm16(const std::filesystem::path& path, const std::vector<int16_t>& samples,
                     int sample_rate) {
  SF_INFO info{};
  info.samplerate = sample_rate;
  info.channels = 1;
  info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_16;
  SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
  if (!f) fail(path, std::string("cannot open for writing: ") + sf_strerror(nullptr));
  const sf_count_t n = static_cast<sf_count_t>(samples.size());
  const sf_count_t written = sf_write_short(f, samples.data(), n);
  const int rc = sf_close(f);
  if (written != n || rc != 0) fail(path, "write failed (disk full?)");
}

}  // namespace llanim::data::synth
