// `llanim sweep`, the paper's ablation as one call: for every run of the plan (variant x seed) it
// trains (or resumes an unfinished run, or skips a finished one), generates the evaluation split
// from the run's `best` checkpoint, evaluates it against the real motion and audio, and writes the
// comparison table (eval/sweep_table.h). Before the first evaluation it may train an own FGD
// autoencoder (sweep.train_fgd) into <out>/fgd_autoencoder.bin, reused by reruns. A rerun skips
// what is done: a run whose <run>/sweep_done.json matches (sweep_done.h) is neither generated nor
// evaluated again, and its eval/metrics.json goes into the table as it is.
//
// Layout: <out>/config.yaml (the sweep's resolved config), <out>/<variant>-seed<seed>/ (a run
// directory, with generated/<split>/ and eval/ inside), <out>/table.{md,csv,tex}.
#pragma once

#include <optional>
#include <string>
#include <vector>

#include "core/config/config.h"
#include "eval/sweep_table.h"
#include "sweep/sweep_plan.h"
#include "sweep/training_jobs.h"

namespace llanim::sweep {

struct SweepRequest {
  config::Config config;  // the sweep's resolved config, sweep.out set
  bool progress = true;
  fs::path executable;    // the llanim program child trainings run (sweep.jobs > 1); empty: this process's own
};

// What happened to one run.
struct RunOutcome {
  SweepRun run;
  Training training = Training::AlreadyTrained;
  bool generated = false;         // false: sweep_done.json said it was done
  std::string checkpoint_note;    // "best = step-00001800 (epoch 12, train.select: last)"
};

struct SweepResult {
  SweepPlan plan;
  std::vector<RunOutcome> runs;        // plan order
  std::optional<eval::SweepTable> table;  // with sweep.evaluate; also written to <out>/table.*
};

// Error (before anything is trained) for a config the plan refuses; a failed training names the
// run and its log; a run that did not finish training is an error naming it.
SweepResult run_sweep(const SweepRequest& request);

}  // namespace llanim::sweep
