// The configurable comparison table (see metrics_table.h).
#include "eval/metrics_table.h"

#include <cstdio>
#include <sstream>

#include "core/util/error.h"
#include "core/util/fs.h"
#include "eval/text_format.h"

namespace llanim::eval {

namespace {

using text_format::fmt;


using text_format::latex_escape;

const Metric* field_of(const EvaluationReport& r, const char* key) {
  const auto it = r.field.find(key);
  return it == r.field.end() ? nullptr : &it->second;
}

#define LLANIM_FIELD(key) [](const EvaluationReport& r) { return field_of(r, key); }

}  // namespace

const std::vector<TableColumn>& table_columns() {
  static const std::vector<TableColumn> columns = {
      {"fgd", "FGD", "FGD $\\downarrow$", 2, [](const EvaluationReport& r) { return &r.fgd; }, nullptr},
      {"fgd_trn", "FGD (trn)", "FGD$_{trn}$ $\\downarrow$", 2, [](const EvaluationReport& r) { return &r.fgd_trn; }, nullptr},
      {"fd_k", "FD_k", "FD$_k$ $\\downarrow$", 2, [](const EvaluationReport& r) { return &r.fd_k; }, nullptr},
      {"fd_g", "FD_g", "FD$_g$ $\\downarrow$", 2, [](const EvaluationReport& r) { return &r.fd_g; }, nullptr},
      {"ba", "BA", "BA $\\uparrow$", 3, [](const EvaluationReport& r) { return &r.ba; },
       [](const EvaluationReport& r) { return &r.ba_real; }},
      {"semantic_recall", "semantic recall", "Recall $\\uparrow$", 3,
       [](const EvaluationReport& r) { return &r.semantic_recall; },
       [](const EvaluationReport& r) { return &r.semantic_recall_real; }},
      {"movement", "movement", "Movement", 2, [](const EvaluationReport& r) { return &r.movement; }, nullptr},
      {"jerk", "jerk (cm/s^3)", "Jerk", 1, LLANIM_FIELD("jerk.generated"), LLANIM_FIELD("jerk.real")},
      {"acceleration", "acceleration (cm/s^2)", "Acc.", 1, LLANIM_FIELD("acceleration.generated"),
       LLANIM_FIELD("acceleration.real")},
      {"hellinger_speed", "Hellinger (speed)", "HD$_{speed}$ $\\downarrow$", 4, LLANIM_FIELD("hellinger_speed"), nullptr},
      {"cca", "CCA", "CCA $\\uparrow$", 6, LLANIM_FIELD("cca.global"), nullptr},
      {"cca_mean", "CCA (clip mean)", "CCA$_{mean}$ $\\uparrow$", 6, LLANIM_FIELD("cca.mean"), nullptr},
      {"l1div", "L1div (cm)", "L1div", 2, LLANIM_FIELD("l1div.generated"), LLANIM_FIELD("l1div.real")},
      {"diversity", "diversity (cm)", "Div.", 2, LLANIM_FIELD("diversity.generated"), LLANIM_FIELD("diversity.real")},
      {"gac_dice", "GAC Dice", "GAC $\\uparrow$", 4, LLANIM_FIELD("gac_dice"), nullptr},
      {"bc", "BC", "BC", 4, LLANIM_FIELD("bc.generated"), LLANIM_FIELD("bc.real")},
      {"bc_corrected", "BC (corrected)", "BC$_{c}$", 4, LLANIM_FIELD("bc_corrected.generated"),
       LLANIM_FIELD("bc_corrected.real")},
  };
  return columns;
}

std::vector<TableColumn> parse_table_columns(const std::vector<std::string>& names, const std::string& key) {
  std::vector<TableColumn> out;
  for (const auto& n : names) {
    const TableColumn* found = nullptr;
    for (const auto& c : table_columns())
      if (c.name == n) found = &c;
    if (!found) {
      std::string known;
      for (const auto& c : table_columns()) known += (known.empty() ? "" : ", ") + c.name;
      fail_config(key, "unknown column '" + n + "' (known: " + known + ")");
    }
    out.push_back(*found);
  }
  if (out.empty()) fail_config(key, "names no column");
  return out;
}

std::vector<TableColumn> default_table_columns() {
  return parse_table_columns({"fgd", "fd_k", "fd_g", "ba", "semantic_recall", "movement"}, "columns");
}

bool has_real_row(const std::vector<const EvaluationReport*>& reports, const std::vector<TableColumn>& columns) {
  if (reports.empty()) return false;
  for (const auto& c : columns)
    if (c.real) {
      const Metric* m = c.real(*reports.front());
      if (m && m->value) return true;
    }
  return false;
}

std::string metrics_table_markdown(const std::vector<const EvaluationReport*>& reports,
                                   const std::vector<TableColumn>& columns) {
  std::ostringstream o;
  o << "| system |";
  for (const auto& c : columns) o << " " << c.label << " |";
  o << "\n|---|";
  for (size_t i = 0; i < columns.size(); ++i) o << "---:|";
  o << "\n";
  const auto row = [&](const std::string& name, const EvaluationReport& r, bool real) {
    o << "| " << name << " |";
    for (const auto& c : columns) {
      const Metric* m = real ? (c.real ? c.real(r) : nullptr) : c.generated(r);
      std::string s = m ? fmt(m->value, c.decimals) : "";
      if (m && m->value && m->ci_low && m->ci_high) s += " [" + fmt(m->ci_low, c.decimals) + ", " + fmt(m->ci_high, c.decimals) + "]";
      o << " " << s << " |";
    }
    o << "\n";
  };
  for (const auto* r : reports) row(r->name, *r, false);
  if (has_real_row(reports, columns)) row("real motion", *reports.front(), true);
  return o.str();
}

std::string metrics_table_latex(const std::vector<const EvaluationReport*>& reports,
                                const std::vector<TableColumn>& columns) {
  std::ostringstream o;
  o << "% llanim: [95% bootstrap interval over clips] where computed, -- where not; docs/metrics.md and\n"
       "% docs/field_metrics.md define the columns.\n";
  o << "\\begin{tabular}{l" << std::string(columns.size(), 'c') << "}\n\\hline\nSystem";
  for (const auto& c : columns) o << " & " << c.latex;
  o << " \\\\\n\\hline\n";
  const auto row = [&](const std::string& name, const EvaluationReport& r, bool real) {
    o << latex_escape(name);
    for (const auto& c : columns) {
      const Metric* m = real ? (c.real ? c.real(r) : nullptr) : c.generated(r);
      std::string s = "--";
      if (m && m->value) {
        s = fmt(m->value, c.decimals);
        if (m->ci_low && m->ci_high)
          s += " {\\scriptsize [" + fmt(m->ci_low, c.decimals) + ", " + fmt(m->ci_high, c.decimals) + "]}";
      }
      o << " & " << s;
    }
    o << " \\\\\n";
  };
  for (const auto* r : reports) row(r->name, *r, false);
  if (has_real_row(reports, columns)) {
    o << "\\hline\n";
    row("Real motion", *reports.front(), true);
  }
  o << "\\hline\n\\end{tabular}\n";
  return o.str();
}

std::vector<std::string> table_csv_header(const std::vector<TableColumn>& columns) {
  std::vector<std::string> h;
  for (const auto& c : columns) {
    h.push_back(c.name);
    h.push_back(c.name + "_ci_low");
    h.push_back(c.name + "_ci_high");
  }
  return h;
}

std::vector<std::string> table_csv_cells(const EvaluationReport& report, const std::vector<TableColumn>& columns,
                                         bool real_row) {
  std::vector<std::string> cells;
  const auto num = [](const std::optional<double>& v) {
    if (!v) return std::string();
    char b[64];
    std::snprintf(b, sizeof b, "%.9g", *v);
    return std::string(b);
  };
  for (const auto& c : columns) {
    const Metric* m = real_row ? (c.real ? c.real(report) : nullptr) : c.generated(report);
    cells.push_back(m ? num(m->value) : "");
    cells.push_back(m && m->value ? num(m->ci_low) : "");
    cells.push_back(m && m->value ? num(m->ci_high) : "");
  }
  return cells;
}

}  // namespace llanim::eval
