// The sweep's phases: the own FGD autoencoder, training, generation and evaluation, the table
// (see sweep.h).
#include "sweep/sweep.h"

#include <ATen/Parallel.h>

#include <spdlog/spdlog.h>

#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/json_file.h"
#include "eval/evaluate.h"
#include "eval/fgd_training.h"
#include "infer/generator.h"
#include "sweep/sweep_done.h"
#include "train/checkpoint.h"
#include "train/method_profile.h"
#include "train/training_run.h"

namespace llanim::sweep {

namespace {

// Trains the own FGD autoencoder into <out>/fgd_autoencoder.bin unless it is there, and points
// evaluate.fgd_checkpoint at it.
void prepare_fgd(SweepPlan& plan, bool progress) {
  const fs::path fgd = plan.fgd_checkpoint();
  if (fs::exists(fgd)) {
    spdlog::info("sweep: FGD autoencoder {} already trained", fgd.string());
  } else {
    auto o = eval::FgdTrainOptions::from_config(plan.config);
    o.cache = plan.config.get_string("train.cache");
    spdlog::info("sweep: training an own FGD autoencoder ({} epochs) on {}", o.epochs, o.cache.string());
    const auto rep = eval::train_fgd_autoencoder(o, fgd, [&](int64_t epoch, double loss) {
      if (progress && ((epoch + 1) % 10 == 0 || epoch + 1 == o.epochs))
        spdlog::info("sweep: FGD autoencoder epoch {}/{} loss {:.5f}", epoch + 1, o.epochs, loss);
    });
    spdlog::info("sweep: FGD autoencoder: {} joints, {} chunks, {:.1f} s -> {}", rep.joints.size(), rep.chunks,
                 rep.seconds, fgd.string());
  }
  plan.config.set_string("evaluate.fgd_checkpoint", fgd.string());
}

// "best = step-00001800 (epoch 12, train.select: last)": the checkpoint a run is generated from.
std::string describe_checkpoint(const fs::path& run, const fs::path& dir, const std::string& which) {
  const auto cfg = train::load_run_config(run);
  return which + " = " + dir.filename().string() + " (epoch " + std::to_string(train::read_training_state(dir).epoch) +
         ", train.select: " + cfg.get_string("train.select") + ")";
}

// The run's earlier evaluation, when sweep_done.json says it is still what this sweep would make.
std::optional<eval::EvaluationReport> earlier_report(const SweepRun& run) {
  const fs::path metrics = run.dir / "eval" / "metrics.json";
  try {
    auto report = eval::EvaluationReport::from_json(read_json_file(metrics));
    report.name = run.label;  // the table's row name follows this sweep's seeds, not the earlier one's
    return report;
  } catch (const std::exception& e) {
    spdlog::warn("sweep: {}: {}; generating and evaluating {} again", metrics.string(), e.what(), run.name);
    return std::nullopt;
  }
}

// Generates the plan's split from the run's best checkpoint, evaluates it (with sweep.evaluate),
// and marks it done; or reads what an earlier sweep made of the same checkpoint and settings.
// The report is empty without sweep.evaluate.
std::optional<eval::EvaluationReport> generate_and_evaluate(const SweepPlan& plan, RunOutcome& outcome,
                                                            bool progress) {
  const SweepRun& run = outcome.run;
  if (!run_finished(run.dir)) throw Error("sweep: " + run.dir.string() + " did not finish training");
  infer::GenerateRequest g;
  g.run_dir = run.dir;
  g.split = plan.split;
  g.out_dir = run.dir / "generated" / plan.split;
  g.progress = progress;
  const fs::path checkpoint = train::resolve_checkpoint(run.dir, g.checkpoint);
  outcome.checkpoint_note = describe_checkpoint(run.dir, checkpoint, g.checkpoint);
  const nlohmann::json stamp = generation_stamp(checkpoint, plan);
  const fs::path marker = sweep_done_file(run.dir);
  if (generation_done(run.dir, stamp)) {
    std::optional<eval::EvaluationReport> report;
    if (plan.evaluate) report = earlier_report(run);
    if (!plan.evaluate || report) {
      spdlog::info("sweep: {} already generated{} from {} (delete {} to redo)", run.name,
                   plan.evaluate ? " and evaluated" : "", outcome.checkpoint_note, marker.string());
      return report;
    }
  }
  fs::remove(marker);
  const auto gr = infer::generate(g);
  outcome.generated = true;
  spdlog::info("sweep: {} generated from {}: {}", run.name, outcome.checkpoint_note, gr.summary());
  std::optional<eval::EvaluationReport> report;
  if (plan.evaluate) {
    eval::EvaluateOptions eo;
    eo.real_dir = plan.inputs.real_dir;
    eo.generated_dir = g.out_dir;
    eo.audio_dir = plan.inputs.audio_dir;
    eo.train_real_dir = plan.inputs.train_real_dir;
    eo.manifest = plan.inputs.manifest;
    eo.config = plan.config;
    eo.name = run.label;
    report = eval::evaluate(eo);
    eval::write_reports(*report, run.dir / "eval");
  }
  fs_util::write_file_atomic(marker, stamp.dump(2) + "\n");
  return report;
}

}  // namespace

SweepResult run_sweep(const SweepRequest& request) {
  SweepResult result;
  result.plan = SweepPlan::from_config(request.config);
  SweepPlan& plan = result.plan;
  fs::create_directories(plan.out);
  if (plan.train_fgd) prepare_fgd(plan, request.progress);
  plan.config.save(plan.out / "config.yaml");

  // Training first: with sweep.jobs > 1 the runs train side by side in child processes, then
  // every run is generated and evaluated in this process.
  TrainingOptions topt;
  topt.jobs = plan.jobs;
  topt.threads_per_job = std::max<int64_t>(1, static_cast<int64_t>(at::get_num_threads()) / plan.jobs);
  topt.executable = request.executable;
  topt.progress = request.progress;
  const std::vector<Training> training = train_runs(plan, topt);

  eval::SweepTable table;
  table.split = plan.split;
  table.columns = plan.columns;
  table.method = train::describe_departures(plan.config);
  for (size_t i = 0; i < plan.runs.size(); ++i) {
    RunOutcome outcome;
    outcome.run = plan.runs[i];
    outcome.training = training[i];
    auto report = generate_and_evaluate(plan, outcome, request.progress);
    if (report) {
      eval::SweepTableRow row;
      row.variant = model::variant_name(plan.runs[i].variant);
      row.seed = plan.runs[i].seed;
      row.checkpoint = train::resolve_checkpoint(plan.runs[i].dir, "best").filename().string();
      row.checkpoint_note = outcome.checkpoint_note;
      row.report = std::move(*report);
      table.rows.push_back(std::move(row));
    }
    result.runs.push_back(std::move(outcome));
  }
  if (plan.evaluate) {
    eval::write_sweep_table(plan.out, table);
    result.table = std::move(table);
  }
  return result;
}

}  // namespace llanim::sweep
