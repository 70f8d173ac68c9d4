// Random smooth motion (random_motion.h).
#include "data/synth/random_motion.h"

#include <cmath>
#include <random>

namespace llanim::data::synth {

motion::BvhMotion random_smooth_motion(const motion::Skeleton& skeleton, int64_t frames, uint32_t seed,
                                       const RandomMotionOptions& options) {
  constexpr double kTwoPi = 6.283185307179586;
  std::mt19937 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  motion::BvhMotion m;
  m.skeleton = skeleton;
  m.num_frames = frames;
  m.frame_time = 1.0 / options.fps;
  const int C = skeleton.num_channels;
  m.values.assign(static_cast<size_t>(frames * C), 0.0);
  struct Wave {
    double amplitude, hz, phase;
  };
  std::vector<Wave> waves(options.bands.size());
  for (const auto& j : skeleton.joints)
    for (size_t k = 0; k < j.channels.size(); ++k) {
      const bool rot = motion::is_rotation(j.channels[k]);
      const bool level = options.level_height && j.channels[k] == motion::Channel::Yposition;
      const double width = rot ? options.rotation_offset_width : options.position_offset_width;
      const double offset = level ? 0.0 : width * (u(rng) - 0.5);
      for (size_t b = 0; b < waves.size(); ++b) {
        const SinusoidBand& band = options.bands[b];
        waves[b].amplitude = (rot ? band.rotation_amplitude : band.position_amplitude) * u(rng);
        waves[b].hz = band.min_hz + (band.max_hz - band.min_hz) * u(rng);
        waves[b].phase = kTwoPi * u(rng);
      }
      const int c = j.first_channel + static_cast<int>(k);
      for (int64_t f = 0; f < frames; ++f) {
        const double t = static_cast<double>(f) / options.fps;
        double v = offset;
        for (const Wave& w : waves) v += w.amplitude * std::sin(kTwoPi * w.hz * t + w.phase);
        m.values[static_cast<size_t>(f * C + c)] = v;
      }
    }
  return m;
}

}  // namespace llanim::data::synth
