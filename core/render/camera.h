// The one fixed camera of a video, framed from the joints' bounding box over the whole clip
// (body_style.json "camera_about"), and its pinhole projection. Figures side by side share it:
// each is drawn with the same camera into its own viewport.
#pragma once

#include "core/render/body_style.h"
#include "core/render/vec3.h"

namespace llanim::render {

struct Bounds {
  Vec3 lo{1e30f, 1e30f, 1e30f}, hi{-1e30f, -1e30f, -1e30f};
  void add(Vec3 p);
  void add(const Bounds& b);
  bool empty() const { return lo.x > hi.x; }
};

struct Camera {
  Vec3 eye, forward, right, up;  // right-handed: right = forward x up
  float tan_half_fov = 0;        // vertical
  int width = 0, height = 0;     // the viewport in pixels

  // Looks at the box's centre from +Z, turned by azimuth about Y and raised by elevation, at the
  // distance where margin x the box's larger extent (height, or width / aspect) fills the vertical
  // field of view.
  static Camera frame(const Bounds& box, const BodyStyle& style, int width, int height);

  // The unit ray through the centre of pixel (x, y) of the viewport.
  Vec3 ray(float x, float y) const;
  // Pixel coordinates of a point (x right, y down) and its depth along `forward`.
  void project(Vec3 p, float& sx, float& sy, float& depth) const;
  // Pixels per world unit at `depth`.
  float pixels_per_unit(float depth) const { return 0.5f * height / (tan_half_fov * depth); }
};

}  // namespace llanim::render
