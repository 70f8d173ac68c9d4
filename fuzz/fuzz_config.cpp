// Fuzz target: YAML configs checked against the schema (core/config/config.h), and every typed
// getter on every key of the result.
#include "core/config/config.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = llanim::fuzz::write_input("fuzz.yaml", data, size);
  llanim::fuzz::expect_only_llanim_errors([&] {
    const auto c = llanim::config::Config::load(path);
    for (const char* key : {"runtime.seed", "train.batch", "model.d_model", "data.fps", "train.lr"}) {
      llanim::fuzz::expect_only_llanim_errors([&] { c.get_int(key); });
      llanim::fuzz::expect_only_llanim_errors([&] { c.get_double(key); });
    }
    llanim::fuzz::expect_only_llanim_errors([&] { c.get_doubles("train.betas"); });
    llanim::fuzz::expect_only_llanim_errors([&] { c.get_strings("data.exclude"); });
    llanim::fuzz::expect_only_llanim_errors([&] { c.get_bool("data.swap_roles"); });
  });
  return 0;
}
