// GENEA 2023 transcript reader (see tsv.h).
#include "data/tsv.h"

#include <cmath>
#include <cstdlib>
#include <sstream>

#include "core/util/error.h"
#include "core/util/fs.h"

namespace llanim::data {

namespace {

bool is_blank(const std::string& s) {
  return s.find_first_not_of(" \t\r\v\f") == std::string::npos;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\v\f");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\v\f");
  return s.substr(b, e - b + 1);
}

// A finite, non-negative number of seconds; the whole field must be the number.
double parse_time(const std::string& field, const char* what, const std::string& name, long line) {
  const std::string s = trim(field);
  if (s.empty()) fail_at(name, line, std::string(what) + " time is empty");
  char* end = nullptr;
  const double v = std::strtod(s.c_str(), &end);
  if (end != s.c_str() + s.size())
    fail_at(name, line, std::string(what) + " time '" + s + "' is not a number");
  if (!std::isfinite(v))
    fail_at(name, line, std::string(what) + " time '" + s + "' is not a finite number");
  if (v < 0) fail_at(name, line, std::string(what) + " time " + s + " is negative");
  return v;
}

std::vector<std::string> split_tabs(const std::string& line) {
  std::vector<std::string> out;
  size_t pos = 0;
  while (true) {
    const auto tab = line.find('\t', pos);
    out.push_back(line.substr(pos, tab == std::string::npos ? std::string::npos : tab - pos));
    if (tab == std::string::npos) break;
    pos = tab + 1;
  }
  return out;
}

// Offset of the first byte that breaks UTF-8 in `s`, or npos. Transcripts go into JSON (the text
// caches' words.json) and into the LLM's tokenizer, and both need UTF-8.
size_t invalid_utf8_at(const std::string& s) {
  size_t i = 0;
  while (i < s.size()) {
    const unsigned char c = static_cast<unsigned char>(s[i]);
    size_t n = 0;
    unsigned min = 0;
    if (c < 0x80) n = 0;
    else if ((c & 0xE0) == 0xC0) n = 1, min = 0x80;
    else if ((c & 0xF0) == 0xE0) n = 2, min = 0x800;
    else if ((c & 0xF8) == 0xF0) n = 3, min = 0x10000;
    else return i;
    if (n > 0 && i + n >= s.size()) return i;   // a sequence cut off by the end
    unsigned cp = n == 0 ? c : (c & (0x3F >> n));
    for (size_t k = 1; k <= n; ++k) {
      const unsigned char d = static_cast<unsigned char>(s[i + k]);
      if ((d & 0xC0) != 0x80) return i;
      cp = (cp << 6) | (d & 0x3F);
    }
    if (n > 0 && (cp < min || cp > 0x10FFFF || (cp >= 0xD800 && cp <= 0xDFFF))) return i;
    i += n + 1;
  }
  return std::string::npos;
}

}  // namespace

std::vector<Word> parse_transcript(const std::string& text, const std::string& name) {
  std::vector<Word> words;
  double previous_start = -1.0;
  long previous_line = 0;
  long line_no = 0;
  size_t pos = 0;
  while (pos < text.size()) {
    auto nl = text.find('\n', pos);
    if (nl == std::string::npos) nl = text.size();
    std::string line = text.substr(pos, nl - pos);
    pos = nl + 1;
    ++line_no;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (is_blank(line)) continue;

    const auto cols = split_tabs(line);
    if (cols.size() != 3)
      fail_at(name, line_no,
              "expected 3 tab-separated columns (start, end, text), got " + std::to_string(cols.size()));
    const double start = parse_time(cols[0], "start", name, line_no);
    const double end = parse_time(cols[1], "end", name, line_no);
    if (start > end)
      fail_at(name, line_no, "start " + trim(cols[0]) + " is after end " + trim(cols[1]));
    if (start < previous_start)
      fail_at(name, line_no,
              "entry starts at " + trim(cols[0]) + " s, before the entry on line " +
                  std::to_string(previous_line) + ": transcript is not in time order");
    previous_start = start;
    previous_line = line_no;

    if (const size_t bad = invalid_utf8_at(cols[2]); bad != std::string::npos)
      fail_at(name, line_no, "text is not valid UTF-8 (byte " + std::to_string(bad + 1) + " of the text column)");
    std::vector<std::string> tokens;
    std::istringstream ss(cols[2]);
    for (std::string t; ss >> t;) tokens.push_back(t);
    if (tokens.empty()) fail_at(name, line_no, "text column is empty");

    // Several words in one entry share its span evenly; the last ends exactly at `end`.
    const double step = (end - start) / static_cast<double>(tokens.size());
    for (size_t i = 0; i < tokens.size(); ++i) {
      const double ws = start + step * static_cast<double>(i);
      const double we = i + 1 == tokens.size() ? end : start + step * static_cast<double>(i + 1);
      words.push_back({ws, we, std::move(tokens[i])});
    }
  }
  return words;
}

std::vector<Word> read_transcript(const std::filesystem::path& path) {
  return parse_transcript(fs_util::read_file(path), path.string());
}

std::vector<Word> strip_word_characters(const std::vector<Word>& words, const std::string& strip) {
  if (strip.empty()) return words;
  std::vector<Word> out;
  out.reserve(words.size());
  for (const Word& w : words) {
    Word k = w;
    k.text.clear();
    for (char c : w.text)
      if (strip.find(c) == std::string::npos) k.text += c;
    if (!k.text.empty()) out.push_back(std::move(k));
  }
  return out;
}

}  // namespace llanim::data
