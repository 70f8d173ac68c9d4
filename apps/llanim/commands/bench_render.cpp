// `llanim bench render`: speed of `llanim render` (core/render/render_video.h) on a 30 s clip of
// random smooth motion on the real GENEA 2023 skeleton (the built-in copy when the assets are
// absent), with a WAV and word captions, at 640x480: seconds, the multiple of real time (target:
// at least 2x on two cores, encoding included) and the split between rendering and encoding.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <random>

#include "apps/llanim/commands/bench.h"
#include "core/audio/audio_io.h"
#include "core/motion/bvh.h"
#include "core/render/render_options.h"
#include "core/render/render_video.h"
#include "core/util/cpu_load.h"
#include "data/synth/genea_skeleton.h"
#include "data/synth/random_motion.h"

namespace llanim::cli::bench {
namespace {

namespace fs = std::filesystem;
constexpr double kTargetSpeed = 2.0;

struct RenderBenchArgs {
  ConfigOptions config;
  double seconds = 30.0;
  int64_t width = 640, height = 480;
  int contend = 0;
  std::string keep;
};

// A voiced tone with a syllable rhythm: something for the AAC encoder to encode.
std::vector<float> soundtrack(double seconds, int rate) {
  std::vector<float> x(static_cast<size_t>(seconds * rate));
  for (size_t i = 0; i < x.size(); ++i) {
    const double t = static_cast<double>(i) / rate;
    const double syllable = std::max(0.0, std::sin(2 * M_PI * 3.7 * t));
    x[i] = static_cast<float>(0.2 * syllable * (std::sin(2 * M_PI * 160 * t) + 0.4 * std::sin(2 * M_PI * 320 * t)));
  }
  return x;
}

// Words of 0.3 s with 0.1 s pauses, so that a caption line is on screen most of the time.
std::vector<render::Caption> words(double seconds) {
  static const char* const kWords[] = {"so", "the", "model", "moves", "its", "hands", "with", "the", "speech", "rhythm"};
  std::vector<render::Caption> v;
  for (int i = 0; 0.4 * i + 0.3 < seconds; ++i) v.push_back({0.4 * i, 0.4 * i + 0.3, kWords[i % 10]});
  return v;
}

void print_run(const char* what, const render::RenderReport& r) {
  const double frames = static_cast<double>(r.frames);
  std::printf("%-10s %6.2f s for %.1f s of video = %5.2fx real time (target %.0fx: %s)\n", what, r.seconds,
              r.seconds_video, r.seconds_video / r.seconds, kTargetSpeed,
              r.seconds_video / r.seconds >= kTargetSpeed ? "met" : "NOT met");
  std::printf("%-10s render %.2f thread-s (%.1f ms/frame), handing to / waiting for ffmpeg %.2f s\n", "", r.seconds_render,
              1e3 * r.seconds_render / frames, r.seconds_encode_wait);
  std::printf("%-10s CPU: render %.2f s (%.1f ms/frame), ffmpeg %.2f s (%.1f ms/frame); on %d idle core(s) that is "
              "%.1fx real time\n", "", r.cpu_render, 1e3 * r.cpu_render / frames, r.cpu_encode, 1e3 * r.cpu_encode / frames,
              sysinfo::usable_cores(), r.seconds_video * sysinfo::usable_cores() / (r.cpu_render + r.cpu_encode));
}

BenchRegistrar reg("render", "`llanim render` speed: a 30 s clip at 640x480 with audio (x real time, target 2x)",
                   [](CLI::App& sub) {
  auto a = std::make_shared<RenderBenchArgs>();
  sub.add_option("--seconds", a->seconds, "length of the clip")->check(CLI::PositiveNumber);
  sub.add_option("--width", a->width, "frame width");
  sub.add_option("--height", a->height, "frame height");
  sub.add_option("--contend", a->contend, "then render again next to K busy processes");
  sub.add_option("--keep", a->keep, "keep the video at this path (to look at it)");
  add_config_options(sub, a->config);
  sub.callback([a] {
    auto cfg = a->config.resolve();
    cfg.set_int("render.width", a->width);
    cfg.set_int("render.height", a->height);
    render::RenderRequest req;
    render::apply_render_config(cfg, req);
    const fs::path header = find_asset("genea2023/skeleton_header.bvh");
    const motion::Skeleton skeleton = header.empty() ? data::synth::genea2023_skeleton() : motion::read_bvh_skeleton(header);
    const ScratchDir scratch("render");
    const fs::path& dir = scratch.path();
    data::synth::RandomMotionOptions o;
    o.position_offset_width = 10.0;
    o.rotation_offset_width = 16.0;
    o.bands = {{/*rotation_amplitude=*/12.0, /*position_amplitude=*/4.0, /*min_hz=*/0.1, /*max_hz=*/0.7},
               {/*rotation_amplitude=*/4.0, /*position_amplitude=*/1.0, /*min_hz=*/0.8, /*max_hz=*/2.5}};
    const int64_t frames = static_cast<int64_t>(std::llround(a->seconds * 30.0));
    motion::write_bvh(dir / "clip.bvh", data::synth::random_smooth_motion(skeleton, frames, 1, o));
    audio::write_audio(dir / "clip.wav", soundtrack(static_cast<double>(frames) / 30.0, 44100), 1, 44100);
    req.figures = {{dir / "clip.bvh", "random motion"}};
    req.wav = dir / "clip.wav";
    req.captions = words(a->seconds);
    req.out = a->keep.empty() ? dir / "clip.mp4" : fs::path(a->keep);
    std::printf("clip       %.1f s, %lld frames at 30 fps on the %s skeleton (%d joints), %dx%d, WAV + captions\n",
                a->seconds, static_cast<long long>(frames), header.empty() ? "built-in GENEA 2023" : "real GENEA 2023",
                skeleton.num_joints(), req.width, req.height);
    std::printf("encoder    libx264 preset %s crf %d, AAC %d kbit/s; %d render thread(s) on %d usable core(s)\n",
                req.preset.c_str(), req.crf, req.audio_kbps, req.threads > 0 ? req.threads : sysinfo::usable_cores(),
                sysinfo::usable_cores());
    const render::RenderReport idle = render::render_video(req);
    print_run("idle", idle);
    if (a->contend > 0) {
      BusyProcesses busy(a->contend);
      const render::RenderReport r = render::render_video(req);
      char what[32];
      std::snprintf(what, sizeof what, "contend %d", a->contend);
      print_run(what, r);
      std::printf("contended  %.0f%% of the idle speed next to %d busy process(es)\n",
                  100.0 * idle.seconds / r.seconds, a->contend);
    }
  });
});

}  // namespace
}  // namespace llanim::cli::bench
