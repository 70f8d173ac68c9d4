// Sound-file reading (libsndfile) and resampling (libsamplerate) for the evaluation.
#include "eval/audio_input.h"

#include <samplerate.h>
#include <sndfile.h>

#include <algorithm>
#include <cmath>

#include "core/util/error.h"

namespace llanim::eval {

ResampleQuality parse_resample_quality(const std::string& text) {
  if (text == "best") return ResampleQuality::Best;
  if (text == "medium") return ResampleQuality::Medium;
  if (text == "fastest") return ResampleQuality::Fastest;
  throw Error("resample quality must be best, medium or fastest, got '" + text + "'");
}

AudioSignal read_audio(const std::filesystem::path& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) fail(path, "cannot open audio (no such file)");
  SF_INFO info{};
  SNDFILE* f = sf_open(path.c_str(), SFM_READ, &info);
  if (!f) fail(path, std::string("not a readable sound file: ") + sf_strerror(nullptr));
  if (info.frames <= 0 || info.channels <= 0 || info.samplerate <= 0) {
    sf_close(f);
    fail(path, "holds no audio samples");
  }
  std::vector<double> inter(static_cast<size_t>(info.frames) * info.channels);
  const sf_count_t got = sf_readf_double(f, inter.data(), info.frames);
  sf_close(f);
  if (got <= 0) fail(path, "cannot read audio samples");
  AudioSignal out;
  out.sample_rate = info.samplerate;
  out.samples.resize(static_cast<size_t>(got));
  const int C = info.channels;
  for (sf_count_t i = 0; i < got; ++i) {
    double s = 0;
    for (int c = 0; c < C; ++c) s += inter[static_cast<size_t>(i) * C + c];
    out.samples[static_cast<size_t>(i)] = s / C;  // librosa.to_mono: mean over channels
  }
  return out;
}

AudioSignal resample(const AudioSignal& audio, int rate, ResampleQuality quality,
                     const std::string& what) {
  if (rate <= 0) throw Error(what + ": resampling target rate must be positive");
  if (audio.sample_rate <= 0) throw Error(what + ": source has no sample rate");
  if (rate == audio.sample_rate) return audio;
  const double ratio = double(rate) / audio.sample_rate;
  if (!src_is_valid_ratio(ratio))
    throw Error(what + ": cannot resample " + std::to_string(audio.sample_rate) + " Hz to " +
                std::to_string(rate) + " Hz");
  const int64_t n = static_cast<int64_t>(audio.samples.size());
  const int64_t n_out = static_cast<int64_t>(
      std::ceil(double(n) * rate / audio.sample_rate - 1e-9));  // exact ceil for integer ratios
  std::vector<float> in(audio.samples.begin(), audio.samples.end());
  std::vector<float> out(static_cast<size_t>(n_out) + 16, 0.0f);
  SRC_DATA d{};
  d.data_in = in.data();
  d.input_frames = static_cast<long>(n);
  d.data_out = out.data();
  d.output_frames = static_cast<long>(out.size());
  d.src_ratio = ratio;
  const int type = quality == ResampleQuality::Best     ? SRC_SINC_BEST_QUALITY
                   : quality == ResampleQuality::Medium ? SRC_SINC_MEDIUM_QUALITY
                                                        : SRC_SINC_FASTEST;
  const int err = src_simple(&d, type, 1);
  if (err != 0) throw Error(what + ": resampling failed: " + src_strerror(err));
  AudioSignal r;
  r.sample_rate = rate;
  r.samples.assign(static_cast<size_t>(n_out), 0.0);
  const int64_t have = std::min<int64_t>(n_out, d.output_frames_gen);
  for (int64_t i = 0; i < have; ++i) r.samples[static_cast<size_t>(i)] = out[static_cast<size_t>(i)];
  return r;
}

AudioSignal read_audio_at(const std::filesystem::path& path, int rate, ResampleQuality quality) {
  AudioSignal a = read_audio(path);
  if (rate == 0 || rate == a.sample_rate) return a;
  return resample(a, rate, quality, path.string());
}

}  // namespace llanim::eval
