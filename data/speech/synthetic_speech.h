// Speech whose word spans nobody typed in, for the alignment tests and `llanim bench align`
// (docs/speech.md "Accuracy"): each word spoken on its own by espeak-ng, its leading and trailing
// silence trimmed (the true span is then the word's samples, to the sample), and the words joined
// with given pauses (0 = tightly, sample to sample) inside half a second of silence at either end.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace llanim::data::speech {

struct SpokenWord {
  std::string text;
  double start = 0, end = 0;  // seconds: the true span
};

struct SyntheticUtterance {
  std::vector<float> samples;   // (n) at 16 kHz
  std::vector<SpokenWord> words;
  std::string text;             // the words joined by spaces
};

// Whether the espeak-ng program runs here (Debian package espeak-ng).
bool espeak_available();

// `pauses[i]`: seconds of silence between word i and i+1 (missing: 0.15 s). `work_dir` receives
// espeak-ng's WAV files (one per distinct word, reused when present). Error when espeak-ng fails.
SyntheticUtterance speak_word_by_word(const std::vector<std::string>& words, const std::vector<double>& pauses,
                                      const std::filesystem::path& work_dir, const std::string& voice = "en-us");

}  // namespace llanim::data::speech
