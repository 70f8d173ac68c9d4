// Shared helpers for the llanim test binary: tolerance checks on tensors, the shared test
// assets (../shared/assets or $LLANIM_ASSETS) with skip-when-absent, and scratch directories.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <functional>
#include <string>

#include <gtest/gtest.h>
#include <torch/torch.h>

#include "core/util/error.h"

namespace llanim::testing {

namespace fs = std::filesystem;

// The message of the llanim::Error that `fn` throws, "" when it throws none (another exception
// type propagates and fails the test).
inline std::string error_of(const std::function<void()>& fn) {
  try {
    fn();
  } catch (const ::llanim::Error& e) {
    return e.what();
  }
  return "";
}

// Root of the shared assets: $LLANIM_ASSETS, else <source>/../shared/assets. Empty if absent.
inline fs::path assets_dir() {
  if (const char* env = std::getenv("LLANIM_ASSETS"); env && *env) return fs::path(env);
  const fs::path p = fs::path(LLANIM_SOURCE_DIR).parent_path() / "shared" / "assets";
  return fs::exists(p) ? p : fs::path();
}

// Path of an asset; skips the calling test with a message when it is absent.
#define LLANIM_ASSET_OR_SKIP(var, relpath)                                                  \
  const auto var = ::llanim::testing::assets_dir() / (relpath);                             \
  if (::llanim::testing::assets_dir().empty() || !std::filesystem::exists(var)) {           \
    GTEST_SKIP() << "test asset " << (relpath) << " not found (set LLANIM_ASSETS or place " \
                 << "../shared/assets beside the checkout)";                                 \
  }

// A fresh empty directory under the system temp dir, removed at destruction.
class ScratchDir {
 public:
  ScratchDir() {
    const auto* info = ::testing::UnitTest::GetInstance()->current_test_info();
    std::string name = "llanim-test-";
    if (info) name += std::string(info->test_suite_name()) + "-" + info->name() + "-";
    name += std::to_string(::getpid());
    path_ = fs::temp_directory_path() / name;
    fs::remove_all(path_);
    fs::create_directories(path_);
  }
  ~ScratchDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  const fs::path& path() const { return path_; }
  fs::path operator/(const std::string& s) const { return path_ / s; }

 private:
  fs::path path_;
};

// Max absolute difference of two tensors (as float64).
inline double max_abs_diff(const torch::Tensor& a, const torch::Tensor& b) {
  return (a.to(torch::kFloat64) - b.to(torch::kFloat64)).abs().max().item<double>();
}

#define EXPECT_TENSOR_NEAR(a, b, tol)                                                       \
  do {                                                                                      \
    const auto _a = (a);                                                                    \
    const auto _b = (b);                                                                    \
    ASSERT_EQ(_a.sizes(), _b.sizes());                                                      \
    EXPECT_LE(::llanim::testing::max_abs_diff(_a, _b), (tol));                              \
  } while (0)

// Runs the llanim binary with `args`; returns {exit status, stdout+stderr}.
struct CommandResult {
  int status;
  std::string output;
};
// Runs a shell command line; returns {exit status, stdout+stderr}.
inline CommandResult run_command(const std::string& command) {
  const std::string cmd = command + " 2>&1";
  CommandResult r{-1, ""};
  FILE* p = ::popen(cmd.c_str(), "r");
  if (!p) return r;
  char buf[4096];
  size_t n;
  while ((n = std::fread(buf, 1, sizeof buf, p)) > 0) r.output.append(buf, n);
  const int st = ::pclose(p);
  r.status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
  return r;
}
inline CommandResult run_llanim(const std::string& args) { return run_command(std::string(LLANIM_BINARY) + " " + args); }

// The model of the CLI tests' tiny runs: 32 wide, one self- and one cross-attention layer,
// 15-frame segments, feature dims taken from the caches. Variant, dropout and schedule are each
// test's own.
inline const std::string kTinyModel =
    " --set model.d_model=32 --set model.n_head=2 --set model.d_head=16 --set model.d_inner=64"
    " --set model.n_self_layers=1 --set model.n_cross_layers=1 --set model.seg_len=15 --set model.mem_len=30"
    " --set model.n_speakers=4 --set model.audio_dim=0 --set model.text_dim=0";

struct TinyCorpus {
  int clips = 2, seconds = 8, speakers = 2;
  bool text = false;   // also a tiny Llama (root/tiny) and its text features
  int threads = 1;
};

// Builds root/corpus with `llanim synth`, its motion and audio caches in root/cache and, with
// spec.text, a tiny Llama in root/tiny and its text features in the same cache. A step that fails
// fails the calling test (check HasFatalFailure() after it).
inline void build_tiny_corpus(const fs::path& root, const TinyCorpus& spec) {
  const std::string c = (root / "corpus").string(), k = (root / "cache").string(), tiny = (root / "tiny").string();
  const auto run = [&](const std::string& args) {
    const auto r = run_llanim("--threads " + std::to_string(spec.threads) + " " + args);
    ASSERT_EQ(r.status, 0) << args << "\n" << r.output;
  };
  run("synth --out " + c + " --set synth.clips=" + std::to_string(spec.clips) + " --set synth.seconds=" +
      std::to_string(spec.seconds) + " --set synth.speakers=" + std::to_string(spec.speakers));
  run("prepare --data " + c + " --out " + k);
  run("embed-audio --quiet --data " + c + " --out " + k);
  if (!spec.text) return;
  run("make-tiny-llm --data " + c + " --out " + tiny);
  run("embed-text --model " + tiny + " --data " + c + " --out " + k);
}

// Trains root/run on root/cache (build_tiny_corpus) with kTinyModel and `flags` on one thread.
// Returns at once when the calling test has already failed; a failing run fails it.
inline void train_tiny_run(const fs::path& root, const std::string& flags) {
  if (::testing::Test::HasFatalFailure()) return;
  const std::string args = "--threads 1 train --cache " + (root / "cache").string() + " --out " +
                           (root / "run").string() + kTinyModel + flags;
  const auto r = run_llanim(args);
  ASSERT_EQ(r.status, 0) << args << "\n" << r.output;
}

}  // namespace llanim::testing
