// End-to-end tests of `llanim train` and `llanim generate` on a tiny synthetic corpus: a resumed
// run ends with bit-identical weights, the loss falls, NaN inputs stop the run with a message
// naming the step and the term, generated BVH reads back with the clip's frame count, and bad
// run directories are clear errors.
#include <gtest/gtest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "core/config/config.h"
#include "core/motion/bvh.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/npy.h"
#include "data/motion_cache.h"
#include "test_util.h"
#include "train/checkpoint.h"
#include "train/training_data.h"

namespace llanim {
namespace {

namespace fs = std::filesystem;
using testing::run_llanim;

// A tiny model and schedule; every test trains the same configuration, on one thread (two
// OpenMP threads on a tiny model only add synchronisation, and other tests run beside it).
const std::string kTiny = testing::kTinyModel +
                          " --set model.variant=audio --set model.dropout=0.1 --set train.batch=4 --set train.lr=1e-3"
                          " --set train.log_every=1 --set train.val_every=1 --set train.checkpoint_every=1 --quiet";

class TrainCommand : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new testing::ScratchDir();
    testing::build_tiny_corpus(root_->path(), {/*clips=*/4, /*seconds=*/8, /*speakers=*/2});
  }
  static void TearDownTestSuite() {
    delete root_;
    root_ = nullptr;
  }
  static fs::path cache() { return *root_ / "cache"; }
  static fs::path corpus() { return *root_ / "corpus"; }
  static std::string train_args(const fs::path& out, int epochs) {
    return "--threads 1 train --cache " + cache().string() + " --out " + out.string() + " --set train.epochs=" +
           std::to_string(epochs) + kTiny;
  }
  static testing::ScratchDir* root_;
};
testing::ScratchDir* TrainCommand::root_ = nullptr;

std::map<std::string, torch::Tensor> final_weights(const fs::path& run) {
  return train::load_weights(train::resolve_checkpoint(run, "last"));
}

std::vector<nlohmann::json> read_jsonl(const fs::path& file) {
  std::vector<nlohmann::json> out;
  std::ifstream in(file);
  std::string line;
  while (std::getline(in, line))
    if (!line.empty()) out.push_back(nlohmann::json::parse(line));
  return out;
}

TEST_F(TrainCommand, ResumedRunEndsWithBitIdenticalWeights) {
  testing::ScratchDir tmp;
  const auto a = run_llanim(train_args(tmp / "straight", 2));
  ASSERT_EQ(a.status, 0) << a.output;
  // Interrupted mid-epoch (the memory is checkpointed too), then resumed twice.
  const auto b1 = run_llanim(train_args(tmp / "resumed", 2) + " --stop-after-steps 7");
  ASSERT_EQ(b1.status, 0) << b1.output;
  EXPECT_NE(b1.output.find("stopped"), std::string::npos) << b1.output;
  const auto b2 = run_llanim("--threads 1 train --resume " + (tmp / "resumed").string() + " --stop-after-steps 10 --quiet");   // to step 17: across the epoch boundary at 16, stopping mid-epoch again
  ASSERT_EQ(b2.status, 0) << b2.output;
  const auto b3 = run_llanim("--threads 1 train --resume " + (tmp / "resumed").string() + " --quiet");
  ASSERT_EQ(b3.status, 0) << b3.output;
  EXPECT_NE(b3.output.find("finished"), std::string::npos) << b3.output;
  const auto wa = final_weights(tmp / "straight"), wb = final_weights(tmp / "resumed");
  ASSERT_EQ(wa.size(), wb.size());
  ASSERT_GT(wa.size(), 10u);
  for (const auto& [name, t] : wa) EXPECT_TRUE(torch::equal(t, wb.at(name))) << name;
  // metrics.jsonl of the resumed run has each step once, as the uninterrupted run.
  const auto ma = read_jsonl(tmp / "straight" / "metrics.jsonl"), mb = read_jsonl(tmp / "resumed" / "metrics.jsonl");
  ASSERT_EQ(ma.size(), mb.size());
  for (size_t i = 0; i < ma.size(); ++i) {
    EXPECT_EQ(ma[i].value("step", -1), mb[i].value("step", -1));
    if (ma[i].contains("loss")) {
      EXPECT_EQ(ma[i]["loss"].get<double>(), mb[i]["loss"].get<double>()) << i;
    }
  }
  // The run directory is self-contained.
  for (const char* f : {"config.yaml", "train.log", "normalizer.json", "skeleton.bvh", "checkpoints/best"})
    EXPECT_TRUE(fs::exists(tmp / "resumed" / f)) << f;
}

TEST_F(TrainCommand, LossFallsAndEveryTermIsLogged) {
  testing::ScratchDir tmp;
  const auto r = run_llanim(train_args(tmp / "run", 6));
  ASSERT_EQ(r.status, 0) << r.output;
  const auto lines = read_jsonl(tmp / "run" / "metrics.jsonl");
  std::vector<double> train_loss, val_loss;
  for (const auto& j : lines) {
    if (j.contains("val_loss")) {
      val_loss.push_back(j["val_loss"].get<double>());
      continue;
    }
    for (const char* k : {"step", "epoch", "loss", "rot", "pos", "root_pos", "vel", "root_vel", "acc", "kinetic",
                          "lr", "grad_norm", "frames_per_s"})
      ASSERT_TRUE(j.contains(k)) << k << " missing in " << j.dump();
    train_loss.push_back(j["loss"].get<double>());
  }
  ASSERT_GE(train_loss.size(), 20u);
  ASSERT_EQ(val_loss.size(), 6u);
  auto mean = [](const std::vector<double>& v, size_t a, size_t b) {
    double s = 0;
    for (size_t i = a; i < b; ++i) s += v[i];
    return s / static_cast<double>(b - a);
  };
  const size_t n = train_loss.size(), k = n / 5;
  EXPECT_LT(mean(train_loss, n - k, n), 0.8 * mean(train_loss, 0, k));
  EXPECT_LT(val_loss.back(), val_loss.front());
}

TEST_F(TrainCommand, GenerateWritesOneBvhPerClipWithItsFrameCount) {
  testing::ScratchDir tmp;
  ASSERT_EQ(run_llanim(train_args(tmp / "run", 1)).status, 0);
  const auto r = run_llanim("--threads 1 generate --run " + (tmp / "run").string() + " --split val --batch 1 --out " +
                            (tmp / "gen").string() + " --quiet");
  ASSERT_EQ(r.status, 0) << r.output;
  const auto motion = data::MotionCache::open(cache());
  const auto skeleton_header = motion::format_bvh_header(motion.skeleton());
  int64_t clips = 0, calls = 0;
  for (const auto& e : motion.entries()) {
    if (e.split != "val" || e.role != data::Role::MainAgent) continue;
    const fs::path f = tmp / "gen" / (e.prefix + "_main-agent.bvh");
    ASSERT_TRUE(fs::exists(f)) << f;
    const auto bvh = motion::read_bvh(f);
    EXPECT_EQ(bvh.num_frames, e.frames);
    EXPECT_EQ(motion::format_bvh_header(bvh.skeleton), skeleton_header);
    ++clips;
    calls += (e.frames + 14) / 15;  // ceil(N / W), W = 15
  }
  ASSERT_GT(clips, 0);
  EXPECT_NE(r.output.find(std::to_string(calls) + " model calls"), std::string::npos) << r.output;
}

TEST_F(TrainCommand, NanFeaturesStopTheRunNamingStepAndTerm) {
  testing::ScratchDir tmp;
  // A copy of the cache whose audio features of every clip hold a NaN.
  fs::copy(cache(), tmp / "cache", fs::copy_options::recursive);
  for (const auto& e : fs::recursive_directory_iterator(tmp / "cache")) {
    if (e.path().string().find(".audio.npy") == std::string::npos) continue;
    auto x = npy::load(e.path()).to(torch::kFloat32);
    x[x.size(0) / 2][0] = std::numeric_limits<float>::quiet_NaN();
    npy::save(e.path(), x.to(torch::kFloat16));
  }
  const auto r = run_llanim("--threads 1 train --cache " + (tmp / "cache").string() + " --out " + (tmp / "run").string() +
                            " --set train.epochs=1" + kTiny);
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("loss term"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("NaN"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("step "), std::string::npos) << r.output;
  EXPECT_FALSE(fs::exists(tmp / "run" / "checkpoints" / "last"));
}

TEST_F(TrainCommand, BadRunDirectoriesAreClearErrors) {
  testing::ScratchDir tmp;
  ASSERT_EQ(run_llanim(train_args(tmp / "run", 1)).status, 0);
  auto again = run_llanim(train_args(tmp / "run", 1));
  EXPECT_NE(again.status, 0);
  EXPECT_NE(again.output.find("already holds a run"), std::string::npos) << again.output;
  fs::create_directories(tmp / "empty");
  auto resume = run_llanim("--threads 1 train --resume " + (tmp / "empty").string());
  EXPECT_NE(resume.status, 0);
  EXPECT_NE(resume.output.find("empty"), std::string::npos) << resume.output;
  auto gen = run_llanim("--threads 1 generate --run " + (tmp / "empty").string() + " --out " + (tmp / "g").string());
  EXPECT_NE(gen.status, 0);
  EXPECT_NE(gen.output.find("config.yaml"), std::string::npos) << gen.output;
  // A truncated checkpoint.
  const fs::path last = train::resolve_checkpoint(tmp / "run", "last");
  fs::resize_file(last / "model.pt", 100);
  auto bad = run_llanim("--threads 1 generate --run " + (tmp / "run").string() + " --checkpoint last --split val --out " +
                        (tmp / "g").string());
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.output.find("model.pt"), std::string::npos) << bad.output;
  EXPECT_FALSE(fs::exists(tmp / "g" / "val_2023_v0_000_main-agent.bvh"));
}

// A start that fails writes nothing; a run that stops before its first checkpoint is accepted by
// a rerun with the same --out and by --resume (it used to be stuck: "already holds a run" and
// "no checkpoint").
TEST_F(TrainCommand, AFailedStartIsNeverStuck) {
  testing::ScratchDir tmp;
  auto lr = run_llanim(train_args(tmp / "run", 1) + " --set train.lr=.nan");
  EXPECT_NE(lr.status, 0);
  EXPECT_NE(lr.output.find("config key 'train.lr'"), std::string::npos) << lr.output;
  EXPECT_TRUE(!fs::exists(tmp / "run") || fs::is_empty(tmp / "run")) << "the failed start wrote files";
  auto eps = run_llanim(train_args(tmp / "run", 1) + " --set train.eps=0");
  EXPECT_NE(eps.status, 0);
  EXPECT_NE(eps.output.find("config key 'train.eps'"), std::string::npos) << eps.output;

  // A run that stops at its first step (NaN features): config and normaliser are there, no
  // checkpoint.
  fs::copy(cache(), tmp / "cache", fs::copy_options::recursive);
  std::vector<fs::path> poisoned;
  for (const auto& e : fs::recursive_directory_iterator(tmp / "cache")) {
    if (e.path().string().find(".audio.npy") == std::string::npos) continue;
    auto x = npy::load(e.path()).to(torch::kFloat32);
    x[x.size(0) / 2][0] = std::numeric_limits<float>::quiet_NaN();
    npy::save(e.path(), x.to(torch::kFloat16));
    poisoned.push_back(e.path());
  }
  const std::string args = "--threads 1 train --cache " + (tmp / "cache").string() + " --out " +
                           (tmp / "run").string() + " --set train.epochs=1" + kTiny;
  ASSERT_NE(run_llanim(args).status, 0);
  ASSERT_TRUE(fs::exists(tmp / "run" / "config.yaml"));
  ASSERT_FALSE(fs::exists(tmp / "run" / "checkpoints" / "last"));
  // The features mended: --resume starts the run from the beginning, with its own config.
  for (const auto& p : poisoned) fs::copy_file(cache() / fs::relative(p, tmp / "cache"), p, fs::copy_options::overwrite_existing);
  const auto resumed = run_llanim("--threads 1 train --resume " + (tmp / "run").string() + " --quiet");
  ASSERT_EQ(resumed.status, 0) << resumed.output;
  EXPECT_TRUE(fs::exists(tmp / "run" / "checkpoints" / "last"));
  // The same for a rerun with --out over a stopped start.
  ASSERT_NE(run_llanim(train_args(tmp / "run2", 1) + " --set train.lr=1e-3 --set train.epochs=1 --set model.d_model=-1").status, 0);
  fs::create_directories(tmp / "run2" / "checkpoints");
  fs_util::write_file_atomic(tmp / "run2" / "config.yaml", "# left by a killed start\n");
  const auto rerun = run_llanim(train_args(tmp / "run2", 1));
  ASSERT_EQ(rerun.status, 0) << rerun.output;
  EXPECT_TRUE(fs::exists(tmp / "run2" / "checkpoints" / "last"));
}

// A run records its caches by absolute paths, so generate works from any directory; a run whose
// config holds a relative path (older versions) finds the cache beside the run, and a cache that
// moved away is an error saying which key to set.
TEST_F(TrainCommand, RunsWorkFromAnyDirectory) {
  testing::ScratchDir tmp;
  fs::copy(cache(), tmp / "cache", fs::copy_options::recursive);
  fs::create_directories(tmp / "runs");
  const auto r = testing::run_command("cd " + tmp.path().string() + " && " + LLANIM_BINARY +
                                      " --threads 1 train --cache cache --out runs/r --set train.epochs=1" + kTiny);
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string saved = fs_util::read_file(tmp / "runs" / "r" / "config.yaml");
  EXPECT_NE(saved.find((tmp / "cache").string()), std::string::npos) << saved;
  const std::string gen = " --threads 1 generate --run " + (tmp / "runs" / "r").string() + " --split val --out " +
                          (tmp / "gen").string() + " --quiet";
  const auto g = testing::run_command("cd / && " + std::string(LLANIM_BINARY) + gen);
  ASSERT_EQ(g.status, 0) << g.output;
  // An older run's relative path: found beside the run directory.
  std::string text = saved;
  text.replace(text.find((tmp / "cache").string()), (tmp / "cache").string().size(), "cache");
  fs_util::write_file_atomic(tmp / "runs" / "r" / "config.yaml", text);
  fs::remove_all(tmp / "gen");
  const auto old = testing::run_command("cd / && " + std::string(LLANIM_BINARY) + gen);
  ASSERT_EQ(old.status, 0) << old.output;
  // The cache moved: the error names the run's config, the key and how to point at it.
  fs::rename(tmp / "cache", tmp / "moved");
  const auto moved = testing::run_command("cd / && " + std::string(LLANIM_BINARY) + gen);
  EXPECT_NE(moved.status, 0);
  EXPECT_NE(moved.output.find("config.yaml: train.cache is cache"), std::string::npos) << moved.output;
  EXPECT_NE(moved.output.find("--set train.cache=DIR"), std::string::npos) << moved.output;
}

// Output files are named after clips from a cache index: a crafted name must not reach outside
// --out.
TEST_F(TrainCommand, ClipNamesFromAnIndexStayInsideOut) {
  testing::ScratchDir tmp;
  ASSERT_EQ(run_llanim(train_args(tmp / "run", 1)).status, 0);
  fs::copy(cache(), tmp / "cache", fs::copy_options::recursive);
  std::string index = fs_util::read_file(tmp / "cache" / "index.json");
  const size_t at = index.find("\"val_2023_v0_000\"");
  ASSERT_NE(at, std::string::npos);
  index.replace(at, 17, "\"../../escaped\"");
  fs_util::write_file_atomic(tmp / "cache" / "index.json", index);
  const auto g = run_llanim("--threads 1 generate --run " + (tmp / "run").string() + " --data " + (tmp / "cache").string() +
                            " --split val --out " + (tmp / "out" / "gen").string());
  EXPECT_NE(g.status, 0);
  EXPECT_NE(g.output.find("index.json: track name '../../escaped' contains a path separator"), std::string::npos) << g.output;
  EXPECT_FALSE(fs::exists(tmp / "escaped_main-agent.bvh"));
}

TEST_F(TrainCommand, SpeakerIdsAndSelectionAreChecked) {
  testing::ScratchDir tmp;
  // The corpus's ids are 1 and 2: with offset 2 the first is negative, with 1 speaker embedding
  // the second is out of range; both fail before anything is written, naming the key.
  auto negative = run_llanim(train_args(tmp / "a", 1) + " --set data.speaker_id_offset=2");
  EXPECT_NE(negative.status, 0);
  EXPECT_NE(negative.output.find("data.speaker_id_offset"), std::string::npos) << negative.output;
  EXPECT_FALSE(fs::exists(tmp / "a"));
  auto too_few = run_llanim(train_args(tmp / "b", 1) + " --set model.n_speakers=1");
  EXPECT_NE(too_few.status, 0);
  EXPECT_NE(too_few.output.find("model.n_speakers"), std::string::npos) << too_few.output;
  auto select = run_llanim(train_args(tmp / "c", 1) + " --set train.select=val_fgd");
  EXPECT_NE(select.status, 0);
  EXPECT_NE(select.output.find("train.select"), std::string::npos) << select.output;
  // train.select: val_rot makes `best` the checkpoint with the lowest validation rot term; the
  // default `last` the final one.
  ASSERT_EQ(run_llanim(train_args(tmp / "d", 3) + " --set train.select=val_rot").status, 0);
  double best = 1e9;
  int64_t best_epoch = -1;
  for (const auto& j : read_jsonl(tmp / "d" / "metrics.jsonl"))
    if (j.contains("val_rot") && j["val_rot"].get<double>() < best) best = j["val_rot"], best_epoch = j["epoch"];
  const auto state = nlohmann::json::parse(fs_util::read_file(train::resolve_checkpoint(tmp / "d", "best") / "state.json"));
  EXPECT_EQ(state["epoch"].get<int64_t>(), best_epoch);
  ASSERT_EQ(run_llanim(train_args(tmp / "e", 2)).status, 0);
  EXPECT_EQ(train::resolve_checkpoint(tmp / "e", "best"), train::resolve_checkpoint(tmp / "e", "last"));
  // Static-pose terms are logged beside the model's.
  bool has_static = false;
  for (const auto& j : read_jsonl(tmp / "e" / "metrics.jsonl")) has_static |= j.contains("static_rot");
  EXPECT_TRUE(has_static);
}

TEST_F(TrainCommand, TrimmedClipsAndTheAuthorsIteratorTrain) {
  // data.trim_start and data.trim_to_segment keep frames [60, 180) of each 240-frame clip with
  // 90-frame segments; a trim past the kept end leaves no clip, an error naming the key.
  auto cfg = config::Config::load(std::nullopt, {"train.cache=" + cache().string(), "data.trim_start=60",
                                                 "data.trim_to_segment=true", "model.seg_len=90"});
  auto sources = train::DataSources::from_config(cfg, /*use_audio=*/true, /*use_text=*/false);
  const auto whole = train::load_training_data(train::DataSources::from_config(
      config::Config::load(std::nullopt, {"train.cache=" + cache().string()}), true, false), "trn", false);
  const auto trimmed = train::load_training_data(sources, "trn", false);
  ASSERT_EQ(trimmed.clips.size(), whole.clips.size());
  for (size_t i = 0; i < whole.clips.size(); ++i) {
    ASSERT_EQ(whole.clips[i].frames(), 240);
    EXPECT_EQ(trimmed.clips[i].frames(), 120);
    EXPECT_TRUE(torch::equal(trimmed.clips[i].pose.all(), whole.clips[i].pose.all().slice(0, 60, 180)));
    EXPECT_TRUE(torch::equal(trimmed.clips[i].main.audio.all(), whole.clips[i].main.audio.all().slice(0, 60, 180)));
  }
  sources.trim_start = 200;
  try {
    train::load_training_data(sources, "trn", false);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("data.trim_start"), std::string::npos) << e.what();
  }
  // A run with every switch of the authors' data path and loss trains and logs its profile.
  testing::ScratchDir tmp;
  const auto r = run_llanim(train_args(tmp / "a", 1) +
                            " --set data.trim_start=30 --set data.trim_to_segment=true --set train.shuffle=false"
                            " --set train.last_segment=drop --set train.clip_boundary=zero --set loss.seam_terms=all"
                            " --set model.attention_span=same_length --set model.hold_constant=false"
                            " --set loss.detach_positions=true --set motion.normalizer=minmax --set profile=test");
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string log = fs_util::read_file(tmp / "a" / "train.log");
  EXPECT_NE(log.find("profile test: "), std::string::npos) << log;
  EXPECT_EQ(log.find("train.clip_boundary"), std::string::npos) << "zero is the authors' value, not a departure: " << log;
  EXPECT_NE(log.find("loss.norm l2 (authors: l1)"), std::string::npos) << log;
}

TEST_F(TrainCommand, MaxStepsEndsTheRunAndValidationRunsInsideEpochs) {
  // 8 steps per epoch here: train.max_steps=5 ends the run in its first epoch, and
  // train.val_every_steps=2 validates at steps 2 and 4 (select: val_loss keeps the better one
  // as `best`). A resume of the finished run trains nothing more.
  testing::ScratchDir tmp;
  const std::string args = train_args(tmp / "run", 10) +
                           " --set train.max_steps=5 --set train.val_every_steps=2 --set train.select=val_loss";
  const auto r = run_llanim(args);
  ASSERT_EQ(r.status, 0) << r.output;
  const auto lines = read_jsonl(tmp / "run" / "metrics.jsonl");
  std::vector<int64_t> steps, val_steps;
  for (const auto& j : lines) (j.contains("val_loss") ? val_steps : steps).push_back(j.value("step", int64_t{-1}));
  ASSERT_FALSE(steps.empty());
  EXPECT_EQ(steps.back(), 5);
  EXPECT_EQ(val_steps, (std::vector<int64_t>{2, 4}));
  const std::string log = fs_util::read_file(tmp / "run" / "train.log");
  EXPECT_NE(log.find("train.max_steps: the run ends after 5 steps"), std::string::npos) << log;
  EXPECT_TRUE(fs::exists(train::resolve_checkpoint(tmp / "run", "best")));
  EXPECT_TRUE(fs::exists(train::resolve_checkpoint(tmp / "run", "last")));
  const auto again = run_llanim("--threads 1 train --resume " + (tmp / "run").string() + " --quiet");
  ASSERT_EQ(again.status, 0) << again.output;
  EXPECT_EQ(read_jsonl(tmp / "run" / "metrics.jsonl").size(), lines.size()) << again.output;
  const auto bad = run_llanim(train_args(tmp / "bad", 1) + " --set train.max_steps=-1");
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.output.find("config key 'train.max_steps'"), std::string::npos) << bad.output;
}

}  // namespace
}  // namespace llanim
