// The `render:` section of a config (configs/default.yaml) read once into a RenderRequest's
// defaults; the command line overrides what it names.
#pragma once

#include "core/config/config.h"
#include "core/render/render_video.h"

namespace llanim::render {

// Width, height, crf, preset, audio bit rate, ffmpeg and threads of `request` from the config;
// Error naming the key for a value out of range.
void apply_render_config(const config::Config& cfg, RenderRequest& request);

}  // namespace llanim::render
