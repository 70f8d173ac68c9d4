// The MP4 files of a user study run on another platform (`llanim study-page --videos`,
// docs/study.md "Videos for a study elsewhere"), rendered with core/render (the same shaded body
// as the report's players):
//   pairwise: for every clip, every pair of systems side by side on the clip's speech,
//             `videos/<clip>_pair<NN>.mp4`, the pairs' order and each pair's sides drawn from `seed`;
//   rating:   for every clip, every system alone, `videos/<clip>_<NN>.mp4` in an order drawn from `seed`.
// The files carry no labels (blind) and their names say nothing of the systems:
// `videos/key.csv` does (pairwise `video,clip,left,right`; rating `video,clip,system`).
// The same clips, systems and seed give the same assignment on every machine.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "core/render/render_video.h"
#include "eval/report/site.h"

namespace llanim::eval::report {

struct StudyVideoOptions {
  bool pairwise = true;
  int width = 640, height = 480;   // of one figure's view; a pair's video is twice as wide
  uint64_t seed = 1;
  render::RenderRequest render;    // the encoding settings (render.*: crf, preset, ffmpeg, ...)
};

struct StudyVideosResult {
  int64_t videos = 0;
  double seconds_video = 0;
};

// Writes <site>/videos/. Every clip needs its WAV (participants judge motion against speech).
StudyVideosResult write_study_videos(const fs::path& site, const std::vector<Clip>& clips,
                                     const std::vector<std::string>& systems, const StudyVideoOptions& options,
                                     const std::function<void(const std::string&)>& info = {});

}  // namespace llanim::eval::report
