// The marker of a run's finished generation and evaluation (see sweep_done.h).
#include "sweep/sweep_done.h"

#include <yaml-cpp/yaml.h>

#include "core/util/fs.h"
#include "core/util/json_file.h"

namespace llanim::sweep {

nlohmann::json generation_stamp(const fs::path& checkpoint, const SweepPlan& plan) {
  YAML::Emitter e;
  e << plan.config.node("evaluate");
  return {{"checkpoint", fs::absolute(checkpoint).lexically_normal().string()},
          {"checkpoint_state", fs_util::hash_file(checkpoint / "state.json")},
          {"split", plan.split},
          {"real", plan.inputs.real_dir.string()},
          {"audio", plan.inputs.audio_dir.string()},
          {"manifest", plan.inputs.manifest.string()},
          {"train_real", plan.inputs.train_real_dir.string()},
          // The metrics evaluate() computes: 2 added fgd_trn and the field metrics.
          {"metrics_version", 2},
          {"evaluate", fs_util::hash_bytes(e.c_str())},
          {"evaluated", plan.evaluate}};
}

bool generation_done(const fs::path& run, const nlohmann::json& stamp) {
  const fs::path marker = sweep_done_file(run);
  if (!fs::exists(marker)) return false;
  if (stamp.value("evaluated", false) && !fs::exists(run / "eval" / "metrics.json")) return false;
  try {
    return read_json_file(marker) == stamp;
  } catch (const std::exception&) {
    return false;
  }
}

}  // namespace llanim::sweep
