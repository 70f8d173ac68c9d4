// `llanim config [--config FILE] [--set k=v ...] [--get KEY]`: the resolved config (defaults <-
// inherited files <- the file <- --set), as every command sees it: the whole YAML, or one key's
// value (sequences as [a, b]) for scripts (scripts/paper.sh). Errors as every command's config
// errors: an unknown key names the closest valid one.
#include <cstdio>

#include "apps/llanim/command.h"
#include "core/config/config.h"
#include "train/method_profile.h"

namespace llanim::cli {
namespace {

struct ConfigArgs {
  ConfigOptions config;
  std::string get;
  bool departures = false;
};

Registrar reg("config", "Print the resolved config, one key of it, or its departures from the authors' profile",
              [](CLI::App& sub) {
  auto args = std::make_shared<ConfigArgs>();
  add_config_options(sub, args->config);
  sub.add_option("--get", args->get, "print only this key's value (e.g. train.epochs)");
  sub.add_flag("--departures", args->departures, "print the switches on which the config departs from the authors' profile");
  sub.callback([args] {
    const config::Config cfg = args->config.resolve();
    if (args->departures) {
      std::printf("%s\n", train::describe_departures(cfg).c_str());
      return;
    }
    if (!args->get.empty()) {
      std::printf("%s\n", train::switch_value(cfg, args->get).c_str());
      return;
    }
    std::printf("%s", cfg.to_yaml().c_str());
  });
}, 2);

}  // namespace
}  // namespace llanim::cli
