// `synth.*` config section -> SynthOptions (kept apart from synth.cpp so that the corpus writer
// links without the config module).
#include "core/config/config.h"
#include "core/util/error.h"
#include "data/synth/synth.h"

namespace llanim::data::synth {

SynthOptions options_from_config(const config::Config& cfg) {
  SynthOptions o;
  o.clips = static_cast<int>(cfg.get_int("synth.clips"));
  o.seconds = cfg.get_double("synth.seconds");
  const auto range = cfg.get_doubles("synth.seconds_range");
  if (range.size() != 2) fail_config("synth.seconds_range", "expected [min, max], got " + std::to_string(range.size()) + " values");
  o.seconds_min = range[0];
  o.seconds_max = range[1];
  o.val_clips = static_cast<int>(cfg.get_int("synth.val_clips"));
  o.tst_clips = static_cast<int>(cfg.get_int("synth.tst_clips"));
  o.speakers = static_cast<int>(cfg.get_int("synth.speakers"));
  const int64_t seed = cfg.get_int("synth.seed");
  if (seed < 0) fail_config("synth.seed", "must be >= 0, got " + std::to_string(seed));
  o.seed = static_cast<uint64_t>(seed);
  o.sample_rate = static_cast<int>(cfg.get_int("synth.sample_rate"));
  const auto turn = cfg.get_doubles("synth.turn_seconds");
  if (turn.size() != 2) fail_config("synth.turn_seconds", "expected [min, max], got " + std::to_string(turn.size()) + " values");
  o.turn_min = turn[0];
  o.turn_max = turn[1];
  o.trigger_rate = cfg.get_double("synth.trigger_rate");
  o.stress_rate = cfg.get_double("synth.stress_rate");
  o.laugh_rate = cfg.get_double("synth.laugh_rate");
  o.pair_rate = cfg.get_double("synth.pair_rate");
  o.monologue_every = static_cast<int>(cfg.get_int("synth.monologue_every"));
  o.censor_every = static_cast<int>(cfg.get_int("synth.censor_every"));
  o.bvh_precision = static_cast<int>(cfg.get_int("synth.bvh_precision"));
  o.validate();
  return o;
}

}  // namespace llanim::data::synth
