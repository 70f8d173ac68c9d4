// One figure's viewport of a frame on the CPU: the static background (a checkered floor, filtered
// so that its far squares do not shimmer, and the backdrop), the bodies' soft shadow on the floor,
// then every capsule ray-traced inside its screen bounding box with a z-buffer, Blinn-Phong
// shading with one directional light and edge coverage for antialiasing. Colours are linear RGB
// until the last step writes sRGB bytes.
#pragma once

#include <cstdint>
#include <vector>

#include "core/render/body_model.h"
#include "core/render/body_style.h"
#include "core/render/camera.h"

namespace llanim::render {

// Pixels [x0, x1] x [y0, y1] of a viewport (empty when x0 > x1 or y0 > y1).
struct PixelBox {
  int x0 = 0, x1 = -1, y0 = 0, y1 = -1;
  // The pixels a float box touches, inside a width x height viewport.
  static PixelBox clipped(float x0, float x1, float y0, float y1, int width, int height);
};

// Where a capsule lands: its shadow on the floor (the ends moved along the light, the reach
// around them) and its screen image (the projected ends, a radius in pixels).
struct ShadowShape {
  Vec3 af, bf;
  float reach = 0;
  PixelBox box;
};
struct ScreenShape {
  float ax = 0, ay = 0, bx = 0, by = 0, rpx = 0;
  PixelBox box;
};

// A thread's working buffers (one viewport each).
struct ViewScratch {
  std::vector<Vec3> color;
  std::vector<float> depth, shadow;
  std::vector<Capsule> posed;     // the caller's: one figure's capsules of this frame
  std::vector<Capsule> capsules;  // the renderer's: the same sorted far to near
  std::vector<ShadowShape> shadows;
  std::vector<ScreenShape> screens;
  std::vector<int> span_lo, span_hi;  // (H) per row, the columns anything may touch
};

class ViewRenderer {
 public:
  // floor_y: the floor plane's height; tile: the checker square (world units).
  ViewRenderer(const Camera& camera, const BodyStyle& style, float floor_y, float tile);

  // Draws the capsules (any order) into `rgb` (sRGB rgb24, the viewport's top-left pixel, rows
  // `stride` bytes apart). `shadow_softness` is the penumbra at the occluder (world units).
  void render(const std::vector<Capsule>& capsules, float shadow_softness, ViewScratch& scratch, uint8_t* rgb,
              int stride) const;

  const Camera& camera() const { return camera_; }

 private:
  ShadowShape shadow_shape(const Capsule& c, float softness) const;
  ScreenShape screen_shape(const Capsule& c) const;
  void draw_shadow(const Capsule& c, const ShadowShape& shape, float softness, std::vector<float>& mask) const;
  void draw_capsule(const Capsule& c, const ScreenShape& shape, ViewScratch& s) const;
  Vec3 shade(Vec3 base, Vec3 normal, Vec3 d) const;

  Camera camera_;
  const BodyStyle& style_;
  float floor_y_;
  Vec3 to_light_, specular_;
  float specular_floor_ = 0;
  float pixel_angle_;                // world size of a pixel at unit depth
  std::vector<Vec3> rays_;           // (H, W) unit ray per pixel
  std::vector<Vec3> background_;     // (H, W) floor or backdrop, linear RGB
  std::vector<uint8_t> background_srgb_;  // (H, W, 3) the same as sRGB bytes
  std::vector<float> floor_x_, floor_z_;  // (H, W) where the ray meets the floor; NaN where not
};

// Linear [0, 1] to an sRGB byte (the video's colour space).
uint8_t linear_to_srgb(float v);

}  // namespace llanim::render
