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
#include "eval/sweep_table.h"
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

nlohmann::json csv_table(const std::string& title, const fs::path& file) {
  const eval::TableCsv t = eval::read_table_csv(file);
  return {{"title", title}, {"columns", t.columns}, {"rows", t.rows}};
}

// The report's motion statistics of an evaluation (metrics.json "pictures"): the speed histogram
// as a density over 0.5 cm/s bins (10 of its 0.05 cm/s bins each) and the coverage map as the
// fraction of clips whose bones cross each cell.
nlohmann::json motion_statistics(const nlohmann::json& pictures, const std::string& side) {
  nlohmann::json out = nlohmann::json::object();
  if (pictures.contains("speed_histogram")) {
    const auto& h = pictures["speed_histogram"];
    const auto counts = h.at(side).get<std::vector<double>>();
    double total = 0;
    for (const double c : counts) total += c;
    const double width = h.value("bin_width", 0.05) * 10;
    nlohmann::json pts = nlohmann::json::array();
    for (size_t b = 0; b < counts.size(); b += 10) {
      double s = 0;
      for (size_t k = b; k < std::min(counts.size(), b + 10); ++k) s += counts[k];
      pts.push_back({(double(b) / 10 + 0.5) * width, total > 0 ? s / total / width : 0.0});
    }
    out["speed_density"] = pts;  // [[cm/s, density per cm/s], ...]
  }
  if (pictures.contains("gac_map")) {
    const auto& g = pictures["gac_map"];
    const double clips = std::max(1.0, g.value("clips", 1.0));
    const double cells_per_map_cell = 16;  // 4 x 4 raster cells
    nlohmann::json m = nlohmann::json::array();
    for (const auto& v : g.at(side)) m.push_back(v.get<double>() / (clips * cells_per_map_cell));
    out["gac"] = {{"cells", g.value("cells", 100)}, {"cell_cm", g.value("cell_cm", 2.0)}, {"x_from_cm", g.value("x_from_cm", -100.0)},
                  {"values", m}};
  }
  return out;
}

// The evaluation table's columns: evaluation_row's cells.
nlohmann::json evaluation_columns() {
  nlohmann::json c = {"system", "FGD", "FGD (trn)", "FD_k", "FD_g", "BA", "BA of the real motion", "semantic recall", "movement"};
  for (const auto& part : motion::body_parts()) c.push_back("movement: " + part);
  for (const char* f : {"jerk", "jerk (real)", "acceleration", "Hellinger (speed)", "CCA", "L1div", "diversity", "GAC Dice",
                        "BC", "BC (real)"})
    c.push_back(f);
  c.push_back("clips");
  return c;
}

// One row of the evaluation table from an `llanim evaluate` metrics.json.
nlohmann::json evaluation_row(const std::string& name, const fs::path& file) {
  const nlohmann::json m = read_json_file(file);
  // key: a metrics.json name, dotted for the field metrics ("jerk.generated").
  auto cell = [&](const std::string& key, int digits) -> nlohmann::json {
    const auto dot = key.find('.');
    const nlohmann::json none;
    const nlohmann::json& v = dot == std::string::npos
                                  ? (m.contains(key) ? m[key] : none)
                                  : (m.contains(key.substr(0, dot)) && m[key.substr(0, dot)].is_object() &&
                                             m[key.substr(0, dot)].contains(key.substr(dot + 1))
                                         ? m[key.substr(0, dot)][key.substr(dot + 1)]
                                         : none);
    if (!v.is_number()) return nullptr;
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.*f", digits, v.get<double>());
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
  auto row = nlohmann::json::array({name, cell("fgd", 2), cell("fgd_trn", 2), cell("fd_k", 2), cell("fd_g", 2), cell("ba", 3), cell("ba_real", 3),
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
  for (const auto& [key, digits] : std::vector<std::pair<std::string, int>>{
           {"jerk.generated", 1}, {"jerk.real", 1}, {"acceleration.generated", 1}, {"hellinger_speed", 4},
           {"cca.global", 6}, {"l1div.generated", 2}, {"diversity.generated", 2}, {"gac_dice", 4},
           {"bc.generated", 4}, {"bc.real", 4}})
    row.push_back(cell(key, digits));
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
    nlohmann::json statistics = nlohmann::json::array();  // per system, and the real motion first
    auto add_eval = [&](const std::string& name, const fs::path& dir) {
      eval_rows.push_back(evaluation_row(name, dir / "metrics.json"));
      const nlohmann::json m = read_json_file(dir / "metrics.json");
      if (m.contains("pictures") && m["pictures"].is_object()) {
        if (statistics.empty()) {
          auto real = motion_statistics(m["pictures"], "real");
          real["name"] = "real motion";
          statistics.push_back(real);
        }
        auto gen = motion_statistics(m["pictures"], "generated");
        gen["name"] = name;
        statistics.push_back(gen);
      }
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
                              {"tables", tables}, {"figures", figures}, {"statistics", statistics}};
    site.write_page_and_commit(report::report_html(), "report-data.js", "LLANIM_REPORT", page);
    std::printf("report: %zu run(s), %zu clip(s) of %s, %zu table(s) -> %s/index.html\n", runs.size(), clips.size(),
                data.split.c_str(), tables.size(), args->out.c_str());
  });
}, 75);

}  // namespace
}  // namespace llanim::cli
