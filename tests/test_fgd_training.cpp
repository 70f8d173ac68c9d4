// Own FGD autoencoder (eval/fgd_training.h) and the two-kind FGD loader (eval/fgd_model.h): the
// decoder has the official architecture (the official checkpoint's whole gen_dict loads into it),
// training on a tiny motion cache lowers the loss, the checkpoint round-trips, a truncated one is
// a clear error, and the official checkpoint through FgdModel reproduces the reference FGD.
#include <cmath>
#include <fstream>

#include <nlohmann/json.hpp>

#include "core/motion/bvh.h"
#include "core/motion/forward_kinematics.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/motion_cache.h"
#include "data/synth/synth.h"
#include "eval/evaluate.h"
#include "eval/fgd.h"
#include "eval/fgd_model.h"
#include "eval/fgd_training.h"
#include "eval/frechet.h"
#include "eval/torch_pickle.h"
#include "tests/test_util.h"

namespace llanim {
namespace {

namespace fs = std::filesystem;

TEST(FgdTraining, ReconstructionLossIsTheOfficialOne) {
  torch::manual_seed(0);
  const auto x = torch::randn({3, 5, 4}), r = torch::randn({3, 5, 4});
  double expect = 0;
  for (int b = 0; b < 3; ++b) {
    expect += (r[b] - x[b]).abs().mean().item<double>();
    const auto dr = r[b].slice(0, 1) - r[b].slice(0, 0, 4), dx = x[b].slice(0, 1) - x[b].slice(0, 0, 4);
    expect += (dr - dx).abs().mean().item<double>();
  }
  EXPECT_NEAR(eval::fgd_reconstruction_loss(r, x).item<double>(), expect, 1e-5);
}

TEST(FgdTraining, DecoderMatchesTheOfficialCheckpoint) {
  LLANIM_ASSET_OR_SKIP(ckpt, "genea2023/fgd_autoencoder_30.bin");
  eval::FgdEmbeddingNet net(168, 30);
  const auto sd = eval::state_dict(eval::read_torch_pickle(ckpt).at("gen_dict"));
  EXPECT_NO_THROW(eval::load_state_dict(*net, sd, "gen_dict"));  // every key, no prefix ignored
  net->eval();
  torch::NoGradGuard ng;
  const auto [z, recon] = net->forward(torch::randn({2, 30, 168}));
  EXPECT_EQ(z.sizes(), (torch::IntArrayRef{2, 32}));
  EXPECT_EQ(recon.sizes(), (torch::IntArrayRef{2, 30, 168}));
}

TEST(FgdTraining, OfficialCheckpointThroughFgdModelReproducesReference) {
  LLANIM_ASSET_OR_SKIP(ckpt, "genea2023/fgd_autoencoder_30.bin");
  LLANIM_ASSET_OR_SKIP(ref, "genea2023/fgd_reference");
  const auto expected = nlohmann::json::parse(fs_util::read_file(ref / "expected.json"));
  const auto m = eval::FgdModel::load(ckpt);
  EXPECT_EQ(m.kind(), eval::FgdModel::Kind::Official);
  EXPECT_EQ(m.joints().size(), 56u);
  const auto latents_of = [&](const std::string& side) {
    std::vector<torch::Tensor> l;
    for (const auto& f : eval::bvh_files_in(ref / side)) {
      const auto mo = motion::read_bvh(f);
      l.push_back(m.latents(m.chunks(motion::world_positions(mo), m.joint_index(mo.skeleton))));
    }
    return torch::cat(l);
  };
  const auto g = latents_of("generated"), r = latents_of("real");
  EXPECT_EQ(r.size(0), expected["chunks_real"].get<int64_t>());
  const double want = expected["fgd_feature_space"].get<double>();
  EXPECT_NEAR(eval::frechet_distance(g, r), want, 1e-3 * want);
}

// A tiny synthetic corpus, its motion cache, and one short training run, shared by the tests.
class TinyFgd : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("llanim-fgd-training-" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    data::synth::SynthOptions so;
    so.clips = 4;
    so.seconds = 8.0;
    so.speakers = 2;
    so.trigger_rate = 0.12;   // the corpus this test's thresholds were set on (the default is now 0.3)
    so.threads = 2;
    data::synth::write_corpus(*dir_ / "corpus", so);
    data::PrepareOptions po;
    po.data_root = *dir_ / "corpus";
    po.cache_dir = *dir_ / "cache";
    data::prepare_cache(po);
    eval::FgdTrainOptions o;
    o.cache = po.cache_dir;
    o.roles = {"main-agent", "interloctr"};
    o.epochs = 8;
    o.batch_size = 16;
    report_ = new eval::FgdTrainReport(eval::train_fgd_autoencoder(o, *dir_ / "own.bin"));
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete dir_;
    delete report_;
  }
  static fs::path* dir_;
  static eval::FgdTrainReport* report_;
};
fs::path* TinyFgd::dir_ = nullptr;
eval::FgdTrainReport* TinyFgd::report_ = nullptr;

TEST_F(TinyFgd, LossFalls) {
  const auto& r = *report_;
  EXPECT_EQ(r.joints.size(), 110u);  // joint_set all: every joint of the GENEA skeleton, end sites included
  EXPECT_EQ(r.tracks, 8);
  EXPECT_EQ(r.chunks, 8 * 14);  // 240 frames: range(0, 210, 15)
  EXPECT_EQ(r.batches_per_epoch, 7);
  ASSERT_EQ(r.epoch_loss.size(), 8u);
  for (double l : r.epoch_loss) EXPECT_TRUE(std::isfinite(l));
  EXPECT_LT(r.epoch_loss.back(), 0.75 * r.epoch_loss.front());
}

TEST_F(TinyFgd, CheckpointRoundTrips) {
  const auto path = *dir_ / "own.bin";
  const auto m = eval::FgdModel::load(path);
  EXPECT_EQ(m.kind(), eval::FgdModel::Kind::Llanim);
  EXPECT_EQ(m.joints(), report_->joints);
  EXPECT_EQ(m.n_frames(), 30);
  EXPECT_EQ(m.stride(), 15);
  EXPECT_EQ(m.mean().numel(), 330);
  EXPECT_GE(m.std().min().item<double>(), 0.1);
  // The checkpoint's full gen_dict (encoder and decoder) loads into the training network, and the
  // evaluator's latents are that network's encoder output.
  const auto root = eval::read_torch_pickle(path);
  eval::FgdEmbeddingNet net(330, 30);
  eval::load_state_dict(*net, eval::state_dict(root.at("gen_dict")), "gen_dict");
  net->eval();
  const auto cache = data::MotionCache::open(*dir_ / "cache");
  const auto& e = *std::find_if(cache.entries().begin(), cache.entries().end(),
                                [](const data::MotionCache::Entry& x) { return x.has_motion() && x.split == "trn"; });
  const auto world = cache.positions(e).to(torch::kFloat64);
  const auto chunks = m.chunks(world, m.joint_index(cache.skeleton()));
  ASSERT_EQ(chunks.size(0), 14);
  torch::NoGradGuard ng;
  EXPECT_TENSOR_NEAR(m.latents(chunks), net->forward(chunks.to(torch::kFloat32)).first, 1e-6);
  // Normalisation: the chunks are (x - mean) / std of the checkpoint.
  const auto x0 = world.reshape({world.size(0), -1}).slice(0, 0, 30);
  EXPECT_TENSOR_NEAR(chunks[0], (x0 - m.mean()) / m.std(), 1e-9);
  const auto& meta = root.at("llanim_fgd");
  EXPECT_EQ(meta.at("epochs").as_int(), 8);
  EXPECT_EQ(meta.at("loss").as_tensor().numel(), 8);
}

TEST_F(TinyFgd, EvaluateUsesTheOwnCheckpoint) {
  eval::EvaluateOptions o;
  o.real_dir = *dir_ / "corpus" / "val" / "main-agent" / "bvh";
  o.generated_dir = o.real_dir;
  o.fgd_checkpoint = *dir_ / "own.bin";
  o.config.set("evaluate.bootstrap.samples=0");
  const auto r = eval::evaluate(o);
  ASSERT_TRUE(r.fgd.value);
  EXPECT_NEAR(*r.fgd.value, 0.0, 1e-6);
  EXPECT_EQ(r.info["fgd"]["kind"], "llanim");
  EXPECT_EQ(r.info["fgd"]["joints"], 110);
}

TEST_F(TinyFgd, TruncatedOrForeignCheckpointIsAClearError) {
  const auto bytes = fs_util::read_file(*dir_ / "own.bin");
  const auto cut = *dir_ / "truncated.bin";
  fs_util::write_file_atomic(cut, bytes.substr(0, bytes.size() / 2));
  try {
    eval::FgdModel::load(cut);
    FAIL() << "a truncated checkpoint loaded";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("truncated.bin"), std::string::npos) << e.what();
  }
  c10::Dict<std::string, torch::Tensor> d;
  d.insert("w", torch::zeros({2}));
  const auto other = torch::pickle_save(d);
  fs_util::write_file_atomic(*dir_ / "other.bin", std::string(other.begin(), other.end()));
  try {
    eval::FgdModel::load(*dir_ / "other.bin");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("pose_dim"), std::string::npos) << e.what();
  }
  EXPECT_THROW(eval::FgdModel::load(*dir_ / "missing.bin"), Error);
}

TEST_F(TinyFgd, TrainingErrors) {
  eval::FgdTrainOptions o;
  o.cache = *dir_ / "cache";
  o.epochs = 1;
  o.batch_size = 1000;  // more than the chunks
  EXPECT_THROW(eval::train_fgd_autoencoder(o, *dir_ / "x.bin"), Error);
  o.batch_size = 16;
  o.joint_set = "list";
  o.joints = {"b_head", "no_such_joint"};
  EXPECT_THROW(eval::train_fgd_autoencoder(o, *dir_ / "x.bin"), Error);
  o.joint_set = "all";
  o.splits = {"xyz"};
  EXPECT_THROW(eval::train_fgd_autoencoder(o, *dir_ / "x.bin"), Error);
  EXPECT_FALSE(fs::exists(*dir_ / "x.bin"));
}

TEST_F(TinyFgd, CommandLine) {
  const auto out = *dir_ / "cli.bin";
  const auto r = testing::run_llanim("--threads 1 train-fgd --data " + (*dir_ / "cache").string() + " --out " + out.string() +
                                     " --set evaluate.train_fgd.epochs=2 --set evaluate.train_fgd.batch_size=16"
                                     " --set evaluate.train_fgd.joint_set=fgd");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("epoch   2/2"), std::string::npos) << r.output;
  EXPECT_EQ(eval::FgdModel::load(out).joints().size(), 56u);
  const auto bad = testing::run_llanim("--threads 1 train-fgd --data " + (*dir_ / "nope").string() + " --out " + out.string());
  EXPECT_EQ(bad.status, 1);
  EXPECT_NE(bad.output.find("llanim: error:"), std::string::npos) << bad.output;
}

}  // namespace
}  // namespace llanim
