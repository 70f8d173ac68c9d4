// `llanim synth`: a synthetic dyadic corpus in exactly the GENEA 2023 layout, so that the whole
// pipeline can be demonstrated and tested without the (non-redistributable) real data:
//
//   DIR/{trn,val,tst}/{main-agent,interloctr}/{bvh,wav,tsv}/<split>_2023_v0_<NNN>_<role>.<ext>
//   DIR/{trn,val,tst}/metadata.csv   (tst has no main-agent BVH, like GENEA)
//   DIR/manifest.json                (every trigger word, its gesture and joints, beat times)
//
// The main agent's motion depends on its speech in known ways (plan.h), which the manifest
// records so that evaluation can score e.g. semantic-gesture recall. Same options and seed ->
// byte-identical corpus.
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

#include "data/synth/plan.h"

namespace llanim::config {
class Config;
}

namespace llanim::data::synth {

// The `synth.*` section of a config (validated).
SynthOptions options_from_config(const config::Config& cfg);

struct CorpusSummary {
  int clips[3] = {0, 0, 0};   // trn, val, tst
  int files = 0;              // BVH + WAV + TSV + CSV + manifest
  int64_t bytes = 0;
};

// Writes the corpus to `out`, atomically: built in a temporary sibling, renamed into place.
// An existing non-empty `out` is an error, unless `force`, and then only when it holds a
// manifest.json (i.e. looks like an earlier synthetic corpus), so that a typo cannot wipe an
// unrelated directory.
CorpusSummary write_corpus(const std::filesystem::path& out, const SynthOptions& opt, bool force = false);

// The manifest entry of one clip (as written into manifest.json).
nlohmann::json clip_manifest(const ClipPlan& plan, const SynthOptions& opt);
// The lexicon part of the manifest.
nlohmann::json lexicon_manifest();

}  // namespace llanim::data::synth
