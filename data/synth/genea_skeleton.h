// The GENEA 2023 skeleton (83 joints, 27 end sites, 252 channels) built from a table in source,
// so that the synthetic corpus and tests need no data file. Names, hierarchy and channel layout
// are those of the real header; offsets are rounded to 0.1 cm.
#pragma once

#include "core/motion/skeleton.h"

namespace llanim::data::synth {

// Root `body_world` with Xposition Yposition Zposition Zrotation Xrotation Yrotation, every other
// joint Zrotation Xrotation Yrotation, end sites named "<parent>_End" without channels.
// first_channel and num_channels are filled in.
motion::Skeleton genea2023_skeleton();

inline constexpr int kGeneaJoints = 83;      // joints with channels
inline constexpr int kGeneaEndSites = 27;
inline constexpr int kGeneaChannels = 252;   // values per BVH frame line

}  // namespace llanim::data::synth
