// What `llanim sweep` will do, read from its config and checked before anything is trained: the
// runs (every variant of sweep.variants with every seed of sweep.seeds), the split they are
// generated for, the real motion and audio they are scored against, and the table's columns.
// A run's config is the sweep config itself with model.variant, runtime.seed and train.out set.
#pragma once

#include <cstdint>
#include <filesystem>
#include <string>
#include <vector>

#include "core/config/config.h"
#include "core/model/model_config.h"
#include "eval/metrics_table.h"

namespace llanim::sweep {

namespace fs = std::filesystem;

// The paper's name of a variant (Table 1), the table's row name: "PASE+ x Llama-2 (cross)".
std::string variant_label(model::Variant v);

// One run of the sweep: <out>/<variant>-seed<seed>/.
struct SweepRun {
  model::Variant variant = model::Variant::Audio;
  int64_t seed = 1;
  std::string name;   // "cross-seed1"
  fs::path dir;       // <out>/<name>
  std::string label;  // the table's row name: variant_label, with " seed N" when there are several seeds
};

// What the generated motion of a split is scored against; every path empty without sweep.evaluate.
struct EvaluationInputs {
  fs::path real_dir;        // data.root/<split>/main-agent/bvh
  fs::path audio_dir;       // data.root/<split>/main-agent/wav
  fs::path manifest;        // data.root/manifest.json of a synthetic corpus (semantic recall), unless evaluate.manifest is set
  fs::path train_real_dir;  // data.root/trn/main-agent/bvh for fgd_trn, where there is an FGD extractor
};

struct SweepPlan {
  config::Config config;  // the sweep's resolved config (sweep.out set)
  fs::path out;
  std::string split;
  bool evaluate = true;
  bool train_fgd = false;  // train an own FGD autoencoder into <out>/fgd_autoencoder.bin first
  int64_t jobs = 1;        // runs trained side by side in child processes
  std::vector<eval::TableColumn> columns;
  std::vector<SweepRun> runs;
  EvaluationInputs inputs;

  // Error naming the key (or the missing folder) for anything that would fail later: no
  // sweep.out, an empty or unknown variant list, no seeds, sweep.jobs < 1, an unknown column,
  // evaluation without data.root or without the split's real motion, train_fgd without train.cache.
  static SweepPlan from_config(config::Config cfg);

  // The config a run trains with.
  config::Config run_config(const SweepRun& run) const;
  // Where the own FGD autoencoder goes (train_fgd).
  fs::path fgd_checkpoint() const { return out / "fgd_autoencoder.bin"; }
};

}  // namespace llanim::sweep
