// The GENEA-style human-likeness rating study: the CSV reader, the Wilcoxon signed-rank test and
// Holm adjustment (as scipy 1.10), bootstrap intervals, and the JSON / Markdown / LaTeX / SVG
// reports (see study_rating.h and docs/study.md).
#include "eval/study_rating.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <map>
#include <random>
#include <set>
#include <sstream>

#include "core/util/error.h"
#include "core/util/fs.h"
#include "eval/statistics.h"
#include "eval/study.h"
#include "eval/text_format.h"

namespace llanim::eval {

namespace fs = std::filesystem;

namespace stats {

namespace {

// Average ranks (1-based) of x, as scipy.stats.rankdata(x) with method 'average'.
std::vector<double> average_ranks(const std::vector<double>& x) {
  std::vector<size_t> order(x.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return x[a] < x[b]; });
  std::vector<double> r(x.size());
  for (size_t i = 0; i < order.size();) {
    size_t j = i;
    while (j + 1 < order.size() && x[order[j + 1]] == x[order[i]]) ++j;
    const double avg = 0.5 * (static_cast<double>(i + 1) + static_cast<double>(j + 1));
    for (size_t k = i; k <= j; ++k) r[order[k]] = avg;
    i = j + 1;
  }
  return r;
}

// The null distribution of r_plus for n untied, non-zero differences, as scipy's
// _get_wilcoxon_distr: every value is a multiple of 2^-n, so the doubles are exact and any
// summation order gives scipy's sums.
std::vector<double> wilcoxon_pmf(int64_t n) {
  std::vector<double> c(1, 1.0);
  for (int64_t k = 1; k <= n; ++k) {
    std::vector<double> next(static_cast<size_t>(k * (k + 1) / 2 + 1), 0.0);
    const size_t m = c.size();
    for (size_t i = 0; i < m; ++i) next[i] = c[i] * 0.5;
    for (size_t i = 0; i < m; ++i) next[next.size() - m + i] += c[i] * 0.5;
    c.swap(next);
  }
  return c;
}

}  // namespace

WilcoxonResult wilcoxon_signed_rank(const std::vector<double>& d_in) {
  WilcoxonResult res;
  res.n = static_cast<int64_t>(d_in.size());
  if (d_in.empty()) {
    res.statistic = res.p = std::nan("");
    return res;
  }
  for (double x : d_in) res.zeros += x == 0.0;
  // scipy: 'auto' -> exact for len(d) <= 50, then exact -> approx when there is a zero.
  res.exact = d_in.size() <= 50 && res.zeros == 0;
  std::vector<double> d;
  for (double x : d_in)
    if (res.exact || x != 0.0) d.push_back(x);  // zero_method 'wilcox' drops zeros (approx only)
  if (d.empty()) {
    // Every paired rating equal: scipy raises; no evidence of a difference either way.
    res.statistic = 0.0;
    res.p = 1.0;
    return res;
  }
  std::vector<double> absd(d.size());
  for (size_t i = 0; i < d.size(); ++i) absd[i] = std::fabs(d[i]);
  const auto r = average_ranks(absd);
  for (size_t i = 0; i < d.size(); ++i) {
    if (d[i] > 0) res.r_plus += r[i];
    if (d[i] < 0) res.r_minus += r[i];
  }
  res.statistic = std::min(res.r_plus, res.r_minus);
  const double count = static_cast<double>(d.size());
  if (!res.exact) {
    const double mn = count * (count + 1.0) * 0.25;
    double se = count * (count + 1.0) * (2.0 * count + 1.0);
    // Tie correction over groups of equal ranks (scipy's find_repeats on the ranks).
    std::vector<double> sorted = r;
    std::sort(sorted.begin(), sorted.end());
    double correction = 0.0;
    for (size_t i = 0; i < sorted.size();) {
      size_t j = i;
      while (j < sorted.size() && sorted[j] == sorted[i]) ++j;
      const double t = static_cast<double>(j - i);
      if (t > 1) correction += t * (t * t - 1.0);
      i = j;
    }
    se -= 0.5 * correction;
    se = std::sqrt(se / 24.0);
    const double z = (res.statistic - mn) / se;
    res.p = std::erfc(std::fabs(z) / std::sqrt(2.0));  // 2 * norm.sf(|z|)
  } else {
    const auto pmf = wilcoxon_pmf(static_cast<int64_t>(d.size()));
    // scipy: "r_plus is int (ties not allowed)" -- int() truncates a tied, half-integer sum.
    const auto rp = static_cast<size_t>(res.r_plus);
    if (rp == (pmf.size() - 1) / 2) {
      res.p = 1.0;
    } else {
      double p_less = 0.0, p_greater = 0.0;
      for (size_t i = 0; i <= rp; ++i) p_less += pmf[i];
      for (size_t i = rp; i < pmf.size(); ++i) p_greater += pmf[i];
      res.p = std::min(1.0, std::max(0.0, 2.0 * std::min(p_greater, p_less)));
    }
  }
  return res;
}

std::vector<double> holm_adjust(const std::vector<double>& p) {
  std::vector<size_t> order;
  for (size_t i = 0; i < p.size(); ++i)
    if (!std::isnan(p[i])) order.push_back(i);
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) { return p[a] < p[b]; });
  std::vector<double> out(p.size(), std::nan(""));
  const double m = static_cast<double>(order.size());
  double running = 0.0;
  for (size_t k = 0; k < order.size(); ++k) {
    running = std::max(running, std::min(1.0, (m - static_cast<double>(k)) * p[order[k]]));
    out[order[k]] = running;
  }
  return out;
}

double percentile_sorted(const std::vector<double>& s, double q) {
  if (s.empty()) return std::nan("");
  const double pos = q / 100.0 * static_cast<double>(s.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, s.size() - 1);
  const double frac = pos - static_cast<double>(lo);
  return s[lo] + (s[hi] - s[lo]) * frac;
}

double median(std::vector<double> x) {
  if (x.empty()) return std::nan("");
  const size_t h = x.size() / 2;
  std::nth_element(x.begin(), x.begin() + static_cast<std::ptrdiff_t>(h), x.end());
  const double upper = x[h];
  if (x.size() % 2) return upper;
  const double lower = *std::max_element(x.begin(), x.begin() + static_cast<std::ptrdiff_t>(h));
  return 0.5 * (lower + upper);
}

}  // namespace stats

namespace {

// A rating or requested value: a finite decimal number in [0, 100].
double parse_rating(const std::string& text, const char* what, const fs::path& csv, long lineno) {
  const char* b = text.c_str();
  char* end = nullptr;
  errno = 0;
  const double v = text.empty() ? 0.0 : std::strtod(b, &end);
  if (text.empty() || end == b || *end != '\0' || errno == ERANGE || !std::isfinite(v))
    fail_at(csv, lineno, std::string(what) + " '" + text + "' is not a number");
  if (v < 0.0 || v > 100.0) fail_at(csv, lineno, std::string(what) + " " + text + " is outside 0-100");
  return v;
}

using text_format::lower;
using text_format::trim;
using text_format::fmt;
using text_format::fmt_p;
using text_format::latex_escape;
using text_format::latex_p;

std::string fmt_num(double x, const char* f = "%.1f") {
  if (std::isnan(x)) return "n/a";
  return fmt(f, x);
}

std::string xml_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      default: out += c;
    }
  }
  return out;
}

// FNV-1a of a system name: each system's bootstrap stream depends on its name and the seed only,
// so adding a system to a study leaves the other systems' intervals as they were.
uint64_t name_hash(const std::string& s) {
  uint64_t h = 1469598103934665603ull;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ull;
  return h;
}

// Percentile-bootstrap 95% intervals of the median and the mean of x.
void bootstrap_intervals(const std::vector<double>& x, const RatingOptions& o, const std::string& name,
                         RatingSystem& out) {
  std::mt19937_64 rng(o.seed ^ name_hash(name));
  const uint64_t n = x.size();
  std::vector<double> medians, means, sample(x.size());
  medians.reserve(static_cast<size_t>(o.bootstrap));
  means.reserve(static_cast<size_t>(o.bootstrap));
  for (int64_t b = 0; b < o.bootstrap; ++b) {
    double sum = 0.0;
    for (auto& v : sample) {
      // Multiply-shift: an index in [0, n) from 64 random bits, the same on every platform
      // (std::uniform_int_distribution's mapping is the library's own).
      const auto i = static_cast<size_t>((static_cast<unsigned __int128>(rng()) * n) >> 64);
      v = x[i];
      sum += v;
    }
    means.push_back(sum / static_cast<double>(n));
    medians.push_back(stats::median(sample));
  }
  std::sort(medians.begin(), medians.end());
  std::sort(means.begin(), means.end());
  out.median_low = stats::percentile_sorted(medians, 2.5);
  out.median_high = stats::percentile_sorted(medians, 97.5);
  out.mean_low = stats::percentile_sorted(means, 2.5);
  out.mean_high = stats::percentile_sorted(means, 97.5);
}

// Row `r` against column `c` in the significance matrix: +1 row significantly higher, -1 lower,
// 0 not significant.
int row_vs_col(const RatingAnalysis& a, size_t r, size_t c) {
  const auto& rs = a.systems[r];
  const auto& cs = a.systems[c];
  for (const auto& p : a.pairs) {
    if (!p.significant) continue;
    if (p.a == rs && p.b == cs) return p.better;
    if (p.a == cs && p.b == rs) return -p.better;
  }
  return 0;
}

}  // namespace

std::vector<RatingResponse> read_rating_responses(const fs::path& csv) {
  std::vector<RatingResponse> out;
  std::map<std::pair<std::string, std::string>, std::pair<std::string, long>> page_clip;  // -> clip, line
  std::set<std::tuple<std::string, std::string, std::string>> seen;                     // participant, page, system
  for_each_csv_record(csv, kRatingHeader, [&](const std::vector<std::string>& fields, long lineno) {
    RatingResponse r;
    r.participant = fields[0];
    r.page = fields[1];
    r.clip = fields[2];
    r.system = fields[3];
    r.line = lineno;
    if (r.participant.empty()) fail_at(csv, lineno, "empty participant");
    if (r.page.empty()) fail_at(csv, lineno, "empty page");
    if (r.system.empty()) fail_at(csv, lineno, "empty system name");
    if (r.system.find('|') != std::string::npos)
      fail_at(csv, lineno, "system name '" + r.system + "' contains '|' (used in pair keys)");
    r.rating = parse_rating(fields[4], "rating", csv, lineno);
    if (!fields[5].empty()) {
      r.is_check = true;
      r.asked = parse_rating(fields[5], "check value", csv, lineno);
    }
    const auto [it, fresh] = page_clip.try_emplace({r.participant, r.page}, r.clip, lineno);
    if (!fresh && it->second.first != r.clip)
      fail_at(csv, lineno, "page " + r.page + " of participant '" + r.participant + "' shows clip '" + r.clip +
                               "', but line " + std::to_string(it->second.second) + " says '" + it->second.first + "'");
    if (!r.is_check && !seen.insert({r.participant, r.page, r.system}).second)
      fail_at(csv, lineno, "system '" + r.system + "' rated twice on page " + r.page + " by participant '" +
                               r.participant + "'");
    out.push_back(std::move(r));
  });
  if (out.empty()) fail(csv, "no ratings after the header");
  return out;
}

RatingAnalysis analyse_rating_study(const std::vector<RatingResponse>& rows, const fs::path& source,
                                    const RatingOptions& options) {
  if (rows.empty()) fail(source, "no ratings");
  if (options.bootstrap < 1) fail_config("study_page.rating.bootstrap", "must be at least 1");
  if (!(options.alpha > 0.0 && options.alpha < 1.0)) fail_config("study_page.rating.alpha", "must be in (0, 1)");
  if (!(options.tolerance >= 0.0)) fail_config("study_page.rating.tolerance", "must not be negative");
  RatingAnalysis a;
  a.options = options;

  // Attention checks: a participant is left out when any of theirs missed the asked value.
  std::set<std::string> failed, all_participants;
  for (const auto& r : rows) {
    all_participants.insert(r.participant);
    if (!r.is_check) continue;
    ++a.checks;
    if (std::fabs(r.rating - r.asked) > options.tolerance) {
      ++a.checks_failed;
      failed.insert(r.participant);
    }
  }
  a.excluded.assign(failed.begin(), failed.end());
  if (failed.size() == all_participants.size())
    fail(source, "every participant (" + std::to_string(failed.size()) +
                     ") missed an attention check: no ratings left to analyse");

  std::map<std::string, long> first_line, rated;  // kept participant -> first row's line, ratings
  std::map<std::string, std::vector<double>> by_system;
  std::map<std::pair<std::string, std::string>, std::map<std::string, double>> pages;  // (participant, page)
  for (const auto& r : rows) {
    if (failed.count(r.participant)) continue;
    first_line.try_emplace(r.participant, r.line);
    if (r.is_check) continue;
    ++rated[r.participant];
    by_system[r.system].push_back(r.rating);
    pages[{r.participant, r.page}][r.system] = r.rating;
    ++a.ratings;
  }
  for (const auto& [participant, line] : first_line)
    if (!rated.count(participant))
      fail_at(source, line, "participant '" + participant + "' has attention checks but no ratings");
  a.participants = static_cast<int64_t>(first_line.size());
  a.pages = static_cast<int64_t>(pages.size());
  for (const auto& [name, values] : by_system) a.systems.push_back(name);
  if (a.systems.size() < 2) {
    long line = 0;
    for (const auto& r : rows)
      if (!r.is_check && !failed.count(r.participant)) {
        line = r.line;
        break;
      }
    fail_at(source, line, "only one system ('" + a.systems.front() +
                              "') rated: the pairwise tests need at least two systems");
  }

  for (const auto& name : a.systems) {
    const auto& x = by_system[name];
    RatingSystem s;
    s.system = name;
    s.n = static_cast<int64_t>(x.size());
    s.median = stats::median(x);
    s.mean = stats::numpy_mean(x);
    bootstrap_intervals(x, options, name, s);
    a.results.push_back(s);
  }
  a.by_median.resize(a.systems.size());
  for (size_t i = 0; i < a.by_median.size(); ++i) a.by_median[i] = i;
  std::stable_sort(a.by_median.begin(), a.by_median.end(), [&](size_t x, size_t y) {
    if (a.results[x].median != a.results[y].median) return a.results[x].median > a.results[y].median;
    return a.results[x].mean > a.results[y].mean;
  });

  std::vector<double> raw;
  for (size_t i = 0; i < a.systems.size(); ++i)
    for (size_t j = i + 1; j < a.systems.size(); ++j) {
      RatingPair p;
      p.a = a.systems[i];
      p.b = a.systems[j];
      std::vector<double> d;  // in (participant, page) order
      for (const auto& [key, ratings] : pages) {
        const auto ia = ratings.find(p.a), ib = ratings.find(p.b);
        if (ia != ratings.end() && ib != ratings.end()) d.push_back(ia->second - ib->second);
      }
      p.test = stats::wilcoxon_signed_rank(d);
      p.better = p.test.r_plus > p.test.r_minus ? 1 : p.test.r_plus < p.test.r_minus ? -1 : 0;
      raw.push_back(p.test.p);
      a.pairs.push_back(p);
    }
  const auto holm = stats::holm_adjust(raw);
  for (size_t k = 0; k < a.pairs.size(); ++k) {
    a.pairs[k].p_holm = holm[k];
    a.pairs[k].significant = !std::isnan(holm[k]) && holm[k] < options.alpha && a.pairs[k].better != 0;
  }
  return a;
}

nlohmann::json rating_to_json(const RatingAnalysis& a) {
  using nlohmann::json;
  json j;
  j["design"] = "rating";
  j["ratings"] = a.ratings;
  j["participants"] = a.participants;
  j["pages"] = a.pages;
  j["excluded_participants"] = a.excluded;
  j["attention_checks"] = {{"checks", a.checks}, {"failed", a.checks_failed}, {"tolerance", a.options.tolerance}};
  j["systems"] = a.systems;
  json order = json::array();
  for (size_t i : a.by_median) order.push_back(a.systems[i]);
  j["by_median"] = order;
  j["bootstrap"] = {{"resamples", a.options.bootstrap}, {"seed", a.options.seed}, {"level", 0.95},
                    {"method", "percentile; each system's ratings resampled with replacement"}};
  j["alpha"] = a.options.alpha;
  j["pair_keys"] = "\"A|B\" with A < B (byte order); d = rating(A) - rating(B) per participant and page; "
                   "better 1: A rated higher (r_plus > r_minus), -1: B";
  json sys = json::object();
  for (const auto& s : a.results)
    sys[s.system] = {{"n", s.n}, {"median", s.median}, {"median_ci", {s.median_low, s.median_high}},
                     {"mean", s.mean}, {"mean_ci", {s.mean_low, s.mean_high}}};
  j["rating"] = sys;
  json w = json::object();
  for (const auto& p : a.pairs)
    w[p.a + "|" + p.b] = {{"n", p.test.n}, {"zeros", p.test.zeros}, {"statistic", p.test.statistic},
                          {"r_plus", p.test.r_plus}, {"r_minus", p.test.r_minus},
                          {"method", p.test.exact ? "exact" : "approx"}, {"p", p.test.p}, {"p_holm", p.p_holm},
                          {"significant", p.significant}, {"better", p.better}};
  j["wilcoxon"] = w;
  return j;
}

std::string rating_markdown(const RatingAnalysis& a) {
  std::ostringstream o;
  o << "# Human-likeness rating study\n\n"
    << a.ratings << " ratings (0-100) on " << a.pages << " pages by " << a.participants << " participants, "
    << a.systems.size() << " systems. Attention checks: " << a.checks << ", " << a.checks_failed << " missed (tolerance "
    << fmt_num(a.options.tolerance, "%g") << "); " << a.excluded.size() << " participant(s) excluded"
    << (a.excluded.empty() ? "" : ":");
  for (size_t k = 0; k < a.excluded.size(); ++k) o << (k ? ", " : " ") << a.excluded[k];
  o << ".\n\n| System | Median | 95% CI | Mean | 95% CI | n |\n|---|---:|---:|---:|---:|---:|\n";
  for (size_t i : a.by_median) {
    const auto& s = a.results[i];
    o << "| " << s.system << " | " << fmt_num(s.median) << " | [" << fmt_num(s.median_low) << ", "
      << fmt_num(s.median_high) << "] | " << fmt_num(s.mean, "%.2f") << " | [" << fmt_num(s.mean_low, "%.2f") << ", "
      << fmt_num(s.mean_high, "%.2f") << "] | " << s.n << " |\n";
  }
  o << "\nIntervals: percentile bootstrap, " << a.options.bootstrap << " resamples, seed " << a.options.seed
    << ".\n\nPairwise two-sided Wilcoxon signed-rank tests on ratings paired by participant and page, "
       "Holm-Bonferroni adjusted (significant: p_Holm < "
    << fmt_num(a.options.alpha, "%g") << "):\n\n| Pair | n | W | p | p (Holm) | Higher |\n|---|---:|---:|---:|---:|---|\n";
  for (const auto& p : a.pairs)
    o << "| " << p.a << " − " << p.b << " | " << p.test.n << " | " << fmt_num(p.test.statistic, "%g") << " | "
      << fmt_p(p.test.p) << (p.test.exact ? "" : " ᵃ") << " | " << fmt_p(p.p_holm) << " | "
      << (p.significant ? (p.better > 0 ? p.a : p.b) : "n.s.") << " |\n";
  o << "\nᵃ normal approximation (zeros among the differences, or n > 50); the others exact.\n\n"
    << "Significance (row vs column): + row rated significantly higher, − lower, · no significant difference.\n\n|  |";
  for (size_t c : a.by_median) o << " " << a.systems[c] << " |";
  o << "\n|---|";
  for (size_t k = 0; k < a.by_median.size(); ++k) o << ":-:|";
  o << "\n";
  for (size_t r : a.by_median) {
    o << "| " << a.systems[r] << " |";
    for (size_t c : a.by_median) {
      const int v = r == c ? 2 : row_vs_col(a, r, c);
      o << " " << (v == 2 ? "" : v > 0 ? "+" : v < 0 ? "−" : "·") << " |";
    }
    o << "\n";
  }
  return o.str();
}

std::string rating_latex(const RatingAnalysis& a) {
  std::ostringstream o;
  o << "% llanim study: human-likeness rating study (GENEA style). Needs \\usepackage{booktabs}.\n"
    << "\\begin{table}[t]\n\\centering\n\\begin{tabular}{lcccr}\n\\toprule\n"
       "System & Median & 95\\% CI & Mean & $n$ \\\\\n\\midrule\n";
  for (size_t i : a.by_median) {
    const auto& s = a.results[i];
    o << latex_escape(s.system) << " & " << fmt_num(s.median) << " & $[" << fmt_num(s.median_low) << ", "
      << fmt_num(s.median_high) << "]$ & $" << fmt_num(s.mean, "%.2f") << "\\,[" << fmt_num(s.mean_low, "%.2f")
      << ", " << fmt_num(s.mean_high, "%.2f") << "]$ & " << s.n << " \\\\\n";
  }
  o << "\\bottomrule\n\\end{tabular}\n\\caption{Human-likeness ratings (0--100): median and mean with 95\\% "
       "percentile-bootstrap intervals ("
    << a.options.bootstrap << " resamples); " << a.participants << " participants, " << a.excluded.size()
    << " excluded for missed attention checks.}\n\\end{table}\n\n"
    << "\\begin{table}[t]\n\\centering\n\\begin{tabular}{lrrrr}\n\\toprule\n"
       "Pair & $n$ & $W$ & $p$ & $p_\\text{Holm}$ \\\\\n\\midrule\n";
  for (const auto& p : a.pairs)
    o << latex_escape(p.a) << " -- " << latex_escape(p.b) << " & " << p.test.n << " & " << fmt_num(p.test.statistic, "%g")
      << " & $" << latex_p(p.test.p) << "$ & $" << latex_p(p.p_holm) << "$ \\\\\n";
  o << "\\bottomrule\n\\end{tabular}\n\\caption{Two-sided Wilcoxon signed-rank tests on ratings paired by "
       "participant and page, Holm--Bonferroni adjusted.}\n\\end{table}\n";
  return o.str();
}

std::string rating_significance_svg(const RatingAnalysis& a) {
  const size_t k = a.by_median.size();
  size_t longest = 1;
  for (const auto& s : a.systems) longest = std::max(longest, s.size());
  const double cell = 26.0, label = 12.0 + 6.5 * static_cast<double>(longest);
  const double left = label, top = label, height = top + cell * k + 64;
  const double width = std::max(left + cell * k + 16, 380.0);  // room for the caption line
  std::ostringstream o;
  o << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << width << "\" height=\"" << height
    << "\" viewBox=\"0 0 " << width << " " << height << "\" font-family=\"sans-serif\" font-size=\"11\">\n"
    << "<rect width=\"100%\" height=\"100%\" fill=\"#ffffff\"/>\n";
  for (size_t c = 0; c < k; ++c) {
    const double x = left + cell * (c + 0.5);
    o << "<text transform=\"translate(" << x + 4 << "," << top - 6 << ") rotate(-90)\">"
      << xml_escape(a.systems[a.by_median[c]]) << "</text>\n";
  }
  for (size_t r = 0; r < k; ++r) {
    const double y = top + cell * r;
    o << "<text x=\"" << left - 6 << "\" y=\"" << y + cell * 0.5 + 4 << "\" text-anchor=\"end\">"
      << xml_escape(a.systems[a.by_median[r]]) << "</text>\n";
    for (size_t c = 0; c < k; ++c) {
      const double x = left + cell * c;
      const size_t ri = a.by_median[r], ci = a.by_median[c];
      if (r == c) {
        o << "<rect x=\"" << x << "\" y=\"" << y << "\" width=\"" << cell << "\" height=\"" << cell
          << "\" fill=\"#ffffff\" stroke=\"#444444\"/><line x1=\"" << x << "\" y1=\"" << y << "\" x2=\"" << x + cell
          << "\" y2=\"" << y + cell << "\" stroke=\"#444444\"/>\n";
        continue;
      }
      const int v = row_vs_col(a, ri, ci);
      const char* fill = v > 0 ? "#ffffff" : v < 0 ? "#000000" : "#9a9a9a";
      o << "<rect x=\"" << x << "\" y=\"" << y << "\" width=\"" << cell << "\" height=\"" << cell << "\" fill=\""
        << fill << "\" stroke=\"#444444\"><title>" << xml_escape(a.systems[ri]) << " vs " << xml_escape(a.systems[ci])
        << (v > 0 ? ": significantly higher" : v < 0 ? ": significantly lower" : ": no significant difference")
        << "</title></rect>\n";
    }
  }
  const double ly = top + cell * k + 18;
  const struct { const char* fill; const char* text; } legend[] = {
      {"#ffffff", "row higher"}, {"#000000", "row lower"}, {"#9a9a9a", "n.s."}};
  double lx = 8;
  for (const auto& l : legend) {
    o << "<rect x=\"" << lx << "\" y=\"" << ly << "\" width=\"12\" height=\"12\" fill=\"" << l.fill
      << "\" stroke=\"#444444\"/><text x=\"" << lx + 16 << "\" y=\"" << ly + 10 << "\">" << l.text << "</text>\n";
    lx += 90;
  }
  o << "<text x=\"8\" y=\"" << ly + 32 << "\" fill=\"#444444\">Wilcoxon signed-rank, Holm-adjusted, alpha "
    << fmt("%g", a.options.alpha) << "; systems by median rating</text>\n</svg>\n";
  return o.str();
}

void write_rating_report(const RatingAnalysis& a, const fs::path& out_dir) {
  fs::create_directories(out_dir);
  fs_util::write_file_atomic(out_dir / "study.json", rating_to_json(a).dump(2) + "\n");
  fs_util::write_file_atomic(out_dir / "study.md", rating_markdown(a));
  fs_util::write_file_atomic(out_dir / "study.tex", rating_latex(a));
  fs_util::write_file_atomic(out_dir / "significance.svg", rating_significance_svg(a));
}

}  // namespace llanim::eval
