// GENEA 2023 transcripts: TSV files of timed words, `start<TAB>end<TAB>text` in seconds, no
// header. An entry may hold several words (the ASR grouped them); its time span is split evenly
// across its whitespace-separated words, so every Word holds exactly one word.
//
// Accepted: empty files (no words: clips with no speech), CRLF line ends, blank lines (skipped,
// typically trailing ones), zero-length words (start == end), and entries that overlap the
// previous one (ASR timings of neighbouring words often overlap by a few ms; the frame aligner
// decides which word a frame gets). Rejected with "<path>:<line>: ...": a column count other than
// 3, a time that is not a finite number, a negative time, start > end, empty text, and an entry
// starting before the previous entry's start (the file is not in time order).
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace llanim::data {

struct Word {
  double start = 0.0;  // seconds
  double end = 0.0;    // seconds, >= start
  std::string text;    // one word, no whitespace (laughter is "###")
};

std::vector<Word> read_transcript(const std::filesystem::path& path);
// The words without the characters of `strip` (text.strip_punctuation; bytes, e.g. ",.!?"),
// anywhere in the word, as the authors' word features remove them; a word left empty is dropped
// and its time stays without a word (docs/method.md "Features"). `strip` empty: `words` unchanged.
std::vector<Word> strip_word_characters(const std::vector<Word>& words, const std::string& strip);
// Parses in-memory TSV text; `name` stands for the file in error messages.
std::vector<Word> parse_transcript(const std::string& text, const std::string& name);

}  // namespace llanim::data
