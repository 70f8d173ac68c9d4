// Tests of `llanim report` and `llanim study-page` without a browser (the browser tests are
// web/tests/browser.test.mjs): the site's files and data on hand-made runs, and bad inputs as
// one-line errors that leave nothing behind.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/audio/audio_io.h"
#include "core/util/fs.h"
#include "eval/report/web_assets.h"
#include "test_util.h"

namespace llanim {
namespace {

namespace fs = std::filesystem;
using testing::run_llanim;

// A sweep directory with two runs that "generated" clips a and b (run2 also c), metrics.jsonl, an
// evaluation of run1, and a data root with ground truth, audio and words for a and b.
fs::path make_sweep(const fs::path& root) {
  const std::string bvh = "HIERARCHY\nROOT hips\n{\n  OFFSET 0 0 0\n  CHANNELS 6 Xposition Yposition Zposition "
                          "Zrotation Xrotation Yrotation\n  End Site\n  {\n    OFFSET 0 10 0\n  }\n}\nMOTION\nFrames: 2\n"
                          "Frame Time: 0.0333333\n0 0 0 0 0 0\n1 0 0 0 0 0\n";
  for (const char* run : {"run1", "run2"}) {
    const fs::path d = root / "sweep" / run;
    fs::create_directories(d / "generated" / "val");
    fs_util::write_file_atomic(d / "config.yaml", "data:\n  root: " + (root / "data").string() + "\n");
    fs_util::write_file_atomic(d / "metrics.jsonl",
                               "{\"step\":1,\"epoch\":1,\"loss\":2.0,\"rot\":1.5,\"lr\":0.001,\"frames_per_s\":10}\n"
                               "{\"step\":2,\"epoch\":1,\"loss\":1.0,\"rot\":0.5,\"lr\":0.001,\"frames_per_s\":10}\n"
                               "{\"step\":2,\"epoch\":1,\"val_loss\":1.2}\n");
    for (const char* clip : {"val_2023_v0_000", "val_2023_v0_001"})
      fs_util::write_file_atomic(d / "generated" / "val" / (std::string(clip) + "_main-agent.bvh"), bvh);
  }
  fs_util::write_file_atomic(root / "sweep" / "run2" / "generated" / "val" / "val_2023_v0_002_main-agent.bvh", bvh);
  fs::create_directories(root / "sweep" / "run1" / "eval");
  fs_util::write_file_atomic(root / "sweep" / "run1" / "eval" / "metrics.json",
                             R"({"fgd": 12.5, "fd_k": 3.25, "ba": 0.91, "ci95": {"fd_k": 0.5, "fgd": [10, 15.25]}, "n": {"fd_k": 2}})");
  fs_util::write_file_atomic(root / "sweep" / "run1" / "eval" / "beats.svg", "<svg xmlns='http://www.w3.org/2000/svg'/>");
  fs_util::write_file_atomic(root / "sweep" / "table.csv", "variant,seed,fgd\naudio,1,12.5\n");
  const fs::path base = root / "data" / "val" / "main-agent";
  for (const char* sub : {"bvh", "wav", "tsv"}) fs::create_directories(base / sub);
  for (const char* clip : {"val_2023_v0_000", "val_2023_v0_001"}) {
    fs_util::write_file_atomic(base / "bvh" / (std::string(clip) + "_main-agent.bvh"), bvh);
    fs_util::write_file_atomic(base / "wav" / (std::string(clip) + "_main-agent.wav"), "RIFF....WAVE");
    fs_util::write_file_atomic(base / "tsv" / (std::string(clip) + "_main-agent.tsv"), "0.0\t0.5\thello world\n");
  }
  return root / "sweep";
}

nlohmann::json page_data(const fs::path& file, const std::string& var) {
  std::string text = fs_util::read_file(file);
  const std::string prefix = "window." + var + " = ";
  EXPECT_EQ(text.rfind(prefix, 0), 0u);
  text = text.substr(prefix.size());
  while (!text.empty() && (text.back() == '\n' || text.back() == ';')) text.pop_back();
  return nlohmann::json::parse(text);
}

class ReportCommand : public ::testing::Test {
 protected:
  void SetUp() override {
    if (!eval::report::web_pages_built()) GTEST_SKIP() << "built without web/node_modules: run scripts/setup.sh and rebuild";
  }
};

TEST_F(ReportCommand, WritesTheSiteWithClipsCurvesAndTables) {
  testing::ScratchDir tmp;
  const fs::path sweep = make_sweep(tmp.path());
  const auto r = run_llanim("report --runs " + sweep.string() + " --out " + (tmp / "site").string());
  ASSERT_EQ(r.status, 0) << r.output;
  for (const char* f : {"index.html", "llanim-web.js", "style.css", "report-data.js", "clips/val_2023_v0_000.js",
                        "audio/val_2023_v0_000.wav", "figures/run1-beats.svg"})
    EXPECT_TRUE(fs::exists(tmp / "site" / f)) << f;
  EXPECT_FALSE(fs::exists(tmp / "site" / "clips" / "val_2023_v0_002.js")) << "run1 did not generate clip 002";
  const auto d = page_data(tmp / "site" / "report-data.js", "LLANIM_REPORT");
  EXPECT_EQ(d["systems"], nlohmann::json({"ground-truth", "run1", "run2"}));
  EXPECT_EQ(d["clips"].size(), 2u);
  EXPECT_EQ(d["runs"][0]["curves"]["loss"], nlohmann::json({{1, 2.0}, {2, 1.0}}));
  EXPECT_EQ(d["runs"][0]["curves"]["val_loss"], nlohmann::json({{2, 1.2}}));
  EXPECT_FALSE(d["runs"][0]["curves"].contains("frames_per_s"));
  ASSERT_EQ(d["tables"].size(), 2u);
  EXPECT_EQ(d["tables"][1]["rows"][0][0], "run1");
  EXPECT_EQ(d["tables"][1]["rows"][0][1], "12.50 [10.00, 15.25]");
  EXPECT_EQ(d["tables"][1]["rows"][0][2], nullptr);  // no fgd_trn
  EXPECT_EQ(d["tables"][1]["rows"][0][3], "3.25 ± 0.50");
  const std::string clip = fs_util::read_file(tmp / "site" / "clips" / "val_2023_v0_000.js");
  EXPECT_NE(clip.find("LlanimWeb.registerClip(\"val_2023_v0_000\""), std::string::npos);
  EXPECT_NE(clip.find("[0.25,0.5,\"world\"]"), std::string::npos) << "a TSV entry's words split its time";
  // The site refers to nothing outside itself.
  const std::string html = fs_util::read_file(tmp / "site" / "index.html");
  EXPECT_EQ(html.find("http"), std::string::npos) << html;
  // A second report replaces the first.
  ASSERT_EQ(run_llanim("report --runs " + sweep.string() + " --out " + (tmp / "site").string()).status, 0);
}

// Two sweeps of the same variants (e.g. float32 and bf16): one report overlays them, each run
// named after its sweep because the names clash; each sweep's table is there.
TEST_F(ReportCommand, OverlaysTheRunsOfTwoSweeps) {
  testing::ScratchDir tmp;
  const fs::path a = tmp / "fp32" / "sweep-fp32", b = tmp / "bf16" / "sweep-bf16";
  fs::rename(make_sweep(tmp / "fp32"), a);
  fs::rename(make_sweep(tmp / "bf16"), b);
  const auto r = run_llanim("report --runs " + a.string() + " --runs " + b.string() + " --out " + (tmp / "site").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const auto d = page_data(tmp / "site" / "report-data.js", "LLANIM_REPORT");
  EXPECT_EQ(d["systems"], nlohmann::json({"ground-truth", "sweep-fp32:run1", "sweep-fp32:run2", "sweep-bf16:run1",
                                          "sweep-bf16:run2"}));
  ASSERT_EQ(d["runs"].size(), 4u);
  EXPECT_EQ(d["runs"][2]["name"], "sweep-bf16:run1");
  EXPECT_EQ(d["runs"][0]["curves"]["loss"], nlohmann::json({{1, 2.0}, {2, 1.0}}));
  EXPECT_EQ(d["tables"].size(), 3u) << "two sweep tables and the evaluation table";
  // The same directory twice is an error naming it.
  const auto twice = run_llanim("report --runs " + a.string() + " --runs " + a.string() + " --out " + (tmp / "site2").string());
  EXPECT_NE(twice.status, 0);
  EXPECT_NE(twice.output.find("twice"), std::string::npos) << twice.output;
  EXPECT_FALSE(fs::exists(tmp / "site2"));
}

TEST_F(ReportCommand, BadInputsAreOneLineErrorsAndWriteNothing) {
  testing::ScratchDir tmp;
  const fs::path sweep = make_sweep(tmp.path());
  fs::create_directories(tmp / "empty");
  auto r = run_llanim("report --runs " + (tmp / "empty").string() + " --out " + (tmp / "site").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("holds no run"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(tmp / "site"));
  // An --out that holds something else is never replaced.
  fs::create_directories(tmp / "precious");
  fs_util::write_file_atomic(tmp / "precious" / "thesis.tex", "x");
  r = run_llanim("report --runs " + sweep.string() + " --out " + (tmp / "precious").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("is not a site written by llanim"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(tmp / "precious" / "thesis.tex"));
  // A malformed metrics.jsonl names the file and line.
  fs_util::write_file_atomic(sweep / "run2" / "metrics.jsonl", "{\"step\":1}\nnot json\n");
  r = run_llanim("report --runs " + sweep.string() + " --out " + (tmp / "site").string());
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("metrics.jsonl: line 2 is not JSON"), std::string::npos) << r.output;
  for (const auto& e : fs::directory_iterator(tmp.path()))
    EXPECT_EQ(e.path().filename().string().find(".tmp-"), std::string::npos) << "left behind: " << e.path();
}

TEST_F(ReportCommand, StudyPageHasEveryPairAndChecksItsInputs) {
  testing::ScratchDir tmp;
  const fs::path sweep = make_sweep(tmp.path());
  const std::string base = "study-page --runs " + sweep.string() + " --out " + (tmp / "study").string();
  auto r = run_llanim(base + " --clips val_2023_v0_000,val_2023_v0_001");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("3 systems, 2 clip(s): 6 pairs + 2 attention checks"), std::string::npos) << r.output;
  const auto d = page_data(tmp / "study" / "study-data.js", "LLANIM_STUDY");
  EXPECT_EQ(d["codes"], nlohmann::json({"clear_left", "slight_left", "none", "slight_right", "clear_right"}));
  EXPECT_EQ(d["answers"].size(), 5u);
  EXPECT_EQ(d["systems"], nlohmann::json({"ground-truth", "run1", "run2"}));
  EXPECT_TRUE(fs::exists(tmp / "study" / "audio" / "val_2023_v0_001.wav"));

  r = run_llanim(base + " --clips val_2023_v0_002");   // only run2 generated it
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("clip 'val_2023_v0_002' was not generated by every run"), std::string::npos) << r.output;
  r = run_llanim(base + " --clips val_2023_v0_000 --set 'study_page.answers=[a, b, c]'");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("config key 'study_page.answers': must list five answers"), std::string::npos) << r.output;
  fs::remove(tmp / "data" / "val" / "main-agent" / "wav" / "val_2023_v0_000_main-agent.wav");
  r = run_llanim(base + " --clips val_2023_v0_000");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("has no audio"), std::string::npos) << r.output;
  // The earlier study site is untouched by the failed runs.
  EXPECT_EQ(page_data(tmp / "study" / "study-data.js", "LLANIM_STUDY")["clips"].size(), 2u);
}

// `study-page --videos`: one blind side-by-side video per pair and clip (one per system with the
// rating design), the key says who is where, and the same seed gives the same key.
TEST_F(ReportCommand, StudyPageVideosAreBlindWithAKey) {
  if (testing::run_command("ffprobe -version").status != 0) GTEST_SKIP() << "ffprobe not installed (scripts/setup.sh)";
  testing::ScratchDir tmp;
  const fs::path sweep = make_sweep(tmp.path());
  std::vector<float> tone(16000 / 15);   // two frames at 30 fps
  for (size_t i = 0; i < tone.size(); ++i) tone[i] = 0.3f * static_cast<float>(std::sin(0.2 * static_cast<double>(i)));
  for (const char* clip : {"val_2023_v0_000", "val_2023_v0_001"})
    audio::write_audio(tmp / "data" / "val" / "main-agent" / "wav" / (std::string(clip) + "_main-agent.wav"), tone, 1, 16000);
  const std::string base = "study-page --runs " + sweep.string() + " --clips val_2023_v0_000,val_2023_v0_001 --videos "
                           "--set study_page.videos.width=64 --set study_page.videos.height=48 --out ";
  auto r = run_llanim(base + (tmp / "study").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("6 videos"), std::string::npos) << r.output;
  const std::string key = fs_util::read_file(tmp / "study" / "videos" / "key.csv");
  std::istringstream lines(key);
  std::string line;
  std::getline(lines, line);
  EXPECT_EQ(line, "video,clip,left,right");
  std::map<std::string, std::set<std::set<std::string>>> pairs;   // clip -> the pairs shown
  int rows = 0;
  while (std::getline(lines, line)) {
    std::vector<std::string> f;
    std::istringstream fields(line);
    for (std::string x; std::getline(fields, x, ',');) f.push_back(x);
    ASSERT_EQ(f.size(), 4u) << line;
    EXPECT_EQ(f[0].rfind(f[1] + "_pair", 0), 0u) << "named by clip and number only: " << line;
    EXPECT_NE(f[2], f[3]);
    pairs[f[1]].insert({f[2], f[3]});
    const auto probe = testing::run_command("ffprobe -v error -count_frames -select_streams v:0 -show_entries "
                                            "stream=nb_read_frames -of csv=p=0 " + (tmp / "study" / "videos" / f[0]).string());
    EXPECT_EQ(probe.status, 0) << probe.output;
    EXPECT_EQ(std::atoi(probe.output.c_str()), 2) << f[0] << ": " << probe.output;
    ++rows;
  }
  EXPECT_EQ(rows, 6);
  for (const auto& [clip, shown] : pairs) EXPECT_EQ(shown.size(), 3u) << clip << ": every pair once";
  // The same seed, the same key; the rating design: one video per system and clip.
  r = run_llanim(base + (tmp / "again").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_EQ(fs_util::read_file(tmp / "again" / "videos" / "key.csv"), key);
  r = run_llanim(base + (tmp / "rating").string() + " --design rating");
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string rating_key = fs_util::read_file(tmp / "rating" / "videos" / "key.csv");
  EXPECT_EQ(rating_key.rfind("video,clip,system\n", 0), 0u) << rating_key;
  EXPECT_EQ(std::count(rating_key.begin(), rating_key.end(), '\n'), 7) << rating_key;
  // A clip without audio: an error, and nothing written.
  fs::remove(tmp / "data" / "val" / "main-agent" / "wav" / "val_2023_v0_001_main-agent.wav");
  r = run_llanim(base + (tmp / "noaudio").string() + " --design rating --set study_page.rating.audio=false");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("clip 'val_2023_v0_001' has no audio"), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(tmp / "noaudio"));
}

}  // namespace
}  // namespace llanim
