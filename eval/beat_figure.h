// The beat-timing figure (as the LLAnimation paper's Figure 4): over a few seconds of one clip,
//   top     the log-power mel spectrogram of the speech with the audio onsets (beats) as lines;
//   middle  the onset-strength envelope, raw peaks and (backtracked) onsets;
//   bottom  the speed of one joint in the generated and the real motion with their motion beats
//           (speed minima), audio onsets repeated as faint lines.
// Written as a self-contained SVG (no fonts or scripts beyond plain <text>).
#pragma once

#include <string>
#include <vector>

#include "eval/onset.h"

namespace llanim::eval {

struct BeatFigureData {
  std::string clip, joint, variant;
  OnsetAnalysis audio;                 // with mel_db (keep_spectrogram)
  double fps = 30.0;
  double speed_offset = 0.0;           // time of speed sample 0 (s)
  std::vector<double> speed_generated, speed_real;   // the joint's speed curves (variant units)
  std::vector<double> beats_generated, beats_real;   // motion beat times (s)
  std::string speed_unit;              // axis label
  double start = 0.0, seconds = 5.0;   // shown time range
};

std::string beat_figure_svg(const BeatFigureData& data);

}  // namespace llanim::eval
