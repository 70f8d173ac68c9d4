// Pairwise user-study analysis: CSV reading, merit / win / tie, ANOVA + Tukey HSD, and the
// JSON / Markdown / LaTeX reports (see study.h).
#include "eval/study.h"
#include "eval/text_format.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>
#include <sstream>

#include "core/util/error.h"
#include "core/util/fs.h"

namespace llanim::eval {

namespace fs = std::filesystem;

namespace {

using text_format::lower;
using text_format::trim;

std::vector<std::string> split_csv_line(const std::string& line, const fs::path& path, long lineno) {
  std::vector<std::string> fields;
  std::string cur;
  bool quoted = false, was_quoted = false;
  for (size_t i = 0; i < line.size(); ++i) {
    const char c = line[i];
    if (quoted) {
      if (c == '"') {
        if (i + 1 < line.size() && line[i + 1] == '"') {
          cur += '"';
          ++i;
        } else {
          quoted = false;
        }
      } else {
        cur += c;
      }
    } else if (c == '"' && trim(cur).empty() && !was_quoted) {
      cur.clear();
      quoted = was_quoted = true;
    } else if (c == ',') {
      fields.push_back(was_quoted ? cur : trim(cur));
      cur.clear();
      was_quoted = false;
    } else {
      if (was_quoted && !std::isspace(static_cast<unsigned char>(c)))
        fail_at(path, lineno, "text after a closing quote");
      cur += c;
    }
  }
  if (quoted) fail_at(path, lineno, "unterminated quoted field");
  fields.push_back(was_quoted ? cur : trim(cur));
  return fields;
}

const char* const kPreferenceNames[] = {"clear_left", "slight_left", "none", "slight_right",
                                        "clear_right"};

using text_format::fmt;
using text_format::fmt_p;
using text_format::latex_escape;
using text_format::latex_p;

std::string fmt_num(double x, const char* f = "%.3f") {
  if (std::isnan(x)) return "n/a";
  if (std::isinf(x)) return x > 0 ? "inf" : "-inf";
  return fmt(f, x);
}

// Systems by merit, best first (ties by name): the row order of the tables.
std::vector<size_t> merit_order(const StudyAnalysis& a) {
  std::vector<size_t> order(a.systems.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t x, size_t y) { return a.merit[x].merit > a.merit[y].merit; });
  return order;
}

// Win and tie rate of system `row` against `col` (either order of the canonical pair).
struct RowVsCol {
  double win, tie;
  int64_t n;
};
RowVsCol row_vs_col(const StudyAnalysis& a, size_t row, size_t col) {
  const auto& r = a.systems[row];
  const auto& c = a.systems[col];
  for (const auto& p : a.pairwise) {
    if (p.a == r && p.b == c) return {p.win_rate, p.tie_rate, p.n};
    if (p.a == c && p.b == r)
      return {p.n ? static_cast<double>(p.wins_b) / p.n : std::nan(""), p.tie_rate, p.n};
  }
  return {std::nan(""), std::nan(""), 0};
}

std::string pct(double x) { return std::isnan(x) ? "n/a" : fmt("%.1f", 100.0 * x); }

}  // namespace

namespace {

// The length of the UTF-8 sequence at text[i], or 0 when it is not one (overlong forms,
// surrogates and code points past U+10FFFF included, as JSON output requires).
size_t utf8_sequence(const std::string& text, size_t i) {
  const auto b = [&](size_t k) { return static_cast<unsigned char>(text[k]); };
  const unsigned char c = b(i);
  if (c < 0x80) return 1;
  size_t n = 0;
  uint32_t cp = 0;
  if (c >= 0xC2 && c <= 0xDF) n = 2, cp = c & 0x1F;
  else if (c >= 0xE0 && c <= 0xEF) n = 3, cp = c & 0x0F;
  else if (c >= 0xF0 && c <= 0xF4) n = 4, cp = c & 0x07;
  else return 0;
  if (i + n > text.size()) return 0;
  for (size_t k = 1; k < n; ++k) {
    if ((b(i + k) & 0xC0) != 0x80) return 0;
    cp = (cp << 6) | (b(i + k) & 0x3F);
  }
  if ((n == 3 && (cp < 0x800 || (cp >= 0xD800 && cp <= 0xDFFF))) || (n == 4 && (cp < 0x10000 || cp > 0x10FFFF))) return 0;
  return n;
}

}  // namespace

std::string read_csv_text(const fs::path& csv) {
  if (!fs::exists(csv)) fail(csv, "no such file");
  std::string text = fs_util::read_file(csv);
  if (text.size() >= 3 && text.compare(0, 3, "\xEF\xBB\xBF") == 0) text.erase(0, 3);  // UTF-8 BOM
  // Participant ids and clip names go into study.json, which must be UTF-8: say where a file saved
  // in another encoding (Latin-1 from a spreadsheet) goes wrong, before anything is parsed.
  long line = 1, column = 1;
  for (size_t i = 0; i < text.size();) {
    const size_t n = utf8_sequence(text, i);
    if (n == 0) {
      char hex[8];
      std::snprintf(hex, sizeof hex, "0x%02X", static_cast<unsigned char>(text[i]));
      fail_at(csv, line, "byte " + std::string(hex) + " at column " + std::to_string(column) +
                             " is not UTF-8 text (save the file as UTF-8)");
    }
    if (text[i] == '\n') ++line, column = 0;
    i += n;
    ++column;
  }
  return text;
}

StudyDesign parse_study_design(const std::string& name) {
  if (name == "pairwise") return StudyDesign::Pairwise;
  if (name == "rating") return StudyDesign::Rating;
  throw Error("--design: unknown study design '" + name + "' (pairwise | rating)");
}

const char* study_design_name(StudyDesign design) { return design == StudyDesign::Rating ? "rating" : "pairwise"; }

void for_each_csv_record(const fs::path& csv, const std::string& header,
                         const std::function<void(const std::vector<std::string>& fields, long line)>& record) {
  const std::string text = read_csv_text(csv);
  std::istringstream in(text);
  std::string line;
  long lineno = 0;
  bool header_seen = false;
  size_t columns = 1;
  for (const char c : header) columns += c == ',';
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (trim(line).empty()) continue;
    const auto fields = split_csv_line(line, csv, lineno);
    if (!header_seen) {
      std::string got;
      for (const auto& f : fields) got += (got.empty() ? "" : ",") + lower(f);
      if (got != header) fail_at(csv, lineno, "bad header '" + line + "': expected '" + header + "'");
      header_seen = true;
      continue;
    }
    if (fields.size() != columns)
      fail_at(csv, lineno, "expected " + std::to_string(columns) + " fields (" + header + "), got " +
                               std::to_string(fields.size()));
    record(fields, lineno);
  }
  if (!header_seen) fail(csv, "empty file (expected header '" + header + "')");
}

StudyDesign detect_study_design(const fs::path& csv) {
  std::string text = read_csv_text(csv);
  std::istringstream in(text);
  std::string line;
  long lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (trim(line).empty()) continue;
    std::string got;
    for (const auto& f : split_csv_line(line, csv, lineno)) got += (got.empty() ? "" : ",") + lower(f);
    if (got == "participant,clip,left,right,response") return StudyDesign::Pairwise;
    if (got == "participant,page,clip,system,rating,check") return StudyDesign::Rating;
    fail_at(csv, lineno, "bad header '" + line + "': expected 'participant,clip,left,right,response' (pairwise "
                         "design) or 'participant,page,clip,system,rating,check' (rating design)");
  }
  fail(csv, "empty file (expected the header 'participant,clip,left,right,response' or "
            "'participant,page,clip,system,rating,check')");
}

bool parse_preference(const std::string& text, Preference& out) {
  const std::string t = lower(trim(text));
  for (int i = 0; i < 5; ++i)
    if (t == kPreferenceNames[i]) {
      out = static_cast<Preference>(i);
      return true;
    }
  return false;
}

std::pair<int, int> preference_scores(Preference p) {
  switch (p) {
    case Preference::ClearLeft: return {2, 0};
    case Preference::SlightLeft: return {1, 0};
    case Preference::None: return {0, 0};
    case Preference::SlightRight: return {0, 1};
    case Preference::ClearRight: return {0, 2};
  }
  return {0, 0};
}

std::vector<StudyResponse> read_study_responses(const fs::path& csv) {
  std::vector<StudyResponse> out;
  for_each_csv_record(csv, "participant,clip,left,right,response", [&](const std::vector<std::string>& fields,
                                                                      long lineno) {
    StudyResponse r;
    r.participant = fields[0];
    r.clip = fields[1];
    r.left = fields[2];
    r.right = fields[3];
    r.line = lineno;
    if (r.participant.empty()) fail_at(csv, lineno, "empty participant");
    if (r.left.empty() || r.right.empty()) fail_at(csv, lineno, "empty system name");
    for (const auto* s : {&r.left, &r.right})
      if (s->find('|') != std::string::npos)
        fail_at(csv, lineno, "system name '" + *s + "' contains '|' (used in pair keys)");
    if (r.left == r.right)
      fail_at(csv, lineno, "left and right are the same system '" + r.left + "'");
    if (!parse_preference(fields[4], r.response))
      fail_at(csv, lineno, "unknown response '" + fields[4] +
                               "' (expected clear_left, slight_left, none, slight_right or clear_right)");
    out.push_back(std::move(r));
  });
  if (out.empty()) fail(csv, "no responses after the header");
  return out;
}

StudyAnalysis analyse_study(const std::vector<StudyResponse>& responses, const fs::path& source) {
  if (responses.empty()) fail(source, "no responses");
  StudyAnalysis a;
  std::set<std::string> systems, participants;
  for (const auto& r : responses) {
    systems.insert(r.left);
    systems.insert(r.right);
    participants.insert(r.participant);
  }
  a.systems.assign(systems.begin(), systems.end());
  a.responses = static_cast<int64_t>(responses.size());
  a.participants = static_cast<int64_t>(participants.size());
  if (a.systems.size() < 2)
    fail(source, "only one system ('" + a.systems[0] + "'): the ANOVA needs at least 2 systems");
  for (const auto& r : responses)
    if (r.left == r.right) fail_at(source, r.line, "left and right are the same system '" + r.left + "'");

  std::map<std::string, size_t> index;
  for (size_t i = 0; i < a.systems.size(); ++i) index[a.systems[i]] = i;
  std::vector<std::vector<double>> scores(a.systems.size());
  std::map<std::pair<size_t, size_t>, PairwiseRates> pairs;
  for (const auto& r : responses) {
    const auto [sl, sr] = preference_scores(r.response);
    const size_t il = index[r.left], ir = index[r.right];
    scores[il].push_back(sl);
    scores[ir].push_back(sr);
    auto& p = pairs[{std::min(il, ir), std::max(il, ir)}];
    ++p.n;
    const int score_a = il < ir ? sl : sr, score_b = il < ir ? sr : sl;
    if (score_a > 0) ++p.wins_a;
    else if (score_b > 0) ++p.wins_b;
    else ++p.ties;
  }

  for (size_t i = 0; i < a.systems.size(); ++i) {
    const auto& s = scores[i];
    if (s.size() < 2)
      fail(source, "system '" + a.systems[i] + "' appears in only " + std::to_string(s.size()) +
                       " comparison: Tukey HSD needs at least 2 per system");
    SystemMerit m;
    m.system = a.systems[i];
    m.n = static_cast<int64_t>(s.size());
    m.merit = stats::numpy_mean(s);
    double ss = 0.0;
    for (double x : s) ss += (x - m.merit) * (x - m.merit);
    m.ci95 = 1.96 * std::sqrt(ss / static_cast<double>(s.size() - 1)) / std::sqrt(static_cast<double>(s.size()));
    a.merit.push_back(m);
  }

  for (size_t i = 0; i < a.systems.size(); ++i)
    for (size_t j = i + 1; j < a.systems.size(); ++j) {
      PairwiseRates p;
      if (auto it = pairs.find({i, j}); it != pairs.end()) p = it->second;
      p.a = a.systems[i];
      p.b = a.systems[j];
      p.win_rate = p.n ? static_cast<double>(p.wins_a) / p.n : std::nan("");
      p.tie_rate = p.n ? static_cast<double>(p.ties) / p.n : std::nan("");
      a.pairwise.push_back(p);
    }

  a.anova = stats::one_way_anova(scores);
  for (const auto& t : stats::tukey_hsd(scores, 0.95))
    a.tukey.push_back({a.systems[t.i], a.systems[t.j], t.diff, t.p, t.ci_low, t.ci_high});
  return a;
}

nlohmann::json study_to_json(const StudyAnalysis& a) {
  using nlohmann::json;
  json j;
  j["responses"] = a.responses;
  j["participants"] = a.participants;
  j["systems"] = a.systems;
  j["pair_keys"] = "\"A|B\" with A < B (byte order); win_rate is A's, B's is 1 - win_rate - tie_rate; "
                   "tukey diff = mean(A) - mean(B)";
  json merit = json::object();
  for (const auto& m : a.merit) merit[m.system] = {{"merit", m.merit}, {"ci95", m.ci95}, {"n", m.n}};
  j["merit"] = merit;
  json pairwise = json::object();
  for (const auto& p : a.pairwise)
    pairwise[p.a + "|" + p.b] = {{"win_rate", p.win_rate}, {"tie_rate", p.tie_rate}, {"n", p.n},
                                 {"wins_a", p.wins_a}, {"wins_b", p.wins_b}, {"ties", p.ties}};
  j["pairwise"] = pairwise;
  j["anova"] = {{"F", a.anova.f}, {"p", a.anova.p}, {"df_between", a.anova.df_between},
                {"df_within", a.anova.df_within}};
  json tukey = json::object();
  for (const auto& t : a.tukey)
    tukey[t.a + "|" + t.b] = {{"diff", t.diff}, {"p", t.p}, {"ci_low", t.ci_low}, {"ci_high", t.ci_high}};
  j["tukey"] = tukey;
  return j;
}

std::string study_markdown(const StudyAnalysis& a) {
  std::ostringstream o;
  const auto order = merit_order(a);
  o << "# User study\n\n"
    << a.responses << " pairwise comparisons by " << a.participants << " participants, "
    << a.systems.size() << " systems.\n\n";
  o << "| System | Merit | 95% CI | n |\n|---|---:|---:|---:|\n";
  for (size_t i : order) {
    const auto& m = a.merit[i];
    o << "| " << m.system << " | " << fmt_num(m.merit) << " | ± " << fmt_num(m.ci95) << " | " << m.n << " |\n";
  }
  o << "\nPairwise preferences: row preferred over column, % / no preference, % (comparisons).\n\n|  |";
  for (size_t c : order) o << " " << a.systems[c] << " |";
  o << "\n|---|";
  for (size_t k = 0; k < order.size(); ++k) o << "---|";
  o << "\n";
  for (size_t r : order) {
    o << "| " << a.systems[r] << " |";
    for (size_t c : order) {
      if (r == c) {
        o << " – |";
        continue;
      }
      const auto v = row_vs_col(a, r, c);
      o << " " << (v.n ? pct(v.win) + " / " + pct(v.tie) + " (" + std::to_string(v.n) + ")" : "–") << " |";
    }
    o << "\n";
  }
  o << "\nOne-way ANOVA: F(" << a.anova.df_between << ", " << a.anova.df_within
    << ") = " << fmt_num(a.anova.f, "%.4f") << ", p = " << fmt_p(a.anova.p) << "\n\n";
  o << "Tukey HSD (95% family-wise confidence intervals):\n\n"
    << "| Pair | Diff | 95% CI | p |\n|---|---:|---:|---:|\n";
  for (const auto& t : a.tukey)
    o << "| " << t.a << " − " << t.b << " | " << fmt_num(t.diff, "%+.3f") << " | [" << fmt_num(t.ci_low)
      << ", " << fmt_num(t.ci_high) << "] | " << fmt_p(t.p) << " |\n";
  return o.str();
}

std::string study_latex(const StudyAnalysis& a) {
  std::ostringstream o;
  const auto order = merit_order(a);
  o << "% llanim study: pairwise user study (Table 2 style). Needs \\usepackage{booktabs}.\n";
  o << "\\begin{table}[t]\n\\centering\n\\begin{tabular}{lcr";
  for (size_t k = 0; k < order.size(); ++k) o << "c";
  o << "}\n\\toprule\nSystem & Merit & $n$";
  for (size_t c : order) o << " & " << latex_escape(a.systems[c]);
  o << " \\\\\n\\midrule\n";
  for (size_t r : order) {
    const auto& m = a.merit[r];
    o << latex_escape(m.system) << " & $" << fmt_num(m.merit) << " \\pm " << fmt_num(m.ci95) << "$ & " << m.n;
    for (size_t c : order) {
      if (r == c) {
        o << " & --";
        continue;
      }
      const auto v = row_vs_col(a, r, c);
      o << " & " << (v.n ? pct(v.win) + " / " + pct(v.tie) : std::string("--"));
    }
    o << " \\\\\n";
  }
  o << "\\bottomrule\n\\end{tabular}\n"
    << "\\caption{Pairwise user study: merit (2 clear, 1 slight, 0 no preference) $\\pm$ 95\\% CI; "
       "row preferred over column, \\% / no preference, \\%. One-way ANOVA: $F("
    << a.anova.df_between << ", " << a.anova.df_within << ") = " << fmt_num(a.anova.f, "%.4f")
    << "$, $p = " << latex_p(a.anova.p) << "$.}\n\\end{table}\n\n";
  o << "\\begin{table}[t]\n\\centering\n\\begin{tabular}{lrcr}\n\\toprule\n"
       "Pair & Diff & 95\\% CI & $p$ \\\\\n\\midrule\n";
  for (const auto& t : a.tukey)
    o << latex_escape(t.a) << " -- " << latex_escape(t.b) << " & $" << fmt_num(t.diff, "%+.3f") << "$ & $["
      << fmt_num(t.ci_low) << ", " << fmt_num(t.ci_high) << "]$ & $" << latex_p(t.p) << "$ \\\\\n";
  o << "\\bottomrule\n\\end{tabular}\n\\caption{Tukey HSD on the per-comparison scores.}\n\\end{table}\n";
  return o.str();
}

void write_study_report(const StudyAnalysis& a, const fs::path& out_dir) {
  fs::create_directories(out_dir);
  fs_util::write_file_atomic(out_dir / "study.json", study_to_json(a).dump(2) + "\n");
  fs_util::write_file_atomic(out_dir / "study.md", study_markdown(a));
  fs_util::write_file_atomic(out_dir / "study.tex", study_latex(a));
}

}  // namespace llanim::eval
