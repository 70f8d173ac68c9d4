// `llanim bench prepare`: speed of the prepare chain (BVH parse, forward kinematics, pose vector)
// on a one-minute GENEA-sized clip, against the Python reference chain (pymo parsing and
// position parameterisation) at about 14 frames/s on this machine (docs/performance.md).
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <unistd.h>

#include "apps/llanim/commands/bench.h"
#include "core/motion/bvh.h"
#include "core/motion/forward_kinematics.h"
#include "core/motion/pose.h"
#include "core/util/error.h"
#include "core/util/median.h"
#include "data/synth/genea_skeleton.h"
#include "data/synth/random_motion.h"

namespace llanim::cli::bench {
namespace {

namespace fs = std::filesystem;
constexpr double kPythonFramesPerSecond = 14.0;  // docs/performance.md: official GENEA FGD chain in Python

// Smooth random motion: every channel a sinusoid around a random offset; rotations within about
// +-40 degrees, the root wandering a few tens of cm at a level height.
motion::BvhMotion random_motion(const motion::Skeleton& skeleton, int64_t frames, uint32_t seed) {
  data::synth::RandomMotionOptions o;
  o.bands = {{/*rotation_amplitude=*/25.0, /*position_amplitude=*/15.0, /*min_hz=*/0.1, /*max_hz=*/1.5}};
  o.level_height = true;
  return data::synth::random_smooth_motion(skeleton, frames, seed, o);
}

BenchRegistrar reg("prepare", "BVH parse + forward kinematics + pose vectors of a one-minute GENEA clip", [](CLI::App& sub) {
  auto frames = std::make_shared<int64_t>(1800);
  auto repeats = std::make_shared<int>(5);
  auto header = std::make_shared<std::string>();
  sub.add_option("--frames", *frames, "frames of the generated clip (1800 = one minute at 30 fps)")->check(CLI::PositiveNumber);
  sub.add_option("--repeats", *repeats, "timed repeats (the median is reported)")->check(CLI::PositiveNumber);
  sub.add_option("--header", *header, "BVH file whose skeleton to use (default: the GENEA header from the assets)");
  sub.callback([frames, repeats, header] {
    const fs::path header_path = header->empty() ? find_asset("genea2023/skeleton_header.bvh") : fs::path(*header);
    const motion::Skeleton skeleton =
        header_path.empty() ? data::synth::genea2023_skeleton() : motion::read_bvh_skeleton(header_path);
    const std::string source = header_path.empty() ? "built-in GENEA 2023 skeleton (assets not found)" : header_path.string();

    const ScratchDir scratch("prepare");
    const fs::path& dir = scratch.path();
    const fs::path clip = dir / "clip.bvh";
    motion::write_bvh(clip, random_motion(skeleton, *frames, 1));
    const auto bytes = fs::file_size(clip);

    using clock = std::chrono::steady_clock;
    const auto secs = [](clock::time_point a, clock::time_point b) { return std::chrono::duration<double>(b - a).count(); };
    std::vector<double> t_parse, t_fk, t_pose, t_total;
    int64_t joints = 0, dim = 0;
    for (int r = 0; r < *repeats + 1; ++r) {  // the first run warms caches and is not counted
      const auto a = clock::now();
      const motion::BvhMotion m = motion::read_bvh(clip);
      const auto b = clock::now();
      const torch::Tensor pos = motion::world_positions(m);
      const auto c = clock::now();
      const torch::Tensor pose = motion::bvh_to_pose(m);
      const auto d = clock::now();
      joints = pos.size(1);
      dim = pose.size(1);
      if (r == 0) continue;
      t_parse.push_back(secs(a, b));
      t_fk.push_back(secs(b, c));
      t_pose.push_back(secs(c, d));
      t_total.push_back(secs(a, d));
    }

    const double n = static_cast<double>(*frames);
    const double total = median(t_total);
    std::printf("skeleton     %s: %d joints (%zu with rotations), %d channels\n", source.c_str(),
                skeleton.num_joints(), skeleton.rotation_joints().size(), skeleton.num_channels);
    std::printf("clip         %lld frames, %.1f MB of BVH text; positions (F, %lld, 3), pose (F, %lld)\n",
                static_cast<long long>(*frames), static_cast<double>(bytes) / 1e6, static_cast<long long>(joints),
                static_cast<long long>(dim));
    std::printf("threads      %d; median of %d repeats\n", torch::get_num_threads(), *repeats);
    std::printf("parse        %8.1f ms  %10.0f frames/s\n", 1e3 * median(t_parse), n / median(t_parse));
    std::printf("kinematics   %8.1f ms  %10.0f frames/s\n", 1e3 * median(t_fk), n / median(t_fk));
    std::printf("pose vector  %8.1f ms  %10.0f frames/s\n", 1e3 * median(t_pose), n / median(t_pose));
    std::printf("total        %8.1f ms  %10.0f frames/s  = %.0fx the Python reference (%.0f frames/s; target 1000x)\n",
                1e3 * total, n / total, n / total / kPythonFramesPerSecond, kPythonFramesPerSecond);
  });
});

}  // namespace
}  // namespace llanim::cli::bench
