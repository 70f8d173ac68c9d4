// `llanim study-page`: the user-study site whose CSV `llanim study` reads, and with `videos` the
// MP4 files a study run on another platform needs. The systems are the runs, and the ground truth
// unless study_page.include_natural is false.
// - pairwise (the paper's protocol, web/src/study.js): every pair of systems on every listed
//   clip, two bodies side by side on the same audio, sides and order randomised per participant,
//   the `study_page.question` with its five answers, attention checks;
// - rating (GENEA 2022/2023's human-likeness study, web/src/study_rating.js, docs/study.md): one
//   page per clip with every system as a stimulus, each with a 0-100 slider (HEMVIP), the order of
//   pages and stimuli randomised per participant, `study_page.rating.attention_checks` pages with
//   one more stimulus that asks for a slider value.
// Videos (docs/study.md "Videos for a study elsewhere"): pairwise, one side-by-side video per pair
// and clip with the sides drawn from study_page.videos.seed; rating, one video per system and
// clip; every file named by clip and number only, `videos/key.csv` saying which system is where.
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "core/config/config.h"
#include "eval/report/site.h"
#include "eval/study.h"

namespace llanim::eval::report {

struct StudySiteRequest {
  fs::path runs_dir;                // a sweep directory or one run
  std::vector<std::string> clips;   // clip names of the split
  fs::path out;                     // the site directory (replaced atomically)
  std::string data_root, split;     // "" = the runs' data.root, the sweep's split (else val)
  StudyDesign design = StudyDesign::Pairwise;
  bool videos = false;              // also write videos/*.mp4 and videos/key.csv
};

struct StudySiteReport {
  StudyDesign design = StudyDesign::Pairwise;
  std::vector<std::string> systems;
  int64_t clips = 0, pairs = 0, attention_checks = 0, videos = 0;
  double seconds_video = 0;   // length of the videos written, summed
  double seconds = 0;         // wall time of the whole command
  fs::path out;
  std::string summary() const;
};

// `info` receives progress (one line per video). Errors name the config key, clip or file.
StudySiteReport write_study_site(const StudySiteRequest& request, const config::Config& cfg,
                                 const std::function<void(const std::string&)>& info = {});

// "a,b,c" or a file with one clip name per line. Error when it names none.
std::vector<std::string> parse_clip_list(const std::string& spec);

}  // namespace llanim::eval::report
