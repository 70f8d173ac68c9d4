// Tests of the sweep (sweep/) on a tiny corpus. Through the command: a variant trained, generated
// and evaluated into the table; a rerun skips all three and writes the same table; a changed
// evaluation setting scores again without training or generating again; other table columns only
// rewrite the table. Through the module: the plan refuses a bad config before anything runs; two
// variants trained side by side in child processes, one of which fails, then a rerun that resumes;
// the table files written and read back.
#include <gtest/gtest.h>

#include "core/config/config.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "eval/sweep_table.h"
#include "sweep/sweep.h"
#include "test_util.h"
#include "train/training_run.h"

namespace llanim {
namespace {

namespace fs = std::filesystem;
using testing::run_llanim;

TEST(SweepCommand, RerunSkipsWhatIsDone) {
  testing::ScratchDir tmp;
  testing::build_tiny_corpus(tmp.path(), {});
  if (HasFatalFailure()) return;
  const fs::path out = tmp / "sweep";
  const std::string cmd = "--threads 1 sweep --out " + out.string() + " --set train.cache=" + (tmp / "cache").string() +
                          " --set data.root=" + (tmp / "corpus").string() + testing::kTinyModel +
                          " --set sweep.variants=[audio] --set sweep.train_fgd=false --set train.epochs=2"
                          " --set evaluate.bootstrap.samples=0";
  const auto first = run_llanim(cmd);
  ASSERT_EQ(first.status, 0) << first.output;
  const std::string table = fs_util::read_file(out / "table.md");
  EXPECT_NE(table.find("PASE+ (audio)"), std::string::npos) << table;
  // The default columns (sweep.columns) with the field metrics, and the real motion's own row.
  EXPECT_NE(table.find("| jerk (cm/s^3) |"), std::string::npos) << table;
  EXPECT_NE(table.find("| real motion |"), std::string::npos) << table;
  const std::string csv = fs_util::read_file(out / "table.csv");
  EXPECT_EQ(csv.rfind("variant,seed,fgd,fgd_ci_low,fgd_ci_high,fgd_trn,", 0), 0u) << csv;
  EXPECT_NE(csv.find("\nreal,"), std::string::npos) << csv;
  ASSERT_TRUE(fs::exists(out / "audio-seed1" / "sweep_done.json"));
  const auto generated = fs::last_write_time(out / "audio-seed1" / "eval" / "metrics.json");

  const auto again = run_llanim(cmd);
  ASSERT_EQ(again.status, 0) << again.output;
  EXPECT_NE(again.output.find("audio-seed1 already trained"), std::string::npos) << again.output;
  EXPECT_NE(again.output.find("audio-seed1 already generated and evaluated"), std::string::npos) << again.output;
  EXPECT_EQ(fs_util::read_file(out / "table.md"), table);
  EXPECT_EQ(fs::last_write_time(out / "audio-seed1" / "eval" / "metrics.json"), generated);

  // Another evaluation setting: evaluated again (not trained again).
  const auto changed = run_llanim(cmd + " --set evaluate.movement.min_std=0.4");
  ASSERT_EQ(changed.status, 0) << changed.output;
  EXPECT_NE(changed.output.find("audio-seed1 already trained"), std::string::npos) << changed.output;
  EXPECT_EQ(changed.output.find("already generated and evaluated"), std::string::npos) << changed.output;
  EXPECT_NE(fs::last_write_time(out / "audio-seed1" / "eval" / "metrics.json"), generated);

  // Other columns: only the table changes; an unknown column is an error naming the key.
  const auto columns = run_llanim(cmd + " --set evaluate.movement.min_std=0.4 --set sweep.columns=[fgd,jerk,bc]");
  ASSERT_EQ(columns.status, 0) << columns.output;
  EXPECT_NE(columns.output.find("already generated and evaluated"), std::string::npos) << columns.output;
  EXPECT_NE(fs_util::read_file(out / "table.md").find("| system | FGD | jerk (cm/s^3) | BC |"), std::string::npos);
  const auto unknown = run_llanim(cmd + " --set evaluate.movement.min_std=0.4 --set sweep.columns=[fgd,fid]");
  EXPECT_NE(unknown.status, 0);
  EXPECT_NE(unknown.output.find("sweep.columns"), std::string::npos) << unknown.output;
  EXPECT_NE(unknown.output.find("'fid'"), std::string::npos) << unknown.output;
}

// The "--set a=b" pairs of a command-line tail, as Config::load overrides.
std::vector<std::string> overrides_of(const std::string& flags) {
  std::vector<std::string> out;
  const std::string sep = "--set ";
  for (size_t at = flags.find(sep); at != std::string::npos;) {
    const size_t from = at + sep.size();
    const size_t next = flags.find(sep, from);
    std::string a = flags.substr(from, next == std::string::npos ? std::string::npos : next - from);
    while (!a.empty() && a.back() == ' ') a.pop_back();
    out.push_back(a);
    at = next;
  }
  return out;
}

config::Config tiny_sweep_config(const fs::path& tmp, const std::vector<std::string>& more) {
  auto o = overrides_of(testing::kTinyModel);
  for (const std::string& a :
       {"sweep.out=" + (tmp / "sweep").string(), "train.cache=" + (tmp / "cache").string(),
        "data.root=" + (tmp / "corpus").string(), std::string("sweep.train_fgd=false"), std::string("train.epochs=2"),
        std::string("evaluate.bootstrap.samples=0")})
    o.push_back(a);
  for (const auto& a : more) o.push_back(a);
  return config::Config::load(std::nullopt, o);
}

TEST(SweepPlan, ChecksTheConfigBeforeAnythingRuns) {
  testing::ScratchDir tmp;
  fs::create_directories(tmp / "corpus" / "val" / "main-agent" / "bvh");
  fs::create_directories(tmp / "corpus" / "trn" / "main-agent" / "bvh");
  const auto plan = sweep::SweepPlan::from_config(
      tiny_sweep_config(tmp.path(), {"sweep.variants=[audio,cross]", "sweep.seeds=[1,2]", "sweep.jobs=2"}));
  ASSERT_EQ(plan.runs.size(), 4u);
  EXPECT_EQ(plan.runs[1].name, "audio-seed2");
  EXPECT_EQ(plan.runs[1].dir, tmp / "sweep" / "audio-seed2");
  EXPECT_EQ(plan.runs[2].label, "PASE+ x Llama-2 (cross) seed 1");
  EXPECT_EQ(plan.inputs.real_dir, tmp / "corpus" / "val" / "main-agent" / "bvh");
  EXPECT_TRUE(plan.inputs.train_real_dir.empty());  // no FGD extractor, so no fgd_trn
  const auto rc = plan.run_config(plan.runs[3]);
  EXPECT_EQ(rc.get_string("model.variant"), "cross");
  EXPECT_EQ(rc.get_int("runtime.seed"), 2);
  EXPECT_EQ(rc.get_string("train.out"), (tmp / "sweep" / "cross-seed2").string());

  const auto refused = [&](const std::vector<std::string>& more) {
    return testing::error_of([&] { sweep::SweepPlan::from_config(tiny_sweep_config(tmp.path(), more)); });
  };
  EXPECT_NE(refused({"sweep.variants=[audio,mime]"}).find("sweep.variants"), std::string::npos);
  EXPECT_NE(refused({"sweep.variants=[audio,mime]"}).find("'mime'"), std::string::npos);
  EXPECT_NE(refused({"sweep.variants=[text,text]"}).find("twice"), std::string::npos);
  EXPECT_NE(refused({"sweep.seeds=[]"}).find("sweep.seeds"), std::string::npos);
  EXPECT_NE(refused({"sweep.seeds=[3,3]"}).find("sweep.seeds"), std::string::npos);
  EXPECT_NE(refused({"sweep.jobs=0"}).find("sweep.jobs"), std::string::npos);
  EXPECT_NE(refused({"sweep.columns=[fgd,fid]"}).find("'fid'"), std::string::npos);
  EXPECT_NE(refused({"sweep.split=tst"}).find("tst"), std::string::npos);
  EXPECT_NE(refused({"sweep.train_fgd=true", "train.cache=~"}).find("train.cache"), std::string::npos);
  EXPECT_NE(refused({"data.root=~"}).find("data.root"), std::string::npos);
  // Nothing was written by a refused plan.
  EXPECT_FALSE(fs::exists(tmp / "sweep"));
}

// Two variants side by side in child processes. The audio run was interrupted before the sweep
// and is resumed; the text run fails in its child (the corpus has no text features yet), and the
// error names it and its log while the audio run still trains. With the text features made, a
// rerun trains only the text run and tables both; a third run changes nothing.
TEST(Sweep, FailedChildRunThenARerunThatResumes) {
  testing::ScratchDir tmp;
  testing::build_tiny_corpus(tmp.path(), {});
  if (HasFatalFailure()) return;
  sweep::SweepRequest req;
  req.config = tiny_sweep_config(tmp.path(), {"sweep.variants=[audio,text]", "sweep.jobs=2", "train.epochs=3"});
  req.progress = false;
  req.executable = LLANIM_BINARY;
  const auto plan = sweep::SweepPlan::from_config(req.config);
  train::TrainRequest interrupted;
  interrupted.run_dir = plan.runs[0].dir;
  interrupted.stop_after_steps = 1;  // of 3 (one step an epoch)
  interrupted.progress = false;
  train::train(plan.run_config(plan.runs[0]), interrupted);
  ASSERT_FALSE(sweep::run_finished(plan.runs[0].dir));

  const std::string failed = testing::error_of([&] { sweep::run_sweep(req); });
  EXPECT_NE(failed.find("1 of 2 training jobs failed"), std::string::npos) << failed;
  EXPECT_NE(failed.find("text-seed1: training failed (exit status"), std::string::npos) << failed;
  EXPECT_NE(failed.find("text-seed1.train-output.log"), std::string::npos) << failed;
  EXPECT_NE(failed.find("text"), std::string::npos) << failed;
  EXPECT_EQ(failed.find("audio-seed1: training failed"), std::string::npos) << failed;
  EXPECT_TRUE(sweep::run_finished(plan.runs[0].dir)) << "the audio run was resumed and finished";
  EXPECT_FALSE(fs::exists(tmp / "sweep" / "text-seed1.config.yaml")) << "the child's config is left behind";
  EXPECT_FALSE(fs::exists(tmp / "sweep" / "table.csv"));

  const std::string c = (tmp / "corpus").string(), k = (tmp / "cache").string(), tiny = (tmp / "tiny").string();
  for (const std::string& args : {"make-tiny-llm --data " + c + " --out " + tiny,
                                  "embed-text --model " + tiny + " --data " + c + " --out " + k}) {
    const auto r = testing::run_llanim("--threads 1 " + args);
    ASSERT_EQ(r.status, 0) << args << "\n" << r.output;
  }
  const sweep::SweepResult second = sweep::run_sweep(req);
  ASSERT_EQ(second.runs.size(), 2u);
  EXPECT_EQ(second.runs[0].training, sweep::Training::AlreadyTrained);
  EXPECT_EQ(second.runs[1].training, sweep::Training::Trained);
  EXPECT_TRUE(second.runs[0].generated);
  EXPECT_TRUE(second.runs[1].generated);
  ASSERT_TRUE(second.table);
  ASSERT_EQ(second.table->rows.size(), 2u);
  EXPECT_EQ(second.table->rows[1].report.name, "Llama-2 (text)");
  EXPECT_NE(second.runs[1].checkpoint_note.find("best = step-"), std::string::npos) << second.runs[1].checkpoint_note;

  // table.csv as `llanim report` reads it: one row per run, then the real motion.
  const auto csv = eval::read_table_csv(tmp / "sweep" / "table.csv");
  ASSERT_EQ(csv.rows.size(), 3u);
  EXPECT_EQ(csv.columns.front(), "variant");
  EXPECT_EQ(csv.rows[0][0], "audio");
  EXPECT_EQ(csv.rows[1][0], "text");
  EXPECT_EQ(csv.rows[2][0], "real");
  EXPECT_EQ(fs_util::read_file(tmp / "sweep" / "table.md"), eval::sweep_table_markdown(*second.table));
  EXPECT_EQ(fs_util::read_file(tmp / "sweep" / "table.csv"), eval::sweep_table_csv(*second.table));

  const std::string table = fs_util::read_file(tmp / "sweep" / "table.csv");
  const sweep::SweepResult third = sweep::run_sweep(req);
  for (const auto& r : third.runs) {
    EXPECT_EQ(r.training, sweep::Training::AlreadyTrained) << r.run.name;
    EXPECT_FALSE(r.generated) << r.run.name;
  }
  EXPECT_EQ(fs_util::read_file(tmp / "sweep" / "table.csv"), table);
}

TEST(SweepTable, NoRowsIsAnErrorAndWritesNothing) {
  testing::ScratchDir tmp;
  eval::SweepTable t;
  t.split = "val";
  t.columns = eval::default_table_columns();
  EXPECT_NE(testing::error_of([&] { eval::write_sweep_table(tmp.path(), t); }).find("at least one"), std::string::npos);
  EXPECT_FALSE(fs::exists(tmp / "table.md"));
}

}  // namespace
}  // namespace llanim
