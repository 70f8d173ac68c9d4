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
  // What runtime.deterministic: auto means for this command: on, except in the benchmarks, which
  // measure the adaptive thread count (their --contend figures).
  bool deterministic_by_default = true;
  // defaults <- file <- overrides; the thread count of the resolved config is applied when the
  // command line did not give --threads (apply_runtime_threads).
  config::Config resolve() const;
};
void add_config_options(CLI::App& sub, ConfigOptions& opts);

// Sets the LibTorch intra-op thread count: N fixed, or 0 = as many as cores are free, re-checked
// by long loops (core/model/thread_governor.h).
void apply_threads(int64_t threads);
// runtime.threads and runtime.deterministic of a resolved config, unless --threads was given:
// deterministic (true, or auto where `deterministic_by_default`: all but the benchmarks) with threads 0
// fixes the count at every usable core, whatever the load, so that the same config and seed give
// the same numbers on one machine (docs/training.md "What repeats"); otherwise threads 0 follows
// the free cores. Error naming the key for another value.
void apply_runtime_threads(const config::Config& cfg, bool deterministic_by_default);
// Whether runtime.deterministic is on (true, or auto with `by_default`).
bool deterministic_runtime(const config::Config& cfg, bool by_default);
// `message` with the file or --set that gave the config value it is about (Config::with_source),
// for the config this command resolved; unchanged when it is about none.
std::string with_config_source(const std::string& message);
// The thread count given with --threads, if any.
std::optional<int64_t> threads_from_command_line();

}  // namespace llanim::cli
