// `llanim bench <name>`: a registry of benchmarks, each a sub-subcommand of `bench`. A benchmark
// file registers itself with a static BenchRegistrar, like top-level commands do with Registrar.
#pragma once

#include <filesystem>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "apps/llanim/command.h"
#include "core/model/precision.h"

namespace llanim::cli::bench {

struct BenchRegistrar {
  BenchRegistrar(const std::string& name, const std::string& description, Setup setup);
};

struct BenchInfo {
  std::string name, description;
  Setup setup;
};
std::vector<BenchInfo>& bench_registry();

// A file of the shared test assets (e.g. "genea2023/skeleton_header.bvh"): under $LLANIM_ASSETS,
// ../shared/assets from the working directory, or beside the checkout that holds this
// executable; empty when absent (benchmarks then fall back to built-in inputs).
std::filesystem::path find_asset(const std::string& relative);

// A benchmark's scratch directory, <tmp>/llanim-bench-<name>-<pid>, created empty and removed
// with everything in it when the object goes, also when the benchmark throws.
class ScratchDir {
 public:
  explicit ScratchDir(const std::string& name);
  ~ScratchDir();
  ScratchDir(const ScratchDir&) = delete;
  ScratchDir& operator=(const ScratchDir&) = delete;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// K busy processes (each spins on one core) for the lifetime of the object: the other jobs of a
// shared machine, for `--contend K` (docs/performance.md "Shared machines"). They die with this
// process, even when it is killed.
class BusyProcesses {
 public:
  explicit BusyProcesses(int count);
  ~BusyProcesses();
  BusyProcesses(const BusyProcesses&) = delete;
  BusyProcesses& operator=(const BusyProcesses&) = delete;

 private:
  std::vector<int> pids_;
};

// `--contend K` of a benchmark: runs `measure` (one timed pass of the benchmark, returning its
// throughput in `unit`) again next to K busy processes, the thread count chosen as a command
// started then would choose it (runtime.threads 0: a fresh look at the free cores), and prints
// the throughput as a fraction of `idle`, measured just before in the same run.
void report_contention(int k, const std::string& unit, double idle, const std::function<double()>& measure);

// The machine's GEMM rate (720x1024 by 1024x4096, the paper model's feed-forward shape) sampled
// between a benchmark's timed steps: float32 torch::mm, or for bf16-mixed the bf16 product with
// float32 sums that the mixed-precision layers run (core/model/bf16_gemm.h). On a shared or
// virtual machine the rate moves from second to second (83-166 GFLOP/s within one minute here),
// so one sample before and one after a run can miss what the run itself had; the mean of samples
// taken between its steps is the roofline, and the range shows how much the machine moved.
class GemmRateSamples {
 public:
  explicit GemmRateSamples(model::Precision precision = model::Precision::Float32) : precision_(precision) {}
  void sample();
  model::Precision precision() const { return precision_; }
  // "float32" or "bf16".
  const char* kind() const;
  double mean() const;
  double min() const;
  double max() const;
  size_t count() const { return rates_.size(); }

 private:
  model::Precision precision_;
  std::vector<double> rates_;
};

// `--precision LIST` of the benchmarks: the precisions to time one after the other in one run
// (names as runtime.precision; "auto" is this machine's default). Empty: float32, then bf16-mixed
// where this machine has bf16 products (the last one listed is the machine's default, which
// `--contend` and the data-parallel runs use). An unknown or unsupported name is an error
// naming --precision.
std::vector<model::Precision> bench_precisions(const std::vector<std::string>& names);
void add_precision_option(CLI::App& sub, std::vector<std::string>& names);

// `--profile FILE` of a benchmark: LibTorch's (legacy) autograd profiler records every operator
// run between construction and finish(), which returns the chrome trace (chrome://tracing).
class OperatorProfile {
 public:
  OperatorProfile();
  ~OperatorProfile();
  OperatorProfile(const OperatorProfile&) = delete;
  OperatorProfile& operator=(const OperatorProfile&) = delete;
  std::string finish();

 private:
  struct Recorder;
  std::unique_ptr<Recorder> recorder_;
};

// Prints the `top` largest operators of a chrome trace from OperatorProfile by total inclusive
// time (a nested operator counts in its caller too), with their call counts; `what` names the
// profiled span ("one step").
void print_profile(const std::string& trace, int top, const std::string& what);

}  // namespace llanim::cli::bench
