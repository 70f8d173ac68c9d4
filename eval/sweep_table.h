// The sweep's table files, the paper's Table 1 over an ablation: table.md, table.csv and table.tex
// written together from one list of rows, and table.csv read back for `llanim report`. This file
// is the one that knows table.csv's layout (docs/formats.md): variant, seed,
// each chosen column with `_ci_low` / `_ci_high`, `movement_<part>` per body part, checkpoint and
// clips; a last row "real" holds the real motion's own values where a column has one.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "eval/evaluate.h"
#include "eval/metrics_table.h"

namespace llanim::eval {

// One system of the table: a run's evaluation and where it came from.
struct SweepTableRow {
  std::string variant;          // model.variant ("audio"), table.csv's first cell
  int64_t seed = 0;
  std::string checkpoint;       // the checkpoint directory generated from ("step-00004950")
  std::string checkpoint_note;  // "best = step-00004950 (epoch 33, train.select: last)", for table.md
  EvaluationReport report;      // report.name is the row's label
};

struct SweepTable {
  std::string split;                 // the split generated and evaluated
  std::vector<TableColumn> columns;  // sweep.columns
  std::vector<SweepTableRow> rows;
  std::string method;                // how every run was trained, table.md's last paragraph ("" for none)
};

// table.md: the metrics table, recall per gesture and movement per body part where there are
// any, the checkpoints and the method.
std::string sweep_table_markdown(const SweepTable& table);
// table.csv (no quoting needed: names, numbers, or empty where not computed).
std::string sweep_table_csv(const SweepTable& table);
// Writes dir/table.{md,csv,tex}, each under a temporary name renamed into place. Error when the
// table has no rows.
void write_sweep_table(const std::filesystem::path& dir, const SweepTable& table);

// table.csv read back for display (`llanim report`): each column's `_ci_low` / `_ci_high` folded
// into its cell as "value [low, high]", numbers at the column's decimals. Error naming the file
// on a row with another number of cells than the header.
struct TableCsv {
  std::vector<std::string> columns;
  std::vector<std::vector<std::string>> rows;
};
TableCsv read_table_csv(const std::filesystem::path& file);

}  // namespace llanim::eval
