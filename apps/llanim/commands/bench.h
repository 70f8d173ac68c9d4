// `llanim bench <name>`: a registry of benchmarks, each a sub-subcommand of `bench`. A benchmark
// file registers itself with a static BenchRegistrar, like top-level commands do with Registrar.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "apps/llanim/command.h"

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

}  // namespace llanim::cli::bench
