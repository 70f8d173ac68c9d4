// Tests of data-parallel training (train/distributed.h, scripts/launch.sh) on loopback Gloo:
// the collectives and the gradient averager between two ranks in threads; torchrun's environment;
// two processes with the global batch of one ending with the same weights (also across a
// mid-epoch checkpoint and resume); and a rank that dies, hangs or never arrives making the others
// fail with a clear error within a bounded time.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <signal.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <fstream>
#include <functional>
#include <optional>
#include <sstream>
#include <thread>

#include <nlohmann/json.hpp>

#include "core/config/config.h"
#include "core/util/error.h"
#include "test_util.h"
#include "train/checkpoint.h"
#include "train/distributed.h"

extern char** environ;

namespace llanim {
namespace {

namespace fs = std::filesystem;
using testing::run_command;
using testing::run_llanim;
using Clock = std::chrono::steady_clock;

int free_port() { return train::free_loopback_port(); }

// Sets an environment variable for the lifetime of the object.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) { ::setenv(name, value.c_str(), 1); }
  ~ScopedEnv() { ::unsetenv(name_); }

 private:
  const char* name_;
};

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const std::exception& e) {
    return e.what();
  }
  return "";
}

TEST(DistributedConfig, EnvironmentWinsOverTheConfigAndIsChecked) {
  const auto cfg = config::Config::defaults();
  EXPECT_FALSE(train::DistributedConfig::from_config(cfg).enabled());
  {
    ScopedEnv ws("WORLD_SIZE", "4"), r("RANK", "3"), lr("LOCAL_RANK", "1"), a("MASTER_ADDR", "10.0.0.7"),
        p("MASTER_PORT", "31000");
    const auto d = train::DistributedConfig::from_config(cfg);
    EXPECT_EQ(d.world_size, 4);
    EXPECT_EQ(d.rank, 3);
    EXPECT_EQ(d.local_rank, 1);
    EXPECT_EQ(d.master_addr, "10.0.0.7");
    EXPECT_EQ(d.master_port, 31000);
    EXPECT_TRUE(d.enabled());
  }
  {
    ScopedEnv ws("WORLD_SIZE", "two");
    EXPECT_NE(error_of([&] { train::DistributedConfig::from_config(cfg); }).find("WORLD_SIZE='two' is not an integer"),
              std::string::npos);
  }
  {
    ScopedEnv ws("WORLD_SIZE", "2"), r("RANK", "2");
    EXPECT_NE(error_of([&] { train::DistributedConfig::from_config(cfg); }).find("rank 2 is outside [0, 2)"),
              std::string::npos);
  }
  auto c = cfg;
  c.set("distributed.backend=mpi");
  EXPECT_NE(error_of([&] { train::DistributedConfig::from_config(c); }).find("distributed.backend"), std::string::npos);
}

// Two ranks in two threads of this process, each with its own Gloo process group.
TEST(ProcessGroup, CollectivesAndBucketedGradientAveragingBetweenTwoRanks) {
  const int port = free_port();
  std::vector<std::string> errors(2);
  auto rank_body = [&](int rank) {
    try {
      train::DistributedConfig dc;
      dc.world_size = 2;
      dc.rank = rank;
      dc.master_port = port;
      dc.timeout_s = 30;
      dc.bucket_mb = 16.0 / (1024.0 * 1024.0);  // 16-byte buckets: one per parameter here
      train::ProcessGroup group(dc);
      EXPECT_STREQ(group.backend(), "gloo");

      // Parameters with rank-dependent gradients; `c` has none on rank 1 (counts as zeros).
      auto a = torch::zeros({3, 2}, torch::requires_grad()), b = torch::zeros({5}, torch::requires_grad()),
           c = torch::zeros({4}, torch::requires_grad());
      a.mutable_grad() = torch::arange(6, torch::kFloat32).view({3, 2}) * (rank + 1);
      b.mutable_grad() = torch::full({5}, rank == 0 ? 1.0f : 3.0f);
      if (rank == 0) c.mutable_grad() = torch::full({4}, 8.0f);
      train::GradientAverager avg({a, b, c}, group);
      EXPECT_EQ(avg.buckets(), 3);
      avg.average();
      EXPECT_TRUE(torch::allclose(a.grad(), torch::arange(6, torch::kFloat32).view({3, 2}) * 1.5));
      EXPECT_TRUE(torch::allclose(b.grad(), torch::full({5}, 2.0f)));
      EXPECT_TRUE(torch::allclose(c.grad(), torch::full({4}, 4.0f)));
      // With the hooks (distributed.overlap): each bucket starts as backward produces its
      // gradient; the means are the same.
      auto x = torch::ones({2}, torch::requires_grad()), y = torch::ones({3}, torch::requires_grad());
      train::GradientAverager hooked({x, y}, group, /*overlap=*/true);
      for (int step = 0; step < 2; ++step) {
        x.mutable_grad() = torch::Tensor();
        y.mutable_grad() = torch::Tensor();
        hooked.arm();
        ((x * (rank + 1.0)).sum() + (y * y * (rank == 0 ? 1.0 : 3.0)).sum()).backward();
        hooked.average();
        EXPECT_TRUE(torch::allclose(x.grad(), torch::full({2}, 1.5f))) << x.grad();   // (1 + 2) / 2
        EXPECT_TRUE(torch::allclose(y.grad(), torch::full({3}, 4.0f))) << y.grad();   // (2 + 6) / 2
      }

      const auto sums = group.all_reduce_sum(std::vector<double>{rank + 1.0, 0.25}, "test sum");
      EXPECT_DOUBLE_EQ(sums[0], 3.0);
      EXPECT_DOUBLE_EQ(sums[1], 0.5);
      const auto g = group.all_gather_cat(torch::full({1, 2}, static_cast<int64_t>(rank)), "test gather");
      EXPECT_TRUE(torch::equal(g, torch::tensor({0, 0, 1, 1}, torch::kInt64).view({2, 2})));
      auto t = torch::full({3}, static_cast<float>(rank + 10));
      group.broadcast({t}, 0, "test broadcast");
      EXPECT_TRUE(torch::equal(t, torch::full({3}, 10.0f)));
      group.barrier("test barrier");
    } catch (const std::exception& e) {
      errors[static_cast<size_t>(rank)] = e.what();
    }
  };
  std::thread other(rank_body, 1);
  rank_body(0);
  other.join();
  EXPECT_EQ(errors[0], "");
  EXPECT_EQ(errors[1], "");
}

// A process started with extra environment variables, its output in a file.
struct Spawned {
  pid_t pid = -1;
  fs::path log;
  std::optional<int> status;   // exit status once it has ended (-1: killed by a signal)
  double seconds = 0;          // how long wait_for waited

  bool wait_for(double timeout_s) {
    const auto t0 = Clock::now();
    while (!status) {
      int st = 0;
      if (::waitpid(pid, &st, WNOHANG) == pid) {
        status = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
        break;
      }
      seconds = std::chrono::duration<double>(Clock::now() - t0).count();
      if (seconds > timeout_s) return false;
      std::this_thread::sleep_for(std::chrono::milliseconds(50));
    }
    seconds = std::chrono::duration<double>(Clock::now() - t0).count();
    return true;
  }
  std::string output() const {
    std::ifstream in(log);
    return std::string(std::istreambuf_iterator<char>(in), {});
  }
  ~Spawned() {
    if (pid > 0 && !status) {
      ::kill(pid, SIGKILL);
      ::waitpid(pid, nullptr, 0);
    }
  }
};

std::unique_ptr<Spawned> spawn_llanim(const std::vector<std::string>& args, const std::vector<std::string>& env,
                                      const fs::path& log) {
  auto s = std::make_unique<Spawned>();
  s->log = log;
  std::vector<std::string> argv_s{LLANIM_BINARY};
  argv_s.insert(argv_s.end(), args.begin(), args.end());
  std::vector<char*> argv;
  for (auto& a : argv_s) argv.push_back(a.data());
  argv.push_back(nullptr);
  std::vector<std::string> env_s(env);
  for (char** e = environ; *e; ++e) env_s.emplace_back(*e);
  std::vector<char*> envp;
  for (auto& e : env_s) envp.push_back(e.data());
  envp.push_back(nullptr);
  posix_spawn_file_actions_t fa;
  posix_spawn_file_actions_init(&fa);
  posix_spawn_file_actions_addopen(&fa, 1, log.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&fa, 1, 2);
  const int rc = ::posix_spawn(&s->pid, argv[0], &fa, nullptr, argv.data(), envp.data());
  posix_spawn_file_actions_destroy(&fa);
  if (rc != 0) throw std::runtime_error("posix_spawn failed");
  return s;
}

std::vector<std::string> split_args(const std::string& s) {
  std::vector<std::string> out;
  std::istringstream in(s);
  std::string w;
  while (in >> w) out.push_back(w);
  return out;
}

// The tiny model of test_train.cpp without dropout: with dropout the ranks draw their own masks,
// and the runs agree in distribution only.
const std::string kTiny =
    testing::kTinyModel +
    " --set model.variant=audio --set model.dropout=0.0 --set model.dropatt=0.0 --set train.batch=4 --set train.lr=1e-3"
    " --set train.log_every=1 --set train.val_every=1 --set train.checkpoint_every=1 --set train.grad_clip=1.0"
    " --set data.swap_roles=true --quiet";   // both roles of the 4 clips: 32 steps per epoch

class DataParallelTraining : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new testing::ScratchDir();
    const fs::path corpus = *root_ / "corpus", cache = *root_ / "cache";
    for (const std::string& args : {"synth --out " + corpus.string() + " --set synth.clips=4 --set synth.seconds=8 --set synth.speakers=2",
                                   "prepare --data " + corpus.string() + " --out " + cache.string(),
                                   "embed-audio --data " + corpus.string() + " --out " + cache.string()}) {
      const auto r = run_llanim("--threads 1 " + args);
      ASSERT_EQ(r.status, 0) << args << "\n" << r.output;
    }
  }
  static void TearDownTestSuite() {
    delete root_;
    root_ = nullptr;
  }
  static std::string train_args(const fs::path& out, int epochs) {
    return "train --cache " + (*root_ / "cache").string() + " --out " + out.string() + " --set train.epochs=" +
           std::to_string(epochs) + kTiny;
  }
  // scripts/launch.sh N <llanim arguments>, one thread per process.
  static testing::CommandResult launch(int n, const std::string& args) {
    return run_command("LLANIM_BIN=" + std::string(LLANIM_BINARY) + " MASTER_PORT=" + std::to_string(free_port()) + " " +
                       std::string(LLANIM_SOURCE_DIR) + "/scripts/launch.sh " + std::to_string(n) + " --threads 1 " + args);
  }
  static testing::ScratchDir* root_;
};
testing::ScratchDir* DataParallelTraining::root_ = nullptr;

// Largest absolute difference over every weight of two runs' last checkpoints.
double weight_difference(const fs::path& a, const fs::path& b) {
  const auto wa = train::load_weights(train::resolve_checkpoint(a, "last"));
  const auto wb = train::load_weights(train::resolve_checkpoint(b, "last"));
  EXPECT_EQ(wa.size(), wb.size());
  double worst = 0;
  for (const auto& [name, t] : wa) worst = std::max(worst, testing::max_abs_diff(t, wb.at(name)));
  return worst;
}

// In float64: in float32 the two runs' gradients agree to rounding (1e-8 here), but AdamW divides
// each gradient entry by its own running magnitude, so in entries whose gradient is itself of the
// order of rounding (the low-frequency rows of the positional projections r_net) it turns rounding
// into steps of the size of the learning rate; README "Scaling out" has the figures.
TEST_F(DataParallelTraining, TwoProcessesEndWithTheWeightsOfOneAcrossAResume) {
  testing::ScratchDir tmp;
  const fs::path single = tmp / "single", ddp = tmp / "ddp";
  const std::string f64 = " --set runtime.dtype=float64";
  // 32 steps per epoch: both runs stop mid-epoch (the segment memory is checkpointed), resume, and
  // cross into the second epoch (reshuffle, memory reset, validation sharded over the ranks).
  const auto s1 = run_llanim("--threads 1 " + train_args(single, 2) + f64 + " --stop-after-steps 7");
  ASSERT_EQ(s1.status, 0) << s1.output;
  const auto d1 = launch(2, train_args(ddp, 2) + f64 + " --stop-after-steps 7");
  ASSERT_EQ(d1.status, 0) << d1.output;
  EXPECT_NE(d1.output.find("[rank 0]"), std::string::npos) << d1.output;
  const double after7 = weight_difference(single, ddp);
  EXPECT_LT(after7, 1e-5);

  const auto s2 = run_llanim("--threads 1 train --resume " + single.string() + " --stop-after-steps 28 --quiet");
  ASSERT_EQ(s2.status, 0) << s2.output;
  const auto d2 = launch(2, "train --resume " + ddp.string() + " --stop-after-steps 28 --quiet");
  ASSERT_EQ(d2.status, 0) << d2.output;
  EXPECT_LT(weight_difference(single, ddp), 1e-5) << "after 35 steps (after 7: " << after7 << ")";
  // The runs did train: the weights moved far more than the runs differ.
  const auto w7 = train::load_weights(ddp / "checkpoints" / "step-00000007");
  const auto w35 = train::load_weights(train::resolve_checkpoint(ddp, "last"));
  double moved = 0;
  for (const auto& [name, t] : w35) moved = std::max(moved, testing::max_abs_diff(t, w7.at(name)));
  EXPECT_GT(moved, 1e-3);

  // Only rank 0 wrote: one metrics line per step, a validation line after epoch 1, the same losses.
  auto lines = [](const fs::path& f) {
    std::vector<std::string> v;
    std::ifstream in(f);
    for (std::string l; std::getline(in, l);)
      if (!l.empty()) v.push_back(l);
    return v;
  };
  const auto ms = lines(single / "metrics.jsonl"), md = lines(ddp / "metrics.jsonl");
  ASSERT_EQ(md.size(), ms.size());
  EXPECT_EQ(md.size(), 35u + 1u);
  const auto state = nlohmann::json::parse(std::ifstream(train::resolve_checkpoint(ddp, "last") / "state.json"));
  EXPECT_EQ(state.at("world_size").get<int64_t>(), 2);
  EXPECT_EQ(state.at("global_step").get<int64_t>(), 35);

  // A resume must use the same world size.
  const auto wrong = run_llanim("--threads 1 train --resume " + ddp.string() + " --quiet");
  EXPECT_NE(wrong.status, 0);
  EXPECT_NE(wrong.output.find("was trained by 2 process(es); resume it with the same world size, not 1"),
            std::string::npos)
      << wrong.output;
  const auto odd = launch(3, train_args(tmp / "odd", 1));
  EXPECT_NE(odd.status, 0);
  EXPECT_NE(odd.output.find("config key 'train.batch': 4 cannot be split evenly over 3 processes"), std::string::npos) << odd.output;
  EXPECT_FALSE(fs::exists(tmp / "odd" / "config.yaml"));
}

// Two ranks training for long; `disturb` is done to rank 1 once rank 0 has logged a few steps.
struct RankFailure {
  std::unique_ptr<Spawned> rank0, rank1;
};

RankFailure start_two_ranks(const fs::path& tmp, const std::string& train, double timeout_s) {
  const std::string port = "MASTER_PORT=" + std::to_string(free_port());
  const auto args = split_args("--threads 1 " + train + " --set distributed.timeout_s=" + std::to_string(timeout_s));
  RankFailure f;
  f.rank0 = spawn_llanim(args, {"WORLD_SIZE=2", "RANK=0", port}, tmp / "rank0.log");
  f.rank1 = spawn_llanim(args, {"WORLD_SIZE=2", "RANK=1", port}, tmp / "rank1.log");
  return f;
}

bool wait_for_steps(const fs::path& metrics, size_t n, double timeout_s) {
  const auto t0 = Clock::now();
  while (std::chrono::duration<double>(Clock::now() - t0).count() < timeout_s) {
    std::ifstream in(metrics);
    size_t lines = 0;
    for (std::string l; std::getline(in, l);) lines += !l.empty();
    if (lines >= n) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

TEST_F(DataParallelTraining, WhenARankDiesTheOtherStopsAtOnceWithAClearError) {
  testing::ScratchDir tmp;
  // A long timeout: a closed connection must be noticed without waiting for it.
  auto f = start_two_ranks(tmp.path(), train_args(tmp / "run", 500), 120.0);
  ASSERT_TRUE(wait_for_steps(tmp / "run" / "metrics.jsonl", 3, 60.0)) << f.rank0->output() << f.rank1->output();
  ::kill(f.rank1->pid, SIGKILL);
  ASSERT_TRUE(f.rank0->wait_for(30.0)) << "rank 0 still running 30 s after rank 1 died\n" << f.rank0->output();
  EXPECT_NE(*f.rank0->status, 0);
  EXPECT_LT(f.rank0->seconds, 20.0);
  const std::string out = f.rank0->output();
  EXPECT_NE(out.find("failed on rank 0 of 2: another process has stopped or is not responding"), std::string::npos) << out;
}

TEST_F(DataParallelTraining, WhenARankHangsTheOtherFailsAfterTheTimeout) {
  testing::ScratchDir tmp;
  auto f = start_two_ranks(tmp.path(), train_args(tmp / "run", 500), 8.0);
  ASSERT_TRUE(wait_for_steps(tmp / "run" / "metrics.jsonl", 3, 60.0)) << f.rank0->output() << f.rank1->output();
  ::kill(f.rank1->pid, SIGSTOP);
  const bool ended = f.rank0->wait_for(40.0);
  ::kill(f.rank1->pid, SIGKILL);
  ASSERT_TRUE(ended) << "rank 0 still running 40 s after rank 1 stopped answering\n" << f.rank0->output();
  EXPECT_NE(*f.rank0->status, 0);
  const std::string out = f.rank0->output();
  EXPECT_NE(out.find("failed on rank 0 of 2"), std::string::npos) << out;
}

TEST_F(DataParallelTraining, ARankAloneFailsTheRendezvousAfterTheTimeout) {
  testing::ScratchDir tmp;
  auto rank0 = spawn_llanim(split_args("--threads 1 " + train_args(tmp / "run", 1) + " --set distributed.timeout_s=2"),
                            {"WORLD_SIZE=2", "RANK=0", "MASTER_PORT=" + std::to_string(free_port())}, tmp / "rank0.log");
  ASSERT_TRUE(rank0->wait_for(30.0)) << rank0->output();
  EXPECT_NE(*rank0->status, 0);
  const std::string out = rank0->output();
  EXPECT_NE(out.find("rendezvous at 127.0.0.1:"), std::string::npos) << out;
  EXPECT_NE(out.find("failed on rank 0 of 2 within 2 s"), std::string::npos) << out;
  EXPECT_EQ(out.find("Exception raised from"), std::string::npos) << "a backtrace instead of a message:\n" << out;
  EXPECT_FALSE(fs::exists(tmp / "run" / "config.yaml"));
}

TEST(BenchTrain, TimesOneProcessAndTwoProcessesAtTheSameGlobalBatch) {
  const auto r = run_llanim("--threads 2 bench train --batch 2 --steps 1 --warmup 0 --set model.variant=audio"
                            " --set model.d_model=32 --set model.n_head=2 --set model.d_head=16 --set model.d_inner=64"
                            " --set model.n_self_layers=1 --set model.n_cross_layers=1 --set model.seg_len=15"
                            " --set model.mem_len=30 --set model.audio_dim=20 --set model.n_speakers=4");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("1 process  x 2 thread(s):"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("2 processes x 1 thread(s):"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("gradient all-reduce"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace llanim
