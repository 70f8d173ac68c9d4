// `llanim bench audio`: speed of the built-in audio encoder (log-mel, energy, F0, voicing at
// 30 fps, core/audio/builtin_encoder.h) on one thread, as a multiple of real time (goal: at
// least 500x), on a generated speech-like clip; plus, for information, the cost of reading and
// resampling a 44.1 kHz stereo WAV to 16 kHz with each libsamplerate converter.
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>
#include <unistd.h>

#include <torch/torch.h>

#include "apps/llanim/commands/bench.h"
#include "core/audio/audio_io.h"
#include "core/audio/builtin_encoder.h"
#include "core/audio/frames.h"
#include "core/util/median.h"

namespace llanim::cli::bench {
namespace {

namespace fs = std::filesystem;
using Clock = std::chrono::steady_clock;
constexpr double kTargetSpeed = 500.0;

// Speech-like test audio: syllables of a harmonic voice with a wandering F0 (90-260 Hz), breathy
// noise, pauses over a low noise floor, and one censored stretch of exact zeros.
std::vector<float> speech_like(double seconds, int rate, uint32_t seed) {
  std::mt19937 rng(seed);
  std::normal_distribution<float> noise(0.0f, 1.0f);
  const int64_t n = static_cast<int64_t>(seconds * rate);
  std::vector<float> x(static_cast<size_t>(n));
  double phase = 0.0;
  for (int64_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / rate;
    const double f0 = 175.0 + 85.0 * std::sin(2 * M_PI * 0.23 * t) * std::cos(2 * M_PI * 0.07 * t);
    phase += 2 * M_PI * f0 / rate;
    const double syllable = std::max(0.0, std::sin(2 * M_PI * 4.1 * t));
    const bool pause = std::fmod(t, 5.0) > 4.0;
    double v = 0.0;
    for (int h = 1; h <= 12; ++h) v += std::sin(h * phase) / h;
    const double amp = pause ? 0.0 : 0.25 * syllable * syllable;
    x[static_cast<size_t>(i)] = static_cast<float>(amp * v + (0.02 * amp + 0.002) * noise(rng));
  }
  const int64_t c0 = n / 3, c1 = std::min(n, c0 + 3 * rate);  // censored
  std::fill(x.begin() + c0, x.begin() + c1, 0.0f);
  return x;
}

BenchRegistrar reg("audio", "Built-in audio encoder speed (x real time, one thread) and WAV resampling cost", [](CLI::App& sub) {
  auto seconds = std::make_shared<double>(60.0);
  auto repeats = std::make_shared<int>(5);
  sub.add_option("--seconds", *seconds, "length of the generated clip")->check(CLI::PositiveNumber);
  sub.add_option("--repeats", *repeats, "timed repeats (the median is reported)")->check(CLI::PositiveNumber);
  sub.callback([seconds, repeats] {
    torch::set_num_threads(1);
    const audio::BuiltinOptions opt;  // the defaults of configs/default.yaml
    const audio::BuiltinEncoder enc(opt, 30.0);
    const std::vector<float> x = speech_like(*seconds, audio::kEncoderRate, 1);
    const int64_t frames = audio::frames_for_duration(static_cast<int64_t>(x.size()), audio::kEncoderRate, 30.0);
    std::vector<double> t_enc;
    float checksum = 0.0f;
    for (int r = 0; r < *repeats + 1; ++r) {  // the first run warms caches and is not counted
      const auto a = Clock::now();
      const std::vector<float> f = enc.encode(x.data(), static_cast<int64_t>(x.size()), frames);
      const auto b = Clock::now();
      checksum = f[f.size() / 2];
      if (r > 0) t_enc.push_back(std::chrono::duration<double>(b - a).count());
    }
    const double te = median(t_enc);
    std::printf("clip           %.1f s of speech-like 16 kHz audio (3 s censored), %lld motion frames at 30 fps\n",
                *seconds, static_cast<long long>(frames));
    std::printf("features       %lld per frame = %lld vectors x (%lld log-mel + energy + log F0 + voicing)\n",
                static_cast<long long>(enc.dim()), static_cast<long long>(opt.vectors_per_frame),
                static_cast<long long>(opt.mel_bands));
    std::printf("threads        1; median of %d repeats (checksum %.4f)\n", *repeats, static_cast<double>(checksum));
    std::printf("builtin        %8.2f ms  %8.0fx real time  (target %.0fx: %s)\n", 1e3 * te, *seconds / te, kTargetSpeed,
                *seconds / te >= kTargetSpeed ? "met" : "NOT met");

    // Reading + resampling a 44.1 kHz stereo WAV, for information (not part of the target).
    const ScratchDir scratch("audio");
    const fs::path& dir = scratch.path();
    const int rate = 44100;
    const std::vector<float> src = audio::resample(x, audio::kEncoderRate, rate, audio::ResampleQuality::SincFastest);
    std::vector<float> stereo(src.size() * 2);
    for (size_t i = 0; i < src.size(); ++i) stereo[2 * i] = stereo[2 * i + 1] = src[i];
    const fs::path wav = dir / "clip.wav";
    audio::write_audio(wav, stereo, 2, rate);
    for (const auto q : {audio::ResampleQuality::SincFastest, audio::ResampleQuality::SincMedium,
                         audio::ResampleQuality::SincBest}) {
      std::vector<double> t;
      for (int r = 0; r < std::min(*repeats, 3); ++r) {
        const auto a = Clock::now();
        const audio::Audio in = audio::read_audio_16k(wav, q);
        t.push_back(std::chrono::duration<double>(Clock::now() - a).count());
      }
      const double tr = median(t);
      std::printf("read+resample  %8.2f ms  %8.0fx real time  (44.1 kHz stereo WAV -> 16 kHz, %s)\n", 1e3 * tr,
                  *seconds / tr, audio::resample_quality_name(q));
    }
  });
});

}  // namespace
}  // namespace llanim::cli::bench
