// Skeleton queries (see skeleton.h): channel names, joint lookup with a "did you mean" hint,
// Euler orders, structural comparison and channel indexing.
#include "core/motion/skeleton.h"

#include <algorithm>
#include <cctype>
#include <cmath>

#include "core/util/error.h"

namespace llanim::motion {

const char* channel_name(Channel c) {
  switch (c) {
    case Channel::Xposition: return "Xposition";
    case Channel::Yposition: return "Yposition";
    case Channel::Zposition: return "Zposition";
    case Channel::Xrotation: return "Xrotation";
    case Channel::Yrotation: return "Yrotation";
    case Channel::Zrotation: return "Zrotation";
  }
  return "?";
}

bool is_rotation(Channel c) {
  return c == Channel::Xrotation || c == Channel::Yrotation || c == Channel::Zrotation;
}

namespace {

char axis_letter(Channel c) {
  switch (c) {
    case Channel::Xposition:
    case Channel::Xrotation: return 'X';
    case Channel::Yposition:
    case Channel::Yrotation: return 'Y';
    case Channel::Zposition:
    case Channel::Zrotation: return 'Z';
  }
  return '?';
}

// Case-insensitive Levenshtein distance, for suggesting a joint name after a typo.
size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> row(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    size_t diag = row[0];
    row[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t up = row[j];
      const bool same = std::tolower(static_cast<unsigned char>(a[i - 1])) ==
                        std::tolower(static_cast<unsigned char>(b[j - 1]));
      row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (same ? 0 : 1)});
      diag = up;
    }
  }
  return row[b.size()];
}

}  // namespace

std::vector<int> Skeleton::rotation_joints() const {
  std::vector<int> out;
  for (int j = 0; j < num_joints(); ++j) {
    const auto& ch = joints[j].channels;
    if (std::any_of(ch.begin(), ch.end(), is_rotation)) out.push_back(j);
  }
  return out;
}

int Skeleton::find(const std::string& name) const {
  for (int j = 0; j < num_joints(); ++j)
    if (joints[j].name == name) return j;
  return -1;
}

int Skeleton::require(const std::string& name) const {
  const int j = find(name);
  if (j >= 0) return j;
  std::string msg = "no joint '" + name + "' in the skeleton (" + std::to_string(num_joints()) +
                    " joints, end sites included)";
  // Suggest the closest name when it is plausibly a typo (at most a third of the letters off).
  size_t best = std::string::npos;
  int best_j = -1;
  for (int k = 0; k < num_joints(); ++k) {
    const size_t d = edit_distance(name, joints[k].name);
    if (d < best) best = d, best_j = k;
  }
  if (best_j >= 0 && best <= std::max<size_t>(2, name.size() / 3))
    msg += "; did you mean '" + joints[best_j].name + "'?";
  throw Error(msg);
}

std::string Skeleton::euler_order(int joint) const {
  if (joint < 0 || joint >= num_joints())
    throw Error("euler_order: joint index " + std::to_string(joint) + " out of range (" +
                std::to_string(num_joints()) + " joints)");
  const Joint& jt = joints[joint];
  std::string order;
  for (Channel c : jt.channels)
    if (is_rotation(c)) order += axis_letter(c);
  if (order.empty()) return order;
  const bool distinct = order.size() == 3 && order[0] != order[1] && order[0] != order[2] &&
                        order[1] != order[2];
  if (!distinct)
    throw Error("joint '" + jt.name + "' has rotation channels " + order +
                "; an Euler order needs exactly three distinct axes");
  return order;
}

bool Skeleton::same_as(const Skeleton& other, double offset_tol) const {
  if (num_joints() != other.num_joints() || num_channels != other.num_channels) return false;
  for (int j = 0; j < num_joints(); ++j) {
    const Joint& a = joints[j];
    const Joint& b = other.joints[j];
    if (a.name != b.name || a.parent != b.parent || a.end_site != b.end_site ||
        a.channels != b.channels)
      return false;
    for (int k = 0; k < 3; ++k)
      if (!(std::abs(a.offset[k] - b.offset[k]) <= offset_tol)) return false;
  }
  return true;
}

void Skeleton::index_channels() {
  int next = 0;
  for (Joint& j : joints) {
    j.first_channel = next;
    next += static_cast<int>(j.channels.size());
  }
  num_channels = next;
}

}  // namespace llanim::motion
