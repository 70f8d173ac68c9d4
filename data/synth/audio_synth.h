// Speech-like audio of one speaker of a synthetic clip, rendered from its plan (plan.h): a
// glottal pulse train with the speaker's F0 contour through three formant resonators, word
// energy envelopes (sharp onsets with a plosive burst on stressed words, soft ones otherwise),
// silence between words over a low noise floor, laughter as voiced/noisy bursts, and censored
// stretches of exact digital zero.
#pragma once

#include <cstdint>
#include <filesystem>
#include <vector>

#include "data/synth/plan.h"

namespace llanim::data::synth {

// `samples` values at `sample_rate`, already quantised to 16 bits.
std::vector<int16_t> synthesize_audio(const RolePlan& plan, int64_t samples, int sample_rate,
                                      uint64_t seed);

// Mono PCM_16 WAV via libsndfile (not atomic: used inside a directory that is renamed into
// place as a whole). Error naming the file on failure.
void write_wav_pcm16(const std::filesystem::path& path, const std::vector<int16_t>& samples,
                     int sample_rate);

}  // namespace llanim::data::synth
