// `llanim bench <name>`: a registry of benchmarks, each a sub-subcommand of `bench`. A benchmark
// file registers itself with a static BenchRegistrar, like top-level commands do with Registrar.
#pragma once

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

}  // namespace llanim::cli::bench
