// Motion helpers shared by the skeleton tests (test_pose.cpp, test_forward_kinematics.cpp):
// building joints of hand-made skeletons, and uniformly random channel values on them.
#pragma once

#include <array>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/motion/bvh.h"
#include "core/motion/skeleton.h"

namespace llanim::testing {

inline motion::Joint joint(const std::string& name, int parent, std::array<double, 3> offset,
                           std::vector<motion::Channel> channels) {
  motion::Joint j;
  j.name = name;
  j.parent = parent;
  j.offset = offset;
  j.channels = std::move(channels);
  j.end_site = j.channels.empty();
  return j;
}

// Every channel uniform in [-180, 180) (degrees or cm); with zero_non_root_positions the position
// channels of joints other than the root are 0. Seeded through torch::manual_seed.
inline motion::BvhMotion uniform_random_motion(const motion::Skeleton& s, int64_t frames, uint64_t seed,
                                               bool zero_non_root_positions = false) {
  torch::manual_seed(seed);
  motion::BvhMotion m;
  m.skeleton = s;
  m.num_frames = frames;
  auto v = (torch::rand({frames, s.num_channels}, torch::kFloat64) * 2 - 1) * 180;
  if (zero_non_root_positions)
    for (int j = 1; j < s.num_joints(); ++j)
      for (size_t n = 0; n < s.joints[j].channels.size(); ++n)
        if (!motion::is_rotation(s.joints[j].channels[n])) v.select(1, s.joints[j].first_channel + n).zero_();
  m.values.assign(v.data_ptr<double>(), v.data_ptr<double>() + v.numel());
  return m;
}

}  // namespace llanim::testing
