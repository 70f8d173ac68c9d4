// Random smooth motion on any skeleton, for benchmarks and tests that need plausible BVH values
// but no gestures: every channel is a sum of sinusoids around a random offset, so joint speeds
// are continuous and have minima (what beat detection looks for).
#pragma once

#include <cstdint>
#include <vector>

#include "core/motion/bvh.h"

namespace llanim::data::synth {

// One sinusoid of every channel: amplitude drawn uniformly in [0, max], frequency in [min_hz,
// max_hz], phase in [0, 2 pi).
struct SinusoidBand {
  double rotation_amplitude = 20.0;   // degrees
  double position_amplitude = 15.0;   // cm
  double min_hz = 0.1, max_hz = 1.5;
};

struct RandomMotionOptions {
  // Offsets drawn uniformly in [-width/2, width/2].
  double rotation_offset_width = 30.0;   // degrees
  double position_offset_width = 20.0;   // cm
  std::vector<SinusoidBand> bands = {SinusoidBand{}};
  bool level_height = false;             // Yposition channels oscillate around 0 (no height offset)
  double fps = 30.0;
};

// `frames` frames at options.fps; the same seed gives the same motion.
motion::BvhMotion random_smooth_motion(const motion::Skeleton& skeleton, int64_t frames, uint32_t seed,
                                       const RandomMotionOptions& options = {});

}  // namespace llanim::data::synth
