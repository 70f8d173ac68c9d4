// Ray against capsule (a sphere swept along a segment; a sphere when the segment is a point): the
// closest approach of a ray to the segment, which gives the edge coverage (antialiasing) and the
// soft shadow, and the first hit with its normal. Derived in docs/render.md "Capsules"; inline
// because they run per pixel.
#pragma once

#include <algorithm>
#include <cmath>

#include "core/render/vec3.h"

namespace llanim::render {

// A capsule seen from one ray origin: the quantities that do not depend on the ray direction.
struct CapsuleFromOrigin {
  Vec3 oa, ba;          // origin - a, b - a
  float baba, baoa, oaoa;
  float c0;             // baba oaoa - baoa^2: the cylinder's constant term without the radius

  CapsuleFromOrigin(Vec3 origin, Vec3 a, Vec3 b)
      : oa(origin - a), ba(b - a), baba(dot(ba, ba)), baoa(dot(ba, oa)), oaoa(dot(oa, oa)),
        c0(baba * oaoa - baoa * baoa) {}
};

// Closest approach of the ray origin + t d (d unit) to the segment: t of the ray point, s in
// [0, 1] of the segment point, and their squared distance. The squared distance is a convex
// quadratic in (s, t); the best t for each s is s (ba.d) - (d.oa), so clamping the free minimum's s
// to [0, 1] is exact.
inline float closest_approach(const CapsuleFromOrigin& c, Vec3 d, float& t, float& s) {
  const float bard = dot(c.ba, d), rdoa = dot(d, c.oa);
  const float denom = c.baba - bard * bard;
  s = denom > 1e-6f * c.baba ? clamp01((c.baoa - rdoa * bard) / denom) : (c.baoa - rdoa * bard > 0 ? 1.0f : 0.0f);
  if (c.baba <= 0) s = 0;
  t = s * bard - rdoa;
  const Vec3 gap = c.oa + d * t - c.ba * s;
  return dot(gap, gap);
}

// First hit of the ray with the capsule of radius r: its t and the outward unit normal; false on
// a miss.
inline bool hit_capsule(const CapsuleFromOrigin& c, Vec3 d, float r, float& t, Vec3& normal) {
  const float bard = dot(c.ba, d), rdoa = dot(d, c.oa);
  const float k2 = c.baba - bard * bard;
  if (k2 > 1e-6f * c.baba && c.baba > 0) {
    // The infinite cylinder around the axis: k2 t^2 + 2 k1 t + k0 = 0 (scaled by baba).
    const float k1 = c.baba * rdoa - c.baoa * bard;
    const float k0 = c.c0 - r * r * c.baba;
    const float h = k1 * k1 - k2 * k0;
    if (h < 0) return false;
    t = (-k1 - std::sqrt(h)) / k2;
    const float y = c.baoa + t * bard;  // (hit - a).ba
    if (y > 0 && y < c.baba) {
      normal = (c.oa + d * t - c.ba * (y / c.baba)) * (1.0f / r);
      return t > 0;
    }
    // Past an end of the side: the cap sphere at that end.
    const Vec3 oc = y <= 0 ? c.oa : c.oa - c.ba;
    const float b = dot(d, oc), cc = dot(oc, oc) - r * r, hs = b * b - cc;
    if (hs < 0) return false;
    t = -b - std::sqrt(hs);
    normal = (oc + d * t) * (1.0f / r);
    return t > 0;
  }
  // Seen along its axis (or a sphere): the nearer of the two end spheres.
  bool any = false;
  for (const Vec3 oc : {c.oa, c.oa - c.ba}) {
    const float b = dot(d, oc), cc = dot(oc, oc) - r * r, hs = b * b - cc;
    if (hs < 0) continue;
    const float ts = -b - std::sqrt(hs);
    if (ts > 0 && (!any || ts < t)) {
      t = ts;
      normal = (oc + d * ts) * (1.0f / r);
      any = true;
    }
  }
  return any;
}

// One pixel's ray against a capsule drawn with edge coverage: false when the ray passes farther
// than half a pixel (`pixel_angle` x distance) outside it; else the coverage of the pixel, the hit
// distance and the normal. A ray whose centre misses by less than half a pixel is shaded as if on
// a capsule just wide enough for it to hit.
inline bool trace_capsule(const CapsuleFromOrigin& c, Vec3 d, float radius, float pixel_angle, float& cover, float& t_hit,
                          Vec3& normal) {
  float t, s;
  const float d2 = closest_approach(c, d, t, s);
  if (t <= 0) return false;
  const float px = t * pixel_angle;
  const float reach = radius + 0.5f * px;
  if (d2 >= reach * reach) return false;  // most rejected pixels, without a square root
  const float dist = std::sqrt(d2);
  cover = clamp01(0.5f + (radius - dist) / px);
  const float r = std::max(radius, dist * 1.0001f + 1e-6f);
  if (!hit_capsule(c, d, r, t_hit, normal)) {
    t_hit = t;
    normal = normalize(c.oa + d * t - c.ba * s);
  }
  return true;
}

}  // namespace llanim::render
