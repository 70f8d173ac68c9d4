// Shared helpers for the llanim test binary: tolerance checks on tensors, the shared test
// assets (../shared/assets or $LLANIM_ASSETS) with skip-when-absent, and scratch directories.
#pragma once

#include <cstdlib>
#include <filesystem>
#include <string>

#include <gtest/gtest.h>
#include <torch/torch.h>

namespace llanim::testing {

namespace fs = std::filesystem;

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

}  // namespace llanim::testing
