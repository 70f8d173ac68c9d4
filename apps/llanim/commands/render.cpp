// `llanim render`: one BVH (--bvh) or several side by side (--compare), with the speech (--wav)
// and its words as captions (--transcript), to an MP4 video (core/render/render_video.h). --blind
// drops the labels and shuffles the positions, and --key records which input is where.
#include <algorithm>
#include <cstdio>
#include <memory>
#include <random>

#include <nlohmann/json.hpp>

#include "apps/llanim/command.h"
#include "core/render/render_options.h"
#include "core/render/render_video.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/word_transcript.h"

namespace llanim::cli {
namespace {

namespace fs = std::filesystem;

struct RenderArgs {
  ConfigOptions config;
  std::string bvh, wav, transcript, labels, key, out;
  std::vector<std::string> compare;
  bool blind = false;
  int64_t width = 0, height = 0;
  int64_t seed = -1;
};

std::vector<std::string> split_labels(const std::string& text) {
  std::vector<std::string> v;
  size_t start = 0;
  for (;;) {
    const size_t comma = text.find(',', start);
    v.push_back(text.substr(start, comma == std::string::npos ? std::string::npos : comma - start));
    if (comma == std::string::npos) return v;
    start = comma + 1;
  }
}

// The inputs in the order they are drawn, left to right (shuffled when blind).
std::vector<render::Figure> figures_of(const RenderArgs& a) {
  std::vector<std::string> files = a.compare;
  if (!a.bvh.empty()) files.insert(files.begin(), a.bvh);
  if (files.empty()) throw Error("render: give --bvh FILE or --compare A.bvh B.bvh [...]");
  if (!a.bvh.empty() && !a.compare.empty()) throw Error("render: give either --bvh or --compare, not both");
  if (!a.compare.empty() && a.compare.size() < 2) throw Error("render: --compare needs two or more BVH files");
  std::vector<std::string> labels;
  if (!a.labels.empty()) {
    labels = split_labels(a.labels);
    if (labels.size() != files.size())
      throw Error("render: --labels gives " + std::to_string(labels.size()) + " labels for " +
                  std::to_string(files.size()) + " BVH files");
  }
  std::vector<render::Figure> figures;
  for (size_t i = 0; i < files.size(); ++i)
    figures.push_back({files[i], labels.empty() ? fs::path(files[i]).stem().string() : labels[i]});
  return figures;
}

// {"seed": ..., "positions": [{"position": 0, "side": "left", "bvh": ..., "label": ...}, ...]}
std::string key_json(const std::vector<render::Figure>& shown, uint64_t seed) {
  nlohmann::json positions = nlohmann::json::array();
  for (size_t i = 0; i < shown.size(); ++i) {
    const std::string side = shown.size() == 2 ? (i == 0 ? "left" : "right") : std::to_string(i + 1) + " from the left";
    positions.push_back({{"position", i}, {"side", side}, {"bvh", shown[i].bvh.string()}, {"label", shown[i].label}});
  }
  return nlohmann::json{{"seed", seed}, {"positions", positions}}.dump(2) + "\n";
}

Registrar reg("render", "Render BVH motion (+ WAV, + words) to an MP4 video on the CPU, one figure or several side by side",
              [](CLI::App& sub) {
  auto a = std::make_shared<RenderArgs>();
  sub.add_option("--bvh", a->bvh, "the motion to draw");
  sub.add_option("--compare", a->compare, "two or more BVH files drawn side by side (one frame rate)")->expected(2, -1);
  sub.add_option("--wav", a->wav, "the speech, as the video's soundtrack");
  sub.add_option("--transcript", a->transcript, "its words with times (GENEA TSV or Whisper-style JSON) as captions");
  sub.add_option("--labels", a->labels, "labels under the figures, comma-separated (default: the file stems)");
  sub.add_flag("--blind", a->blind, "no labels, positions shuffled; --key says which input is where");
  sub.add_option("--key", a->key, "JSON file written with --blind: the input at each position");
  sub.add_option("--seed", a->seed, "seed of the --blind shuffle (default: a random one, written to the key)");
  sub.add_option("--width", a->width, "frame width in pixels (render.width)");
  sub.add_option("--height", a->height, "frame height in pixels (render.height)");
  sub.add_option("--out", a->out, "MP4 file to write")->required();
  add_config_options(sub, a->config);
  sub.callback([a] {
    auto cfg = a->config.resolve();
    if (a->width > 0) cfg.set_int("render.width", a->width);
    if (a->height > 0) cfg.set_int("render.height", a->height);
    render::RenderRequest req;
    render::apply_render_config(cfg, req);
    req.figures = figures_of(*a);
    if (a->blind && a->key.empty()) throw Error("render: --blind needs --key FILE to record which input is where");
    if (!a->blind && !a->key.empty()) throw Error("render: --key is written only with --blind");
    uint64_t seed = 0;
    if (a->blind) {
      seed = a->seed >= 0 ? static_cast<uint64_t>(a->seed) : std::random_device{}();
      std::mt19937_64 rng(seed);
      std::shuffle(req.figures.begin(), req.figures.end(), rng);
      req.blind = true;
    }
    req.wav = a->wav;
    if (!a->transcript.empty())
      for (const auto& w : data::read_word_transcript(a->transcript)) req.captions.push_back({w.start, w.end, w.text});
    req.out = a->out;
    const auto report = render::render_video(req);
    if (a->blind) fs_util::write_file_atomic(a->key, key_json(req.figures, seed));
    std::printf("render: %s -> %s\n", report.summary().c_str(), req.out.string().c_str());
    if (a->blind) std::printf("render: key (which input is where) -> %s\n", a->key.c_str());
  });
}, 44);

}  // namespace
}  // namespace llanim::cli
