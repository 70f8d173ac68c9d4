// Body parts of a skeleton by joint name, for the per-part movement figures (`movement_by_part`
// in metrics.json, the sweep's tables, the fit check): docs/metrics.md "Movement by body part".
// The rule follows GENEA 2023's joint names (b_<side>_<bone>); a joint of another skeleton that
// matches none of them belongs to no part (it still counts in the overall `movement`):
//   head   b_neck*, b_head*                                           (head and neck: nods, shakes)
//   face   b_jaw*, b_*eye*, b_teeth, b_*tongue*                       (the jaw moves with speech)
//   torso  b_spine*, p_navel                                          (spine 0-3; not the root)
//   arms   *shoulder*, *scap*, *delt*, *_arm, *_arm_twist, *forearm*
//   hands  *wrist*, *thumb*, *index*, *middle*, *ring*, *pinky*       (wrist and fingers)
//   legs   *upleg*, *_leg, *foot*, *toe*
#pragma once

#include <string>
#include <vector>

namespace llanim::motion {

// The parts in report order: head, face, torso, arms, hands, legs.
const std::vector<std::string>& body_parts();

// The part of a joint (its BVH name; an end site "<parent>_End" belongs to its parent's part), or
// "" for none (the root, world nodes, unknown names).
std::string body_part(const std::string& joint_name);

}  // namespace llanim::motion
