// Beat alignment: librosa-compatible onset detection (eval/onset.h) and motion beats / alignment
// score (eval/beat_alignment.h). Reference values were computed once with numpy/scipy: a numpy
// transcription of librosa's onset_strength and rms, and scipy.ndimage / scipy.signal for the
// scipy-based librosa peak_pick and argrelextrema.
#include <sndfile.h>

#include <cmath>
#include <random>

#include "core/config/config.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "eval/audio_input.h"
#include "eval/beat_alignment.h"
#include "eval/onset.h"
#include "tests/test_util.h"

namespace llanim {
namespace {

using namespace eval;

// The LCG sequence of the Python reference: s = (s * 1103515245 + 12345) mod 2^31,
// x = ((s >> 8) mod 1000) / 1000.
std::vector<double> lcg(int n, uint64_t seed) {
  std::vector<double> x;
  uint64_t s = seed;
  for (int i = 0; i < n; ++i) {
    s = (s * 1103515245ull + 12345ull) % 2147483648ull;
    x.push_back(double((s >> 8) % 1000) / 1000.0);
  }
  return x;
}

TEST(Onset, MelScaleAndFilterbankAsLibrosa) {
  EXPECT_DOUBLE_EQ(hz_to_mel(1000.0), 15.0);
  EXPECT_NEAR(hz_to_mel(500.0), 7.5, 1e-12);
  for (double f : {0.0, 120.0, 999.0, 1000.0, 4321.0, 11025.0}) EXPECT_NEAR(mel_to_hz(hz_to_mel(f)), f, 1e-9 * (1 + f));
  const auto w = mel_filterbank(22050, 2048, 128, 0.0, 0.0);
  ASSERT_EQ(w.size(), 128u * 1025u);
  // Band 10 (numpy reference): bins 24..28.
  const double expect[5] = {0.0006952386465854943, 0.016878092661499977, 0.0330609455704689, 0.028294850140810013,
                            0.012111996300518513};
  for (int k = 0; k < 1025; ++k) {
    const double v = w[10 * 1025 + k];
    if (k >= 24 && k <= 28) EXPECT_NEAR(v, expect[k - 24], 1e-9) << k;
    else EXPECT_EQ(v, 0.0) << k;
  }
  double sum100 = 0;
  for (int k = 0; k < 1025; ++k) sum100 += w[100 * 1025 + k];
  EXPECT_NEAR(sum100, 0.09291450447926763, 1e-8);
}

TEST(Onset, PeakPickMatchesScipyBasedLibrosa) {
  const auto x = lcg(200, 42);
  const std::vector<int64_t> a = {0,   2,   5,   8,   15,  19,  21,  28,  30,  35,  37,  40,  43,  46,
                                  53,  55,  63,  67,  70,  75,  77,  81,  84,  87,  89,  93,  96,  99,
                                  105, 111, 114, 118, 120, 125, 128, 131, 133, 136, 141, 145, 150, 156,
                                  158, 160, 163, 166, 169, 172, 176, 179, 184, 187, 193, 195, 198};
  EXPECT_EQ(peak_pick(x, 1, 1, 4, 5, 0.07, 1), a);
  const std::vector<int64_t> b = {0,  5,  15, 21, 28,  35,  40,  44,  51,  55,  63,  67,  75,  81,  90, 96,
                                  99, 106, 111, 118, 125, 133, 146, 150, 156, 160, 169, 173, 184, 188, 193};
  EXPECT_EQ(peak_pick(x, 3, 2, 3, 4, 0.05, 2), b);
  const auto c = peak_pick(x, 0, 1, 3, 4, 0.07, 0);  // pre_max 0 (EMAGE's 16 kHz windows)
  EXPECT_EQ(c.size(), 81u);
  EXPECT_EQ(c[5], 16);
  EXPECT_EQ(c.back(), 198);
  EXPECT_THROW(peak_pick(x, 1, 0, 4, 5, 0.07, 1), Error);
}

TEST(Onset, PeakPickWindowsFromSeconds) {
  OnsetOptions o;
  const auto a = peak_pick_frames(o, 22050, 512);
  EXPECT_EQ(a.pre_max, 1);
  EXPECT_EQ(a.post_max, 1);
  EXPECT_EQ(a.pre_avg, 4);
  EXPECT_EQ(a.post_avg, 5);
  EXPECT_EQ(a.wait, 1);
  const auto b = peak_pick_frames(o, 16000, 512);
  EXPECT_EQ(b.pre_max, 0);
  EXPECT_EQ(b.post_max, 1);
  EXPECT_EQ(b.pre_avg, 3);
  EXPECT_EQ(b.post_avg, 4);
  EXPECT_EQ(b.wait, 0);
}

TEST(Onset, BacktrackToPrecedingMinimum) {
  const std::vector<double> e = {3, 2, 2, 5, 6, 1, 4, 4, 7, 0, 9};
  // minima (e[i] <= e[i-1] and e[i] < e[i+1]): 0 (padded), 2, 5, 7, 9; frame 1 is not (2 < 2 fails)
  EXPECT_EQ(onset_backtrack({1, 3, 4, 5, 8, 10}, e), (std::vector<int64_t>{0, 2, 2, 5, 7, 9}));
}

// Four 0.15 s tone bursts (300, 500, 700, 900 Hz) at 0.2, 0.5, 0.8, 1.1 s; 1.5 s at 22050 Hz.
std::vector<double> tone_bursts() {
  const int sr = 22050, n = static_cast<int>(1.5 * sr);
  std::vector<double> y(static_cast<size_t>(n), 0.0);
  for (int k = 0; k < 4; ++k) {
    const int a = static_cast<int>((0.2 + 0.3 * k) * sr), len = static_cast<int>(0.15 * sr);
    for (int t = 0; t < len; ++t) y[static_cast<size_t>(a + t)] += 0.5 * std::sin(2 * M_PI * (300 + 200 * k) * t / sr);
  }
  return y;
}

TEST(Onset, EnvelopeRmsAndOnsetsMatchNumpyTranscription) {
  OnsetOptions o;
  o.backtrack = Backtrack::None;
  const auto r = detect_onsets(tone_bursts(), 22050, SpectralOptions{}, o);
  ASSERT_EQ(r.frames, 65);
  const std::vector<int> nz = {9,  10, 11, 12, 13, 14, 15, 16, 17, 22, 23, 24, 25, 26, 27, 28, 29, 30,
                               35, 36, 37, 38, 39, 40, 41, 42, 43, 48, 49, 50, 51, 52, 53, 54, 55, 56};
  for (int t = 0; t < 65; ++t) {
    const bool on = std::find(nz.begin(), nz.end(), t) != nz.end();
    if (!on) EXPECT_EQ(r.envelope[t], 0.0) << t;
    else EXPECT_GT(r.envelope[t], 0.0) << t;
  }
  const std::pair<int, double> env[] = {{9, 7.83213253791204}, {16, 14.144426138902276}, {29, 18.088446495515043},
                                        {42, 22.804603121981714}, {55, 21.35193711554373}};
  for (const auto& [t, v] : env) EXPECT_NEAR(r.envelope[t], v, 1e-6 * v) << t;
  const std::pair<int, double> rms[] = {{6, 0.0}, {9, 0.18659002838603408}, {12, 0.21650635102455285},
                                        {25, 0.21650635095346507}};
  for (const auto& [t, v] : rms) EXPECT_NEAR(r.rms[t], v, 1e-9) << t;
  EXPECT_EQ(r.peaks, (std::vector<int64_t>{9, 16, 22, 29, 35, 42, 48, 55}));
  EXPECT_EQ(r.onsets, r.peaks);
  o.backtrack = Backtrack::Rms;
  EXPECT_EQ(detect_onsets(tone_bursts(), 22050, SpectralOptions{}, o).onsets,
            (std::vector<int64_t>{6, 6, 19, 19, 32, 32, 45, 45}));
  o.backtrack = Backtrack::Envelope;
  EXPECT_EQ(detect_onsets(tone_bursts(), 22050, SpectralOptions{}, o).onsets,
            (std::vector<int64_t>{8, 15, 21, 28, 34, 40, 47, 52}));
}

// Clicks (5 ms decaying noise bursts) over faint noise at the given times.
std::vector<double> click_train(const std::vector<double>& times, int sr, double seconds) {
  std::mt19937 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> y(static_cast<size_t>(seconds * sr));
  for (double& v : y) v = 1e-4 * g(rng);
  for (const double t : times) {
    const auto a = static_cast<size_t>(t * sr);
    for (size_t i = 0; i < static_cast<size_t>(0.005 * sr) && a + i < y.size(); ++i)
      y[a + i] += 0.8 * std::exp(-double(i) / (0.001 * sr)) * g(rng);
  }
  return y;
}

TEST(Onset, ClickTrainOnsetsAreTheClicks) {
  const std::vector<double> clicks = {0.5, 1.13, 1.71, 2.42, 3.05, 3.9, 4.37};
  for (const int sr : {22050, 16000}) {
    const double frame = 512.0 / sr;
    OnsetOptions o;
    o.backtrack = Backtrack::None;
    const auto t = detect_onsets(click_train(clicks, sr, 5.0), sr, SpectralOptions{}, o).onset_times();
    // Every click is found and every onset is a click's, within 2.5 frames (58 ms at 22050 Hz).
    const auto near = [&](double a, const std::vector<double>& set) {
      return std::any_of(set.begin(), set.end(), [&](double b) { return std::abs(a - b) <= 2.5 * frame; });
    };
    for (const double c : clicks) EXPECT_TRUE(near(c, t)) << sr << " Hz: click at " << c << " s not found";
    for (const double x : t) EXPECT_TRUE(near(x, clicks)) << sr << " Hz: onset at " << x << " s is no click";
    // At 22050 Hz librosa's windows (wait 1 frame, pre_max 1) give one onset per click; at 16 kHz
    // they are 0 frames wide, so a click may give a cluster of adjacent onsets.
    if (sr == 22050) {
      EXPECT_EQ(t.size(), clicks.size());
    }
    // Backtracked to the RMS minimum: the quiet frame before the click enters the 2048-sample window.
    o.backtrack = Backtrack::Rms;
    const auto b = detect_onsets(click_train(clicks, sr, 5.0), sr, SpectralOptions{}, o).onset_times();
    ASSERT_EQ(b.size(), t.size());
    for (size_t k = 0; k < b.size(); ++k) {
      EXPECT_LE(b[k], t[k] + 1e-9);
      EXPECT_TRUE(std::any_of(clicks.begin(), clicks.end(), [&](double c) { return b[k] <= c && b[k] >= c - 0.15; }))
          << sr << " Hz: backtracked onset " << b[k];
    }
  }
}

TEST(Onset, SilenceHasNoOnsetsAndBadInputIsAnError) {
  const std::vector<double> zeros(22050, 0.0);
  EXPECT_TRUE(detect_onsets(zeros, 22050, SpectralOptions{}, OnsetOptions{}).onsets.empty());
  EXPECT_THROW(detect_onsets({}, 22050, SpectralOptions{}, OnsetOptions{}), Error);
  SpectralOptions reflect;
  reflect.pad_mode = PadMode::Reflect;
  EXPECT_THROW(detect_onsets(std::vector<double>(100, 0.1), 22050, reflect, OnsetOptions{}), Error);
  EXPECT_NO_THROW(detect_onsets(click_train({0.3}, 22050, 1.0), 22050, reflect, OnsetOptions{}));
}

TEST(AudioInput, ReadsMixesAndResamples) {
  testing::ScratchDir dir;
  const auto path = dir / "stereo.wav";
  {
    SF_INFO info{};
    info.samplerate = 16000;
    info.channels = 2;
    info.format = SF_FORMAT_WAV | SF_FORMAT_PCM_16;
    SNDFILE* f = sf_open(path.c_str(), SFM_WRITE, &info);
    ASSERT_NE(f, nullptr);
    std::vector<short> s(2 * 16000);
    for (int i = 0; i < 16000; ++i) {
      s[2 * i] = static_cast<short>(8000 * std::sin(2 * M_PI * 440 * i / 16000.0));
      s[2 * i + 1] = 0;
    }
    sf_writef_short(f, s.data(), 16000);
    sf_close(f);
  }
  const auto a = read_audio(path);
  EXPECT_EQ(a.sample_rate, 16000);
  ASSERT_EQ(a.samples.size(), 16000u);
  EXPECT_NEAR(a.samples[40], 0.5 * 8000 * std::sin(2 * M_PI * 440 * 40 / 16000.0) / 32768.0, 1e-4);
  const auto b = read_audio_at(path, 22050, ResampleQuality::Medium);
  EXPECT_EQ(b.sample_rate, 22050);
  EXPECT_EQ(b.samples.size(), 22050u);  // ceil(16000 * 22050 / 16000)
  double peak = 0;
  for (size_t i = 2000; i < 20000; ++i) peak = std::max(peak, std::abs(b.samples[i]));
  EXPECT_NEAR(peak, 0.5 * 8000 / 32768.0, 2e-3);  // a 440 Hz tone keeps its amplitude
  EXPECT_THROW(read_audio(dir / "missing.wav"), Error);
  fs_util::write_file_atomic(dir / "bad.wav", "not a sound file");
  try {
    read_audio(dir / "bad.wav");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("bad.wav"), std::string::npos);
  }
}

TEST(BeatAlignment, LocalMinimaMatchArgrelextrema) {
  const auto x = lcg(200, 42);
  EXPECT_EQ(local_minima(x, 2),
            (std::vector<int64_t>{4,   9,   13,  20,  23,  31,  34,  38,  42,  45,  48,  54,  59,  62,
                                  65,  73,  76,  79,  83,  88,  92,  95,  102, 108, 115, 123, 127, 135,
                                  139, 144, 149, 154, 161, 164, 167, 171, 175, 178, 181, 186, 192}));
  EXPECT_EQ(local_minima(x, 7), (std::vector<int64_t>{9, 20, 42, 59, 73, 92, 102, 115, 127, 135, 154, 171, 181, 192}));
  EXPECT_TRUE(local_minima({1, 1, 1, 1}, 1).empty());
}

TEST(BeatAlignment, ScoreOfAlignedShiftedAndMissingBeats) {
  const std::vector<double> audio = {1.0, 2.5, 4.0, 5.5};
  EXPECT_DOUBLE_EQ(alignment_score(audio, audio, 0.3), 1.0);
  std::vector<double> shifted;
  for (double t : audio) shifted.push_back(t + 0.3);
  EXPECT_NEAR(alignment_score(audio, shifted, 0.3), std::exp(-0.5), 1e-12);
  EXPECT_EQ(alignment_score(audio, {}, 0.3), 0.0);
  EXPECT_TRUE(std::isnan(alignment_score({}, audio, 0.3)));
  // The nearest motion beat counts, on either side.
  EXPECT_NEAR(alignment_score({1.0}, {0.0, 1.1, 5.0}, 0.3), std::exp(-0.01 / 0.18), 1e-12);
}

// Positions (F, 1, 3) of one joint moving along x with speed v(t) = 1 - depth * bump(t) where
// the bumps (Gaussian, 60 ms) sit at `minima`; cm per frame. The step from frame f to f + 1 is
// taken at time (f + offset) / fps: offset 0 puts beat2022's forward-difference speed sample f at
// f / fps, offset 0.5 centres emage2024's central difference at frame f.
torch::Tensor joint_with_speed_minima(const std::vector<double>& minima, int frames, double fps, double offset,
                                      double depth = 0.6) {
  auto w = torch::zeros({frames, 1, 3}, torch::kFloat64);
  double x = 0;
  for (int f = 0; f < frames; ++f) {
    w[f][0][0] = x;
    const double t = (f + offset) / fps;
    double bump = 0;
    for (double m : minima) bump = std::max(bump, std::exp(-(t - m) * (t - m) / (2 * 0.06 * 0.06)));
    x += 1.0 - depth * bump;
  }
  return w;
}

TEST(BeatAlignment, MotionBeatsOnAudioOnsetsScoreOneShiftedBySigmaExpMinusHalf) {
  const double fps = 30.0;
  const std::vector<double> clicks = {0.6, 1.9, 3.3, 4.6, 6.0, 7.2};
  OnsetOptions o;
  o.backtrack = Backtrack::Rms;
  const auto audio = detect_onsets(click_train(clicks, 22050, 8.5), 22050, SpectralOptions{}, o);
  const auto onsets = audio.onset_times();
  ASSERT_EQ(onsets.size(), clicks.size());
  const std::vector<int64_t> joint = {0};
  for (const auto variant : {BeatVariant::Beat2022, BeatVariant::Emage2024}) {
    BeatSettings s;
    s.variant = variant;
    s.order = variant == BeatVariant::Beat2022 ? 2 : 7;
    s.threshold = variant == BeatVariant::Beat2022 ? 0.0 : 0.3;
    const std::vector<double> mean_speed = {30.0};  // 1 cm/frame at 30 fps: minima at 0.4 > 0.3
    const double offset = variant == BeatVariant::Beat2022 ? 0.0 : 0.5;
    const auto on = motion_beats(joint_with_speed_minima(onsets, 255, fps, offset), joint, fps, s, &mean_speed);
    // Motion beats land on the frame nearest each onset (30 fps quantisation).
    ASSERT_EQ(on.times[0].size(), onsets.size()) << beat_variant_name(variant);
    for (size_t k = 0; k < onsets.size(); ++k) EXPECT_NEAR(on.times[0][k], onsets[k], 1.0 / fps);
    EXPECT_GT(beat_alignment(onsets, on, 0.3), 0.995) << beat_variant_name(variant);
    std::vector<double> late;
    for (double t : onsets) late.push_back(t + 0.3);
    const auto sh = motion_beats(joint_with_speed_minima(late, 255, fps, offset), joint, fps, s, &mean_speed);
    ASSERT_EQ(sh.times[0].size(), onsets.size());
    // exp(-0.5) up to the frame quantisation of the beats (+-1/60 s moves exp(-d^2/2s^2) by ~0.035).
    EXPECT_NEAR(beat_alignment(onsets, sh, 0.3), std::exp(-0.5), 0.03) << beat_variant_name(variant);
  }
  // Random smooth motion (a few slow sinusoids per axis): beats unrelated to the audio.
  std::mt19937 rng(11);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  double total = 0;
  const int trials = 8;
  for (int k = 0; k < trials; ++k) {
    auto w = torch::zeros({255, 1, 3}, torch::kFloat64);
    for (int a = 0; a < 3; ++a) {
      const double f1 = 0.15 + 0.25 * u(rng), f2 = 0.1 + 0.3 * u(rng), p1 = 6.28 * u(rng), p2 = 6.28 * u(rng);
      for (int f = 0; f < 255; ++f)
        w[f][0][a] = 20 * std::sin(6.28 * f1 * f / fps + p1) + 12 * std::sin(6.28 * f2 * f / fps + p2);
    }
    BeatSettings s;
    total += beat_alignment(onsets, motion_beats(w, joint, fps, s), 0.3);
  }
  EXPECT_LT(total / trials, 0.6);
}

TEST(BeatAlignment, SettingsFromConfig) {
  auto cfg = config::Config::defaults();
  const auto a = BeatSettings::from_config(cfg);
  EXPECT_EQ(a.variant, BeatVariant::Beat2022);
  EXPECT_EQ(a.sample_rate, 22050);
  EXPECT_EQ(a.order, 2);
  EXPECT_EQ(a.onset.backtrack, Backtrack::Rms);
  EXPECT_EQ(a.joints, (std::vector<std::string>{"b_l_wrist", "b_r_wrist"}));
  EXPECT_DOUBLE_EQ(a.sigma, 0.3);
  cfg.set("evaluate.beat.variant=emage2024");
  const auto b = BeatSettings::from_config(cfg);
  EXPECT_EQ(b.sample_rate, 16000);
  EXPECT_EQ(b.order, 7);
  EXPECT_EQ(b.onset.backtrack, Backtrack::None);
  EXPECT_DOUBLE_EQ(b.threshold, 0.3);
  cfg.set("evaluate.beat.variant=beat2023");
  EXPECT_THROW(BeatSettings::from_config(cfg), Error);
}

}  // namespace
}  // namespace llanim
