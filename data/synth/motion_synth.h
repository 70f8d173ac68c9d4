// Body motion of one speaker of a synthetic clip, rendered from its plan (plan.h) on the GENEA
// 2023 skeleton: idle sway and breathing, a gesture space raised while speaking, beats on
// stressed onsets, the lexicon's semantic gestures, laughter, and a jaw that opens with speech.
// Every layer is a smooth (raised-cosine or sinusoidal) function of time, so the motion is
// continuous with continuous velocity.
#pragma once

#include <cstdint>
#include <vector>

#include "core/motion/skeleton.h"
#include "data/synth/plan.h"

namespace llanim::data::synth {

inline constexpr double kFps = 30.0;

// Returns (frames, skeleton.num_channels) BVH channel values, row-major: degrees for rotations,
// cm for the root position. `skeleton` must have the GENEA 2023 joint names
// (genea2023_skeleton()); `seed` drives the idle layers only.
std::vector<double> synthesize_motion(const motion::Skeleton& skeleton, const RolePlan& plan,
                                      int frames, uint64_t seed);

// Nominal pose offsets (degrees, Z X Y) of the held arm gestures for the right arm; the left arm
// uses the mirror image (Z and Y negated). Exposed for tests and documentation.
struct ArmPose {
  double arm[3], forearm[3], wrist[3];
};
ArmPose arm_gesture_pose(GestureKind kind);

}  // namespace llanim::data::synth
