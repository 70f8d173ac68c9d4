// Text normalisation of plain transcripts for the speech decoder (see text_normalise.h).
#include "data/speech/text_normalise.h"

#include <cctype>

namespace llanim::data::speech {

namespace {

const char* const kOnes[] = {"zero",    "one",     "two",       "three",    "four",    "five",    "six",
                             "seven",   "eight",   "nine",      "ten",      "eleven",  "twelve",  "thirteen",
                             "fourteen", "fifteen", "sixteen",  "seventeen", "eighteen", "nineteen"};
const char* const kTens[] = {"", "", "twenty", "thirty", "forty", "fifty", "sixty", "seventy", "eighty", "ninety"};

void below_thousand(long n, std::vector<std::string>& out) {
  if (n >= 100) {
    out.push_back(kOnes[n / 100]);
    out.push_back("hundred");
    n %= 100;
    if (n == 0) return;
  }
  if (n >= 20) {
    out.push_back(kTens[n / 10]);
    if (n % 10) out.push_back(kOnes[n % 10]);
  } else {
    out.push_back(kOnes[n]);
  }
}

bool is_separator(const std::string& s, size_t i) {
  const unsigned char c = static_cast<unsigned char>(s[i]);
  if (std::isspace(c) || c == '-' || c == '/') return true;
  // UTF-8 en dash and em dash (E2 80 93 / E2 80 94).
  return c == 0xE2 && i + 2 < s.size() && static_cast<unsigned char>(s[i + 1]) == 0x80 &&
         (static_cast<unsigned char>(s[i + 2]) == 0x93 || static_cast<unsigned char>(s[i + 2]) == 0x94);
}

// The spoken words of one cleaned piece ([a-z0-9',]*): letter runs as they are, digit runs spelled.
std::vector<std::string> speak(const std::string& piece) {
  std::vector<std::string> out;
  std::string letters, digits;
  const auto flush_letters = [&] {
    size_t b = letters.find_first_not_of('\''), e = letters.find_last_not_of('\'');
    if (b != std::string::npos) out.push_back(letters.substr(b, e - b + 1));
    letters.clear();
  };
  const auto flush_digits = [&] {
    if (digits.empty()) return;
    if (digits.size() <= 9) {
      const auto w = number_words(std::stol(digits));
      out.insert(out.end(), w.begin(), w.end());
    } else {
      for (char d : digits) out.push_back(kOnes[d - '0']);
    }
    digits.clear();
  };
  for (size_t i = 0; i < piece.size(); ++i) {
    const char c = piece[i];
    if (std::isdigit(static_cast<unsigned char>(c))) {
      flush_letters();
      digits += c;
    } else if (c == ',') {
      // A thousands separator inside a number ("1,000"); elsewhere punctuation.
      if (digits.empty() || i + 1 >= piece.size() || !std::isdigit(static_cast<unsigned char>(piece[i + 1]))) {
        flush_digits();
        flush_letters();
      }
    } else {
      flush_digits();
      letters += c;
    }
  }
  flush_digits();
  flush_letters();
  return out;
}

}  // namespace

std::vector<std::string> number_words(long n) {
  std::vector<std::string> out;
  if (n == 0) return {"zero"};
  if (n >= 1000000) {
    below_thousand(n / 1000000, out);
    out.push_back("million");
    n %= 1000000;
  }
  if (n >= 1000) {
    below_thousand(n / 1000, out);
    out.push_back("thousand");
    n %= 1000;
  }
  if (n > 0) below_thousand(n, out);
  return out;
}

std::vector<TranscriptToken> normalise_transcript(const std::string& text) {
  std::vector<TranscriptToken> tokens;
  size_t i = 0;
  while (i < text.size()) {
    while (i < text.size() && is_separator(text, i)) i += (static_cast<unsigned char>(text[i]) == 0xE2) ? 3 : 1;
    size_t j = i;
    while (j < text.size() && !is_separator(text, j)) ++j;
    if (j == i) break;
    const std::string raw = text.substr(i, j - i);
    i = j;
    std::string clean;
    for (char c : raw) {
      const unsigned char u = static_cast<unsigned char>(c);
      if (std::isalpha(u) && u < 0x80) clean += static_cast<char>(std::tolower(u));
      else if (std::isdigit(u) || c == '\'' || c == ',') clean += c;
    }
    TranscriptToken t;
    t.spoken = speak(clean);
    if (t.spoken.empty()) continue;
    // The typed token without the punctuation around it ("(Hello)," -> "Hello").
    size_t b = 0, e = raw.size();
    while (b < e && std::ispunct(static_cast<unsigned char>(raw[b]))) ++b;
    while (e > b && std::ispunct(static_cast<unsigned char>(raw[e - 1]))) --e;
    t.text = raw.substr(b, e - b);
    if (t.text.empty()) t.text = t.spoken.front();
    tokens.push_back(std::move(t));
  }
  return tokens;
}

}  // namespace llanim::data::speech
