// How audio lines up with 30 fps motion frames (docs/method.md), shared by every audio encoder:
//
// * Frame t of a clip covers the 16 kHz samples [start(t), start(t) + 534), start(t) =
//   floor(t * 16000 / fps): hops of 533, 533, 534 samples, i.e. one extra sample every third
//   frame, the windowing of PASE+ in the UEA reference code. Samples past the end are zeros.
// * The number of frames of a track is the motion's frame count when the track has a BVH; a track
//   without motion (the tst main agent) gets N = round(samples * fps / rate) from the WAV's
//   duration. A track with motion whose WAV duration gives a count more than
//   `audio.frame_tolerance` frames away from the motion's is an error.
// * Imported per-frame features (PASE+ .npy files) may differ from N by up to the same tolerance:
//   extra rows at the end are dropped, missing rows are filled by repeating the last row (the
//   nearest frame in time; zeros would be a feature value the encoder never produces).
// * Encoders with their own frame rate (TorchScript modules) are brought to fps by linear
//   interpolation in time, optionally at `stack` sub-frames per frame whose vectors are then
//   concatenated (stack 3 at 10 ms per vector is the PASE+ layout).
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>

#include <torch/torch.h>

namespace llanim::audio {

// The first sample of frame t at `rate`: floor(t * rate / fps).
int64_t frame_start_sample(int64_t t, double rate, double fps);
// Samples of one frame's window: floor(rate / fps) + 1 (534 at 16 kHz and 30 fps).
int64_t frame_window_samples(double rate, double fps);
// Frames covered by `samples` at `rate`: round(samples * fps / rate).
int64_t frames_for_duration(int64_t samples, double rate, double fps);

// The tolerance rule for imported features. feats: (M, D) -> (n, D), same dtype. When
// |M - n| > tolerance: Error "<file>: M feature frames, but <reference> has n frames ..." naming
// both counts.
torch::Tensor fit_frame_count(const torch::Tensor& feats, int64_t n, int64_t tolerance,
                              const std::filesystem::path& file, const std::string& reference);

// Frame-rate conversion for encoders with their own rate. feats: (T, D), the encoder's frames,
// evenly covering `seconds` of audio (frame i centred at (i + 0.5) * seconds / T). Returns
// (n, stack * D) float32: sub-frame j (j < n * stack) is centred at (j + 0.5) / (fps * stack) s,
// linearly interpolated between the two nearest encoder frames (clamped at the ends); the stack
// vectors of frame t are concatenated in time order. When T == n * stack and the audio lasts
// n / fps seconds this is exactly a regrouping of the rows.
torch::Tensor to_motion_rate(const torch::Tensor& feats, double seconds, int64_t n, double fps, int64_t stack);

}  // namespace llanim::audio
