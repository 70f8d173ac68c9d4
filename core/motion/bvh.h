// BVH reading and writing. Any hierarchy, per-joint channel lists and orders, position channels
// on any joint, end sites, Frame Time. Values are kept exactly as in the file (degrees, file
// units); see pose.h for the model's pose vector.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/motion/skeleton.h"

namespace llanim::motion {

struct BvhMotion {
  Skeleton skeleton;
  double frame_time = 1.0 / 30.0;     // seconds per frame as written in the file
  int64_t num_frames = 0;
  std::vector<double> values;         // (num_frames, skeleton.num_channels), row-major

  double* frame(int64_t f) { return values.data() + f * skeleton.num_channels; }
  const double* frame(int64_t f) const { return values.data() + f * skeleton.num_channels; }
};

// Parses a BVH file. Errors are one line naming the file and, where it helps, the line number:
// missing HIERARCHY/MOTION, unbalanced braces, bad CHANNELS, "Frames:" disagreeing with the
// number of frame lines (truncated file), a frame line with the wrong number of values,
// non-numeric or NaN/Inf values.
BvhMotion read_bvh(const std::filesystem::path& path);
BvhMotion parse_bvh(const std::string& text, const std::string& name);

// Only the HIERARCHY part (a header file with no MOTION section is accepted here).
Skeleton read_bvh_skeleton(const std::filesystem::path& path);

// Header text "HIERARCHY ... }\n" as this writer prints it: one keyword per line, no
// indentation, offsets in shortest round-trip form with at least one decimal ("0.0", "91.593"),
// the layout of the GENEA 2023 files, so that their header is reproduced byte for byte.
std::string format_bvh_header(const Skeleton& skeleton);
// Whole file; frame values printed with `precision` digits after the decimal point.
std::string format_bvh(const BvhMotion& motion, int precision = 6);
// Atomic write (temporary name, rename).
void write_bvh(const std::filesystem::path& path, const BvhMotion& motion, int precision = 6);

}  // namespace llanim::motion
