// Videos of a user study: who is where, drawn from a seed, and one render per video (see
// study_videos.h).
#include "eval/report/study_videos.h"

#include <cstdio>
#include <random>
#include <sstream>
#include <utility>

#include "core/util/error.h"
#include "core/util/fs.h"

namespace llanim::eval::report {

namespace {

// Fisher-Yates with the engine's raw output: std::shuffle's result differs between standard
// libraries, and the key must be the same wherever the site is rebuilt.
template <class T>
void seeded_shuffle(std::vector<T>& v, std::mt19937_64& rng) {
  for (size_t i = v.size(); i > 1; --i) std::swap(v[i - 1], v[rng() % i]);
}

std::string numbered(const std::string& clip, const std::string& infix, size_t k) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "%02zu", k + 1);
  return clip + "_" + infix + buf + ".mp4";
}

std::string csv_field(const std::string& s) {
  if (s.find_first_of(",\"\n") == std::string::npos) return s;
  std::string q = "\"";
  for (char c : s) q += c == '"' ? std::string("\"\"") : std::string(1, c);
  return q + "\"";
}

struct Video {
  std::string file;
  const Clip* clip = nullptr;
  std::vector<std::string> systems;   // left to right
};

// Every video of the study in the order they are written, with who is where.
std::vector<Video> plan_videos(const std::vector<Clip>& clips, const std::vector<std::string>& systems,
                               const StudyVideoOptions& options) {
  std::mt19937_64 rng(options.seed);
  std::vector<Video> videos;
  for (const auto& clip : clips) {
    if (options.pairwise) {
      std::vector<std::pair<std::string, std::string>> pairs;
      for (size_t a = 0; a < systems.size(); ++a)
        for (size_t b = a + 1; b < systems.size(); ++b) pairs.emplace_back(systems[a], systems[b]);
      seeded_shuffle(pairs, rng);
      for (size_t k = 0; k < pairs.size(); ++k) {
        auto [left, right] = pairs[k];
        if (rng() & 1) std::swap(left, right);
        videos.push_back({numbered(clip.name, "pair", k), &clip, {left, right}});
      }
    } else {
      auto order = systems;
      seeded_shuffle(order, rng);
      for (size_t k = 0; k < order.size(); ++k) videos.push_back({numbered(clip.name, "", k), &clip, {order[k]}});
    }
  }
  return videos;
}

}  // namespace

StudyVideosResult write_study_videos(const fs::path& site, const std::vector<Clip>& clips,
                                     const std::vector<std::string>& systems, const StudyVideoOptions& options,
                                     const std::function<void(const std::string&)>& info) {
  for (const auto& c : clips)
    if (c.wav.empty()) throw Error("study-page --videos: clip '" + c.name + "' has no audio (give --data ROOT)");
  const fs::path dir = site / "videos";
  fs::create_directories(dir);
  const auto videos = plan_videos(clips, systems, options);
  StudyVideosResult result;
  std::ostringstream key;
  key << (options.pairwise ? "video,clip,left,right\n" : "video,clip,system\n");
  for (size_t i = 0; i < videos.size(); ++i) {
    const auto& v = videos[i];
    const Clip& clip = *v.clip;
    render::RenderRequest req = options.render;
    req.figures.clear();
    for (const auto& s : v.systems) req.figures.push_back({clip.motion.at(s), ""});
    req.wav = clip.wav;
    req.captions.clear();   // studies judge the motion against the speech heard, not read
    req.width = options.width * static_cast<int>(v.systems.size());
    req.height = options.height;
    req.blind = true;
    req.out = dir / v.file;
    const auto r = render::render_video(req);
    result.videos++;
    result.seconds_video += r.seconds_video;
    key << csv_field(v.file) << ',' << csv_field(clip.name);
    for (const auto& s : v.systems) key << ',' << csv_field(s);
    key << '\n';
    if (info) info("video " + std::to_string(i + 1) + "/" + std::to_string(videos.size()) + ": " + v.file + " (" + r.summary() + ")");
  }
  fs_util::write_file_atomic(dir / "key.csv", key.str());
  return result;
}

}  // namespace llanim::eval::report
