// `llanim render`: BVH motion (one figure, or several side by side) to an MP4 file (H.264 video,
// AAC audio from an optional WAV) through Debian's ffmpeg, rendered on the CPU without a GPU: a
// shaded body (lit capsules for the bones, a sphere for the head, thin capsules for the fingers),
// a floor with the body's shadow, a camera framed from the motion's bounds, optional word
// captions and figure labels. The look (radii, colours, light, camera) is web/src/body_style.json,
// which the report's three.js players read too, so the browser shows the same body as the video.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace llanim::render {

namespace fs = std::filesystem;

struct Caption {
  double start = 0, end = 0;  // seconds
  std::string text;
};

struct Figure {
  fs::path bvh;
  std::string label;  // drawn under the figure unless the request is blind ("" = none)
};

struct RenderRequest {
  std::vector<Figure> figures;   // one, or several side by side (same length is not required:
                                 // the video lasts as long as the longest; a shorter one holds its last pose)
  fs::path wav;                  // optional: the soundtrack (AAC); the video lasts as long as the motion,
                                 // or as the WAV when that is longer (the last pose held, to the nearest frame)
  std::vector<Caption> captions; // optional word captions, shown at the bottom while spoken
  int width = 640, height = 480; // the whole frame (figures share it side by side)
  bool blind = false;            // no labels; the caller writes the key (which label is where)
  int crf = 23;                  // x264 quality
  std::string preset = "veryfast";
  int threads = 0;               // rendering threads (0: usable cores)
  std::string ffmpeg = "ffmpeg"; // the ffmpeg executable: a name looked up on PATH, or a path
  int audio_kbps = 128;          // AAC bit rate
  fs::path out;                  // .mp4, written under a temporary name and renamed
};

struct RenderReport {
  int64_t frames = 0;
  double fps = 0, seconds_video = 0, seconds_audio = 0;
  // seconds: wall clock of the whole call; seconds_render: time spent rendering frames, summed
  // over the render threads; seconds_encode_wait: time the writer spent handing frames to ffmpeg
  // (blocked while it encodes) and waiting for it to finish.
  double seconds_render = 0, seconds_encode_wait = 0, seconds = 0;
  // CPU seconds of the rendering (all threads) and of ffmpeg: what the clip costs whatever else
  // runs on the machine.
  double cpu_render = 0, cpu_encode = 0;
  std::string summary() const;
};

// Errors (llanim::Error) name the file: an unreadable BVH, figures with different frame rates, a
// WAV that cannot be read, ffmpeg missing or failing (its last stderr line); nothing is left at
// `out` on failure.
RenderReport render_video(const RenderRequest& request);

}  // namespace llanim::render
