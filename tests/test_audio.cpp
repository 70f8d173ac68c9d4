// Tests of the audio core (core/audio): the FFT against a naive DFT, the 30 fps frame rule, the
// built-in encoder on known signals (a sine's F0 and mel peak, silence's energy, noise, the
// stacked-vector layout), WAV reading and resampling at many rates and channel counts, bad files,
// the PASE+ frame-count tolerance rule, and the TorchScript encoder with a module built and saved
// by the test through torch::jit::Module's own API.
#include <cmath>
#include <fstream>
#include <random>

#include <gtest/gtest.h>
#include <sndfile.h>
#include <torch/script.h>

#include "core/audio/audio_io.h"
#include "core/audio/builtin_encoder.h"
#include "core/audio/fft.h"
#include "core/audio/frames.h"
#include "core/audio/torchscript_encoder.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "tests/test_util.h"

namespace llanim::audio {
namespace {

using testing::ScratchDir;
constexpr int kRate = 16000;

std::vector<float> sine(double freq, double seconds, int rate, double amp = 0.5, double phase = 0.0) {
  std::vector<float> x(static_cast<size_t>(std::llround(seconds * rate)));
  for (size_t i = 0; i < x.size(); ++i)
    x[i] = static_cast<float>(amp * std::sin(2 * M_PI * freq * static_cast<double>(i) / rate + phase));
  return x;
}

// Column `col` of vector k of frame t.
float at(const torch::Tensor& f, const BuiltinEncoder& enc, int64_t t, int64_t k, int64_t col) {
  return f[t][k * enc.options().vector_dim() + col].item<float>();
}

using ::llanim::testing::error_of;

// ---- FFT ----

TEST(AudioFft, PowerSpectrumMatchesNaiveDft) {
  std::mt19937 rng(3);
  std::uniform_real_distribution<float> u(-1.0f, 1.0f);
  for (const int n : {8, 64, 512}) {
    std::vector<float> x(n), p(n / 2 + 1), scratch(n);
    for (auto& v : x) v = u(rng);
    RealFft fft(n);
    fft.power(x.data(), p.data(), scratch.data());
    double max_p = 0.0;
    for (int k = 0; k <= n / 2; ++k) {
      double re = 0.0, im = 0.0;
      for (int j = 0; j < n; ++j) {
        re += x[j] * std::cos(2 * M_PI * j * k / n);
        im -= x[j] * std::sin(2 * M_PI * j * k / n);
      }
      max_p = std::max(max_p, re * re + im * im);
      EXPECT_NEAR(p[k], re * re + im * im, 1e-4 * (1.0 + re * re + im * im)) << "n " << n << " bin " << k;
    }
    EXPECT_GT(max_p, 1.0);
  }
  EXPECT_THROW(RealFft(48), Error);
}

// ---- Frame rule ----

TEST(AudioFrames, WindowsOf534SamplesWithHops533_533_534) {
  std::vector<int64_t> starts;
  for (int t = 0; t <= 6; ++t) starts.push_back(frame_start_sample(t, kRate, 30.0));
  EXPECT_EQ(starts, (std::vector<int64_t>{0, 533, 1066, 1600, 2133, 2666, 3200}));
  EXPECT_EQ(frame_window_samples(kRate, 30.0), 534);
  EXPECT_EQ(frame_start_sample(900, kRate, 30.0), 480000);  // 30 s: no drift
  EXPECT_EQ(frames_for_duration(480000, kRate, 30.0), 900);
  EXPECT_EQ(frames_for_duration(110250, 44100, 30.0), 75);   // 2.5 s
  EXPECT_EQ(frames_for_duration(16000 + 266, kRate, 30.0), 30);  // 30.4985 frames rounds down
  EXPECT_EQ(frames_for_duration(16000 + 267, kRate, 30.0), 31);  // 30.5006 rounds up
}

TEST(AudioFrames, ToleranceRuleTrimsPadsOrFailsWithBothCounts) {
  const int64_t n = 50;
  for (int64_t m = n - 2; m <= n + 2; ++m) {
    const torch::Tensor f = torch::arange(m * 4, torch::kFloat32).reshape({m, 4});
    const torch::Tensor g = fit_frame_count(f, n, 2, "x.npy", "the motion (x.bvh)");
    ASSERT_EQ(g.sizes(), (std::vector<int64_t>{n, 4}));
    const int64_t common = std::min(m, n);
    EXPECT_TRUE(torch::equal(g.narrow(0, 0, common), f.narrow(0, 0, common)));
    for (int64_t r = common; r < n; ++r) EXPECT_TRUE(torch::equal(g[r], f[m - 1])) << "padded row " << r;
  }
  for (const int64_t m : {n - 3, n + 3, int64_t{1}}) {
    const torch::Tensor f = torch::zeros({m, 4});
    const std::string e = error_of([&] { fit_frame_count(f, n, 2, "clip.npy", "the motion (clip.bvh)"); });
    EXPECT_NE(e.find("clip.npy"), std::string::npos) << e;
    EXPECT_NE(e.find(std::to_string(m) + " feature frames"), std::string::npos) << e;
    EXPECT_NE(e.find("has " + std::to_string(n) + " frames"), std::string::npos) << e;
  }
  EXPECT_NE(error_of([] { fit_frame_count(torch::zeros({10}), 10, 2, "a.npy", "x"); }).find("2-D"), std::string::npos);
}

TEST(AudioFrames, MotionRateConversionRegroupsOrInterpolates) {
  // T == 3N over N / 30 s: stacking 3 is an exact regrouping.
  const int64_t n = 20;
  const torch::Tensor f = torch::randn({3 * n, 5});
  const torch::Tensor g = to_motion_rate(f, n / 30.0, n, 30.0, 3);
  EXPECT_TRUE(torch::allclose(g, f.reshape({n, 15}), 0.0, 1e-6));
  // 100 fps features of a linear function of time: stack 1 samples it at the frame centres.
  const int64_t T = 250;  // 2.5 s
  const torch::Tensor times = (torch::arange(T, torch::kFloat64) + 0.5) / 100.0;
  const torch::Tensor lin = (3.0 * times - 1.0).unsqueeze(1).to(torch::kFloat32);
  const torch::Tensor h = to_motion_rate(lin, 2.5, 75, 30.0, 1);
  ASSERT_EQ(h.sizes(), (std::vector<int64_t>{75, 1}));
  for (int64_t t = 0; t < 75; ++t) {
    const double centre = (t + 0.5) / 30.0;
    const double expect = 3.0 * std::clamp(centre, 0.005, 2.495) - 1.0;
    EXPECT_NEAR(h[t][0].item<float>(), expect, 1e-5) << t;
  }
}

// ---- Built-in encoder ----

TEST(BuiltinEncoder, DimensionIs249WithTheDefaults) {
  const BuiltinEncoder enc(BuiltinOptions{});
  EXPECT_EQ(enc.dim(), 249);
  EXPECT_EQ(enc.options().vector_dim(), 83);
  BuiltinOptions o;
  o.mel_bands = 40;
  o.vectors_per_frame = 2;
  EXPECT_EQ(BuiltinEncoder(o).dim(), 86);
}

TEST(BuiltinEncoder, SineF0VoicingAndEnergy) {
  const BuiltinEncoder enc(BuiltinOptions{});
  for (const double f0 : {70.0, 110.0, 196.0, 261.6, 440.0}) {
    const auto x = sine(f0, 1.0, kRate, 0.5);
    const torch::Tensor f = enc.encode_tensor(x, 30);
    ASSERT_EQ(f.sizes(), (std::vector<int64_t>{30, 249}));
    for (int64_t t = 2; t < 28; ++t)
      for (int64_t k = 0; k < 3; ++k) {
        EXPECT_NEAR(std::exp(at(f, enc, t, k, enc.f0_column())), f0, 0.003 * f0) << "f0 " << f0 << " frame " << t;
        EXPECT_GT(at(f, enc, t, k, enc.voicing_column()), 0.97f);
        // Mean square A^2 / 2, up to the part period a 25 ms window holds: relative error at most
        // 1 / (2 pi f0 * 25 ms).
        EXPECT_NEAR(at(f, enc, t, k, enc.energy_column()), std::log(0.125), 1.05 / (2 * M_PI * f0 * 0.025));
      }
  }
}

TEST(BuiltinEncoder, SilenceGivesTheLogFloorNeverNan) {
  BuiltinOptions o;
  const BuiltinEncoder enc(o);
  const float floor = static_cast<float>(std::log(o.log_floor));
  for (const auto& x : {std::vector<float>(32000, 0.0f), std::vector<float>()}) {
    const torch::Tensor f = enc.encode_tensor(x, 60);
    ASSERT_EQ(f.sizes(), (std::vector<int64_t>{60, 249}));
    EXPECT_TRUE(torch::isfinite(f).all().item<bool>());
    for (int64_t k = 0; k < 3; ++k) {
      const torch::Tensor v = f.narrow(1, k * 83, 83);
      EXPECT_NEAR(v.narrow(1, 0, 81).max().item<float>(), floor, 1e-4);  // mel and energy
      EXPECT_NEAR(v.narrow(1, 0, 81).min().item<float>(), floor, 1e-4);
      EXPECT_EQ(v.narrow(1, 81, 2).abs().max().item<float>(), 0.0f);    // F0 and voicing
    }
  }
}

TEST(BuiltinEncoder, CensoredStretchInsideSpeechIsFinite) {
  const BuiltinEncoder enc(BuiltinOptions{});
  auto x = sine(150.0, 3.0, kRate, 0.3);
  std::fill(x.begin() + 16000, x.begin() + 32000, 0.0f);  // second 1..2 censored
  const torch::Tensor f = enc.encode_tensor(x, 90);
  EXPECT_TRUE(torch::isfinite(f).all().item<bool>());
  for (int64_t t = 35; t < 55; ++t) {
    EXPECT_NEAR(at(f, enc, t, 1, enc.energy_column()), std::log(1e-10), 1e-3) << t;
    EXPECT_EQ(at(f, enc, t, 1, enc.voicing_column()), 0.0f);
  }
  for (const int64_t t : {5, 20, 70, 85}) EXPECT_NEAR(std::exp(at(f, enc, t, 1, enc.f0_column())), 150.0, 0.5);
}

TEST(BuiltinEncoder, EnergyFollowsAmplitudeAndNoiseIsUnvoiced) {
  const BuiltinEncoder enc(BuiltinOptions{});
  const torch::Tensor a = enc.encode_tensor(sine(300.0, 1.0, kRate, 0.1), 30);
  const torch::Tensor b = enc.encode_tensor(sine(300.0, 1.0, kRate, 0.2), 30);
  for (int64_t t = 3; t < 27; ++t)
    EXPECT_NEAR(at(b, enc, t, 0, enc.energy_column()) - at(a, enc, t, 0, enc.energy_column()), std::log(4.0), 1e-3);

  std::mt19937 rng(5);
  std::normal_distribution<float> g(0.0f, 0.1f);
  std::vector<float> noise(2 * kRate);
  for (auto& v : noise) v = g(rng);
  const torch::Tensor n = enc.encode_tensor(noise, 60);
  int voiced = 0, total = 0;
  for (int64_t t = 1; t < 59; ++t)
    for (int64_t k = 0; k < 3; ++k, ++total) voiced += at(n, enc, t, k, enc.f0_column()) != 0.0f;
  EXPECT_LT(voiced, total / 20) << voiced << " of " << total << " noise vectors called voiced";
}

TEST(BuiltinEncoder, MelPeakSitsAtTheSineFrequency) {
  const BuiltinEncoder enc(BuiltinOptions{});
  // Slaney mel scale, computed here independently.
  const auto mel = [](double f) { return f < 1000.0 ? f * 3.0 / 200.0 : 15.0 + std::log(f / 1000.0) * 27.0 / std::log(6.4); };
  const double step = mel(8000.0) / 81.0;  // spacing of the 80 band centres
  for (const double freq : {250.0, 1000.0, 3000.0, 6500.0}) {
    const torch::Tensor f = enc.encode_tensor(sine(freq, 0.5, kRate), 15);
    const int64_t band = f[7].narrow(0, 83, 80).argmax().item<int64_t>();  // vector 1 of frame 7
    const double centre = (band + 1) * step;
    EXPECT_LE(std::abs(centre - mel(freq)), step) << freq << " Hz peaked in band " << band;
  }
}

TEST(BuiltinEncoder, StackedVectorsFollowTheMotionFrameWindow) {
  // A 10 ms tone burst centred on vector k of frame t must make that vector the loudest one.
  const BuiltinEncoder enc(BuiltinOptions{});
  for (const auto& [t, k] : std::vector<std::pair<int64_t, int64_t>>{{4, 0}, {5, 2}, {11, 1}}) {
    std::vector<float> x(kRate / 2, 0.0f);
    const int64_t c = enc.centre_sample(t, k);
    EXPECT_EQ(c, frame_start_sample(t, kRate, 30.0) + 160 * k + 80);
    for (int64_t i = c - 80; i < c + 80; ++i) x[i] = static_cast<float>(0.5 * std::sin(2 * M_PI * 1000.0 * i / kRate));
    const torch::Tensor f = enc.encode_tensor(x, 15);
    const torch::Tensor energy = f.reshape({15 * 3, 83}).select(1, 80);
    EXPECT_EQ(energy.argmax().item<int64_t>(), 3 * t + k);
  }
}

TEST(BuiltinEncoder, InvalidOptionsNameTheKey) {
  BuiltinOptions o;
  o.fft_size = 300;
  EXPECT_NE(error_of([&] { o.validate(); }).find("audio.builtin.fft_size"), std::string::npos);
  o = BuiltinOptions{};
  o.window_ms = 40.0;  // 640 samples > 512
  EXPECT_NE(error_of([&] { o.validate(); }).find("audio.builtin.window_ms"), std::string::npos);
  o = BuiltinOptions{};
  o.f0_max = 2000.0;
  EXPECT_NE(error_of([&] { o.validate(); }).find("audio.builtin.f0_max"), std::string::npos);
  o = BuiltinOptions{};
  o.fmax = 9000.0;
  EXPECT_NE(error_of([&] { o.validate(); }).find("audio.builtin.fmax"), std::string::npos);
}

// ---- Reading and resampling ----

TEST(AudioIo, FrameCountsForManyRatesDurationsAndChannels) {
  ScratchDir dir;
  const BuiltinEncoder enc(BuiltinOptions{});
  for (const int rate : {8000, 16000, 22050, 44100, 48000})
    for (const int channels : {1, 2})
      for (const double seconds : {0.25, 1.0, 1.37, 3.01}) {
        const auto mono = sine(200.0, seconds, rate, 0.4);
        std::vector<float> inter(mono.size() * channels);
        for (size_t i = 0; i < mono.size(); ++i)
          for (int c = 0; c < channels; ++c) inter[i * channels + c] = mono[i];
        const fs::path p = dir / ("a" + std::to_string(rate) + "_" + std::to_string(channels) + "_" +
                                  std::to_string(static_cast<int>(seconds * 100)) + ".wav");
        write_audio(p, inter, channels, rate);
        const AudioInfo info = read_audio_info(p);
        EXPECT_EQ(info.sample_rate, rate);
        EXPECT_EQ(info.channels, channels);
        EXPECT_EQ(info.frames, static_cast<int64_t>(mono.size()));
        const Audio a = read_audio_16k(p, ResampleQuality::SincMedium);
        EXPECT_EQ(a.sample_rate, kRate);
        EXPECT_EQ(static_cast<int64_t>(a.samples.size()), std::llround(mono.size() * 16000.0 / rate)) << p;
        const int64_t frames = frames_for_duration(info.frames, rate, 30.0);
        EXPECT_EQ(frames, std::llround(seconds * 30.0)) << p;
        const torch::Tensor f = enc.encode_tensor(a.samples, frames);
        ASSERT_EQ(f.size(0), frames);
        EXPECT_TRUE(torch::isfinite(f).all().item<bool>());
        if (frames >= 6) {
          EXPECT_NEAR(std::exp(at(f, enc, frames / 2, 1, enc.f0_column())), 200.0, 1.0) << p;
        }
      }
}

TEST(AudioIo, StereoIsMixedToTheMeanOfTheChannels) {
  ScratchDir dir;
  const auto s = sine(440.0, 0.5, 22050, 0.5);
  std::vector<float> inter(2 * s.size());
  for (size_t i = 0; i < s.size(); ++i) {
    inter[2 * i] = s[i];
    inter[2 * i + 1] = 0.2f - s[i];
  }
  write_audio(dir / "st.wav", inter, 2, 22050, SF_FORMAT_WAV | SF_FORMAT_FLOAT);
  const Audio a = read_audio(dir / "st.wav");
  EXPECT_EQ(a.source.channels, 2);
  ASSERT_EQ(a.samples.size(), s.size());
  for (float v : a.samples) ASSERT_NEAR(v, 0.1f, 1e-6f);
  // FLAC is read like WAV.
  write_audio(dir / "m.flac", s, 1, 22050, SF_FORMAT_FLAC | SF_FORMAT_PCM_16);
  EXPECT_EQ(read_audio(dir / "m.flac").samples.size(), s.size());
}

TEST(AudioIo, ResamplingKeepsASineInPlace) {
  for (const int rate : {8000, 22050, 44100, 48000}) {
    const auto x = sine(1000.0, 1.0, rate, 0.5, 0.3);
    const auto y = resample(x, rate, kRate, ResampleQuality::SincMedium);
    const auto ref = sine(1000.0, 1.0, kRate, 0.5, 0.3);
    ASSERT_EQ(y.size(), ref.size());
    double err = 0.0;
    for (size_t i = 800; i + 800 < ref.size(); ++i) err = std::max(err, std::abs(static_cast<double>(y[i] - ref[i])));
    EXPECT_LT(err, 2e-3) << rate << " Hz";
  }
  EXPECT_THROW(parse_resample_quality("sinc_good"), Error);
}

TEST(AudioIo, BadFilesAreOneLineErrorsNamingTheFile) {
  ScratchDir dir;
  EXPECT_NE(error_of([&] { read_audio(dir / "missing.wav"); }).find("missing.wav: no such audio file"), std::string::npos);
  fs_util::write_file_atomic(dir / "garbage.wav", "RIFF this is not really a wave file at all");
  EXPECT_NE(error_of([&] { read_audio(dir / "garbage.wav"); }).find("garbage.wav: cannot read audio"), std::string::npos);
  fs_util::write_file_atomic(dir / "zero.wav", "");
  EXPECT_NE(error_of([&] { read_audio_info(dir / "zero.wav"); }).find("zero.wav"), std::string::npos);
  write_audio(dir / "empty.wav", {}, 1, kRate);
  EXPECT_NE(error_of([&] { read_audio_info(dir / "empty.wav"); }).find("empty.wav: no audio samples"), std::string::npos);
  auto x = sine(100.0, 0.5, kRate);
  x[4000] = std::nanf("");
  write_audio(dir / "nan.wav", x, 1, kRate, SF_FORMAT_WAV | SF_FORMAT_FLOAT);
  const std::string e = error_of([&] { read_audio(dir / "nan.wav"); });
  EXPECT_NE(e.find("nan.wav: non-finite sample"), std::string::npos) << e;
  EXPECT_NE(e.find("0.250 s"), std::string::npos) << e;
  EXPECT_EQ(e.find('\n'), std::string::npos);
  // A tiny rate makes a small file claim hours of speech (a 1 Hz header: 600,000 frames to animate).
  write_audio(dir / "slow.wav", sine(1.0, 2000.0, 4), 1, 4);
  const std::string slow = error_of([&] { read_audio_info(dir / "slow.wav"); });
  EXPECT_NE(slow.find("slow.wav: sample rate 4 Hz is below 8000 Hz"), std::string::npos) << slow;
}

// ---- TorchScript ----

// A module with a 100 fps frame rate: the mean of every 160 samples, times a (2,) parameter.
fs::path save_chunk_module(const fs::path& path, const std::string& forward_body = "") {
  torch::jit::Module m("ChunkMeans");
  m.register_parameter("scale", torch::tensor({2.0f, -1.0f}), false);
  m.define(forward_body.empty() ? R"(
def forward(self, x):
    n = x.size(1) // 160
    f = x[:, : n * 160].reshape(1, n, 160).mean(dim=2, keepdim=True)
    return f * self.scale
)"
                                : forward_body);
  m.save(path.string());
  return path;
}

TEST(TorchScriptEncoder, BringsA100FpsModuleTo30Fps) {
  ScratchDir dir;
  const fs::path p = save_chunk_module(dir / "chunk.pt");
  const TorchScriptEncoder enc(p, 1);
  EXPECT_EQ(enc.module_dim(), 2);
  EXPECT_EQ(enc.dim(), 2);
  EXPECT_DOUBLE_EQ(enc.module_fps(), 100.0);
  // A ramp: chunk j's mean is (160 j + 79.5) / S, linear in time, so interpolation is exact.
  const int64_t S = 3 * kRate;
  std::vector<float> x(S);
  for (int64_t i = 0; i < S; ++i) x[i] = static_cast<float>(i) / S;
  const torch::Tensor f = enc.encode(x, 90, "ramp");
  ASSERT_EQ(f.sizes(), (std::vector<int64_t>{90, 2}));
  for (int64_t t = 0; t < 90; ++t) {
    const double s = std::clamp((t + 0.5) / 30.0 * 100.0 - 0.5, 0.0, 299.0);
    const double mean = (160.0 * s + 79.5) / S;
    EXPECT_NEAR(f[t][0].item<float>(), 2.0 * mean, 1e-5) << t;
    EXPECT_NEAR(f[t][1].item<float>(), -mean, 1e-5) << t;
  }
  // Three sub-frames per motion frame: 6 values, the middle one at the frame centre.
  const TorchScriptEncoder enc3(p, 3);
  EXPECT_EQ(enc3.dim(), 6);
  const torch::Tensor g = enc3.encode(x, 90, "ramp");
  ASSERT_EQ(g.sizes(), (std::vector<int64_t>{90, 6}));
  EXPECT_NEAR(g[45][2].item<float>(), f[45][0].item<float>(), 1e-5);
  EXPECT_LT(g[45][0].item<float>(), g[45][4].item<float>());  // in time order
}

TEST(TorchScriptEncoder, BadModulesAreClearErrors) {
  ScratchDir dir;
  fs_util::write_file_atomic(dir / "junk.pt", "not a zip archive");
  EXPECT_NE(error_of([&] { TorchScriptEncoder(dir / "junk.pt", 1); }).find("not a loadable TorchScript module"),
            std::string::npos);
  EXPECT_NE(error_of([&] { TorchScriptEncoder(dir / "none.pt", 1); }).find("no such TorchScript module"), std::string::npos);
  const fs::path flat = save_chunk_module(dir / "flat.pt", "def forward(self, x):\n    return x * self.scale[0]\n");
  const std::string e = error_of([&] { TorchScriptEncoder(flat, 1); });
  EXPECT_NE(e.find("flat.pt: forward must return (1, T, D)"), std::string::npos) << e;
  EXPECT_NE(e.find("(1, 16000)"), std::string::npos) << e;
  EXPECT_NE(error_of([&] { TorchScriptEncoder(save_chunk_module(dir / "ok.pt"), 0); }).find("audio.torchscript.stack"),
            std::string::npos);
}

}  // namespace
}  // namespace llanim::audio
