// Training a sweep's runs: one after another in this process (sweep.jobs 1), or sweep.jobs at a
// time side by side, each in a child process of the llanim executable with its own thread count
// (a small model is many small operators: two single-threaded processes get more out of two cores
// than one process with two threads). A run is trained, resumed from its last checkpoint, or
// left alone when that checkpoint has done all its config asks.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "sweep/sweep_plan.h"

namespace llanim::sweep {

enum class Training { AlreadyTrained, Trained, Resumed };
const char* training_name(Training t);  // "already trained", "trained", "resumed"

// True when the run's last checkpoint has done all its config asks (train.epochs, train.max_steps).
bool run_finished(const fs::path& run);

struct TrainingOptions {
  int64_t jobs = 1;             // sweep.jobs: 1 trains in this process
  int64_t threads_per_job = 1;  // `llanim --threads N train ...` of each child
  fs::path executable;          // the llanim program the children run; empty: this process's own (/proc/self/exe)
  bool progress = true;
};

// Trains every run of the plan that is not finished, and says what was done to each (plan order).
// Child processes write <out>/<run>.train-output.log. With jobs > 1 every run is tried even when
// one fails; then Error names each failed run with its exit status, the last line of its log and
// the log. A rerun resumes the runs that were left unfinished.
std::vector<Training> train_runs(const SweepPlan& plan, const TrainingOptions& options);

}  // namespace llanim::sweep
