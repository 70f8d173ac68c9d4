// Word-timed transcripts for `llanim animate`: TSV or Whisper-style JSON (see word_transcript.h).
#include "data/word_transcript.h"

#include <cmath>
#include <cstdio>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/util/error.h"
#include "core/util/json_file.h"
#include "core/util/fs.h"

namespace llanim::data {

namespace {

using json = nlohmann::json;

constexpr const char* kFormats =
    "word timings are needed: a GENEA TSV (start<TAB>end<TAB>word per line) or JSON "
    "{\"segments\": [{\"words\": [{\"word\", \"start\", \"end\"}, ...]}]} or {\"words\": [...]}";

std::string seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", s);
  return buf;
}

// Splits one timed entry into whitespace-separated words with evenly divided spans.
void add_entry(std::vector<Word>& out, const std::string& text, double start, double end) {
  std::istringstream in(text);
  std::vector<std::string> parts;
  for (std::string w; in >> w;) parts.push_back(w);
  const double step = parts.empty() ? 0.0 : (end - start) / static_cast<double>(parts.size());
  for (size_t i = 0; i < parts.size(); ++i)
    out.push_back({start + step * static_cast<double>(i), start + step * static_cast<double>(i + 1), parts[i]});
}

double time_of(const json& w, const char* key, const std::string& name, size_t index) {
  if (!w.contains(key) || w[key].is_null())
    fail(name, "word " + std::to_string(index + 1) + " has no \"" + key + "\" time; " + kFormats);
  if (!w[key].is_number()) fail(name, "word " + std::to_string(index + 1) + ": \"" + key + "\" is not a number");
  const double v = w[key].get<double>();
  if (!std::isfinite(v) || v < 0)
    fail(name, "word " + std::to_string(index + 1) + ": \"" + key + "\" time " + std::to_string(v) +
                   " is not a finite non-negative number");
  return v;
}

std::vector<Word> parse_json(const std::string& text, const std::string& name) {
  json doc;
  try {
    doc = json::parse(text);
  } catch (const json::exception& e) {
    fail(name, "not valid JSON: " + json_error_text(e));
  }
  if (!doc.is_object()) fail(name, std::string("expected a JSON object; ") + kFormats);
  std::vector<const json*> entries;
  if (doc.contains("words")) {
    if (!doc["words"].is_array()) fail(name, "\"words\" is not an array");
    for (const auto& w : doc["words"]) entries.push_back(&w);
  } else if (doc.contains("segments")) {
    if (!doc["segments"].is_array()) fail(name, "\"segments\" is not an array");
    for (const auto& seg : doc["segments"]) {
      if (!seg.is_object() || !seg.contains("words") || !seg["words"].is_array())
        fail(name, std::string("a segment has no \"words\" list (segment-level timings only); ") + kFormats);
      for (const auto& w : seg["words"]) entries.push_back(&w);
    }
  } else {
    fail(name, std::string("no \"words\" or \"segments\"; ") + kFormats);
  }
  std::vector<Word> out;
  for (size_t i = 0; i < entries.size(); ++i) {
    const json& w = *entries[i];
    if (!w.is_object()) fail(name, "word " + std::to_string(i + 1) + " is not an object");
    const char* key = w.contains("word") ? "word" : "text";
    if (!w.contains(key) || !w[key].is_string())
      fail(name, "word " + std::to_string(i + 1) + " has no \"word\" text");
    const double start = time_of(w, "start", name, i), end = time_of(w, "end", name, i);
    if (start > end)
      fail(name, "word " + std::to_string(i + 1) + " ('" + w[key].get<std::string>() + "') starts at " +
                     seconds(start) + " s, after its end " + seconds(end) + " s");
    add_entry(out, w[key].get<std::string>(), start, end);
  }
  return out;
}

}  // namespace

std::vector<Word> parse_word_transcript(const std::string& text, const std::string& name,
                                        const TranscriptCheck& check) {
  const auto first = text.find_first_not_of(" \t\r\n\xef\xbb\xbf");
  std::vector<Word> words;
  if (first != std::string::npos && (text[first] == '{' || text[first] == '['))
    words = parse_json(text, name);
  else
    words = parse_transcript(text, name);
  if (words.empty()) fail(name, std::string("empty transcript: no words to animate; ") + kFormats);
  for (size_t i = 1; i < words.size(); ++i) {
    const Word& a = words[i - 1];
    const Word& b = words[i];
    if (b.start < a.start)
      fail(name, "word " + std::to_string(i + 1) + " ('" + b.text + "' at " + seconds(b.start) +
                     " s) starts before the previous word ('" + a.text + "' at " + seconds(a.start) +
                     " s): words must be in time order");
    if (b.start < a.end - check.max_overlap - 1e-9)
      fail(name, "word " + std::to_string(i + 1) + " ('" + b.text + "', " + seconds(b.start) + "-" + seconds(b.end) +
                     " s) overlaps the previous word ('" + a.text + "', " + seconds(a.start) + "-" + seconds(a.end) +
                     " s) by more than " + seconds(check.max_overlap) + " s");
  }
  return words;
}

std::vector<Word> read_word_transcript(const std::filesystem::path& path, const TranscriptCheck& check) {
  if (!std::filesystem::exists(path)) fail(path, "no such transcript");
  return parse_word_transcript(fs_util::read_file(path), path.string(), check);
}

}  // namespace llanim::data
