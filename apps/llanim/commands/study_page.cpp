// `llanim study-page --runs DIR --clips LIST --out DIR [--design pairwise|rating] [--videos]`: the
// user-study site whose CSV `llanim study` reads, and with --videos the study's MP4 files. The
// work is eval/report/study_site.h, which describes both designs and the videos.
#include <cstdio>
#include <memory>

#include "apps/llanim/command.h"
#include "core/config/config.h"
#include "eval/report/study_site.h"

namespace llanim::cli {
namespace {

namespace report = eval::report;

struct StudyPageArgs {
  ConfigOptions config;
  std::string runs, clips, out, data, split, design = "pairwise";
  bool videos = false;
};

Registrar reg("study-page", "Write the user-study site (pairwise, or GENEA's 0-100 ratings) whose CSV `llanim study` analyses",
              [](CLI::App& sub) {
  auto args = std::make_shared<StudyPageArgs>();
  add_config_options(sub, args->config);
  sub.add_option("--runs", args->runs, "a sweep directory (its runs are the systems) or one run directory")->required();
  sub.add_option("--clips", args->clips, "clips to judge: comma-separated names (val_2023_v0_000,...) or a file of names")
      ->required();
  sub.add_option("--out", args->out, "site directory to write (index.html opens from disk)")->required();
  sub.add_option("--data", args->data, "GENEA-layout data root for ground truth and audio (default: the runs' data.root)");
  sub.add_option("--split", args->split, "split of the clips (default: the sweep's, else val)");
  sub.add_option("--design", args->design,
                 "pairwise: two systems per screen, five answers (default); rating: every system of a clip on one "
                 "page, a 0-100 slider each (GENEA's human-likeness study)")
      ->check(CLI::IsMember({"pairwise", "rating"}));
  sub.add_flag("--videos", args->videos,
               "also write the study's MP4 files (pairs side by side, or one per system) with no labels, and "
               "videos/key.csv saying which system is where (study_page.videos.*)");
  sub.callback([args] {
    const auto cfg = args->config.resolve();
    report::StudySiteRequest req;
    req.runs_dir = args->runs;
    req.clips = report::parse_clip_list(args->clips);
    req.out = args->out;
    req.data_root = args->data;
    req.split = args->split;
    req.design = eval::parse_study_design(args->design);
    req.videos = args->videos;
    const auto r = report::write_study_site(req, cfg, [](const std::string& line) { std::printf("%s\n", line.c_str()); });
    std::printf("%s\n", r.summary().c_str());
  });
}, 76);

}  // namespace
}  // namespace llanim::cli
