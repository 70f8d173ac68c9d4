// The paper's pairwise user-study analysis (LLAnimation, Table 2): participants saw two systems'
// clips side by side and answered clear_left | slight_left | none | slight_right | clear_right.
//
// - Merit: in every comparison both systems get a score: 2 for a clear preference for it, 1 for
//   a slight one, 0 otherwise (so `none` scores 0 for both). A system's merit is the mean over its
//   appearances; ci95 = 1.96 * sample sd (ddof 1) / sqrt(n).
// - Pairwise: for every unordered pair {A, B}, A < B in byte order (the canonical key "A|B"), the
//   fraction of A-vs-B comparisons (on either side) in which A was preferred (clear or slight)
//   and in which neither was. B's win rate is 1 - win_rate - tie_rate.
// - One-way ANOVA of the per-appearance scores grouped by system (scipy.stats.f_oneway) and
//   Tukey HSD on the same groups (scipy.stats.tukey_hsd), key "A|B" with A < B,
//   diff = mean(A) - mean(B).
// The other design, GENEA's 0-100 human-likeness ratings, is eval/study_rating.h; `llanim study`
// tells the two apart by the CSV's header (detect_study_design).
#pragma once

#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "eval/statistics.h"

namespace llanim::eval {

enum class Preference { ClearLeft, SlightLeft, None, SlightRight, ClearRight };

// "clear_left" -> Preference::ClearLeft etc.; false for anything else (case-insensitive, trimmed).
bool parse_preference(const std::string& text, Preference& out);
// Scores (left, right) of one comparison: clear 2, slight 1, otherwise 0.
std::pair<int, int> preference_scores(Preference p);

// The two study designs `llanim study` reads, told apart by the CSV's header.
enum class StudyDesign { Pairwise, Rating };
StudyDesign parse_study_design(const std::string& name);  // pairwise | rating (Error naming --design otherwise)
const char* study_design_name(StudyDesign design);
// Reads the first non-blank line of `csv` (after a UTF-8 BOM): `participant,clip,left,right,
// response` is Pairwise, `participant,page,clip,system,rating,check` Rating (case-insensitive,
// fields trimmed). Errors naming the file: missing, empty, any other header (its line).
StudyDesign detect_study_design(const std::filesystem::path& csv);

// A study CSV's text without a UTF-8 byte-order mark; Error naming the file when it is missing.
std::string read_csv_text(const std::filesystem::path& csv);
// Calls `record(fields, line)` for every record after the header of a study CSV whose header must
// be `header` (compared case-insensitively), blank lines skipped. A record is one line,
// comma-separated, fields optionally in double quotes ("" inside a quoted field is a quote),
// unquoted fields trimmed. Errors "<csv>:<line>: ..." for another header, a record with another
// number of fields than the header, or a bad quote; "<csv>: empty file" for no header.
void for_each_csv_record(const std::filesystem::path& csv, const std::string& header,
                         const std::function<void(const std::vector<std::string>& fields, long line)>& record);

struct StudyResponse {
  std::string participant, clip, left, right;
  Preference response = Preference::None;
  long line = 0;  // 1-based line in the CSV, for messages
};

// Reads `participant,clip,left,right,response` (header required; fields may be double-quoted;
// blank lines skipped). Errors (llanim::Error, "<file>:<line>: ..."): missing file, empty file,
// bad header, wrong field count, empty participant / system name, a system name containing '|',
// left == right, unknown response, no responses after the header.
std::vector<StudyResponse> read_study_responses(const std::filesystem::path& csv);

struct SystemMerit {
  std::string system;
  double merit = 0.0, ci95 = 0.0;
  int64_t n = 0;  // appearances (comparisons the system took part in)
};

struct PairwiseRates {
  std::string a, b;  // a < b
  int64_t n = 0, wins_a = 0, wins_b = 0, ties = 0;
  double win_rate = 0.0, tie_rate = 0.0;  // of a; NaN when the pair was never compared
};

struct TukeyRow {
  std::string a, b;  // a < b
  double diff = 0.0, p = 0.0, ci_low = 0.0, ci_high = 0.0;
};

struct StudyAnalysis {
  std::vector<std::string> systems;  // sorted
  std::vector<SystemMerit> merit;    // same order as systems
  std::vector<PairwiseRates> pairwise;  // every pair a < b, in (a, b) order
  stats::AnovaResult anova;
  std::vector<TukeyRow> tukey;  // every pair a < b, in (a, b) order
  int64_t responses = 0, participants = 0;
};

// `source` names the CSV in errors: fewer than 2 systems (ANOVA impossible), a system with a
// single appearance (Tukey HSD needs two per system).
StudyAnalysis analyse_study(const std::vector<StudyResponse>& responses,
                            const std::filesystem::path& source);

// {"merit": {sys: {merit, ci95, n}}, "pairwise": {"A|B": {win_rate, tie_rate, n, ...}},
//  "anova": {F, p, df_between, df_within}, "tukey": {"A|B": {diff, p, ci_low, ci_high}}, ...}.
// NaN / inf (degenerate data) become null, as nlohmann::json writes them.
nlohmann::json study_to_json(const StudyAnalysis& a);
// Table 2 style: systems as rows (by merit, best first) with merit +- ci95 and n; the win/tie
// matrix (row's win % / tie % against the column); the ANOVA line; the Tukey rows.
std::string study_markdown(const StudyAnalysis& a);
std::string study_latex(const StudyAnalysis& a);

// Writes out_dir/study.json, study.md and study.tex, each atomically.
void write_study_report(const StudyAnalysis& a, const std::filesystem::path& out_dir);

}  // namespace llanim::eval
