// Letter-to-sound rules (see letter_to_sound.h).
#include "data/speech/letter_to_sound.h"

#include <cstring>

namespace llanim::data::speech {

namespace {

struct Rule {
  const char* graphemes;
  const char* phones;  // space-separated CMU phones; "" is silent
};

// Longest first within the table: the matcher tries every rule at each position and keeps the
// longest match, so the order below is only for reading.
const Rule kRules[] = {
    // Consonant clusters.
    {"tch", "CH"}, {"sch", "S K"}, {"ch", "CH"}, {"sh", "SH"}, {"th", "TH"}, {"ph", "F"}, {"wh", "W"},
    {"ck", "K"}, {"ng", "NG"}, {"qu", "K W"}, {"gh", ""}, {"dg", "JH"}, {"x", "K S"}, {"q", "K"},
    // Vowel teams and r-coloured vowels.
    {"eau", "OW"}, {"igh", "AY"}, {"ough", "AO"}, {"augh", "AO"}, {"tion", "SH AH N"}, {"sion", "ZH AH N"},
    {"ee", "IY"}, {"ea", "IY"}, {"oo", "UW"}, {"ou", "AW"}, {"ow", "OW"}, {"oi", "OY"}, {"oy", "OY"},
    {"ai", "EY"}, {"ay", "EY"}, {"au", "AO"}, {"aw", "AO"}, {"ie", "IY"}, {"ei", "EY"}, {"ey", "EY"},
    {"ue", "UW"}, {"ui", "UW"}, {"oa", "OW"}, {"eu", "UW"}, {"ew", "UW"},
    {"ar", "AA R"}, {"er", "ER"}, {"ir", "ER"}, {"ur", "ER"}, {"or", "AO R"}, {"yr", "ER"},
    // Single letters (vowels short; c, g, y and silent e are handled in context below).
    {"a", "AE"}, {"e", "EH"}, {"i", "IH"}, {"o", "AA"}, {"u", "AH"},
    {"b", "B"}, {"d", "D"}, {"f", "F"}, {"h", "HH"}, {"j", "JH"}, {"k", "K"}, {"l", "L"}, {"m", "M"},
    {"n", "N"}, {"p", "P"}, {"r", "R"}, {"s", "S"}, {"t", "T"}, {"v", "V"}, {"w", "W"}, {"z", "Z"},
};

bool is_vowel(char c) { return c == 'a' || c == 'e' || c == 'i' || c == 'o' || c == 'u'; }
bool front_vowel(char c) { return c == 'e' || c == 'i' || c == 'y'; }

void append(std::vector<std::string>& out, const char* phones) {
  const char* p = phones;
  while (*p) {
    while (*p == ' ') ++p;
    const char* e = p;
    while (*e && *e != ' ') ++e;
    if (e > p) out.emplace_back(p, e);
    p = e;
  }
}

const char* long_vowel(char v) {
  switch (v) {
    case 'a': return "EY";
    case 'e': return "IY";
    case 'i': return "AY";
    case 'o': return "OW";
    default: return "UW";
  }
}

}  // namespace

std::vector<std::string> letter_to_sound(const std::string& input) {
  std::string w;
  for (char c : input)
    if (c >= 'a' && c <= 'z') w += c;
  std::vector<std::string> out;
  const size_t n = w.size();
  // A final e after a consonant is silent and makes the vowel before that consonant long
  // ("make", "mike", "tone"); not in short words ("the", "be").
  const bool silent_e = n >= 3 && w[n - 1] == 'e' && !is_vowel(w[n - 2]) && w[n - 2] != 'l';
  const size_t magic_vowel = (silent_e && is_vowel(w[n - 3])) ? n - 3 : std::string::npos;
  const size_t end = silent_e ? n - 1 : n;
  size_t i = 0;
  if (n >= 2 && (w.compare(0, 2, "kn") == 0 || w.compare(0, 2, "gn") == 0 || w.compare(0, 2, "ps") == 0 ||
                 w.compare(0, 2, "wr") == 0))
    i = 1;  // the first letter is silent
  while (i < end) {
    const char c = w[i];
    // A doubled consonant is one sound ("ll", "tt").
    if (i > 0 && c == w[i - 1] && !is_vowel(c) && c != 'c') {
      ++i;
      continue;
    }
    if (i == magic_vowel) {
      append(out, long_vowel(c));
      ++i;
      continue;
    }
    if (c == 'c' || c == 'g') {
      const bool soft = i + 1 < n && front_vowel(w[i + 1]);
      if (c == 'c' && i + 1 < n && w[i + 1] == 'h') {
        // falls through to the table (ch)
      } else if (c == 'g' && i + 1 < n && w[i + 1] == 'h') {
        // gh: the table
      } else if (c == 'c') {
        append(out, soft ? "S" : "K");
        i += (i + 1 < n && w[i + 1] == 'c') ? 2 : 1;
        continue;
      } else if (!(i + 1 < n && w[i + 1] == 'g')) {
        append(out, soft ? "JH" : "G");
        ++i;
        continue;
      }
    }
    if (c == 'y') {
      // A consonant at a word's or syllable's start, a vowel elsewhere (final: "happy").
      if (i == 0 || (i + 1 < end && is_vowel(w[i + 1]))) append(out, "Y");
      else append(out, i + 1 >= end ? (i <= 2 ? "AY" : "IY") : "IH");
      ++i;
      continue;
    }
    if (c == 's' && i + 1 == end && i > 0 && !is_vowel(w[i - 1]) && w[i - 1] != 's' && w[i - 1] != 'p' &&
        w[i - 1] != 't' && w[i - 1] != 'k' && w[i - 1] != 'f') {
      append(out, "Z");  // a voiced plural ending ("dogs")
      ++i;
      continue;
    }
    size_t best_len = 0;
    const char* best = nullptr;
    for (const Rule& r : kRules) {
      const size_t len = std::strlen(r.graphemes);
      if (len > best_len && i + len <= end && w.compare(i, len, r.graphemes) == 0) {
        best_len = len;
        best = r.phones;
      }
    }
    if (!best) {
      ++i;  // no rule: skipped (cannot happen for [a-z])
      continue;
    }
    append(out, best);
    i += best_len;
  }
  if (out.empty() && n > 0) append(out, "AH");  // e.g. "h'": the decoder needs one phone
  return out;
}

}  // namespace llanim::data::speech
