// Letter-to-sound rules: a pronunciation in the CMU phone set (the 39 phones of the en-us acoustic
// model, no stress marks) for a word the dictionary lacks: names, made-up words. A table of our
// own, written from the spelling conventions of English (docs/speech.md "Letter-to-sound"): the
// longest grapheme rule matching at each position, left to right, with context for c/g before
// e/i/y, a silent final e that lengthens the vowel before it ("make"), and word-initial kn/wr/ps.
// Good enough to give the aligner the right number and kind of sounds; not a dictionary.
#pragma once

#include <string>
#include <vector>

namespace llanim::data::speech {

// `word`: lower-case [a-z'] (text_normalise.h); other characters are skipped. Never empty for a
// word with a letter in it.
std::vector<std::string> letter_to_sound(const std::string& word);

}  // namespace llanim::data::speech
