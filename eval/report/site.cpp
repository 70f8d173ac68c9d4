// Runs, clips and output directories of the report and study pages (see site.h).
#include "eval/report/site.h"

#include <algorithm>
#include <set>
#include <unistd.h>

#include "core/config/config.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/genea.h"
#include "data/tsv.h"
#include "eval/report/web_assets.h"

namespace llanim::eval::report {

namespace {

bool is_run(const fs::path& d) {
  return fs::exists(d / "config.yaml") && (fs::exists(d / "checkpoints") || fs::exists(d / "metrics.jsonl"));
}

}  // namespace

void require_web_pages() {
  if (!web_pages_built())
    throw Error("this llanim was built without its web pages (web/node_modules missing): run scripts/setup.sh, which "
                "installs them with npm, then rebuild");
}

std::vector<Run> find_runs(const fs::path& dir) {
  if (!fs::is_directory(dir)) fail(dir, "is not a directory (give a run directory or a sweep directory)");
  std::vector<Run> runs;
  if (is_run(dir)) {
    runs.push_back({fs::absolute(dir).lexically_normal().filename().string(), dir});
    return runs;
  }
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory() && is_run(e.path())) runs.push_back({e.path().filename().string(), e.path()});
  std::sort(runs.begin(), runs.end(), [](const Run& a, const Run& b) { return a.name < b.name; });
  if (runs.empty()) fail(dir, "holds no run (no subdirectory with config.yaml and checkpoints/ or metrics.jsonl)");
  return runs;
}

DataSource resolve_data(const fs::path& runs_dir, const std::vector<Run>& runs, const std::string& data_root,
                        const std::string& split) {
  DataSource d;
  d.root = data_root;
  d.split = split;
  // The sweep's resolved config, else the first run's.
  // (For one run its own config is both; its sweep.split is the default, val.)
  const fs::path file = fs::exists(runs_dir / "config.yaml") ? runs_dir / "config.yaml" : runs.front().dir / "config.yaml";
  if (fs::exists(file)) {
    const auto cfg = config::Config::load(file);
    if (d.root.empty() && !cfg.is_null("data.root")) d.root = cfg.get_string("data.root");
    if (d.split.empty() && file == runs_dir / "config.yaml") d.split = cfg.get_string("sweep.split");
  }
  if (d.split.empty()) d.split = data::kValSplit;
  if (!d.root.empty() && !fs::is_directory(d.root / d.split))
    fail(d.root / d.split, "does not exist (the data root of the runs; give --data ROOT or --split S)");
  return d;
}

std::vector<Clip> find_clips(const std::vector<Run>& runs, const DataSource& data) {
  std::map<std::string, Clip> clips;
  bool first = true;
  for (const auto& r : runs) {
    const fs::path gen = r.dir / "generated" / data.split;
    std::set<std::string> here;
    if (fs::is_directory(gen))
      for (const auto& e : fs::directory_iterator(gen)) {
        const std::string f = e.path().filename().string();
        const std::string suffix = "_main-agent.bvh";
        if (f.size() > suffix.size() && f.compare(f.size() - suffix.size(), suffix.size(), suffix) == 0) {
          const std::string name = f.substr(0, f.size() - suffix.size());
          here.insert(name);
          if (first) clips[name].name = name;
          if (clips.count(name)) clips[name].motion[r.name] = e.path();
        }
      }
    for (auto it = clips.begin(); it != clips.end();) it = here.count(it->first) ? std::next(it) : clips.erase(it);
    first = false;
  }
  std::vector<Clip> out;
  for (auto& [name, c] : clips) {
    if (!data.root.empty()) {
      const fs::path base = data.root / data.split / "main-agent";
      const fs::path bvh = base / "bvh" / (name + "_main-agent.bvh"), wav = base / "wav" / (name + "_main-agent.wav"),
                     tsv = base / "tsv" / (name + "_main-agent.tsv");
      if (fs::exists(bvh)) c.motion[kGroundTruth] = bvh;
      if (fs::exists(wav)) c.wav = wav;
      if (fs::exists(tsv)) c.tsv = tsv;
    }
    out.push_back(c);
  }
  return out;
}

std::string js_assignment(const std::string& name, const nlohmann::json& value) {
  return "window." + name + " = " + value.dump() + ";\n";
}

nlohmann::json write_clip(const fs::path& site, const Clip& clip, const std::vector<std::string>& systems) {
  nlohmann::json bvh = nlohmann::json::object();
  for (const auto& s : systems) {
    const auto it = clip.motion.find(s);
    if (it == clip.motion.end()) throw Error("clip " + clip.name + ": no motion of '" + s + "'");
    bvh[s] = fs_util::read_file(it->second);
  }
  nlohmann::json words = nlohmann::json::array();
  if (!clip.tsv.empty())
    for (const auto& w : data::read_transcript(clip.tsv)) words.push_back({w.start, w.end, w.text});
  nlohmann::json payload{{"bvh", bvh}, {"words", words}};
  fs::create_directories(site / "clips");
  const std::string script = "clips/" + clip.name + ".js";
  fs_util::write_file_atomic(site / script, "LlanimWeb.registerClip(" + nlohmann::json(clip.name).dump() + ", " +
                                                payload.dump() + ");\n");
  nlohmann::json entry{{"name", clip.name}, {"script", script}, {"audio", nullptr}};
  if (!clip.wav.empty()) {
    fs::create_directories(site / "audio");
    fs::copy_file(clip.wav, site / "audio" / (clip.name + ".wav"), fs::copy_options::overwrite_existing);
    entry["audio"] = "audio/" + clip.name + ".wav";
  }
  return entry;
}

SiteDir::SiteDir(const fs::path& out, const std::string& marker) : out_(out), marker_(marker) {
  if (fs::exists(out_) && !(fs::is_directory(out_) && (fs::is_empty(out_) || fs::exists(out_ / marker_))))
    fail(out_, "exists and is not a site written by llanim (no " + marker_ + "); choose another --out");
  tmp_ = out_;
  tmp_ += ".tmp-" + std::to_string(::getpid());
  fs::remove_all(tmp_);
  fs::create_directories(tmp_);
}

SiteDir::~SiteDir() {
  if (!committed_) {
    std::error_code ec;
    fs::remove_all(tmp_, ec);
  }
}

void SiteDir::write(const std::string& relative, const std::string& bytes) {
  const fs::path p = tmp_ / relative;
  fs::create_directories(p.parent_path());
  fs_util::write_file_atomic(p, bytes);
}

void SiteDir::write_page_and_commit(const std::string& index_html, const std::string& data_file,
                                    const std::string& var, const nlohmann::json& data) {
  write("llanim-web.js", web_bundle_js());
  write("style.css", style_css());
  write("index.html", index_html);
  write(data_file, js_assignment(var, data));
  commit();
}

void SiteDir::commit() {
  if (!fs::exists(tmp_ / marker_)) throw Error(tmp_.string() + ": incomplete site (no " + marker_ + ")");
  fs::path old;
  if (fs::exists(out_)) {
    old = out_;
    old += ".old-" + std::to_string(::getpid());
    fs::rename(out_, old);
  }
  fs::rename(tmp_, out_);
  committed_ = true;
  if (!old.empty()) fs::remove_all(old);
}

}  // namespace llanim::eval::report
