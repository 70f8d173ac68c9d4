// render_video: the BVH files read and posed once (forward kinematics in torch, then plain float
// arrays), the camera framed over every figure and frame, and the frames rendered on a thread pool
// while ffmpeg encodes them (docs/render.md).
#include "core/render/render_video.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <memory>

#include "core/audio/audio_io.h"
#include "core/motion/bvh.h"
#include "core/motion/forward_kinematics.h"
#include "core/render/body_model.h"
#include "core/render/frame_pipeline.h"
#include "core/render/overlay.h"
#include "core/render/rasterizer.h"
#include "core/render/video_writer.h"
#include "core/util/cpu_load.h"
#include "core/util/error.h"
#include "core/util/fs.h"

namespace llanim::render {

namespace {

using Clock = std::chrono::steady_clock;

// One figure's motion as world positions, ready for the per-pixel work.
struct PosedFigure {
  BodyModel body;
  int64_t frames = 0;
  int joints = 0;
  double frame_time = 0;
  std::vector<float> positions;  // (frames, joints, 3)
  Bounds bounds;

  const float* frame(int64_t f) const {
    const int64_t held = std::min(f, frames - 1);  // a shorter figure holds its last pose
    return positions.data() + static_cast<size_t>(held) * joints * 3;
  }
};

PosedFigure pose_figure(const fs::path& bvh, const BodyStyle& style) {
  const motion::BvhMotion m = motion::read_bvh(bvh);
  if (m.num_frames < 1) fail(bvh, "no frames to render");
  const torch::Tensor world = motion::world_positions(m);  // (F, J, 3) float64
  motion::check_world_positions(world, bvh);
  PosedFigure p;
  p.body = BodyModel::build(m.skeleton, style);
  p.frames = m.num_frames;
  p.joints = m.skeleton.num_joints();
  p.frame_time = m.frame_time;
  const torch::Tensor w = world.to(torch::kFloat32).contiguous();
  p.positions.assign(w.data_ptr<float>(), w.data_ptr<float>() + w.numel());
  for (size_t i = 0; i + 2 < p.positions.size(); i += 3)
    p.bounds.add(Vec3{p.positions[i], p.positions[i + 1], p.positions[i + 2]});
  return p;
}

// ffmpeg's -framerate: an integer rate when the frame time is one (0.0333333 is 30), else decimals.
std::string rate_text(double fps) {
  const double r = std::round(fps);
  if (std::abs(fps - r) < 1e-4 * fps) return std::to_string(static_cast<int64_t>(r));
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6f", fps);
  return buf;
}

// SIGPIPE ignored while frames go down the pipe, so that a crashed ffmpeg is an error (EPIPE) to
// report rather than the end of this process.
class IgnoreSigpipe {
 public:
  IgnoreSigpipe() {
    struct sigaction ignore {};
    ignore.sa_handler = SIG_IGN;
    ::sigaction(SIGPIPE, &ignore, &saved_);
  }
  ~IgnoreSigpipe() { ::sigaction(SIGPIPE, &saved_, nullptr); }

 private:
  struct sigaction saved_ {};
};

void check_request(const RenderRequest& r) {
  if (r.figures.empty()) throw Error("render: no figure to draw (give a BVH file)");
  if (r.out.empty()) throw Error("render: no output file given");
  const int n = static_cast<int>(r.figures.size());
  if (r.width < 16 * n || r.height < 16 || r.width % 2 || r.height % 2 || r.width > 8192 || r.height > 8192)
    throw Error("render: the frame must be even-sized, at least 16 pixels per figure and at most 8192 (got " +
                std::to_string(r.width) + "x" + std::to_string(r.height) + ")");
  if (r.crf < 0 || r.crf > 51) throw Error("render: crf must be in [0, 51]");
}

}  // namespace

std::string RenderReport::summary() const {
  char buf[384];
  std::snprintf(buf, sizeof buf,
                "%lld frames at %.3g fps (%.2f s video, %.2f s audio) in %.2f s = %.2fx real time "
                "(render %.2f thread-s, waiting on ffmpeg %.2f s; CPU: render %.2f s, ffmpeg %.2f s)",
                static_cast<long long>(frames), fps, seconds_video, seconds_audio, seconds,
                seconds > 0 ? seconds_video / seconds : 0.0, seconds_render, seconds_encode_wait, cpu_render, cpu_encode);
  return buf;
}

RenderReport render_video(const RenderRequest& request) {
  const auto t0 = Clock::now();
  check_request(request);
  const BodyStyle& style = BodyStyle::builtin();
  std::vector<PosedFigure> figures;
  for (const Figure& f : request.figures) {
    figures.push_back(pose_figure(f.bvh, style));
    const double a = figures.front().frame_time, b = figures.back().frame_time;
    if (std::abs(a - b) > 1e-6 * std::max(a, b))
      fail(f.bvh, "frame time " + std::to_string(b) + " s differs from " + request.figures.front().bvh.string() +
                      "'s " + std::to_string(a) + " s: figures side by side need one frame rate");
  }
  RenderReport report;
  report.fps = 1.0 / figures.front().frame_time;
  for (const auto& f : figures) report.frames = std::max(report.frames, f.frames);
  if (!request.wav.empty()) {
    report.seconds_audio = audio::read_audio_info(request.wav).seconds();
    // A longer soundtrack holds the last pose until it ends (to the nearest frame).
    report.frames = std::max(report.frames, static_cast<int64_t>(std::llround(report.seconds_audio * report.fps)));
  }
  report.seconds_video = static_cast<double>(report.frames) / report.fps;

  // One framing for all figures, so that their sizes compare; the floor under the lowest joint.
  Bounds box;
  float height = 0;
  for (const auto& f : figures) box.add(f.bounds), height = std::max(height, f.body.height);
  if (!(height > 0)) height = std::max(1e-3f, box.hi.y - box.lo.y);
  const int n = static_cast<int>(figures.size());
  const OverlayLayout layout = [&] {
    OverlayLayout l = overlay_layout(request.width, request.height, n);
    l.caption_row = !request.captions.empty();
    return l;
  }();
  const Camera camera = Camera::frame(box, style, layout.viewport_width, request.height);
  const ViewRenderer view(camera, style, box.lo.y, style.floor_tile * height);
  const float softness = 0.006f * height;
  std::vector<std::string> labels;
  for (const Figure& f : request.figures) labels.push_back(request.blind ? "" : f.label);
  const size_t max_chars = static_cast<size_t>(std::max(8, (request.width - 8 * layout.scale) / (kGlyphAdvance * layout.scale)));

  const int threads = request.threads > 0 ? request.threads : std::max(1, sysinfo::usable_cores());
  std::vector<ViewScratch> scratch(static_cast<size_t>(threads));
  const size_t frame_bytes = static_cast<size_t>(request.width) * request.height * 3;
  const auto render_frame = [&](int64_t f, uint8_t* rgb, int worker) {
    ViewScratch& s = scratch[static_cast<size_t>(worker)];
    const int stride = request.width * 3;
    if (layout.left > 0 || layout.viewport_width * n < request.width) {  // columns no viewport covers
      const uint8_t bg[3] = {linear_to_srgb(style.background.x), linear_to_srgb(style.background.y),
                             linear_to_srgb(style.background.z)};
      for (size_t i = 0; i < frame_bytes; i += 3) std::copy(bg, bg + 3, rgb + i);
    }
    for (int i = 0; i < n; ++i) {
      figures[static_cast<size_t>(i)].body.pose(figures[static_cast<size_t>(i)].frame(f), s.posed);
      view.render(s.posed, softness, s, rgb + 3 * (layout.left + i * layout.viewport_width), stride);
    }
    Image image{rgb, request.width, request.height};
    draw_overlays(image, layout, labels, caption_at(request.captions, static_cast<double>(f) / report.fps, max_chars));
  };

  VideoFormat format;
  format.ffmpeg = request.ffmpeg;
  format.width = request.width;
  format.height = request.height;
  format.fps = rate_text(report.fps);
  format.wav = request.wav;
  format.crf = request.crf;
  format.preset = request.preset;
  format.audio_kbps = request.audio_kbps;
  fs_util::produce_atomic(request.out, [&](const fs::path& tmp) {
    IgnoreSigpipe quiet;
    VideoWriter writer(format, tmp, request.out);
    const PipelineTimes times = run_frame_pipeline(report.frames, threads, frame_bytes, render_frame,
                                                   [&](int64_t, const uint8_t* rgb) { writer.write_frame(rgb); });
    const auto tf = Clock::now();
    writer.finish();
    report.seconds_render = times.render;
    report.cpu_render = times.render_cpu;
    report.cpu_encode = writer.cpu_seconds();
    report.seconds_encode_wait = times.consume + std::chrono::duration<double>(Clock::now() - tf).count();
  });
  report.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return report;
}

}  // namespace llanim::render
