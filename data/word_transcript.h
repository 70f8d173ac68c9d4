// Word-timed transcripts of a user's own recording (`llanim animate`), in the two formats speech
// tools write:
//   - GENEA 2023 TSV: `start<TAB>end<TAB>words` per line, seconds (data/tsv.h; an entry with
//     several words has its span split evenly across them);
//   - JSON with word timestamps as Whisper-style recognisers write them:
//     {"segments": [{"words": [{"word": " Hello", "start": 0.0, "end": 0.4}, ...]}, ...]}, or a
//     flat {"words": [...]} (also {"text": ...} keys instead of "word"). Surrounding spaces are
//     trimmed; an entry holding several words is split like a TSV entry.
// The format is told from the content (a JSON document starts with '{'). Stricter than the
// dataset reader, because a model fed unsorted words silently generates nonsense: words must be
// in time order and may overlap the previous word by at most `max_overlap` seconds (recogniser
// jitter; the frame aligner gives each frame to the later word), times finite and >= 0, start <=
// end, at least one word. A JSON transcript without word timings (segments with only "text", or
// words without "start"/"end") is an error that names the formats that work.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "data/tsv.h"

namespace llanim::data {

struct TranscriptCheck {
  double max_overlap = 0.05;  // seconds a word may start before the previous word's end
};

// Reads, checks and returns one word per entry. Errors name the file (and the line or the word).
std::vector<Word> read_word_transcript(const std::filesystem::path& path, const TranscriptCheck& check = {});
// The same on text in memory; `name` stands for the file in errors.
std::vector<Word> parse_word_transcript(const std::string& text, const std::string& name,
                                        const TranscriptCheck& check = {});

}  // namespace llanim::data
