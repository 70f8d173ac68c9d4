// Word-boundary errors and word error rate (see accuracy.h).
#include "data/speech/accuracy.h"

#include <algorithm>
#include <cctype>
#include <cmath>

#include "core/util/error.h"

namespace llanim::data::speech {

namespace {
std::string lower(std::string s) {
  for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}
}  // namespace

std::vector<double> boundary_errors(const std::vector<TimedWord>& aligned, const std::vector<SpokenWord>& truth) {
  if (aligned.size() != truth.size())
    throw Error("boundary_errors: " + std::to_string(aligned.size()) + " aligned words for " + std::to_string(truth.size()));
  std::vector<double> e;
  for (size_t i = 0; i < truth.size(); ++i) {
    if (lower(aligned[i].text) != lower(truth[i].text))
      throw Error("boundary_errors: word " + std::to_string(i) + " is '" + aligned[i].text + "', not '" + truth[i].text + "'");
    e.push_back(std::fabs(aligned[i].start - truth[i].start));
    e.push_back(std::fabs(aligned[i].end - truth[i].end));
  }
  return e;
}

double percentile(std::vector<double> v, double p) {
  if (v.empty()) return 0.0;
  std::sort(v.begin(), v.end());
  const double pos = std::clamp(p, 0.0, 100.0) / 100.0 * static_cast<double>(v.size() - 1);
  const size_t i = static_cast<size_t>(std::floor(pos));
  const size_t j = std::min(i + 1, v.size() - 1);
  return v[i] + (pos - static_cast<double>(i)) * (v[j] - v[i]);
}

WordErrors word_errors(const std::vector<std::string>& ref, const std::vector<std::string>& hyp) {
  const size_t n = ref.size(), m = hyp.size();
  std::vector<int64_t> prev(m + 1), cur(m + 1);
  for (size_t j = 0; j <= m; ++j) prev[j] = static_cast<int64_t>(j);
  for (size_t i = 1; i <= n; ++i) {
    cur[0] = static_cast<int64_t>(i);
    for (size_t j = 1; j <= m; ++j) {
      const int64_t sub = prev[j - 1] + (lower(ref[i - 1]) == lower(hyp[j - 1]) ? 0 : 1);
      cur[j] = std::min({sub, prev[j] + 1, cur[j - 1] + 1});
    }
    std::swap(prev, cur);
  }
  return {prev[m], static_cast<int64_t>(n)};
}

}  // namespace llanim::data::speech
