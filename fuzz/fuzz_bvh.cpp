// Fuzz target: the BVH reader (core/motion/bvh.h), then forward kinematics of what it accepts.
#include "core/motion/bvh.h"
#include "core/motion/forward_kinematics.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  llanim::fuzz::expect_only_llanim_errors([&] {
    const auto m = llanim::motion::parse_bvh(std::string(reinterpret_cast<const char*>(data), size), "fuzz.bvh");
    if (m.num_frames <= 64) llanim::motion::world_positions(m);
  });
  return 0;
}
