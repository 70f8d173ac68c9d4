// The `bench` parent command: one sub-subcommand per registered benchmark (see bench.h).
#include "apps/llanim/commands/bench.h"

#include <algorithm>
#include <cstdlib>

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

namespace {

// Runs in main(), after every static BenchRegistrar has been constructed.
Registrar reg("bench", "Measure the speed of a pipeline stage against the Python reference", [](CLI::App& sub) {
  sub.require_subcommand(1);
  auto& benches = bench_registry();
  std::sort(benches.begin(), benches.end(), [](const BenchInfo& a, const BenchInfo& b) { return a.name < b.name; });
  for (auto& b : benches) b.setup(*sub.add_subcommand(b.name, b.description));
}, 90);

}  // namespace
}  // namespace llanim::cli::bench
