// The look of the rendered body, read from web/src/body_style.json (compiled into the binary; the
// report's three.js player reads the same file): radii per joint class as fractions of the
// standing height, the name rules that give a joint its class, linear RGB colours, the light and
// the camera. docs/render.md explains each value.
#pragma once

#include <array>
#include <string>
#include <utility>
#include <vector>

#include "core/render/vec3.h"

namespace llanim::render {

// The text of web/src/body_style.json as it was at build time.
const std::string& body_style_json();

// A joint's class: which radius and colour its segments get.
enum class PartClass { Torso, Neck, Head, ArmUpper, ArmLower, Hand, Finger, LegUpper, LegLower, Foot, Other, Hidden };

struct BodyStyle {
  std::array<float, 11> radius{};  // by PartClass (Hidden excluded), fraction of the height
  // (substring of the lower-case joint name, class), first match wins; no match is Other.
  std::vector<std::pair<std::string, PartClass>> parts;
  Vec3 body, hands, head, floor_light, floor_dark, background;  // linear RGB in [0, 1]
  float shadow = 0.55f;        // a shadowed floor keeps this fraction of its shade
  float floor_tile = 0.25f;    // checker square, fraction of the height
  Vec3 light_direction;        // the direction the light travels (unit), towards the floor
  float ambient = 0.38f, diffuse = 0.62f, specular = 0.18f, shininess = 20.0f;
  float fov_deg = 28, elevation_deg = 6, azimuth_deg = 0, margin = 1.12f;

  // The class of a joint by its BVH name (the "parts" rules).
  PartClass classify(const std::string& joint_name) const;
  float radius_of(PartClass c) const { return radius[static_cast<size_t>(c)]; }

  // Parses a body_style.json text; `name` stands for the file in errors (llanim::Error naming
  // it and the key that is missing or malformed).
  static BodyStyle parse(const std::string& json_text, const std::string& name);
  // The compiled-in web/src/body_style.json.
  static const BodyStyle& builtin();
};

}  // namespace llanim::render
