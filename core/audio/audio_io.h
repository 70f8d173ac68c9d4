// Audio input for the feature encoders: any file libsndfile reads (WAV, FLAC, ...), at any sample
// rate, mixed to mono and resampled to 16 kHz (the rate PASE+ and the built-in encoder work at)
// with libsamplerate's band-limited converters. Censored stretches of exact zeros are ordinary
// samples here; a file that cannot be decoded, has no samples or holds non-finite values is an
// Error naming it.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

namespace llanim::audio {

namespace fs = std::filesystem;

// The encoders' sample rate (docs/method.md: PASE+ works on 16 kHz audio).
constexpr int kEncoderRate = 16000;
// Slower files are refused: below telephone speech (8 kHz) a recording carries no usable speech,
// and a tiny rate makes a small file claim hours (a 1 Hz header turns 40 KB into 5.5 hours of
// frames to generate).
constexpr int kMinSampleRate = 8000;

// What the file header says (no samples read).
struct AudioInfo {
  int sample_rate = 0;
  int channels = 0;
  int64_t frames = 0;  // samples per channel
  double seconds() const { return sample_rate > 0 ? static_cast<double>(frames) / sample_rate : 0.0; }
};

// Mono samples in [-1, 1] (integer formats are scaled by libsndfile; float files are taken as
// they are) at `sample_rate`, with the source's header.
struct Audio {
  std::vector<float> samples;
  int sample_rate = 0;
  AudioInfo source;
};

// The header only. Error naming the file: unreadable / not audio (libsndfile's reason), no samples.
AudioInfo read_audio_info(const fs::path& path);

// The whole file mixed to mono (mean of the channels), at its own rate. Errors as above, plus a
// truncated file (fewer samples than the header promises) and NaN/Inf samples.
Audio read_audio(const fs::path& path);

// libsamplerate converters, best to fastest (config `audio.resample_quality`).
enum class ResampleQuality { SincBest, SincMedium, SincFastest, Linear };
ResampleQuality parse_resample_quality(const std::string& name);  // sinc_best | sinc_medium | sinc_fastest | linear
const char* resample_quality_name(ResampleQuality q);

// Resamples mono audio. The output has exactly round(n * to_rate / from_rate) samples (the
// converter's few missing tail samples are zero-filled). `name` is used in error messages.
std::vector<float> resample(const std::vector<float>& x, int from_rate, int to_rate, ResampleQuality quality,
                            const std::string& name = "audio");

// read_audio, then resampled to kEncoderRate (no conversion when the file already is 16 kHz).
Audio read_audio_16k(const fs::path& path, ResampleQuality quality);

// Writes interleaved samples (frames x channels) atomically with libsndfile. `format` is a
// libsndfile SF_FORMAT_* value; 0 means 16-bit PCM WAV. Used by tests, benchmarks and tools.
void write_audio(const fs::path& path, const std::vector<float>& interleaved, int channels, int sample_rate,
                 int format = 0);

}  // namespace llanim::audio
