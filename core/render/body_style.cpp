// Reading web/src/body_style.json into a BodyStyle (nlohmann::json); the rules it follows are the
// "*_about" texts of that file.
#include "core/render/body_style.h"

#include <algorithm>
#include <cctype>

#include <nlohmann/json.hpp>

#include "core/util/error.h"

namespace llanim::render {

namespace {

using nlohmann::json;

const char* const kClassNames[] = {"torso",    "neck", "head",      "arm_upper", "arm_lower", "hand",
                                   "finger",   "leg_upper", "leg_lower", "foot", "other", "hidden"};

PartClass class_by_name(const std::string& s, const std::string& file) {
  for (size_t i = 0; i < std::size(kClassNames); ++i)
    if (s == kClassNames[i]) return static_cast<PartClass>(i);
  fail(file, "parts: unknown class '" + s + "'");
}

const json& at(const json& j, const std::string& key, const std::string& file, const std::string& where) {
  if (!j.is_object() || !j.contains(key)) fail(file, "missing key '" + where + key + "'");
  return j.at(key);
}

float number(const json& j, const std::string& key, const std::string& file, const std::string& where = "") {
  const json& v = at(j, key, file, where);
  if (!v.is_number()) fail(file, "key '" + where + key + "' must be a number");
  return v.get<float>();
}

Vec3 triple(const json& j, const std::string& key, const std::string& file, const std::string& where) {
  const json& v = at(j, key, file, where);
  if (!v.is_array() || v.size() != 3 || !v[0].is_number() || !v[1].is_number() || !v[2].is_number())
    fail(file, "key '" + where + key + "' must be an array of 3 numbers");
  return {v[0].get<float>(), v[1].get<float>(), v[2].get<float>()};
}

}  // namespace

PartClass BodyStyle::classify(const std::string& joint_name) const {
  std::string lower = joint_name;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const auto& [text, cls] : parts)
    if (lower.find(text) != std::string::npos) return cls;
  return PartClass::Other;
}

BodyStyle BodyStyle::parse(const std::string& json_text, const std::string& name) {
  json j;
  try {
    j = json::parse(json_text);
  } catch (const json::exception& e) {
    fail(name, std::string("not valid JSON: ") + e.what());
  }
  BodyStyle s;
  const json& radius = at(j, "radius", name, "");
  for (size_t i = 0; i + 1 < std::size(kClassNames); ++i) s.radius[i] = number(radius, kClassNames[i], name, "radius.");
  const json& parts = at(j, "parts", name, "");
  if (!parts.is_array()) fail(name, "key 'parts' must be an array of [text, class] pairs");
  for (const json& p : parts) {
    if (!p.is_array() || p.size() != 2 || !p[0].is_string() || !p[1].is_string())
      fail(name, "key 'parts' must be an array of [text, class] pairs");
    s.parts.emplace_back(p[0].get<std::string>(), class_by_name(p[1].get<std::string>(), name));
  }
  const json& color = at(j, "color", name, "");
  s.body = triple(color, "body", name, "color.");
  s.hands = triple(color, "hands", name, "color.");
  s.head = triple(color, "head", name, "color.");
  s.floor_light = triple(color, "floor_light", name, "color.");
  s.floor_dark = triple(color, "floor_dark", name, "color.");
  s.background = triple(color, "background", name, "color.");
  s.shadow = number(color, "shadow", name, "color.");
  s.floor_tile = number(j, "floor_tile", name);
  if (!(s.floor_tile > 0)) fail(name, "key 'floor_tile' must be positive");
  const json& light = at(j, "light", name, "");
  s.light_direction = normalize(triple(light, "direction", name, "light."));
  if (!(s.light_direction.y < -1e-3f)) fail(name, "key 'light.direction' must point down (negative Y)");
  s.ambient = number(light, "ambient", name, "light.");
  s.diffuse = number(light, "diffuse", name, "light.");
  s.specular = number(light, "specular", name, "light.");
  s.shininess = number(light, "shininess", name, "light.");
  const json& camera = at(j, "camera", name, "");
  s.fov_deg = number(camera, "fov_deg", name, "camera.");
  s.elevation_deg = number(camera, "elevation_deg", name, "camera.");
  s.azimuth_deg = number(camera, "azimuth_deg", name, "camera.");
  s.margin = number(camera, "margin", name, "camera.");
  if (!(s.fov_deg > 1 && s.fov_deg < 170)) fail(name, "key 'camera.fov_deg' must be in (1, 170)");
  if (!(s.margin > 0)) fail(name, "key 'camera.margin' must be positive");
  return s;
}

const BodyStyle& BodyStyle::builtin() {
  static const BodyStyle style = parse(body_style_json(), "web/src/body_style.json");
  return style;
}

}  // namespace llanim::render
