// Accuracy of word timings against known spans (docs/speech.md "Accuracy"): word-boundary errors
// of an alignment and the word error rate of a recognition.
#pragma once

#include <string>
#include <vector>

#include "data/speech/speech.h"
#include "data/speech/synthetic_speech.h"

namespace llanim::data::speech {

// |aligned - true| of every start and every end, seconds (2 per word). The two lists must be the
// same words in the same order (an Error otherwise).
std::vector<double> boundary_errors(const std::vector<TimedWord>& aligned, const std::vector<SpokenWord>& truth);

// The p-th percentile (0-100) by linear interpolation between order statistics (numpy's default).
double percentile(std::vector<double> values, double p);

// Word errors (substitutions + deletions + insertions, Levenshtein over words) and the reference's
// length; both lists are compared lower-cased.
struct WordErrors {
  int64_t errors = 0, reference_words = 0;
  double rate() const { return reference_words ? static_cast<double>(errors) / reference_words : 0.0; }
};
WordErrors word_errors(const std::vector<std::string>& reference, const std::vector<std::string>& hypothesis);

}  // namespace llanim::data::speech
