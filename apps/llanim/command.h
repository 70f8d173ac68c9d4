// Subcommand registry of the `llanim` program. Each file in apps/llanim/commands/ registers one
// subcommand with a static Registrar; main.cpp builds the CLI11 app from the registry.
#pragma once

#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "core/config/config.h"

namespace llanim::cli {

// `setup` adds the subcommand's options and sets its callback. The callback runs after the
// global options (--threads, --log-level) have been applied.
using Setup = std::function<void(CLI::App& sub)>;

struct Registrar {
  Registrar(const std::string& name, const std::string& description, Setup setup, int order = 100);
};

struct CommandInfo {
  std::string name, description;
  Setup setup;
  int order;
};
std::vector<CommandInfo>& registry();

// --config FILE and repeated --set key=value, for subcommands that take a config.
struct ConfigOptions {
  std::string file;
  std::vector<std::string> overrides;
  // defaults <- file <- overrides; the thread count of the resolved config is applied when the
  // command line did not give --threads.
  config::Config resolve() const;
};
void add_config_options(CLI::App& sub, ConfigOptions& opts);

// Sets the LibTorch intra-op thread count: N fixed, or 0 = as many as cores are free, re-checked
// by long loops (core/model/thread_governor.h).
void apply_threads(int64_t threads);
// The thread count given with --threads, if any.
std::optional<int64_t> threads_from_command_line();

}  // namespace llanim::cli
