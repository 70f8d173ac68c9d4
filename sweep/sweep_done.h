// <run>/sweep_done.json: what a run's generation and evaluation were made from, so that a rerun
// of the sweep skips both when nothing they depend on changed (docs/formats.md).
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "core/config/config.h"
#include "sweep/sweep_plan.h"

namespace llanim::sweep {

// What a run's generation and evaluation depend on, as one JSON value: the checkpoint generated
// from (its directory, immutable once written, and a hash of its state.json), the split, the
// real motion, audio and manifest it is scored against, and a hash of the evaluate: settings.
nlohmann::json generation_stamp(const fs::path& checkpoint, const SweepPlan& plan);

// True when <run>/sweep_done.json records `stamp` (and, for an evaluated run, eval/metrics.json
// is there). An unreadable marker counts as not done.
bool generation_done(const fs::path& run, const nlohmann::json& stamp);

inline fs::path sweep_done_file(const fs::path& run) { return run / "sweep_done.json"; }

}  // namespace llanim::sweep
