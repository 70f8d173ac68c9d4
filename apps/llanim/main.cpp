// Entry point of the `llanim` program: global options, the subcommand registry, and the one
// place where errors become a one-line message and a non-zero exit status.
#include <algorithm>
#include <cstdio>
#include <thread>

#include <spdlog/spdlog.h>

#include "apps/llanim/command.h"
#include "core/util/cpu_load.h"
#include "core/model/thread_governor.h"
#include "core/util/error.h"

namespace llanim::cli {

namespace {
std::optional<int64_t> g_threads_cli;
// The config the command resolved from --config and --set: an error about one of its values
// says which file or --set gave it (Config::with_source).
std::optional<config::Config> g_resolved_config;
}

std::string with_config_source(const std::string& message) {
  return g_resolved_config ? g_resolved_config->with_source(message) : message;
}

std::vector<CommandInfo>& registry() {
  static std::vector<CommandInfo> commands;
  return commands;
}

Registrar::Registrar(const std::string& name, const std::string& description, Setup setup, int order) {
  registry().push_back({name, description, std::move(setup), order});
}

void add_config_options(CLI::App& sub, ConfigOptions& opts) {
  sub.add_option("--config", opts.file, "YAML config (defaults: configs/default.yaml)");
  sub.add_option("--set", opts.overrides, "Override a config key, e.g. --set runtime.threads=2")
      ->type_name("KEY=VALUE")
      ->allow_extra_args(false);
}

config::Config ConfigOptions::resolve() const {
  auto cfg = config::Config::load(file.empty() ? std::nullopt : std::optional<std::filesystem::path>(file),
                                  overrides);
  g_resolved_config = cfg;
  apply_runtime_threads(cfg, deterministic_by_default);
  return cfg;
}

bool deterministic_runtime(const config::Config& cfg, bool by_default) {
  const std::string v = cfg.get_string("runtime.deterministic");
  if (v == "true") return true;
  if (v == "false") return false;
  if (v == "auto") return by_default;
  fail_config("runtime.deterministic", "must be true, false or auto, got '" + v + "'");
}

void apply_runtime_threads(const config::Config& cfg, bool deterministic_by_default) {
  const bool deterministic = deterministic_runtime(cfg, deterministic_by_default);  // checked either way
  if (g_threads_cli) return;
  const int64_t threads = cfg.get_int("runtime.threads");
  if (threads == 0 && deterministic) {
    static bool logged = false;
    const int cores = sysinfo::usable_cores();
    if (!logged)
      spdlog::info("threads: {} (runtime.deterministic: every usable core whatever the load, so that results repeat)",
                   cores);
    logged = true;
    model::use_fixed_threads(cores);
    return;
  }
  apply_threads(threads);
}

void apply_threads(int64_t threads) {
  if (threads < 0)
    fail_config("runtime.threads", "must be >= 0 (0 = the cores other processes leave free), got " +
                std::to_string(threads));
  if (threads > 0) model::use_fixed_threads(static_cast<int>(threads));
  else if (!model::adaptive_threads()) model::use_adaptive_threads();   // measured once per process
}

std::optional<int64_t> threads_from_command_line() { return g_threads_cli; }

}  // namespace llanim::cli

int main(int argc, char** argv) {
  using namespace llanim;
  CLI::App app{"llanim: LLM-driven speech-to-gesture training and evaluation (LLAnimation)"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "llanim 0.1.0");
  int64_t threads = -1;
  std::string log_level = "info";
  app.add_option("--threads", threads, "LibTorch threads (0 = as many as cores are free, re-checked while running; default: config runtime.threads)");
  app.add_option("--log-level", log_level, "trace|debug|info|warn|error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));

  auto& commands = cli::registry();
  std::stable_sort(commands.begin(), commands.end(),
                   [](const auto& a, const auto& b) { return a.order < b.order; });
  for (auto& c : commands) {
    CLI::App* sub = app.add_subcommand(c.name, c.description);
    c.setup(*sub);
  }
  // Global options take effect before any subcommand callback runs.
  app.parse_complete_callback([&] {
    spdlog::set_level(spdlog::level::from_str(log_level));
    spdlog::set_pattern("[%H:%M:%S] %^%l%$ %v");
    if (threads >= 0) {
      cli::apply_threads(threads);
      cli::g_threads_cli = threads;
    } else {
      cli::apply_threads(0);  // the free cores until a config says otherwise
    }
  });
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  } catch (const Error& e) {
    std::fprintf(stderr, "llanim: error: %s\n", cli::with_config_source(e.what()).c_str());
    return 1;
  } catch (const c10::Error& e) {
    std::fprintf(stderr, "llanim: error: %s\n", e.what_without_backtrace());
    return 1;
  } catch (const std::exception& e) {
    std::fprintf(stderr, "llanim: error: %s\n", e.what());
    return 1;
  }
  return 0;
}
