// Reading the `render:` config section (checked here, so that the message names the key).
#include "core/render/render_options.h"

#include "core/util/error.h"

namespace llanim::render {

namespace {

void check_frame_size(int64_t value, const std::string& what) {
  if (value < 16 || value > 8192 || value % 2 != 0)
    fail_config(what, "must be an even number of pixels in [16, 8192] (H.264 in yuv420p halves both sides)");
}

}  // namespace

void apply_render_config(const config::Config& cfg, RenderRequest& r) {
  const int64_t width = cfg.get_int("render.width"), height = cfg.get_int("render.height");
  check_frame_size(width, "render.width");
  check_frame_size(height, "render.height");
  r.width = static_cast<int>(width);
  r.height = static_cast<int>(height);
  const int64_t crf = cfg.get_int("render.crf");
  if (crf < 0 || crf > 51) fail_config("render.crf", "must be in [0, 51]");
  r.crf = static_cast<int>(crf);
  r.preset = cfg.get_string("render.preset");
  if (r.preset.empty() || r.preset.find_first_not_of("abcdefghijklmnopqrstuvwxyz") != std::string::npos)
    fail_config("render.preset", "must be an x264 preset name such as veryfast or medium");
  const int64_t kbps = cfg.get_int("render.audio_kbps");
  if (kbps < 8 || kbps > 512) fail_config("render.audio_kbps", "must be in [8, 512]");
  r.audio_kbps = static_cast<int>(kbps);
  r.ffmpeg = cfg.get_string("render.ffmpeg");
  if (r.ffmpeg.empty()) fail_config("render.ffmpeg", "must name the ffmpeg executable");
  const int64_t threads = cfg.get_int("render.threads");
  if (threads < 0 || threads > 256) fail_config("render.threads", "must be in [0, 256] (0: the usable cores)");
  r.threads = static_cast<int>(threads);
}

}  // namespace llanim::render
