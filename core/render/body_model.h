// The shaded body of a skeleton: which segments (joint -> child) are drawn as capsules, which as
// the head's sphere, with which radius and colour, following body_style.json's "parts_about"
// rules; and the posed capsules of one frame. Torch-free, plain floats.
#pragma once

#include <vector>

#include "core/motion/skeleton.h"
#include "core/render/body_style.h"
#include "core/render/vec3.h"

namespace llanim::render {

// A capsule between two joints (a == b for a sphere centred at a joint); `sphere` makes it a
// sphere centred at the middle of a and b.
struct BodyPart {
  int a = 0, b = 0;  // joint indices (skeleton order, end sites included)
  bool sphere = false;
  float radius = 0;  // world units (the file's, e.g. cm)
  Vec3 color;
};

// A posed capsule: the swept sphere of `radius` along the segment a-b (a point when a == b).
struct Capsule {
  Vec3 a, b;
  float radius = 0;
  Vec3 color;
};

struct BodyModel {
  std::vector<BodyPart> parts;
  float height = 0;  // the standing height: Y extent of the rest pose (world units)

  static BodyModel build(const motion::Skeleton& skeleton, const BodyStyle& style);
  // positions: (J, 3) world positions of one frame -> the capsules drawn for it.
  void pose(const float* positions, std::vector<Capsule>& out) const;
};

// Y extent of the joints in the rest pose (offsets only, every rotation and position channel 0).
double rest_height(const motion::Skeleton& skeleton);

}  // namespace llanim::render
