// `llanim study --responses FILE.csv --out DIR`: the paper's pairwise user-study analysis
// (merit, win / tie rates, one-way ANOVA, Tukey HSD; eval/study.h) written to DIR/study.json,
// study.md and study.tex.
#include <cstdio>
#include <memory>

#include "apps/llanim/command.h"
#include "eval/study.h"

namespace llanim::cli {
namespace {

struct StudyArgs {
  std::string responses, out;
};

Registrar reg("study", "Analyse a pairwise user study: merit, win/tie rates, ANOVA, Tukey HSD",
              [](CLI::App& sub) {
  auto args = std::make_shared<StudyArgs>();
  sub.add_option("--responses", args->responses,
                 "CSV with header participant,clip,left,right,response "
                 "(clear_left|slight_left|none|slight_right|clear_right)")
      ->required();
  sub.add_option("--out", args->out, "Output directory (study.json, study.md, study.tex)")->required();
  sub.callback([args] {
    const auto responses = eval::read_study_responses(args->responses);
    const auto analysis = eval::analyse_study(responses, args->responses);
    eval::write_study_report(analysis, args->out);
    std::printf("%s", eval::study_markdown(analysis).c_str());
    std::printf("\nwrote %s/study.{json,md,tex}\n", args->out.c_str());
  });
}, 70);

}  // namespace
}  // namespace llanim::cli
