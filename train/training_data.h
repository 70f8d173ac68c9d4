// Training and validation examples from the caches: motion (`llanim prepare`), audio features
// (`llanim embed-audio`) and text features (`llanim embed-text`), joined per clip and role into
// TrainingClips for the stream iterator. The caches may share one directory (the demo's layout).
//
// A training example is a clip with its main agent predicted; with data.swap_roles also the same
// clip with the roles swapped (both have motion in trn). Clips in data.exclude are left out.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <vector>

#include "core/motion/normalizer.h"
#include "core/motion/skeleton.h"
#include "train/stream_iterator.h"

namespace llanim::config {
class Config;
}

namespace llanim::train {

namespace fs = std::filesystem;

struct DataSources {
  fs::path motion_cache;   // train.cache
  fs::path audio_cache;    // train.audio_cache (default: the motion cache)
  fs::path text_cache;     // train.text_cache (default: the motion cache)
  bool use_audio = true, use_text = true;
  bool swap_roles = false;             // data.swap_roles
  int64_t speaker_id_offset = 1;       // data.speaker_id_offset: model speaker index = metadata id - this
  // data.interlocutor_speaker: main = the interlocutor's inputs carry the main agent's speaker id
  // (the authors' files name both roles with the main agent's metadata columns; docs/data.md
  // "Speaker ids"); own = its own id from metadata.csv.
  bool interlocutor_main_speaker = false;
  std::vector<std::string> exclude;    // data.exclude
  // Input standardisation (data/feature_stats.h), applied to every track loaded; unset = none.
  std::optional<motion::Normalizer> audio_stats, text_stats;
  // model.lookahead: frame t is given the features of frame t + lookahead (docs/method.md
  // "Look-ahead"); 0 = the paper's causal model.
  int64_t lookahead = 0;
  // Frames of each training and validation clip that take part (docs/data.md "Frames a run
  // trains on"): data.trim_start frames are dropped at the start of every clip, and with
  // data.trim_to_segment the clip is first cut to a multiple of model.seg_len frames (trim_multiple
  // then holds it; 0 = off). The authors' loader does both (180 frames, multiples of 90).
  int64_t trim_start = 0, trim_multiple = 0;
  // The pose normaliser of the run (motion.normalizer); unset = the motion cache's own.
  std::optional<motion::Normalizer> normalizer;
  static DataSources from_config(const config::Config& cfg, bool use_audio, bool use_text);
};

// What every track goes through before it reaches the model, in training, generation and
// animation alike: the look-ahead shift (the last `lookahead` frames repeat the last audio row
// and have no word), then (x - mean) / std of the audio rows and word vectors with the statistics
// that are set (frames without a word stay zero: they are not word vectors).
void prepare_track(SpeakerTrack& track, const DataSources& sources);

// The caches a run names (its config's train.cache, train.audio_cache, train.text_cache), found
// from wherever the command runs. A run records absolute paths; a relative one (runs of older
// versions, or hand-edited configs) is tried against the current directory, then against each
// parent of the run directory, since the run was usually made from one of them. The caches
// `need_motion` / `use_audio` / `use_text` ask for must be found: Error naming the run's
// config.yaml, the key and how to point at the cache (`--set KEY=DIR`).
void locate_run_caches(DataSources& sources, const fs::path& run_dir, bool need_motion);

// Where a run keeps its standardisation statistics: the files of data/feature_stats.h inside it.
// `load_run_standardisation` reads what the run's config says it was trained with.
void load_run_standardisation(DataSources& sources, const config::Config& run_cfg, const fs::path& run_dir);

struct TrainingData {
  std::vector<TrainingClip> clips;
  motion::Normalizer normalizer;       // from the motion cache (fitted on trn)
  motion::Skeleton skeleton;
  int64_t audio_dim = 0, text_dim = 0, pose_dim = 0;
  int64_t max_speaker = -1;            // largest speaker index seen (metadata id - speaker_id_offset)
  std::string max_speaker_clip;        // a clip with that speaker
  double fps = 30.0;
};

// data.trim_start / data.trim_to_segment: the frames [first, second) of an n-frame clip that a
// run trains and validates on (empty when none is left).
std::pair<int64_t, int64_t> kept_frames(const DataSources& sources, int64_t n);

// Examples of one split. `with_swaps`: add role-swapped examples (training only). Errors name the
// cache and the missing track (e.g. audio features not computed for a clip).
TrainingData load_training_data(const DataSources& sources, const std::string& split, bool with_swaps);

// Inputs of one clip for generation: both speakers' features, no target needed. `frames` is the
// number of frames to generate (the main agent's audio feature rows, else the interlocutor's motion).
struct GenerationClip {
  std::string prefix;
  int64_t frames = 0;
  SpeakerTrack main, interlocutor;
};
std::vector<GenerationClip> load_generation_clips(const DataSources& sources, const std::string& split);

}  // namespace llanim::train
