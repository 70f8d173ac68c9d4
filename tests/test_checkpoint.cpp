// Tests of training checkpoints: weights, optimiser and RNG state round-trip exactly; the weights
// file is a plain pickled dict of named tensors (read back with the project's independent reader
// of Python torch.save files); truncated and mismatched checkpoints give clear errors.
#include <gtest/gtest.h>

#include <fstream>

#include "core/util/error.h"
#include "core/util/fs.h"
#include "eval/torch_pickle.h"
#include "test_util.h"
#include "train/checkpoint.h"

namespace llanim::train {
namespace {

struct TinyImpl : torch::nn::Module {
  TinyImpl(int64_t in, int64_t out) {
    fc = register_module("fc", torch::nn::Linear(in, out));
    norm = register_module("norm", torch::nn::BatchNorm1d(out));
  }
  torch::Tensor forward(torch::Tensor x) { return torch::dropout(norm(fc(x)), 0.5, is_training()); }
  torch::nn::Linear fc{nullptr};
  torch::nn::BatchNorm1d norm{nullptr};
};
TORCH_MODULE(Tiny);

void train_steps(Tiny& m, torch::optim::AdamW& opt, int n) {
  for (int i = 0; i < n; ++i) {
    auto x = torch::randn({8, 4});
    auto loss = m->forward(x).abs().mean();
    opt.zero_grad();
    loss.backward();
    opt.step();
  }
}

TEST(Checkpoint, ResumeContinuesBitForBit) {
  testing::ScratchDir tmp;
  torch::manual_seed(3);
  Tiny a(4, 3);
  torch::optim::AdamW opt_a(a->parameters(), torch::optim::AdamWOptions(1e-2).weight_decay(0.01));
  train_steps(a, opt_a, 5);
  TrainingState st;
  st.epoch = 2;
  st.step = 7;
  st.global_step = 5;
  st.best_val = 0.25;
  st.config_hash = "abc";
  st.extra["memory.0"] = torch::randn({2, 3, 4});
  save_checkpoint(tmp / "ck", *a, &opt_a, st);
  train_steps(a, opt_a, 5);  // the uninterrupted run

  torch::manual_seed(99);  // a different process state before resuming
  Tiny b(4, 3);
  torch::optim::AdamW opt_b(b->parameters(), torch::optim::AdamWOptions(1e-2).weight_decay(0.01));
  const TrainingState got = load_checkpoint(tmp / "ck", *b, &opt_b);
  EXPECT_EQ(got.epoch, 2);
  EXPECT_EQ(got.step, 7);
  EXPECT_EQ(got.global_step, 5);
  EXPECT_DOUBLE_EQ(got.best_val, 0.25);
  EXPECT_EQ(got.config_hash, "abc");
  ASSERT_EQ(got.extra.size(), 1u);
  EXPECT_TRUE(torch::equal(got.extra.at("memory.0"), st.extra.at("memory.0")));
  train_steps(b, opt_b, 5);  // the resumed run: same data (RNG restored), same dropout masks
  const auto wa = named_state(*a), wb = named_state(*b);
  ASSERT_EQ(wa.size(), wb.size());
  for (const auto& [name, t] : wa) EXPECT_TRUE(torch::equal(t, wb.at(name))) << name;
}

TEST(Checkpoint, WeightsArePythonReadableNamedTensors) {
  testing::ScratchDir tmp;
  Tiny a(4, 3);
  save_checkpoint(tmp / "ck", *a, nullptr, TrainingState{});
  const auto sd = eval::state_dict(eval::read_torch_pickle(tmp / "ck" / "model.pt"));
  for (const char* key : {"fc.weight", "fc.bias", "norm.weight", "norm.bias", "norm.running_mean",
                          "norm.running_var", "norm.num_batches_tracked"})
    ASSERT_TRUE(sd.count(key)) << key;
  EXPECT_TRUE(torch::equal(sd.at("fc.weight"), a->fc->weight.detach()));
  EXPECT_EQ(load_weights(tmp / "ck").size(), sd.size());
}

TEST(Checkpoint, BadCheckpointsGiveClearErrors) {
  testing::ScratchDir tmp;
  Tiny a(4, 3);
  torch::optim::AdamW opt(a->parameters());
  save_checkpoint(tmp / "ck", *a, nullptr, TrainingState{});
  // Weights only: resuming needs the optimiser state.
  EXPECT_THROW(load_checkpoint(tmp / "ck", *a, &opt), Error);
  // Truncated weights.
  const std::string bytes = fs_util::read_file(tmp / "ck" / "model.pt");
  std::ofstream(tmp / "ck" / "model.pt", std::ios::binary) << bytes.substr(0, bytes.size() / 2);
  try {
    load_checkpoint(tmp / "ck", *a, nullptr);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("model.pt"), std::string::npos) << msg;
    EXPECT_EQ(msg.find('\n'), std::string::npos) << msg;
  }
  // A model of another shape.
  save_checkpoint(tmp / "ck2", *a, nullptr, TrainingState{});
  Tiny other(5, 3);
  EXPECT_THROW(load_checkpoint(tmp / "ck2", *other, nullptr), Error);
  // Incomplete directory.
  std::filesystem::remove(tmp / "ck2" / "state.json");
  EXPECT_THROW(load_checkpoint(tmp / "ck2", *a, nullptr), Error);
  EXPECT_THROW(resolve_checkpoint(tmp.path(), "best"), Error);
  set_checkpoint_pointer(tmp.path(), "best", tmp / "checkpoints" / "nope");
  EXPECT_THROW(resolve_checkpoint(tmp.path(), "best"), Error);
}

}  // namespace
}  // namespace llanim::train
