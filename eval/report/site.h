// What `llanim report` and `llanim study-page` share: finding the runs of a sweep (or one run),
// the clips every run generated with their ground truth, audio and words, writing one clip's data
// as a classic script (clips/<name>.js, so the pages open from disk), and the output directory,
// written under a temporary name and renamed into place.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace llanim::eval::report {

namespace fs = std::filesystem;

inline const std::string kGroundTruth = "ground-truth";   // the system name of the real motion

// Error saying how to get the web pages when this build has none (no npm packages at build time).
void require_web_pages();

struct Run {
  std::string name;   // the directory name, e.g. "cross-seed1"
  fs::path dir;
};

// `dir` is a run (it holds config.yaml and checkpoints/ or metrics.jsonl) or a directory of runs
// (a sweep: every subdirectory that is a run, by name). Error when there is none.
std::vector<Run> find_runs(const fs::path& dir);

// Where the real data of the runs is: `data_root` / `split` when given, else the sweep's or the
// first run's config (data.root, sweep.split; split "val" by default).
struct DataSource {
  fs::path root;       // empty: no ground truth, audio or words
  std::string split;
};
DataSource resolve_data(const fs::path& runs_dir, const std::vector<Run>& runs, const std::string& data_root,
                        const std::string& split);

struct Clip {
  std::string name;                        // prefix, e.g. "val_2023_v0_000"
  std::map<std::string, fs::path> motion;  // system -> BVH (runs' generated/<split>/, ground-truth)
  fs::path wav, tsv;                       // empty when absent
};

// The clips of `split` that every run has generated (sorted by name), with the ground truth,
// audio and transcript of the main agent where the data root has them.
std::vector<Clip> find_clips(const std::vector<Run>& runs, const DataSource& data);

// Writes <site>/clips/<name>.js (BVH texts and words) and copies the WAV to <site>/audio/; the
// returned entry {name, script, audio} goes into the page's data. `systems` picks the motions.
nlohmann::json write_clip(const fs::path& site, const Clip& clip, const std::vector<std::string>& systems);

// "window.<name> = <json>;\n"
std::string js_assignment(const std::string& name, const nlohmann::json& value);

// An output directory built under <out>.tmp-<pid> and renamed to <out> by commit(). An existing
// <out> is replaced only when it holds a site of the same kind (its marker file); otherwise it is
// an error, so a mistyped --out never deletes someone's data. Without commit the temporary
// directory is removed.
class SiteDir {
 public:
  SiteDir(const fs::path& out, const std::string& marker);
  ~SiteDir();
  const fs::path& path() const { return tmp_; }
  void write(const std::string& relative, const std::string& bytes);
  // The page itself: index.html, the bundle, the style sheet and <data_file> assigning `data` to
  // window.<var>; then commit().
  void write_page_and_commit(const std::string& index_html, const std::string& data_file, const std::string& var,
                             const nlohmann::json& data);
  void commit();

 private:
  fs::path out_, tmp_;
  std::string marker_;
  bool committed_ = false;
};

}  // namespace llanim::eval::report
