// Framing the camera from the motion's bounds (body_style.json "camera_about"; docs/render.md
// "The camera") and the pinhole projection.
#include "core/render/camera.h"

#include <algorithm>
#include <cmath>

namespace llanim::render {

void Bounds::add(Vec3 p) {
  lo = {std::min(lo.x, p.x), std::min(lo.y, p.y), std::min(lo.z, p.z)};
  hi = {std::max(hi.x, p.x), std::max(hi.y, p.y), std::max(hi.z, p.z)};
}

void Bounds::add(const Bounds& b) {
  if (b.empty()) return;
  add(b.lo);
  add(b.hi);
}

Camera Camera::frame(const Bounds& box, const BodyStyle& style, int width, int height) {
  constexpr float kDeg = 3.14159265358979f / 180.0f;
  Camera c;
  c.width = width;
  c.height = height;
  c.tan_half_fov = std::tan(0.5f * style.fov_deg * kDeg);
  const float az = style.azimuth_deg * kDeg, el = style.elevation_deg * kDeg;
  // From the centre towards the camera: +Z turned by the azimuth about Y, raised by the elevation.
  const Vec3 back{std::sin(az) * std::cos(el), std::sin(el), std::cos(az) * std::cos(el)};
  const Vec3 centre = (box.lo + box.hi) * 0.5f;
  const Vec3 size = box.hi - box.lo;
  // The box's width across the view (its X and Z extents seen from the azimuth).
  const float across = std::abs(size.x * std::cos(az)) + std::abs(size.z * std::sin(az));
  const float aspect = static_cast<float>(width) / static_cast<float>(height);
  float extent = style.margin * std::max(size.y, across / aspect);
  if (!(extent > 0)) extent = 1.0f;
  const float distance = 0.5f * extent / c.tan_half_fov;
  c.eye = centre + back * distance;
  c.forward = back * -1.0f;
  c.right = normalize(cross(c.forward, Vec3{0, 1, 0}));
  c.up = cross(c.right, c.forward);
  return c;
}

Vec3 Camera::ray(float x, float y) const {
  const float aspect = static_cast<float>(width) / static_cast<float>(height);
  const float u = (2.0f * (x + 0.5f) / width - 1.0f) * tan_half_fov * aspect;
  const float v = (1.0f - 2.0f * (y + 0.5f) / height) * tan_half_fov;
  return normalize(forward + right * u + up * v);
}

void Camera::project(Vec3 p, float& sx, float& sy, float& depth) const {
  const Vec3 d = p - eye;
  depth = dot(d, forward);
  const float aspect = static_cast<float>(width) / static_cast<float>(height);
  const float z = std::max(depth, 1e-6f);
  sx = (dot(d, right) / (z * tan_half_fov * aspect) + 1.0f) * 0.5f * width - 0.5f;
  sy = (1.0f - dot(d, up) / (z * tan_half_fov)) * 0.5f * height - 0.5f;
}

}  // namespace llanim::render
