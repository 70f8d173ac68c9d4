// The per-pixel work of a viewport: floor, shadow, capsules, shading (docs/render.md "What is
// drawn"). No torch: plain float arrays.
#include "core/render/rasterizer.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>

#include "core/render/capsule_math.h"

namespace llanim::render {

namespace {

// The shadow's penumbra widens by this much per unit of distance between floor and occluder.
constexpr float kPenumbraGrowth = 0.02f;

// Integral of the square wave that is 1 on [2k+1, 2k+2): the box filter of a checker stripe.
float stripe_integral(float u) {
  const float k = std::floor(0.5f * u);
  return k + std::max(0.0f, u - 2.0f * k - 1.0f);
}

// The stripe value (0 or 1) of u averaged over a footprint of width w.
float filtered_stripe(float u, float w) {
  if (w < 1e-4f) return static_cast<float>(static_cast<int64_t>(std::floor(u)) & 1);
  return (stripe_integral(u + 0.5f * w) - stripe_integral(u - 0.5f * w)) / w;
}

struct SrgbTable {
  std::array<uint8_t, 4097> bytes{};
  uint8_t operator()(float v) const { return bytes[static_cast<size_t>(clamp01(v) * 4096.0f + 0.5f)]; }
  SrgbTable() {
    for (size_t i = 0; i < bytes.size(); ++i) {
      const double v = static_cast<double>(i) / 4096.0;
      const double s = v <= 0.0031308 ? 12.92 * v : 1.055 * std::pow(v, 1.0 / 2.4) - 0.055;
      bytes[i] = static_cast<uint8_t>(std::lround(255.0 * std::min(1.0, std::max(0.0, s))));
    }
  }
};

const SrgbTable& srgb_table() {
  static const SrgbTable table;
  return table;
}

// Squared distance of p from the segment a-b in 2D.
inline float segment_distance2(float px, float py, float ax, float ay, float bx, float by) {
  const float ux = bx - ax, uy = by - ay, wx = px - ax, wy = py - ay;
  const float uu = ux * ux + uy * uy;
  const float s = uu > 0 ? clamp01((wx * ux + wy * uy) / uu) : 0.0f;
  const float dx = wx - s * ux, dy = wy - s * uy;
  return dx * dx + dy * dy;
}

}  // namespace

uint8_t linear_to_srgb(float v) { return srgb_table()(v); }

ViewRenderer::ViewRenderer(const Camera& camera, const BodyStyle& style, float floor_y, float tile)
    : camera_(camera), style_(style), floor_y_(floor_y) {
  to_light_ = style.light_direction * -1.0f;
  specular_ = Vec3{1, 1, 1} * style.specular;
  // Below this n.h the highlight adds less than 1/1000: no pow needed.
  specular_floor_ = std::pow(1e-3f, 1.0f / std::max(1.0f, style.shininess));
  pixel_angle_ = 2.0f * camera.tan_half_fov / static_cast<float>(camera.height);
  const size_t n = static_cast<size_t>(camera.width) * static_cast<size_t>(camera.height);
  rays_.resize(n);
  background_.resize(n);
  floor_x_.assign(n, std::numeric_limits<float>::quiet_NaN());
  floor_z_.assign(n, std::numeric_limits<float>::quiet_NaN());
  for (int y = 0; y < camera.height; ++y)
    for (int x = 0; x < camera.width; ++x) {
      const size_t i = static_cast<size_t>(y) * camera.width + x;
      const Vec3 d = camera.ray(static_cast<float>(x), static_cast<float>(y));
      rays_[i] = d;
      background_[i] = style.background;
      if (d.y >= -1e-4f) continue;
      const float t = (floor_y - camera.eye.y) / d.y;
      if (!(t > 0)) continue;
      const Vec3 p = camera.eye + d * t;
      floor_x_[i] = p.x;
      floor_z_[i] = p.z;
      // The pixel's footprint on the floor in squares, stretched where the view grazes the floor;
      // past one square the checker fades to its mean instead of aliasing.
      const float w = std::min(2.0f, t * pixel_angle_ / (std::max(-d.y, 0.02f) * tile));
      const float fu = filtered_stripe(p.x / tile, w), fv = filtered_stripe(p.z / tile, w);
      background_[i] = lerp(style.floor_light, style.floor_dark, fu + fv - 2.0f * fu * fv);
    }
  background_srgb_.resize(3 * n);
  for (size_t i = 0; i < n; ++i) {
    background_srgb_[3 * i] = linear_to_srgb(background_[i].x);
    background_srgb_[3 * i + 1] = linear_to_srgb(background_[i].y);
    background_srgb_[3 * i + 2] = linear_to_srgb(background_[i].z);
  }
}

PixelBox PixelBox::clipped(float x0, float x1, float y0, float y1, int width, int height) {
  PixelBox b;
  b.x0 = std::max(0, static_cast<int>(std::floor(std::max(-1.0f, x0))));
  b.x1 = std::min(width - 1, static_cast<int>(std::ceil(std::min(static_cast<float>(width), x1))));
  b.y0 = std::max(0, static_cast<int>(std::floor(std::max(-1.0f, y0))));
  b.y1 = std::min(height - 1, static_cast<int>(std::ceil(std::min(static_cast<float>(height), y1))));
  return b;
}

Vec3 ViewRenderer::shade(Vec3 base, Vec3 normal, Vec3 d) const {
  const float diffuse = std::max(0.0f, dot(normal, to_light_));
  Vec3 c = base * (style_.ambient + style_.diffuse * diffuse);
  if (diffuse > 0) {
    const Vec3 half = normalize(to_light_ - d);
    const float nh = dot(normal, half);
    if (nh > specular_floor_) c = c + specular_ * std::pow(nh, style_.shininess);
  }
  return c;
}

ShadowShape ViewRenderer::shadow_shape(const Capsule& c, float softness) const {
  const int W = camera_.width, H = camera_.height;
  const Vec3 L = style_.light_direction;
  ShadowShape sh;
  // The capsule's shadow lies around its ends moved along the light onto the floor. A floor point
  // D away from the segment a'-b' is at least D |L.y| from the occluder's axis across the light;
  // the penumbra reaches half its width past the radius.
  sh.af = c.a + L * ((floor_y_ - c.a.y) / L.y);
  sh.bf = c.b + L * ((floor_y_ - c.b.y) / L.y);
  const float t_far = (std::max(c.a.y, c.b.y) - floor_y_) / -L.y + c.radius;
  sh.reach = (c.radius + 0.5f * (softness + kPenumbraGrowth * std::max(0.0f, t_far))) / -L.y + softness;
  float x0 = 1e30f, x1 = -1e30f, y0 = 1e30f, y1 = -1e30f;
  bool behind = false;
  for (const float px : {std::min(sh.af.x, sh.bf.x) - sh.reach, std::max(sh.af.x, sh.bf.x) + sh.reach})
    for (const float pz : {std::min(sh.af.z, sh.bf.z) - sh.reach, std::max(sh.af.z, sh.bf.z) + sh.reach}) {
      float sx, sy, depth;
      camera_.project({px, floor_y_, pz}, sx, sy, depth);
      behind |= depth <= 1e-3f;
      x0 = std::min(x0, sx), x1 = std::max(x1, sx), y0 = std::min(y0, sy), y1 = std::max(y1, sy);
    }
  sh.box = behind ? PixelBox{0, W - 1, 0, H - 1} : PixelBox::clipped(x0, x1, y0, y1, W, H);
  return sh;
}

ScreenShape ViewRenderer::screen_shape(const Capsule& c) const {
  ScreenShape sh;
  float az, bz;
  camera_.project(c.a, sh.ax, sh.ay, az);
  camera_.project(c.b, sh.bx, sh.by, bz);
  if (std::min(az, bz) <= c.radius) return sh;  // at or behind the camera: not in a framed clip
  sh.rpx = c.radius * camera_.pixels_per_unit(std::min(az, bz) - c.radius) + 2.0f;
  sh.box = PixelBox::clipped(std::min(sh.ax, sh.bx) - sh.rpx, std::max(sh.ax, sh.bx) + sh.rpx,
                             std::min(sh.ay, sh.by) - sh.rpx, std::max(sh.ay, sh.by) + sh.rpx, camera_.width,
                             camera_.height);
  return sh;
}

void ViewRenderer::draw_shadow(const Capsule& c, const ShadowShape& sh, float softness, std::vector<float>& mask) const {
  const int W = camera_.width;
  const float reach2 = sh.reach * sh.reach;
  for (int y = sh.box.y0; y <= sh.box.y1; ++y)
    for (int x = sh.box.x0; x <= sh.box.x1; ++x) {
      const size_t i = static_cast<size_t>(y) * W + x;
      if (std::isnan(floor_x_[i])) continue;
      if (segment_distance2(floor_x_[i], floor_z_[i], sh.af.x, sh.af.z, sh.bf.x, sh.bf.z) > reach2) continue;
      const CapsuleFromOrigin k{Vec3{floor_x_[i], floor_y_, floor_z_[i]}, c.a, c.b};
      float t, s;
      const float d2 = closest_approach(k, to_light_, t, s);
      if (t <= 0) continue;
      // The penumbra widens with the distance from the floor to the occluder.
      const float soft = softness + kPenumbraGrowth * t, edge = c.radius + 0.5f * soft;
      if (d2 >= edge * edge) continue;
      mask[i] = std::max(mask[i], clamp01(0.5f + (c.radius - std::sqrt(d2)) / soft));
    }
}

void ViewRenderer::draw_capsule(const Capsule& c, const ScreenShape& sh, ViewScratch& s) const {
  const int W = camera_.width;
  const CapsuleFromOrigin k{camera_.eye, c.a, c.b};
  // Perspective widens a capsule off the axis by a few percent: a 2D test with that margin
  // skips the pixels of the box the capsule cannot touch.
  const float reach2 = (1.06f * sh.rpx) * (1.06f * sh.rpx);
  for (int y = sh.box.y0; y <= sh.box.y1; ++y)
    for (int x = sh.box.x0; x <= sh.box.x1; ++x) {
      if (segment_distance2(static_cast<float>(x), static_cast<float>(y), sh.ax, sh.ay, sh.bx, sh.by) > reach2) continue;
      const size_t i = static_cast<size_t>(y) * W + x;
      const Vec3 d = rays_[i];
      float cover, th;
      Vec3 n;
      if (!trace_capsule(k, d, c.radius, pixel_angle_, cover, th, n)) continue;
      if (th >= s.depth[i]) continue;
      const Vec3 lit = shade(c.color, n, d);
      s.color[i] = cover >= 1.0f ? lit : lerp(s.color[i], lit, cover);
      if (cover >= 0.5f) s.depth[i] = th;
    }
}

void ViewRenderer::render(const std::vector<Capsule>& capsules, float shadow_softness, ViewScratch& s, uint8_t* rgb,
                          int stride) const {
  const int W = camera_.width, H = camera_.height;
  const size_t n = static_cast<size_t>(W) * H;
  s.shadow.resize(n);
  s.depth.resize(n);
  s.color.resize(n);
  // Far to near, so that the antialiased edges of near capsules blend over what lies behind.
  s.capsules = capsules;
  const Vec3 eye = camera_.eye, fwd = camera_.forward;
  std::sort(s.capsules.begin(), s.capsules.end(), [&](const Capsule& a, const Capsule& b) {
    return dot((a.a + a.b) * 0.5f - eye, fwd) > dot((b.a + b.b) * 0.5f - eye, fwd);
  });
  // Only the rows' spans that a capsule or its shadow may touch are drawn; the rest of the
  // viewport is the background, copied as sRGB bytes.
  s.span_lo.assign(static_cast<size_t>(H), W);
  s.span_hi.assign(static_cast<size_t>(H), -1);
  const auto cover = [&](const PixelBox& b) {
    for (int y = b.y0; y <= b.y1; ++y) {
      s.span_lo[static_cast<size_t>(y)] = std::min(s.span_lo[static_cast<size_t>(y)], b.x0);
      s.span_hi[static_cast<size_t>(y)] = std::max(s.span_hi[static_cast<size_t>(y)], b.x1);
    }
  };
  s.shadows.clear();
  s.screens.clear();
  for (const Capsule& c : s.capsules) {
    s.shadows.push_back(shadow_shape(c, shadow_softness));
    s.screens.push_back(screen_shape(c));
    cover(s.shadows.back().box);
    cover(s.screens.back().box);
  }
  for (int y = 0; y < H; ++y) {
    const size_t row = static_cast<size_t>(y) * W;
    for (int x = s.span_lo[static_cast<size_t>(y)]; x <= s.span_hi[static_cast<size_t>(y)]; ++x) {
      s.shadow[row + x] = 0.0f;
      s.depth[row + x] = std::numeric_limits<float>::infinity();
    }
  }
  for (size_t k = 0; k < s.capsules.size(); ++k) draw_shadow(s.capsules[k], s.shadows[k], shadow_softness, s.shadow);
  const float dark = 1.0f - style_.shadow;
  for (int y = 0; y < H; ++y) {
    const size_t row = static_cast<size_t>(y) * W;
    for (int x = s.span_lo[static_cast<size_t>(y)]; x <= s.span_hi[static_cast<size_t>(y)]; ++x)
      s.color[row + x] = background_[row + x] * (1.0f - dark * s.shadow[row + x]);
  }
  for (size_t k = 0; k < s.capsules.size(); ++k) draw_capsule(s.capsules[k], s.screens[k], s);
  const SrgbTable& srgb = srgb_table();
  for (int y = 0; y < H; ++y) {
    uint8_t* out = rgb + static_cast<size_t>(y) * stride;
    std::copy_n(background_srgb_.data() + static_cast<size_t>(y) * W * 3, static_cast<size_t>(W) * 3, out);
    const Vec3* src = s.color.data() + static_cast<size_t>(y) * W;
    for (int x = s.span_lo[static_cast<size_t>(y)]; x <= s.span_hi[static_cast<size_t>(y)]; ++x) {
      out[3 * x] = srgb(src[x].x);
      out[3 * x + 1] = srgb(src[x].y);
      out[3 * x + 2] = srgb(src[x].z);
    }
  }
}

}  // namespace llanim::render
