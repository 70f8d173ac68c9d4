// The `bench` parent command: one sub-subcommand per registered benchmark (see bench.h).
#include "apps/llanim/commands/bench.h"

#include <signal.h>
#include <sys/prctl.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdlib>

#include <cstdio>
#include <map>
#include <optional>
#include <sstream>
#include <thread>

#include <ATen/Parallel.h>
#include <nlohmann/json.hpp>
#include <torch/csrc/autograd/profiler_legacy.h>

#include "core/model/bf16_gemm.h"
#include "core/model/thread_governor.h"
#include "core/util/cpu_load.h"
#include "core/util/error.h"
#include "core/util/system_info.h"

namespace llanim::cli::bench {

std::vector<BenchInfo>& bench_registry() {
  static std::vector<BenchInfo> benches;
  return benches;
}

BenchRegistrar::BenchRegistrar(const std::string& name, const std::string& description, Setup setup) {
  bench_registry().push_back({name, description, std::move(setup)});
}

std::filesystem::path find_asset(const std::string& relative) {
  namespace fs = std::filesystem;
  std::vector<fs::path> roots;
  if (const char* env = std::getenv("LLANIM_ASSETS"); env && *env) roots.emplace_back(env);
  roots.emplace_back(fs::current_path().parent_path() / "shared" / "assets");
  std::error_code ec;
  const fs::path exe = fs::read_symlink("/proc/self/exe", ec);
  if (!ec) roots.push_back(exe.parent_path().parent_path().parent_path() / "shared" / "assets");
  for (const auto& r : roots)
    if (fs::is_regular_file(r / relative, ec)) return r / relative;
  return {};
}

ScratchDir::ScratchDir(const std::string& name)
    : path_(std::filesystem::temp_directory_path() / ("llanim-bench-" + name + "-" + std::to_string(::getpid()))) {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
  std::filesystem::create_directories(path_);
}

ScratchDir::~ScratchDir() {
  std::error_code ec;
  std::filesystem::remove_all(path_, ec);
}

BusyProcesses::BusyProcesses(int count) {
  for (int i = 0; i < count; ++i) {
    const pid_t pid = ::fork();
    if (pid < 0) throw Error("bench: cannot start a busy process (fork failed)");
    if (pid == 0) {
      ::prctl(PR_SET_PDEATHSIG, SIGKILL);
      volatile unsigned long spin = 0;
      for (;;) spin = spin + 1;
    }
    pids_.push_back(pid);
  }
}

BusyProcesses::~BusyProcesses() {
  for (int pid : pids_) ::kill(pid, SIGKILL);
  for (int pid : pids_) ::waitpid(pid, nullptr, 0);
}

void report_contention(int k, const std::string& unit, double idle, const std::function<double()>& measure) {
  if (k <= 0) return;
  const int threads_idle = at::get_num_threads();
  double value = 0;
  int threads = 0;
  {
    BusyProcesses busy(k);
    if (model::adaptive_threads()) model::use_adaptive_threads();
    threads = at::get_num_threads();
    value = measure();
  }
  if (model::adaptive_threads()) model::use_adaptive_threads();   // back to the idle machine
  std::printf("contended    %d busy process(es) on %d core(s): %.1f %s with %d thread(s) = %.0f%% of the idle %.1f %s "
              "with %d thread(s) (target 40%%)\n",
              k, sysinfo::usable_cores(), value, unit.c_str(), threads, 100.0 * value / idle, idle, unit.c_str(),
              threads_idle);
}

namespace {

// Runs in main(), after every static BenchRegistrar has been constructed.
Registrar reg("bench", "Measure the speed of a pipeline stage against the Python reference", [](CLI::App& sub) {
  sub.require_subcommand(1);
  auto& benches = bench_registry();
  std::sort(benches.begin(), benches.end(), [](const BenchInfo& a, const BenchInfo& b) { return a.name < b.name; });
  for (auto& b : benches) b.setup(*sub.add_subcommand(b.name, b.description));
}, 90);

}  // namespace
void GemmRateSamples::sample() {
  rates_.push_back(precision_ == model::Precision::BF16Mixed ? model::measure_bf16_gemm_gflops(720, 1024, 4096, 3)
                                                            : sysinfo::measure_matmul_gflops(720, 1024, 4096, 3));
}
const char* GemmRateSamples::kind() const { return precision_ == model::Precision::BF16Mixed ? "bf16" : "float32"; }

std::vector<model::Precision> bench_precisions(const std::vector<std::string>& names) {
  std::vector<model::Precision> out;
  if (names.empty()) {
    out.push_back(model::Precision::Float32);
    if (model::bf16_support().usable()) out.push_back(model::Precision::BF16Mixed);
    return out;
  }
  for (const auto& n : names) {
    try {
      out.push_back(model::choose_precision(n, false, model::bf16_support(), "runtime.precision").precision);
    } catch (const Error& e) {   // the same message, naming the option rather than the config key
      const std::string what = e.what(), prefix = config_message("runtime.precision", "");
      throw Error("--precision: " + (what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what));
    }
  }
  return out;
}

void add_precision_option(CLI::App& sub, std::vector<std::string>& names) {
  sub.add_option("--precision", names,
                 "precisions to time one after the other (32, bf16-mixed, auto; default: 32 then bf16-mixed where "
                 "the processor has bf16 products)")
      ->delimiter(',');
}
double GemmRateSamples::mean() const {
  double sum = 0;
  for (double r : rates_) sum += r;
  return rates_.empty() ? 0.0 : sum / static_cast<double>(rates_.size());
}
double GemmRateSamples::min() const { return rates_.empty() ? 0.0 : *std::min_element(rates_.begin(), rates_.end()); }
double GemmRateSamples::max() const { return rates_.empty() ? 0.0 : *std::max_element(rates_.begin(), rates_.end()); }

struct OperatorProfile::Recorder {
  std::ostringstream trace;
  std::optional<torch::autograd::profiler::RecordProfile> profile;
};

OperatorProfile::OperatorProfile() : recorder_(std::make_unique<Recorder>()) { recorder_->profile.emplace(recorder_->trace); }
OperatorProfile::~OperatorProfile() = default;

std::string OperatorProfile::finish() {
  recorder_->profile.reset();   // writes the trace
  return recorder_->trace.str();
}

void print_profile(const std::string& trace, int top, const std::string& what) {
  const auto events = nlohmann::json::parse(trace);
  std::map<std::string, std::pair<double, int64_t>> total;   // name -> (microseconds, calls)
  for (const auto& e : events) {
    if (!e.is_object() || e.value("ph", "") != "X") continue;
    auto& t = total[e.value("name", "?")];
    t.first += e.value("dur", 0.0);
    t.second += 1;
  }
  std::vector<std::pair<std::string, std::pair<double, int64_t>>> rows(total.begin(), total.end());
  std::sort(rows.begin(), rows.end(), [](const auto& a, const auto& b) { return a.second.first > b.second.first; });
  std::printf("profile      %s, inclusive times of the %d largest operators:\n", what.c_str(), top);
  for (int i = 0; i < top && i < static_cast<int>(rows.size()); ++i)
    std::printf("  %10.1f ms %6lld x  %s\n", rows[i].second.first / 1e3, static_cast<long long>(rows[i].second.second),
                rows[i].first.c_str());
}

}  // namespace llanim::cli::bench
