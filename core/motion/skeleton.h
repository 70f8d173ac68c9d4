// A BVH skeleton: joints in file (depth-first) order with parent links, offsets and channel
// lists, end sites included as channel-less joints. Torch-free; see forward_kinematics.h for
// the tensor side.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace llanim::motion {

enum class Channel { Xposition, Yposition, Zposition, Xrotation, Yrotation, Zrotation };

const char* channel_name(Channel c);       // "Xrotation"
bool is_rotation(Channel c);

struct Joint {
  std::string name;                 // end sites are named "<parent>_End" (pymo's convention)
  int parent = -1;                  // index into Skeleton::joints, -1 for the root
  std::array<double, 3> offset{};   // OFFSET, in file units (cm for GENEA)
  std::vector<Channel> channels;    // CHANNELS in file order; empty for end sites
  bool end_site = false;
  int first_channel = 0;            // index of this joint's first value in a frame line
};

struct Skeleton {
  std::vector<Joint> joints;        // file order: a parent always precedes its children
  int num_channels = 0;             // values per frame line (252 for GENEA 2023)

  int num_joints() const { return static_cast<int>(joints.size()); }
  // Joints that carry rotation channels, in file order: the joints of the pose vector
  // (83 for GENEA 2023). Indices into `joints`.
  std::vector<int> rotation_joints() const;
  // Index of the joint called `name`, or -1.
  int find(const std::string& name) const;
  // Index of `name`; throws llanim::Error listing the joint count when absent.
  int require(const std::string& name) const;
  // Euler order of a joint's rotation channels as axis letters in channel order, e.g. "ZXY".
  // Empty when the joint has no rotation channels; Error when it has other than 3.
  std::string euler_order(int joint) const;
  // Same hierarchy, names, offsets and channels (used to check that two files share a skeleton).
  bool same_as(const Skeleton& other, double offset_tol = 1e-6) const;
  // Recomputes first_channel and num_channels from the channel lists.
  void index_channels();
};

}  // namespace llanim::motion
