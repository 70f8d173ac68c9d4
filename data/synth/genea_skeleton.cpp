// GENEA 2023 skeleton table (see genea_skeleton.h). The table lists every node in BVH file
// order: name, parent name, offset in cm (rounded to 0.1 cm); `true` marks an end site.
#include "data/synth/genea_skeleton.h"

#include <string>
#include <unordered_map>

#include "core/util/error.h"

namespace llanim::data::synth {
namespace {

struct Node {
  const char* name;
  const char* parent;
  double offset[3];
  bool end_site = false;
};

// Depth-first order of the real header (a parent always precedes its children).
const Node kNodes[] = {
    {"body_world", "", {0.0, 0.0, 0.0}},
    {"b_root", "body_world", {0.0, 91.6, 0.0}},
    {"b_spine0", "b_root", {0.0, 2.5, -2.9}},
    {"b_spine1", "b_spine0", {0.0, 10.9, 2.2}},
    {"b_spine2", "b_spine1", {0.0, 10.4, -4.3}},
    {"b_spine3", "b_spine2", {0.0, 18.4, -1.8}},
    {"b_neck0", "b_spine3", {0.0, 12.8, 3.3}},
    {"b_head", "b_neck0", {0.0, 6.3, 3.2}},
    {"b_head_null", "b_head", {0.0, 19.9, 4.1}},
    {"b_head_null_End", "b_head_null", {0.0, 0.0, 0.0}, true},
    {"b_l_eye", "b_head", {3.4, 7.0, 8.6}},
    {"b_l_eye_End", "b_l_eye", {0.0, -0.2, 1.7}, true},
    {"b_r_eye", "b_head", {-3.3, 7.0, 8.7}},
    {"b_r_eye_End", "b_r_eye", {0.0, -0.2, 1.7}, true},
    {"b_jaw", "b_head", {0.0, 5.0, 2.3}},
    {"b_jaw_null", "b_jaw", {0.0, -8.9, 6.1}},
    {"b_jaw_null_End", "b_jaw_null", {0.0, 0.0, 0.0}, true},
    {"b_teeth", "b_jaw", {0.1, -6.1, 2.9}},
    {"b_teeth_End", "b_teeth", {0.0, 0.0, 0.0}, true},
    {"b_tongue0", "b_jaw", {0.1, -6.1, 2.9}},
    {"b_tongue1", "b_tongue0", {0.0, -0.1, -1.7}},
    {"b_tongue2", "b_tongue1", {0.0, 0.8, 2.5}},
    {"b_tongue3", "b_tongue2", {0.0, -0.5, 2.1}},
    {"b_tongue4", "b_tongue3", {0.0, -0.2, 0.5}},
    {"b_l_tongue4_1", "b_tongue4", {0.2, -0.1, 0.0}},
    {"b_l_tongue4_1_End", "b_l_tongue4_1", {0.2, -0.1, 0.0}, true},
    {"b_r_tongue4_1", "b_tongue4", {-0.2, -0.1, 0.0}},
    {"b_r_tongue4_1_End", "b_r_tongue4_1", {-0.2, -0.1, 0.0}, true},
    {"b_l_tongue3_1", "b_tongue3", {0.2, -0.1, 0.0}},
    {"b_l_tongue3_1_End", "b_l_tongue3_1", {0.4, -0.1, 0.0}, true},
    {"b_r_tongue3_1", "b_tongue3", {-0.2, -0.1, 0.0}},
    {"b_r_tongue3_1_End", "b_r_tongue3_1", {-0.4, -0.1, 0.0}, true},
    {"b_l_tongue2_1", "b_tongue2", {0.2, -0.1, 0.0}},
    {"b_l_tongue2_1_End", "b_l_tongue2_1", {0.6, -0.1, 0.0}, true},
    {"b_r_tongue2_1", "b_tongue2", {-0.2, -0.1, 0.0}},
    {"b_r_tongue2_1_End", "b_r_tongue2_1", {-0.6, -0.1, 0.0}, true},
    {"b_r_tongue1_1", "b_tongue1", {-0.2, -0.1, 0.0}},
    {"b_r_tongue1_1_End", "b_r_tongue1_1", {-0.8, -0.1, 0.0}, true},
    {"b_l_tongue1_1", "b_tongue1", {0.2, -0.1, 0.0}},
    {"b_l_tongue1_1_End", "b_l_tongue1_1", {0.8, -0.1, 0.0}, true},
    {"b_r_shoulder", "b_spine3", {-2.8, 7.2, 9.1}},
    {"p_r_scap", "b_r_shoulder", {-16.1, -1.0, -5.1}},
    {"b_r_arm", "p_r_scap", {-0.4, -4.1, -0.5}},
    {"b_r_arm_twist", "b_r_arm", {0.0, 0.0, 0.0}},
    {"b_r_forearm", "b_r_arm_twist", {-25.6, -0.7, -0.7}},
    {"b_r_wrist_twist", "b_r_forearm", {-24.8, -0.7, -0.7}},
    {"b_r_wrist", "b_r_wrist_twist", {-2.0, -0.3, 1.9}},
    {"b_r_index1", "b_r_wrist", {-9.0, -0.5, 2.3}},
    {"b_r_index2", "b_r_index1", {-4.5, 0.0, 0.0}},
    {"b_r_index3", "b_r_index2", {-2.6, 0.0, 0.0}},
    {"b_r_index3_End", "b_r_index3", {-1.3, 0.0, 0.0}, true},
    {"b_r_ring1", "b_r_wrist", {-8.0, -0.3, -2.1}},
    {"b_r_ring2", "b_r_ring1", {-4.5, 0.0, 0.0}},
    {"b_r_ring3", "b_r_ring2", {-3.0, 0.0, 0.0}},
    {"b_r_ring3_End", "b_r_ring3", {-1.3, 0.0, 0.0}, true},
    {"b_r_middle1", "b_r_wrist", {-8.7, 0.0, 0.0}},
    {"b_r_middle2", "b_r_middle1", {-5.1, 0.0, 0.0}},
    {"b_r_middle3", "b_r_middle2", {-3.1, 0.0, 0.0}},
    {"b_r_middle3_End", "b_r_middle3", {-1.4, 0.0, 0.0}, true},
    {"b_r_pinky1", "b_r_wrist", {-7.1, -1.1, -4.0}},
    {"b_r_pinky2", "b_r_pinky1", {-3.4, 0.0, 0.0}},
    {"b_r_pinky3", "b_r_pinky2", {-2.1, 0.0, 0.0}},
    {"b_r_pinky3_End", "b_r_pinky3", {-1.3, 0.0, 0.0}, true},
    {"b_r_thumb0", "b_r_wrist", {-1.0, -0.4, 0.8}},
    {"b_r_thumb1", "b_r_thumb0", {-1.0, -2.1, 1.7}},
    {"b_r_thumb2", "b_r_thumb1", {-4.2, -0.7, 1.5}},
    {"b_r_thumb3", "b_r_thumb2", {-3.8, -0.1, 0.2}},
    {"b_r_thumb3_End", "b_r_thumb3", {-1.9, 0.0, 0.1}, true},
    {"b_l_shoulder", "b_spine3", {2.8, 7.2, 9.1}},
    {"p_l_delt", "b_l_shoulder", {14.8, 0.1, -4.1}},
    {"p_l_delt_End", "p_l_delt", {0.0, 0.0, 0.0}, true},
    {"p_l_scap", "b_l_shoulder", {16.1, -1.0, -5.1}},
    {"b_l_arm", "p_l_scap", {0.3, -4.2, -0.5}},
    {"b_l_arm_twist", "b_l_arm", {0.0, 0.0, 0.0}},
    {"b_l_forearm", "b_l_arm_twist", {25.6, -0.6, -0.7}},
    {"b_l_wrist_twist", "b_l_forearm", {24.8, -0.6, -0.7}},
    {"b_l_wrist", "b_l_wrist_twist", {2.1, 0.1, 1.8}},
    {"b_l_thumb0", "b_l_wrist", {1.0, -0.4, 0.8}},
    {"b_l_thumb1", "b_l_thumb0", {1.0, -2.2, 1.7}},
    {"b_l_thumb2", "b_l_thumb1", {4.2, -0.8, 1.5}},
    {"b_l_thumb3", "b_l_thumb2", {3.8, -0.2, 0.2}},
    {"b_l_thumb3_End", "b_l_thumb3", {1.9, -0.1, 0.1}, true},
    {"b_l_index1", "b_l_wrist", {8.9, -0.7, 2.3}},
    {"b_l_index2", "b_l_index1", {4.5, -0.1, 0.0}},
    {"b_l_index3", "b_l_index2", {2.6, -0.1, 0.0}},
    {"b_l_index3_End", "b_l_index3", {1.2, 0.0, 0.0}, true},
    {"b_l_middle1", "b_l_wrist", {8.7, -0.2, 0.1}},
    {"b_l_middle2", "b_l_middle1", {5.1, -0.2, 0.0}},
    {"b_l_middle3", "b_l_middle2", {3.1, -0.1, 0.0}},
    {"b_l_middle3_End", "b_l_middle3", {1.4, 0.0, 0.0}, true},
    {"b_l_ring1", "b_l_wrist", {8.0, -0.6, -2.1}},
    {"b_l_ring2", "b_l_ring1", {4.5, -0.1, 0.0}},
    {"b_l_ring3", "b_l_ring2", {3.0, -0.1, 0.0}},
    {"b_l_ring3_End", "b_l_ring3", {1.3, 0.0, 0.0}, true},
    {"b_l_pinky1", "b_l_wrist", {7.0, -1.3, -4.0}},
    {"b_l_pinky2", "b_l_pinky1", {3.4, -0.1, 0.0}},
    {"b_l_pinky3", "b_l_pinky2", {2.1, -0.1, 0.0}},
    {"b_l_pinky3_End", "b_l_pinky3", {1.3, 0.0, 0.0}, true},
    {"p_navel", "b_spine2", {0.0, -11.9, 1.8}},
    {"p_navel_End", "p_navel", {0.0, 0.0, 0.0}, true},
    {"b_r_upleg", "b_root", {-8.7, -7.2, -1.3}},
    {"b_r_leg", "b_r_upleg", {0.0, -37.3, 0.3}},
    {"b_r_foot_twist", "b_r_leg", {0.0, -39.9, -3.2}},
    {"b_r_foot", "b_r_foot_twist", {0.0, 0.0, 0.0}},
    {"b_r_foot_End", "b_r_foot", {0.1, -6.5, 16.9}, true},
    {"b_l_upleg", "b_root", {8.7, -7.2, -1.3}},
    {"b_l_leg", "b_l_upleg", {0.0, -37.3, 0.3}},
    {"b_l_foot_twist", "b_l_leg", {0.0, -39.9, -3.2}},
    {"b_l_foot", "b_l_foot_twist", {0.0, 0.0, 0.0}},
    {"b_l_foot_End", "b_l_foot", {0.0, -6.1, 15.9}, true},
};

}  // namespace

motion::Skeleton genea2023_skeleton() {
  using motion::Channel;
  motion::Skeleton sk;
  std::unordered_map<std::string, int> index;
  int channel = 0;
  for (const Node& n : kNodes) {
    motion::Joint j;
    j.name = n.name;
    if (*n.parent) {
      const auto it = index.find(n.parent);
      // The table is static: a missing parent is a defect of this file, caught by its tests.
      if (it == index.end()) throw Error(std::string("genea2023_skeleton: bad parent of ") + n.name);
      j.parent = it->second;
    }
    j.offset = {n.offset[0], n.offset[1], n.offset[2]};
    j.end_site = n.end_site;
    if (!n.end_site) {
      if (j.parent < 0)
        j.channels = {Channel::Xposition, Channel::Yposition, Channel::Zposition};
      j.channels.insert(j.channels.end(), {Channel::Zrotation, Channel::Xrotation, Channel::Yrotation});
    }
    j.first_channel = channel;
    channel += static_cast<int>(j.channels.size());
    index.emplace(j.name, sk.num_joints());
    sk.joints.push_back(std::move(j));
  }
  sk.num_channels = channel;
  return sk;
}

}  // namespace llanim::data::synth
