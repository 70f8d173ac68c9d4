// `llanim report --runs DIR [--runs DIR ...] [--eval DIR] --out DIR`: a static site to watch the results in a
// browser, opened from disk with no network: the three.js skeleton player (ground truth and every
// run's generated motion side by side, with the clip's audio and words), the training curves of
// every term in the runs' metrics.jsonl, and the metric tables (the sweep's table.csv, every
// evaluation's metrics.json) with their figures.
#include <cstdio>
#include <ctime>
#include <memory>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "apps/llanim/command.h"
#include "core/config/config.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/json_file.h"
#include "core/motion/body_parts.h"
#include "eval/report/site.h"
#include "eval/report/web_assets.h"
#include "train/metrics_log.h"

namespace llanim::cli {
namespace {

namespace fs = std::filesystem;
namespace report = eval::report;

struct ReportArgs {
  ConfigOptions config;
  std::vector<std::string> runs;
  std::string eval, out, data, split;
};

// The runs of every --runs directory. Where two have the same name (the same variant in two
// sweeps, e.g. one trained in float32 and one in bf16), every run is named DIR:RUN after its
// directory's parent, so that the curves and players tell them apart.
std::vector<report::Run> find_all_runs(const std::vector<std::string>& dirs) {
  std::vector<report::Run> runs;
  for (const auto& d : dirs)
    for (auto& r : report::find_runs(d)) runs.push_back(std::move(r));
  std::set<std::string> names;
  bool clash = false;
  for (const auto& r : runs) clash |= !names.insert(r.name).second;
  if (clash)
    for (auto& r : runs) r.name = fs::absolute(r.dir).lexically_normal().parent_path().filename().string() + ":" + r.name;
  names.clear();
  for (const auto& r : runs)
    if (!names.insert(r.name).second)
      fail(r.dir, "run " + r.name + " is there twice (the same --runs given twice, or sweeps in directories of one name)");
  return runs;
}

// {term: [[step, value], ...]} of a metrics.jsonl: training lines by their terms, validation
// lines by theirs (val_*); at most `max_points` per term (evenly thinned).
nlohmann::json read_curves(const fs::path& file, size_t max_points) {
  std::map<std::string, std::vector<std::pair<double, double>>> series;
  for (const auto& r : train::read_metrics_log(file))
    for (const auto& [k, v] : r.values)
      if (k != "frames_per_s") series[k].push_back({static_cast<double>(r.step), v});
  nlohmann::json out = nlohmann::json::object();
  for (auto& [k, pts] : series) {
    nlohmann::json a = nlohmann::json::array();
    const size_t stride = std::max<size_t>(1, (pts.size() + max_points - 1) / max_points);
    for (size_t i = 0; i < pts.size(); i += stride) a.push_back({pts[i].first, pts[i].second});
    if ((pts.size() - 1) % stride != 0) a.push_back({pts.back().first, pts.back().second});
    out[k] = a;
  }
  return out;
}

std::vector<std::string> split_csv_line(const std::string& line) {
  std::vector<std::string> f;
  std::string cur;
  for (char c : line) {
    if (c == ',') {
      f.push_back(cur);
      cur.clear();
    } else if (c != '\r') {
      cur += c;
    }
  }
  f.push_back(cur);
  return f;
}

nlohmann::json csv_table(const std::string& title, const fs::path& file) {
  std::istringstream in(fs_util::read_file(file));
  std::string line;
  nlohmann::json t{{"title", title}, {"columns", nlohmann::json::array()}, {"rows", nlohmann::json::array()}};
  bool header = true;
  while (std::getline(in, line)) {
    if (line.empty()) continue;
    if (header) t["columns"] = split_csv_line(line);
    else t["rows"].push_back(split_csv_line(line));
    header = false;
  }
  return t;
}

// The evaluation table's columns: evaluation_row's cells.
nlohmann::json evaluation_columns() {
  nlohmann::json c = {"system", "FGD", "FD_k", "FD_g", "BA", "BA of the real motion", "semantic recall", "movement"};
  for (const auto& part : motion::body_parts()) c.push_back("movement: " + part);
  c.push_back("clips");
  return c;
}

// One row of the evaluation table from an `llanim evaluate` metrics.json.
nlohmann::json evaluation_row(const std::string& name, const fs::path& file) {
  const nlohmann::json m = read_json_file(file);
  auto cell = [&](const char* key, int digits) -> nlohmann::json {
    if (!m.contains(key) || !m[key].is_number()) return nullptr;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", digits, m[key].get<double>());
    std::string s = buf;
    // The 95% interval: [lo, hi] (bootstrap over clips), or a half-width.
    const nlohmann::json ci = m.contains("ci95") && m["ci95"].is_object() && m["ci95"].contains(key) ? m["ci95"][key]
                                                                                                   : nlohmann::json();
    if (ci.is_number()) {
      std::snprintf(buf, sizeof buf, " ± %.*f", digits, ci.get<double>());
      s += buf;
    } else if (ci.is_array() && ci.size() == 2 && ci[0].is_number() && ci[1].is_number()) {
      std::snprintf(buf, sizeof buf, " [%.*f, %.*f]", digits, ci[0].get<double>(), digits, ci[1].get<double>());
      s += buf;
    }
    return s;
  };
  auto row = nlohmann::json::array({name, cell("fgd", 2), cell("fd_k", 2), cell("fd_g", 2), cell("ba", 3), cell("ba_real", 3),
                                    cell("semantic_recall", 3), cell("movement", 2)});
  const nlohmann::json parts = m.value("movement_by_part", nlohmann::json::object());
  for (const auto& part : motion::body_parts()) {
    if (!parts.contains(part) || !parts[part].is_number()) {
      row.push_back(nullptr);
      continue;
    }
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.2f", parts[part].get<double>());
    row.push_back(buf);
  }
  row.push_back(m.value("n", nlohmann::json::object()).value("fd_k", 0));
  return row;
}

Registrar reg("report", "Write a static HTML report: 3D motion player, training curves, metric tables", [](CLI::App& sub) {
  auto args = std::make_shared<ReportArgs>();
  add_config_options(sub, args->config);
  sub.add_option("--runs", args->runs,
                 "a sweep directory (its runs) or one run directory; more than one (--runs A --runs B) overlays their "
                 "curves and players, runs of the same name then shown as DIR:RUN")
      ->required();
  sub.add_option("--eval", args->eval,
                 "an `llanim evaluate` output directory (metrics.json), or a directory of them, for the tables "
                 "(runs' own eval/ directories are always included)");
  sub.add_option("--out", args->out, "site directory to write (index.html opens from disk)")->required();
  sub.add_option("--data", args->data, "GENEA-layout data root for ground truth, audio and words (default: the runs' data.root)");
  sub.add_option("--split", args->split, "split whose generated clips to play (default: the sweep's, else val)");
  sub.callback([args] {
    const auto cfg = args->config.resolve();
    report::require_web_pages();
    const fs::path runs_dir = args->runs.front();
    const auto runs = find_all_runs(args->runs);
    const auto data = report::resolve_data(runs_dir, runs, args->data, args->split);
    auto clips = report::find_clips(runs, data);
    const size_t max_clips = static_cast<size_t>(std::max<int64_t>(0, cfg.get_int("report.max_clips")));
    if (clips.size() > max_clips) clips.resize(max_clips);

    report::SiteDir site(args->out, "report-data.js");
    std::vector<std::string> systems;
    if (!clips.empty() && clips.front().motion.count(report::kGroundTruth)) systems.push_back(report::kGroundTruth);
    for (const auto& r : runs) systems.push_back(r.name);
    nlohmann::json clip_entries = nlohmann::json::array();
    for (const auto& c : clips) {
      std::vector<std::string> here;
      for (const auto& s : systems)
        if (c.motion.count(s)) here.push_back(s);
      clip_entries.push_back(report::write_clip(site.path(), c, here));
    }

    const size_t max_points = static_cast<size_t>(std::max<int64_t>(2, cfg.get_int("report.max_curve_points")));
    nlohmann::json run_entries = nlohmann::json::array();
    for (const auto& r : runs) {
      const fs::path m = r.dir / "metrics.jsonl";
      run_entries.push_back({{"name", r.name}, {"curves", fs::exists(m) ? read_curves(m, max_points) : nlohmann::json::object()}});
    }

    nlohmann::json tables = nlohmann::json::array(), figures = nlohmann::json::array();
    for (const fs::path dir : args->runs)
      if (fs::exists(dir / "table.csv")) tables.push_back(csv_table("Sweep (" + (dir / "table.csv").string() + ")", dir / "table.csv"));
    nlohmann::json eval_rows = nlohmann::json::array();
    auto add_eval = [&](const std::string& name, const fs::path& dir) {
      eval_rows.push_back(evaluation_row(name, dir / "metrics.json"));
      for (const auto& e : fs::directory_iterator(dir))
        if (e.path().extension() == ".svg") {
          const std::string rel = "figures/" + name + "-" + e.path().filename().string();
          site.write(rel, fs_util::read_file(e.path()));
          figures.push_back({{"title", name + ": " + e.path().stem().string()}, {"src", rel}});
        }
    };
    for (const auto& r : runs)
      if (fs::exists(r.dir / "eval" / "metrics.json")) add_eval(r.name, r.dir / "eval");
    if (!args->eval.empty()) {
      const fs::path e = args->eval;
      if (fs::exists(e / "metrics.json")) add_eval(e.filename().string(), e);
      else if (fs::is_directory(e)) {
        bool any = false;
        for (const auto& d : fs::directory_iterator(e))
          if (fs::exists(d.path() / "metrics.json")) {
            add_eval(d.path().filename().string(), d.path());
            any = true;
          }
        if (!any) fail(e, "holds no metrics.json (an `llanim evaluate --out` directory, or a directory of them)");
      } else {
        fail(e, "does not exist");
      }
    }
    if (!eval_rows.empty())
      tables.push_back({{"title", "Evaluation (" + data.split + ")"},
                        {"columns", evaluation_columns()},
                        {"rows", eval_rows}});

    char when[32];
    const std::time_t now = std::time(nullptr);
    std::strftime(when, sizeof when, "%Y-%m-%d %H:%M", std::localtime(&now));
    const nlohmann::json page{{"title", cfg.get_string("report.title")}, {"generated_at", when}, {"split", data.split},
                              {"systems", systems}, {"clips", clip_entries}, {"runs", run_entries},
                              {"tables", tables}, {"figures", figures}};
    site.write_page_and_commit(report::report_html(), "report-data.js", "LLANIM_REPORT", page);
    std::printf("report: %zu run(s), %zu clip(s) of %s, %zu table(s) -> %s/index.html\n", runs.size(), clips.size(),
                data.split.c_str(), tables.size(), args->out.c_str());
  });
}, 75);

}  // namespace
}  // namespace llanim::cli
