// Audio reading (libsndfile), mono mixdown and resampling (libsamplerate); see audio_io.h.
#include "core/audio/audio_io.h"

#include <cmath>
#include <cstdio>
#include <memory>

#include <samplerate.h>

#include <algorithm>
#include <sndfile.h>

#include "core/util/error.h"
#include "core/util/fs.h"

namespace llanim::audio {

namespace {

struct SndCloser {
  void operator()(SNDFILE* f) const { sf_close(f); }
};
using SndHandle = std::unique_ptr<SNDFILE, SndCloser>;

SndHandle open_for_reading(const fs::path& path, SF_INFO& info) {
  if (!fs::exists(path)) fail(path, "no such audio file");
  if (fs::is_directory(path)) fail(path, "is a directory, not an audio file");
  info = SF_INFO{};
  SNDFILE* f = sf_open(path.c_str(), SFM_READ, &info);
  if (!f) fail(path, std::string("cannot read audio: ") + sf_strerror(nullptr));
  SndHandle h(f);
  if (info.samplerate <= 0) fail(path, "invalid sample rate " + std::to_string(info.samplerate));
  if (info.samplerate < kMinSampleRate)
    fail(path, "sample rate " + std::to_string(info.samplerate) + " Hz is below " + std::to_string(kMinSampleRate) +
                   " Hz (telephone speech); resample the recording first");
  if (info.channels <= 0) fail(path, "invalid channel count " + std::to_string(info.channels));
  if (info.frames <= 0) fail(path, "no audio samples (empty file)");
  return h;
}

int converter_of(ResampleQuality q) {
  switch (q) {
    case ResampleQuality::SincBest: return SRC_SINC_BEST_QUALITY;
    case ResampleQuality::SincMedium: return SRC_SINC_MEDIUM_QUALITY;
    case ResampleQuality::SincFastest: return SRC_SINC_FASTEST;
    case ResampleQuality::Linear: return SRC_LINEAR;
  }
  return SRC_SINC_MEDIUM_QUALITY;
}

}  // namespace

AudioInfo read_audio_info(const fs::path& path) {
  SF_INFO info;
  const SndHandle h = open_for_reading(path, info);
  return AudioInfo{info.samplerate, info.channels, static_cast<int64_t>(info.frames)};
}

Audio read_audio(const fs::path& path) {
  SF_INFO info;
  const SndHandle h = open_for_reading(path, info);
  const int64_t frames = info.frames;
  const int ch = info.channels;
  // Read in blocks: memory follows the samples actually decoded, never the header's promise.
  std::vector<float> buf;
  constexpr sf_count_t kBlock = 1 << 16;
  sf_count_t got = 0;
  for (;;) {
    buf.resize(static_cast<size_t>((got + kBlock) * ch));
    const sf_count_t n = sf_readf_float(h.get(), buf.data() + got * ch, std::min<sf_count_t>(kBlock, frames - got));
    if (n <= 0) break;
    got += n;
    if (got >= frames) break;
  }
  buf.resize(static_cast<size_t>(got * ch));
  if (got != frames)
    fail(path, "truncated audio: the header promises " + std::to_string(frames) + " samples, " +
                   std::to_string(static_cast<long long>(got)) + " could be read");
  Audio a;
  a.sample_rate = info.samplerate;
  a.source = AudioInfo{info.samplerate, ch, frames};
  if (ch == 1) {
    a.samples = std::move(buf);
  } else {
    a.samples.resize(static_cast<size_t>(frames));
    const float inv = 1.0f / static_cast<float>(ch);
    for (int64_t i = 0; i < frames; ++i) {
      float s = 0.0f;
      for (int c = 0; c < ch; ++c) s += buf[static_cast<size_t>(i * ch + c)];
      a.samples[static_cast<size_t>(i)] = s * inv;
    }
  }
  for (size_t i = 0; i < a.samples.size(); ++i)
    if (!std::isfinite(a.samples[i])) {
      char where[64];
      std::snprintf(where, sizeof where, "%.3f", static_cast<double>(i) / info.samplerate);
      fail(path, "non-finite sample (NaN or Inf) at sample " + std::to_string(i) + " (" + where + " s)");
    }
  return a;
}

ResampleQuality parse_resample_quality(const std::string& name) {
  if (name == "sinc_best") return ResampleQuality::SincBest;
  if (name == "sinc_medium") return ResampleQuality::SincMedium;
  if (name == "sinc_fastest") return ResampleQuality::SincFastest;
  if (name == "linear") return ResampleQuality::Linear;
  fail_config("audio.resample_quality", "unknown converter '" + name +
              "' (sinc_best, sinc_medium, sinc_fastest or linear)");
}

const char* resample_quality_name(ResampleQuality q) {
  switch (q) {
    case ResampleQuality::SincBest: return "sinc_best";
    case ResampleQuality::SincMedium: return "sinc_medium";
    case ResampleQuality::SincFastest: return "sinc_fastest";
    case ResampleQuality::Linear: return "linear";
  }
  return "?";
}

std::vector<float> resample(const std::vector<float>& x, int from_rate, int to_rate, ResampleQuality quality,
                            const std::string& name) {
  if (from_rate <= 0 || to_rate <= 0) throw Error(name + ": invalid sample rates for resampling");
  if (from_rate == to_rate) return x;
  const double ratio = static_cast<double>(to_rate) / from_rate;
  if (!src_is_valid_ratio(ratio))
    throw Error(name + ": cannot resample from " + std::to_string(from_rate) + " Hz to " + std::to_string(to_rate) +
                " Hz (ratio outside libsamplerate's 1/256..256)");
  const int64_t want = std::llround(static_cast<double>(x.size()) * ratio);
  std::vector<float> out(static_cast<size_t>(want + 16), 0.0f);
  SRC_DATA d{};
  d.data_in = x.data();
  d.input_frames = static_cast<long>(x.size());
  d.data_out = out.data();
  d.output_frames = static_cast<long>(out.size());
  d.end_of_input = 1;
  d.src_ratio = ratio;
  const int err = src_simple(&d, converter_of(quality), 1);
  if (err != 0) throw Error(name + ": resampling failed: " + src_strerror(err));
  // The converter may stop a few samples short of n * ratio at the very end; those are zeros.
  out.resize(static_cast<size_t>(want));
  for (int64_t i = d.output_frames_gen; i < want; ++i) out[static_cast<size_t>(i)] = 0.0f;
  return out;
}

Audio read_audio_16k(const fs::path& path, ResampleQuality quality) {
  Audio a = read_audio(path);
  if (a.sample_rate != kEncoderRate) {
    a.samples = resample(a.samples, a.sample_rate, kEncoderRate, quality, path.string());
    a.sample_rate = kEncoderRate;
  }
  return a;
}

void write_audio(const fs::path& path, const std::vector<float>& interleaved, int channels, int sample_rate,
                 int format) {
  if (channels <= 0 || interleaved.size() % static_cast<size_t>(channels) != 0)
    fail(path, "sample count is not a multiple of the channel count");
  fs_util::produce_atomic(path, [&](const fs::path& tmp) {
    SF_INFO info{};
    info.samplerate = sample_rate;
    info.channels = channels;
    info.format = format != 0 ? format : (SF_FORMAT_WAV | SF_FORMAT_PCM_16);
    if (!sf_format_check(&info)) fail(path, "libsndfile cannot write this format / rate / channel combination");
    SNDFILE* f = sf_open(tmp.c_str(), SFM_WRITE, &info);
    if (!f) fail(path, std::string("cannot write audio: ") + sf_strerror(nullptr));
    SndHandle h(f);
    // Integer formats clip rather than wrap on full-scale input.
    sf_command(f, SFC_SET_CLIPPING, nullptr, SF_TRUE);
    const sf_count_t frames = static_cast<sf_count_t>(interleaved.size() / static_cast<size_t>(channels));
    if (sf_writef_float(f, interleaved.data(), frames) != frames)
      fail(path, std::string("write failed: ") + sf_strerror(f));
  });
}

}  // namespace llanim::audio
