// Segments of a skeleton to capsules and spheres by body_style.json's rules ("parts_about"): the
// class of a segment's first joint gives its radius and colour; hidden joints end no segment.
#include "core/render/body_model.h"

#include <algorithm>
#include <cmath>

namespace llanim::render {

double rest_height(const motion::Skeleton& skeleton) {
  std::vector<std::array<double, 3>> p(skeleton.joints.size());
  double lo = 0, hi = 0;
  for (size_t j = 0; j < skeleton.joints.size(); ++j) {
    const auto& joint = skeleton.joints[j];
    p[j] = joint.offset;
    if (joint.parent >= 0)
      for (int k = 0; k < 3; ++k) p[j][k] += p[static_cast<size_t>(joint.parent)][k];
    lo = j == 0 ? p[j][1] : std::min(lo, p[j][1]);
    hi = j == 0 ? p[j][1] : std::max(hi, p[j][1]);
  }
  return hi - lo;
}

BodyModel BodyModel::build(const motion::Skeleton& skeleton, const BodyStyle& style) {
  BodyModel m;
  m.height = static_cast<float>(rest_height(skeleton));
  const float h = m.height > 0 ? m.height : 1.0f;
  const int n = skeleton.num_joints();
  std::vector<std::vector<int>> children(static_cast<size_t>(n));
  for (int j = 0; j < n; ++j)
    if (skeleton.joints[j].parent >= 0) children[static_cast<size_t>(skeleton.joints[j].parent)].push_back(j);
  for (int j = 0; j < n; ++j) {
    const PartClass cls = style.classify(skeleton.joints[j].name);
    if (cls == PartClass::Hidden) continue;
    const Vec3 color = cls == PartClass::Head ? style.head
                       : (cls == PartClass::Hand || cls == PartClass::Finger) ? style.hands
                                                                              : style.body;
    const float radius = style.radius_of(cls) * h;
    const int parent = skeleton.joints[j].parent;
    if (cls == PartClass::Head && children[j].empty()) {
      if (parent < 0 || style.classify(skeleton.joints[parent].name) != PartClass::Head)
        m.parts.push_back({j, j, true, radius, color});
      continue;
    }
    for (const int c : children[j]) {
      if (style.classify(skeleton.joints[c].name) == PartClass::Hidden) continue;
      const auto& o = skeleton.joints[c].offset;
      if (std::sqrt(o[0] * o[0] + o[1] * o[1] + o[2] * o[2]) < 1e-6 * h) continue;
      m.parts.push_back({j, c, cls == PartClass::Head, radius, color});
    }
  }
  return m;
}

void BodyModel::pose(const float* positions, std::vector<Capsule>& out) const {
  out.clear();
  const auto at = [&](int j) { return Vec3{positions[3 * j], positions[3 * j + 1], positions[3 * j + 2]}; };
  for (const BodyPart& p : parts) {
    const Vec3 a = at(p.a), b = at(p.b);
    if (p.sphere) {
      const Vec3 c = (a + b) * 0.5f;
      out.push_back({c, c, p.radius, p.color});
    } else {
      out.push_back({a, b, p.radius, p.color});
    }
  }
}

}  // namespace llanim::render
