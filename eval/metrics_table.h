// The comparison table of several systems (the paper's Table 1 form), with the columns a paper
// needs chosen by name (`sweep.columns`): one row per system with its 95% interval where
// computed, and a row for the real motion where a column has a value of its own (BA, recall,
// jerk, acceleration, L1div, diversity, BC). Markdown, LaTeX and the cells of a CSV row; the sweep's
// table files that hold them are eval/sweep_table.h.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "eval/evaluate.h"

namespace llanim::eval {

struct TableColumn {
  std::string name;     // sweep.columns entry, also the CSV header
  std::string label;    // Markdown header
  std::string latex;    // LaTeX header, with its arrow
  int decimals = 2;
  // The system's value, and the real motion's (nullptr where the column has none).
  const Metric* (*generated)(const EvaluationReport&) = nullptr;
  const Metric* (*real)(const EvaluationReport&) = nullptr;
};

// Every column there is, in a paper's order.
const std::vector<TableColumn>& table_columns();
// The named columns; Error naming `key` and the unknown name (with the known ones).
std::vector<TableColumn> parse_table_columns(const std::vector<std::string>& names, const std::string& key);
// FGD, FD_k, FD_g, BA, semantic recall, movement: the table before the field metrics.
std::vector<TableColumn> default_table_columns();

std::string metrics_table_markdown(const std::vector<const EvaluationReport*>& reports,
                                   const std::vector<TableColumn>& columns);
std::string metrics_table_latex(const std::vector<const EvaluationReport*>& reports,
                                const std::vector<TableColumn>& columns);

// The CSV row cells of one system (no quoting needed: numbers, or empty where not computed) and
// its interval bounds as `<name>_ci_low`, `<name>_ci_high`.
std::vector<std::string> table_csv_header(const std::vector<TableColumn>& columns);
std::vector<std::string> table_csv_cells(const EvaluationReport& report, const std::vector<TableColumn>& columns,
                                         bool real_row = false);
// Whether any column has a real-motion value in these reports (the table then gets that row).
bool has_real_row(const std::vector<const EvaluationReport*>& reports, const std::vector<TableColumn>& columns);

}  // namespace llanim::eval
