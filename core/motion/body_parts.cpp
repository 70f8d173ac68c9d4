// Body parts by joint name (body_parts.h).
#include "core/motion/body_parts.h"

#include <algorithm>
#include <cctype>

namespace llanim::motion {

const std::vector<std::string>& body_parts() {
  static const std::vector<std::string> parts = {"head", "face", "torso", "arms", "hands", "legs"};
  return parts;
}

namespace {

bool has(const std::string& s, const char* part) { return s.find(part) != std::string::npos; }
bool ends_with(const std::string& s, const std::string& tail) {
  return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

}  // namespace

std::string body_part(const std::string& joint_name) {
  std::string n = joint_name;
  std::transform(n.begin(), n.end(), n.begin(), [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  if (ends_with(n, "_end")) n.resize(n.size() - 4);
  // Hands before arms: "b_r_wrist_twist" is a wrist, "b_r_arm_twist" an arm.
  for (const char* k : {"wrist", "thumb", "index", "middle", "ring", "pinky"})
    if (has(n, k)) return "hands";
  for (const char* k : {"upleg", "foot", "toe"})
    if (has(n, k)) return "legs";
  if (ends_with(n, "_leg")) return "legs";
  for (const char* k : {"shoulder", "scap", "delt", "forearm"})
    if (has(n, k)) return "arms";
  if (ends_with(n, "_arm") || ends_with(n, "_arm_twist")) return "arms";
  for (const char* k : {"jaw", "eye", "teeth", "tongue"})
    if (has(n, k)) return "face";
  for (const char* k : {"neck", "head"})
    if (has(n, k)) return "head";
  if (has(n, "spine") || has(n, "navel")) return "torso";
  return "";
}

}  // namespace llanim::motion
