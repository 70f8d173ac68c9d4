// Text normalisation for the speech decoder (docs/speech.md "Text normalisation"): a user's plain
// transcript becomes the lower-case ASCII tokens of the CMU dictionary, each remembering the word
// as it was typed, so that the aligned output keeps the user's spelling ("Hello," -> "Hello")
// while the decoder sees "hello". Numbers written in digits are spelled out ("42" -> "forty two"),
// and the output gives the typed token the span of all its spoken words.
#pragma once

#include <string>
#include <vector>

namespace llanim::data::speech {

// One token of the user's text: what is printed in the output, and the dictionary words it is spoken as.
struct TranscriptToken {
  std::string text;                  // as typed, surrounding punctuation removed
  std::vector<std::string> spoken;   // lower-case [a-z'] words, at least one
};

// Splits on white space, hyphens, dashes and slashes; drops tokens with nothing speakable in them
// (lone punctuation). Letters are ASCII-lowered; characters other than [a-z0-9'] are removed;
// apostrophes at a word's ends are removed; runs of digits are spelled as English cardinal numbers
// (up to 999,999,999, longer runs digit by digit; "1,000" is one number).
std::vector<TranscriptToken> normalise_transcript(const std::string& text);

// An integer as English words ("one hundred twenty three"), n <= 999,999,999.
std::vector<std::string> number_words(long n);

}  // namespace llanim::data::speech
