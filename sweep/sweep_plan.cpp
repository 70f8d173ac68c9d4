// Reading and checking a sweep's config (see sweep_plan.h).
#include "sweep/sweep_plan.h"

#include "core/util/error.h"
#include "data/genea.h"

namespace llanim::sweep {

std::string variant_label(model::Variant v) {
  switch (v) {
    case model::Variant::Audio: return "PASE+ (audio)";
    case model::Variant::Text: return "Llama-2 (text)";
    case model::Variant::Concat: return "PASE+ + Llama-2 (concat)";
    case model::Variant::Cross: return "PASE+ x Llama-2 (cross)";
  }
  return model::variant_name(v);
}

namespace {

std::vector<SweepRun> plan_runs(const config::Config& cfg, const fs::path& out) {
  const auto variants = cfg.get_strings("sweep.variants");
  const auto seeds = cfg.get_ints("sweep.seeds");
  if (variants.empty()) fail_config("sweep.variants", "must not be empty");
  if (seeds.empty()) fail_config("sweep.seeds", "must not be empty");
  for (size_t i = 0; i < variants.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      if (variants[i] == variants[j]) fail_config("sweep.variants", "lists '" + variants[i] + "' twice");
  for (size_t i = 0; i < seeds.size(); ++i)
    for (size_t j = 0; j < i; ++j)
      if (seeds[i] == seeds[j]) fail_config("sweep.seeds", "lists " + std::to_string(seeds[i]) + " twice");
  std::vector<SweepRun> runs;
  for (const auto& v : variants) {
    model::Variant variant;
    try {
      variant = model::parse_variant(v);
    } catch (const Error&) {
      fail_config("sweep.variants", "unknown variant '" + v + "' (audio, text, concat, cross)");
    }
    for (const int64_t seed : seeds) {
      SweepRun r;
      r.variant = variant;
      r.seed = seed;
      r.name = v + "-seed" + std::to_string(seed);
      r.dir = out / r.name;
      r.label = variant_label(variant) + (seeds.size() > 1 ? " seed " + std::to_string(seed) : "");
      runs.push_back(std::move(r));
    }
  }
  return runs;
}

// The split's real main-agent motion and audio in data.root, and the corpus manifest.
EvaluationInputs evaluation_inputs(const config::Config& cfg, const std::string& split, bool has_fgd) {
  if (cfg.is_null("data.root"))
    fail_config("data.root", "not set (the corpus whose real " + split + " motion and audio the generated motion is "
                             "evaluated against); set it or sweep.evaluate: false");
  const fs::path root = cfg.get_string("data.root");
  const std::string main_agent = data::role_name(data::Role::MainAgent);
  EvaluationInputs in;
  in.real_dir = root / split / main_agent / "bvh";
  in.audio_dir = root / split / main_agent / "wav";
  if (!fs::is_directory(in.real_dir))
    fail(in.real_dir, "missing: the " + split + " split has no main-agent motion to evaluate against");
  if (cfg.is_null("evaluate.manifest") && fs::exists(root / "manifest.json")) in.manifest = root / "manifest.json";
  // FGD against the training set too (fgd_trn), as GENEA reports it, where there is one.
  const fs::path trn = root / data::kTrainSplit / main_agent / "bvh";
  if (has_fgd && split != data::kTrainSplit && fs::is_directory(trn)) in.train_real_dir = trn;
  return in;
}

}  // namespace

SweepPlan SweepPlan::from_config(config::Config cfg) {
  if (cfg.is_null("sweep.out")) throw Error("no sweep directory: give --out DIR (or set sweep.out)");
  SweepPlan p;
  p.out = cfg.get_string("sweep.out");
  p.split = cfg.get_string("sweep.split");
  p.evaluate = cfg.get_bool("sweep.evaluate");
  p.jobs = cfg.get_int("sweep.jobs");
  if (p.jobs < 1) fail_config("sweep.jobs", "must be at least 1, got " + std::to_string(p.jobs));
  p.runs = plan_runs(cfg, p.out);
  // The table's columns, checked before anything is trained.
  p.columns = eval::parse_table_columns(cfg.get_strings("sweep.columns"), "sweep.columns");
  p.train_fgd = p.evaluate && cfg.is_null("evaluate.fgd_checkpoint") && cfg.get_bool("sweep.train_fgd");
  if (p.train_fgd && cfg.is_null("train.cache"))
    fail_config("sweep.train_fgd", "needs train.cache (the motion cache the FGD autoencoder is trained on)");
  if (p.evaluate) p.inputs = evaluation_inputs(cfg, p.split, p.train_fgd || !cfg.is_null("evaluate.fgd_checkpoint"));
  p.config = std::move(cfg);
  return p;
}

config::Config SweepPlan::run_config(const SweepRun& run) const {
  config::Config rc = config;
  rc.set_string("model.variant", model::variant_name(run.variant));
  rc.set_int("runtime.seed", run.seed);
  rc.set_string("train.out", run.dir.string());
  return rc;
}

}  // namespace llanim::sweep
