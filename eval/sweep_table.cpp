// The sweep's table files (see sweep_table.h).
#include "eval/sweep_table.h"

#include <cstdio>
#include <map>
#include <sstream>

#include "core/motion/body_parts.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "eval/text_format.h"

namespace llanim::eval {

namespace {

using text_format::fmt;

std::vector<const EvaluationReport*> reports_of(const SweepTable& t) {
  std::vector<const EvaluationReport*> reports;
  for (const auto& row : t.rows) reports.push_back(&row.report);
  return reports;
}

std::string csv_line(const std::vector<std::string>& cells) {
  std::string line;
  for (size_t k = 0; k < cells.size(); ++k) line += (k ? "," : "") + cells[k];
  return line + "\n";
}

}  // namespace

std::string sweep_table_markdown(const SweepTable& t) {
  const auto reports = reports_of(t);
  std::string md = "# Ablation (" + t.split + " split)\n\n" + metrics_table_markdown(reports, t.columns);
  const std::string recall = recall_table_markdown(reports);
  if (!recall.empty()) md += "\nSemantic-gesture recall per gesture:\n\n" + recall;
  const std::string by_part = movement_table_markdown(reports);
  if (!by_part.empty()) md += "\nMovement per body part (generated / real):\n\n" + by_part;
  md += "\nCheckpoints evaluated: ";
  for (size_t i = 0; i < t.rows.size(); ++i) md += (i ? "; " : "") + t.rows[i].variant + " " + t.rows[i].checkpoint_note;
  md += "\n";
  if (!t.method.empty()) md += "\nMethod (every run; docs/method.md \"Profiles and departures\"): " + t.method + "\n";
  return md;
}

std::string sweep_table_csv(const SweepTable& t) {
  std::vector<std::string> header = {"variant", "seed"};
  for (const auto& h : table_csv_header(t.columns)) header.push_back(h);
  for (const auto& part : motion::body_parts()) header.push_back("movement_" + part);
  header.push_back("checkpoint");
  header.push_back("clips");
  std::string csv = csv_line(header);
  for (const auto& row : t.rows) {
    const EvaluationReport& r = row.report;
    std::vector<std::string> cells = {row.variant, std::to_string(row.seed)};
    for (const auto& c : table_csv_cells(r, t.columns)) cells.push_back(c);
    for (const auto& part : motion::body_parts()) {
      const auto it = r.movement_by_part.find(part);
      cells.push_back(it == r.movement_by_part.end() || !it->second.value ? std::string() : fmt(it->second.value, 4));
    }
    cells.push_back(row.checkpoint);
    cells.push_back(std::to_string(r.clips.size()));
    csv += csv_line(cells);
  }
  if (!t.rows.empty() && has_real_row(reports_of(t), t.columns)) {
    const EvaluationReport& first = t.rows.front().report;
    std::vector<std::string> cells = {"real", ""};
    for (const auto& c : table_csv_cells(first, t.columns, /*real_row=*/true)) cells.push_back(c);
    for (size_t k = 0; k < motion::body_parts().size(); ++k) cells.push_back("");
    cells.push_back("");
    cells.push_back(std::to_string(first.clips.size()));
    csv += csv_line(cells);
  }
  return csv;
}

void write_sweep_table(const std::filesystem::path& dir, const SweepTable& t) {
  if (t.rows.empty()) fail(dir, "a sweep table needs at least one evaluated run");
  fs_util::write_file_atomic(dir / "table.md", sweep_table_markdown(t));
  fs_util::write_file_atomic(dir / "table.csv", sweep_table_csv(t));
  fs_util::write_file_atomic(dir / "table.tex", metrics_table_latex(reports_of(t), t.columns));
}

TableCsv read_table_csv(const std::filesystem::path& file) {
  std::istringstream in(fs_util::read_file(file));
  std::string line;
  std::vector<std::vector<std::string>> raw;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) continue;
    std::vector<std::string> cells;
    std::string cur;
    for (const char c : line) {
      if (c == ',') {
        cells.push_back(cur);
        cur.clear();
      } else {
        cur += c;
      }
    }
    cells.push_back(cur);
    raw.push_back(std::move(cells));
  }
  TableCsv t;
  if (raw.empty()) return t;
  const auto& header = raw.front();
  for (size_t r = 1; r < raw.size(); ++r)
    if (raw[r].size() != header.size())
      fail_at(file, long(r + 1), std::to_string(raw[r].size()) + " cells, the header has " + std::to_string(header.size()));
  std::map<std::string, int> decimals;
  for (const auto& c : table_columns()) decimals[c.name] = c.decimals;
  const auto find = [&](const std::string& name) {
    for (size_t k = 0; k < header.size(); ++k)
      if (header[k] == name) return static_cast<long>(k);
    return -1L;
  };
  const auto show = [&](const std::string& cell, const std::string& column) {
    const auto it = decimals.find(column);
    if (cell.empty() || it == decimals.end()) return cell;
    try {
      return fmt(std::stod(cell), it->second);
    } catch (const std::exception&) {
      return cell;
    }
  };
  std::vector<size_t> keep;
  for (size_t k = 0; k < header.size(); ++k) {
    const auto& h = header[k];
    const bool bound = (h.size() > 7 && h.compare(h.size() - 7, 7, "_ci_low") == 0) ||
                       (h.size() > 8 && h.compare(h.size() - 8, 8, "_ci_high") == 0);
    if (bound) continue;
    keep.push_back(k);
    t.columns.push_back(h);
  }
  for (size_t r = 1; r < raw.size(); ++r) {
    std::vector<std::string> row;
    for (const size_t k : keep) {
      const std::string& name = header[k];
      std::string cell = show(raw[r][k], name);
      const long lo = find(name + "_ci_low"), hi = find(name + "_ci_high");
      if (lo >= 0 && hi >= 0 && !raw[r][size_t(lo)].empty() && !raw[r][size_t(hi)].empty())
        cell += " [" + show(raw[r][size_t(lo)], name) + ", " + show(raw[r][size_t(hi)], name) + "]";
      row.push_back(cell);
    }
    t.rows.push_back(std::move(row));
  }
  return t;
}

}  // namespace llanim::eval
