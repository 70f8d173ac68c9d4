// Fit check (docs/training.md "Fit check"): on a tiny synthetic corpus, every variant trained with
// the demo's configuration (configs/demo_base.yaml: the loss, inputs and optimiser the demo uses)
// on two clips with `llanim train --overfit-clips 2` must bring its loss on those clips below a
// third of a static mean pose's within a bounded number of steps. This is the test that the
// models can learn at all: a model that stands still scores exactly the static pose's loss.
#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include <nlohmann/json.hpp>

#include "core/util/fs.h"
#include "test_util.h"

namespace llanim {
namespace {

namespace fs = std::filesystem;
using testing::run_llanim;

class FitCheck : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new testing::ScratchDir();
    testing::build_tiny_corpus(root_->path(), {/*clips=*/2, /*seconds=*/8, /*speakers=*/1, /*text=*/true, /*threads=*/2});
  }
  static void TearDownTestSuite() {
    delete root_;
    root_ = nullptr;
  }
  static fs::path cache() { return *root_ / "cache"; }
  static testing::ScratchDir* root_;
};
testing::ScratchDir* FitCheck::root_ = nullptr;

// The last validation line of a run's metrics.jsonl.
nlohmann::json last_validation(const fs::path& run) {
  std::istringstream in(fs_util::read_file(run / "metrics.jsonl"));
  std::string line;
  nlohmann::json last;
  while (std::getline(in, line))
    if (line.find("\"val_loss\"") != std::string::npos) last = nlohmann::json::parse(line);
  return last;
}

TEST_F(FitCheck, EveryVariantFallsBelowAThirdOfAStaticPose) {
  for (const std::string variant : {"audio", "text", "concat", "cross"}) {
    SCOPED_TRACE(variant);
    const fs::path run = *root_ / ("fit-" + variant);
    // --overfit-clips 2 takes the first clip and its role-swapped copy: 2 x 240 frames = 4 steps
    // of 4 x 30 frames per epoch, 60 epochs = 240 steps at a constant learning rate. (Measured:
    // after 240 steps 5-13% of the static pose's loss, after 600 steps 1-2%.) One thread: the
    // test runs beside others.
    const auto r = run_llanim("--threads 1 train --config " + std::string(LLANIM_SOURCE_DIR) +
                              "/configs/demo_base.yaml --cache " + cache().string() + " --out " + run.string() +
                              " --overfit-clips 2 --set model.variant=" + variant +
                              " --set model.text_dim=0 --set model.audio_dim=0 --set train.batch=4"
                              " --set train.epochs=60 --set train.val_every=60 --set train.warmup=20 --set train.schedule=constant --quiet");
    ASSERT_EQ(r.status, 0) << r.output;
    EXPECT_NE(r.output.find("fit check: loss"), std::string::npos) << r.output;
    const auto v = last_validation(run);
    ASSERT_TRUE(v.contains("static_loss")) << v.dump();
    const double loss = v.at("val_loss").get<double>(), still = v.at("static_loss").get<double>();
    EXPECT_LT(loss, still / 3.0) << variant << ": loss " << loss << " against a static pose's " << still;
    // The motion-bearing terms fit too, not only the pose's mean.
    EXPECT_LT(v.at("val_pos").get<double>(), v.at("static_pos").get<double>() / 3.0) << v.dump();
    // Every body part moves (the command fails otherwise, train.overfit_min_movement).
    EXPECT_NE(r.output.find("fit check: movement per body part"), std::string::npos) << r.output;
    for (const char* part : {"head", "torso", "arms", "hands"}) {
      ASSERT_TRUE(v.contains(std::string("movement_") + part)) << v.dump();
      EXPECT_GE(v.at(std::string("movement_") + part).get<double>(), 0.5) << part;
    }
  }
}

TEST_F(FitCheck, FailsWhenABodyPartStaysStill) {
  // Two epochs leave every part well below the training motion: with the bar at 0.9 the check
  // must fail, name the parts and exit non-zero, and the run directory stays usable.
  const fs::path run = *root_ / "fit-still";
  const auto r = run_llanim("--threads 1 train --config " + std::string(LLANIM_SOURCE_DIR) +
                            "/configs/demo_base.yaml --cache " + cache().string() + " --out " + run.string() +
                            " --overfit-clips 2 --set model.variant=text --set model.text_dim=0 --set model.audio_dim=0"
                            " --set train.batch=4 --set train.epochs=2 --set train.val_every=2 --set train.warmup=0"
                            " --set train.overfit_min_movement=0.9 --quiet");
  EXPECT_NE(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("fit check failed: "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("moved less than train.overfit_min_movement (0.9)"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(run / "checkpoints" / "last")) << r.output;
}

}  // namespace
}  // namespace llanim
