// Tests of the motion cache (data/motion_cache.h) and `llanim prepare`: a tiny corpus with a
// three-joint skeleton is written in a scratch directory, prepared, re-prepared and broken.
#include <cmath>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/config/config.h"
#include "core/motion/bvh.h"
#include "core/motion/pose.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/npy.h"
#include "data/motion_cache.h"
#include "tests/genea_corpus.h"
#include "tests/test_util.h"

namespace llanim::data {
namespace {

using json = nlohmann::json;
using testing::clip_path;
using testing::ScratchDir;
using testing::write_clip;
using testing::write_metadata;

// Root with 6 channels, one joint with 3, one end site: J = 3, pose dim 3 + 2 * 6 = 15.
std::string tiny_bvh(int frames, double seed, double spine_offset = 10.0, const char* frame_time = "0.0333333") {
  std::string s =
      "HIERARCHY\nROOT body_world\n{\nOFFSET 0.0 0.0 0.0\n"
      "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
      "JOINT b_spine\n{\nOFFSET 0.0 " + std::to_string(spine_offset) + " 0.0\n"
      "CHANNELS 3 Zrotation Xrotation Yrotation\nEnd Site\n{\nOFFSET 0.0 5.0 0.0\n}\n}\n}\n"
      "MOTION\nFrames: " + std::to_string(frames) + "\nFrame Time: " + frame_time + "\n";
  for (int f = 0; f < frames; ++f) {
    // Frame 0 has no rotation: the joints stand straight above the root at (1, 2, 3).
    const double a = f == 0 ? 0.0 : 20.0 * std::sin(seed + 0.3 * f);
    char line[256];
    std::snprintf(line, sizeof line, "%.4f %.4f %.4f %.4f %.4f %.4f %.4f %.4f %.4f\n", 1.0 + (f ? seed : 0.0), 2.0,
                  3.0, a, 0.5 * a, -a, 0.3 * a, a, 0.1 * seed * f);
    s += line;
  }
  return s;
}

struct Corpus {
  ScratchDir dir;
  fs::path root() const { return dir / "genea"; }
  fs::path cache() const { return dir / "cache"; }
  Corpus() {
    write_metadata(root(), "trn", {{"trn_2023_v0_000", "1"}, {"trn_2023_v0_001", "3", "finger_incl", "4"}});
    write_clip(root(), "trn", "trn_2023_v0_000", true, tiny_bvh(12, 0.1), tiny_bvh(10, 0.2),
               "0.0\t0.2\thello there\n0.3\t0.4\t###\n");
    write_clip(root(), "trn", "trn_2023_v0_001", true, tiny_bvh(8, 0.3), tiny_bvh(9, 0.4), "");
    write_metadata(root(), "val", {{"val_2023_v0_000"}});
    write_clip(root(), "val", "val_2023_v0_000", true, tiny_bvh(7, 0.5), tiny_bvh(7, 0.6));
    write_metadata(root(), "tst", {{"tst_2023_v0_000"}});
    write_clip(root(), "tst", "tst_2023_v0_000", false, "", tiny_bvh(6, 0.7), "1.0\t2.0\tquestion\n");
  }
  PrepareOptions options() const {
    PrepareOptions o;
    o.data_root = root();
    o.cache_dir = cache();
    return o;
  }
  fs::path bvh(const std::string& split, const std::string& prefix, Role role) const {
    return clip_path(root(), split, prefix, role, "bvh");
  }
};

json read_index(const fs::path& cache) { return json::parse(fs_util::read_file(cache / "index.json")); }

TEST(Prepare, WritesPosesPositionsWordsAndIndex) {
  Corpus c;
  const auto cfg = config::Config::defaults();
  const auto report = prepare_cache(c.options(), &cfg);
  EXPECT_EQ(report.processed, 8);  // 4 clips x 2 roles (the tst main agent: words only)
  EXPECT_EQ(report.skipped, 0);
  EXPECT_EQ(report.frames_processed, 12 + 10 + 8 + 9 + 7 + 7 + 6);
  EXPECT_TRUE(report.normalizer_fitted);

  const auto pose = npy::load(c.cache() / "trn/trn_2023_v0_000_main-agent.pose.npy");
  const auto pos = npy::load(c.cache() / "trn/trn_2023_v0_000_main-agent.positions.npy");
  EXPECT_EQ(pose.dtype(), torch::kFloat32);
  EXPECT_EQ(pos.dtype(), torch::kFloat32);
  EXPECT_EQ(pose.sizes(), (std::vector<int64_t>{12, 15}));
  EXPECT_EQ(pos.sizes(), (std::vector<int64_t>{12, 3, 3}));
  EXPECT_EQ(npy::load(c.cache() / "tst/tst_2023_v0_000_interloctr.pose.npy").size(0), 6);
  EXPECT_FALSE(fs::exists(c.cache() / "tst/tst_2023_v0_000_main-agent.pose.npy"));
  // Frame 0: root at (1, 2, 3), no rotation: 6D identity, joints straight up.
  EXPECT_TENSOR_NEAR(pose[0].slice(0, 0, 9), torch::tensor({1.f, 2.f, 3.f, 1.f, 0.f, 0.f, 0.f, 1.f, 0.f}), 1e-6);
  EXPECT_TENSOR_NEAR(pos[0], torch::tensor({{1.f, 2.f, 3.f}, {1.f, 12.f, 3.f}, {1.f, 17.f, 3.f}}), 1e-5);

  const json index = read_index(c.cache());
  EXPECT_TRUE(index["complete"].get<bool>());
  EXPECT_EQ(index["skeleton"]["pose_dim"], 15);
  EXPECT_EQ(index["skeleton"]["joints"], 3);
  EXPECT_EQ(index["normalizer"]["kind"], "standard");
  ASSERT_EQ(index["tracks"].size(), 8u);
  EXPECT_TRUE(fs::exists(c.cache() / "config.yaml"));
  EXPECT_TRUE(fs::exists(c.cache() / "skeleton.bvh"));

  const auto cache = MotionCache::open(c.cache());
  ASSERT_EQ(cache.entries().size(), 8u);
  const auto& e = cache.require("trn", "trn_2023_v0_001", Role::Interlocutor);
  EXPECT_EQ(e.speaker_id, 4);
  EXPECT_EQ(e.frames, 9);
  EXPECT_EQ(e.bvh, c.bvh("trn", "trn_2023_v0_001", Role::Interlocutor));
  EXPECT_EQ(cache.pose(e).size(0), 9);
  EXPECT_EQ(cache.skeleton().num_joints(), 3);
  EXPECT_TRUE(cache.words(e).empty());
  const auto& tst_main = cache.require("tst", "tst_2023_v0_000", Role::MainAgent);
  EXPECT_FALSE(tst_main.has_motion());
  EXPECT_THROW(cache.pose(tst_main), Error);
  const auto tw = cache.words(tst_main);
  ASSERT_EQ(tw.size(), 1u);
  EXPECT_EQ(tw[0].text, "question");
  // Multi-word entries arrive split, as the TSV reader splits them.
  const auto w = cache.words(cache.require("trn", "trn_2023_v0_000", Role::MainAgent));
  ASSERT_EQ(w.size(), 3u);
  EXPECT_EQ(w[1].text, "there");
  EXPECT_DOUBLE_EQ(w[1].start, 0.1);
  EXPECT_DOUBLE_EQ(w[2].end, 0.4);
}

TEST(Prepare, NormaliserIsFittedOnTrainingPosesOfBothRolesAndRoundTrips) {
  Corpus c;
  prepare_cache(c.options());
  const auto cache = MotionCache::open(c.cache());
  std::vector<torch::Tensor> trn;
  for (const auto& e : cache.entries())
    if (e.split == "trn") trn.push_back(cache.pose(e));
  ASSERT_EQ(trn.size(), 4u);
  const auto all = torch::cat(trn);
  const auto expect = motion::Normalizer::fit(motion::Normalizer::Kind::Standard, all);
  const auto& n = cache.normalizer();
  EXPECT_EQ(n.kind(), motion::Normalizer::Kind::Standard);
  EXPECT_TENSOR_NEAR(n.center(), expect.center(), 1e-9);
  EXPECT_TENSOR_NEAR(n.scale(), expect.scale(), 1e-9);
  const auto val = cache.pose(cache.require("val", "val_2023_v0_000", Role::MainAgent));
  EXPECT_TENSOR_NEAR(n.denormalize(n.normalize(val)), val, 1e-5);
  // Standardised training poses have zero mean (dimensions that vary).
  EXPECT_LT(n.normalize(all).mean(0).abs().max().item<double>(), 1e-4);

  // The kind comes from the options (motion.normalizer), and changing it re-fits.
  auto o = c.options();
  o.normalizer = motion::Normalizer::Kind::MinMax;
  const auto r = prepare_cache(o);
  EXPECT_TRUE(r.normalizer_fitted);
  EXPECT_EQ(r.processed, 0);
  const auto mm = MotionCache::open(c.cache()).normalizer();
  EXPECT_EQ(mm.kind(), motion::Normalizer::Kind::MinMax);
  const auto scaled = mm.normalize(all);
  EXPECT_LE(scaled.max().item<double>(), 1.0 + 1e-5);
  EXPECT_GE(scaled.min().item<double>(), -1.0 - 1e-5);
}

TEST(Prepare, RerunSkipsEverything) {
  Corpus c;
  prepare_cache(c.options());
  const auto mtime = fs::last_write_time(c.cache() / "trn/trn_2023_v0_000_main-agent.pose.npy");
  const auto r = prepare_cache(c.options());
  EXPECT_EQ(r.processed, 0);
  EXPECT_EQ(r.skipped, 8);
  EXPECT_EQ(r.frames_processed, 0);
  EXPECT_FALSE(r.normalizer_fitted);
  EXPECT_EQ(fs::last_write_time(c.cache() / "trn/trn_2023_v0_000_main-agent.pose.npy"), mtime);
  EXPECT_EQ(MotionCache::open(c.cache()).require("trn", "trn_2023_v0_000", Role::MainAgent).frames, 12);
}

TEST(Prepare, ChangedFilesAreReprocessedAlone) {
  Corpus c;
  prepare_cache(c.options());
  const auto before = MotionCache::open(c.cache()).normalizer().center().clone();

  // A changed training BVH: that track only, and the normaliser is re-fitted.
  fs_util::write_file_atomic(c.bvh("trn", "trn_2023_v0_001", Role::Interlocutor), tiny_bvh(11, 0.9));
  auto r = prepare_cache(c.options());
  EXPECT_EQ(r.processed, 1);
  EXPECT_EQ(r.skipped, 7);
  EXPECT_EQ(r.frames_processed, 11);
  EXPECT_TRUE(r.normalizer_fitted);
  auto cache = MotionCache::open(c.cache());
  EXPECT_EQ(cache.require("trn", "trn_2023_v0_001", Role::Interlocutor).frames, 11);
  EXPECT_EQ(cache.pose(cache.require("trn", "trn_2023_v0_001", Role::Interlocutor)).size(0), 11);
  EXPECT_GT(testing::max_abs_diff(cache.normalizer().center(), before), 1e-6);

  // A changed validation BVH: re-processed, normaliser kept.
  fs_util::write_file_atomic(c.bvh("val", "val_2023_v0_000", Role::MainAgent), tiny_bvh(5, 1.5));
  r = prepare_cache(c.options());
  EXPECT_EQ(r.processed, 1);
  EXPECT_EQ(r.frames_processed, 5);
  EXPECT_FALSE(r.normalizer_fitted);

  // A changed transcript: its words only; the motion stays.
  fs_util::write_file_atomic(clip_path(c.root(), "trn", "trn_2023_v0_000", Role::MainAgent, "tsv"), "0\t1\tnew\n");
  r = prepare_cache(c.options());
  EXPECT_EQ(r.processed, 1);
  EXPECT_EQ(r.frames_processed, 0);
  EXPECT_FALSE(r.normalizer_fitted);
  cache = MotionCache::open(c.cache());
  const auto& e = cache.require("trn", "trn_2023_v0_000", Role::MainAgent);
  EXPECT_EQ(e.frames, 12);
  ASSERT_EQ(cache.words(e).size(), 1u);
  EXPECT_EQ(cache.words(e)[0].text, "new");
}

TEST(Prepare, DifferentSkeletonIsAnErrorAndLeavesNoIndex) {
  Corpus c;
  write_metadata(c.root(), "val", {{"val_2023_v0_000"}, {"val_2023_v0_001"}});
  write_clip(c.root(), "val", "val_2023_v0_001", true, tiny_bvh(7, 0.5), tiny_bvh(7, 0.6, /*spine_offset=*/12.0));
  const auto bad = c.bvh("val", "val_2023_v0_001", Role::Interlocutor);
  try {
    prepare_cache(c.options());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.rfind(bad.string() + ": skeleton differs from " +
                            c.bvh("trn", "trn_2023_v0_000", Role::MainAgent).string() + ": joint 1 'b_spine' has another OFFSET",
                        0),
              0u)
        << msg;
  }
  EXPECT_FALSE(fs::exists(c.cache() / "index.json"));
  EXPECT_FALSE(fs::exists(c.cache() / "trn"));  // nothing written before the check

  // On an existing cache, a failing run leaves the index as it was.
  fs_util::write_file_atomic(bad, tiny_bvh(7, 0.6));
  prepare_cache(c.options());
  const std::string index = fs_util::read_file(c.cache() / "index.json");
  fs_util::write_file_atomic(c.bvh("trn", "trn_2023_v0_001", Role::MainAgent), tiny_bvh(8, 0.3, 9.0));
  EXPECT_THROW(prepare_cache(c.options()), Error);
  EXPECT_EQ(fs_util::read_file(c.cache() / "index.json"), index);
  EXPECT_NO_THROW(MotionCache::open(c.cache()));
}

TEST(Prepare, BadTranscriptIsReportedAtPrepareTime) {
  Corpus c;
  const auto tsv = clip_path(c.root(), "val", "val_2023_v0_000", Role::Interlocutor, "tsv");
  fs_util::write_file_atomic(tsv, "0\t1\tok\n2\t1\tbad\n");
  try {
    prepare_cache(c.options());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), tsv.string() + ":2: start 2 is after end 1");
  }
  EXPECT_FALSE(fs::exists(c.cache() / "index.json"));
}

TEST(Prepare, FrameTimeMustMatchFps) {
  Corpus c;
  const auto p = c.bvh("val", "val_2023_v0_000", Role::MainAgent);
  fs_util::write_file_atomic(p, tiny_bvh(7, 0.5, 10.0, "0.04"));
  try {
    prepare_cache(c.options());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find(p.string() + ": Frame Time 0.04"), std::string::npos) << e.what();
  }
  // A new cache that fails is removed whole: nothing half-made is left.
  EXPECT_FALSE(fs::exists(c.cache()));
  fs_util::write_file_atomic(p, tiny_bvh(7, 0.5));
  EXPECT_EQ(prepare_cache(c.options()).processed, 8);
  // An existing cache that fails while it is updated keeps an index of what is consistent,
  // marked incomplete (open refuses it), and the next run resumes from it.
  fs_util::write_file_atomic(p, tiny_bvh(7, 0.5, 10.0, "0.04"));
  EXPECT_THROW(prepare_cache(c.options()), Error);
  EXPECT_THROW(MotionCache::open(c.cache()), Error);
  fs_util::write_file_atomic(p, tiny_bvh(7, 0.5));
  const auto r = prepare_cache(c.options());
  EXPECT_EQ(r.processed, 1);
  EXPECT_EQ(r.skipped, 7);
  EXPECT_NO_THROW(MotionCache::open(c.cache()));
}

TEST(Prepare, MissingCacheIsAClearError) {
  ScratchDir dir;
  try {
    MotionCache::open(dir.path());
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("run `llanim prepare`"), std::string::npos);
  }
}

TEST(Prepare, RemovedClipsLeaveTheCache) {
  Corpus c;
  prepare_cache(c.options());
  ASSERT_TRUE(fs::exists(c.cache() / "val/val_2023_v0_000_main-agent.pose.npy"));
  fs::remove_all(c.root() / "val");
  const auto r = prepare_cache(c.options());
  EXPECT_EQ(r.skipped, 6);
  EXPECT_FALSE(fs::exists(c.cache() / "val/val_2023_v0_000_main-agent.pose.npy"));
  EXPECT_EQ(MotionCache::open(c.cache()).entries().size(), 6u);
}

TEST(Prepare, CommandLine) {
  Corpus c;
  auto r = testing::run_llanim("prepare --data " + c.root().string() + " --out " + c.cache().string() +
                               " --set motion.normalizer=minmax");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("processed 8, skipped 0"), std::string::npos) << r.output;
  EXPECT_EQ(MotionCache::open(c.cache()).normalizer().kind(), motion::Normalizer::Kind::MinMax);
  const auto saved = config::Config::load(c.cache() / "config.yaml");
  EXPECT_EQ(fs::path(saved.get_string("data.root")), c.root());
  EXPECT_EQ(saved.get_string("motion.normalizer"), "minmax");
  // Errors are one line with a non-zero status.
  r = testing::run_llanim("prepare --data " + (c.dir / "nope").string() + " --out " + c.cache().string());
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("llanim: error: " + (c.dir / "nope").string() + ": dataset root directory not found"),
            std::string::npos)
      << r.output;
}

TEST(Prepare, RealGeneaSkeleton) {
  LLANIM_ASSET_OR_SKIP(header, "genea2023/skeleton_header.bvh");
  const auto skeleton = motion::read_bvh_skeleton(header);
  motion::BvhMotion m;
  m.skeleton = skeleton;
  m.num_frames = 4;
  m.values.assign(static_cast<size_t>(4 * skeleton.num_channels), 0.0);
  for (size_t i = 0; i < m.values.size(); ++i) m.values[i] = std::fmod(0.37 * static_cast<double>(i), 40.0) - 20.0;
  const std::string text = motion::format_bvh(m);
  ScratchDir dir;
  write_metadata(dir / "genea", "trn", {{"trn_2023_v0_000"}});
  write_clip(dir / "genea", "trn", "trn_2023_v0_000", true, text, text);
  PrepareOptions o;
  o.data_root = dir / "genea";
  o.cache_dir = dir / "cache";
  EXPECT_EQ(prepare_cache(o).processed, 2);
  const auto cache = MotionCache::open(o.cache_dir);
  const auto& e = cache.require("trn", "trn_2023_v0_000", Role::MainAgent);
  EXPECT_EQ(cache.pose(e).sizes(), (std::vector<int64_t>{4, 501}));
  EXPECT_EQ(cache.positions(e).sizes(), (std::vector<int64_t>{4, 83 + 27, 3}));
  // skeleton.bvh is the canonical header: the real one byte for byte.
  EXPECT_EQ(fs_util::read_file(o.cache_dir / "skeleton.bvh"), motion::format_bvh_header(skeleton));
}

}  // namespace
}  // namespace llanim::data

namespace llanim::data {
namespace {

TEST(Prepare, BenchCommandRuns) {
  // A short clip: this checks the `bench prepare` wiring and output, not the speed.
  const auto r = testing::run_llanim("--threads 1 bench prepare --frames 30 --repeats 1");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("30 frames"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("x the Python reference (14 frames/s"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("pose (F, 501)"), std::string::npos) << r.output;
  EXPECT_NE(testing::run_llanim("bench").status, 0);  // a benchmark must be named
}

}  // namespace
}  // namespace llanim::data
