// Joins the motion, audio and text caches into training examples (see training_data.h).
#include "train/training_data.h"

#include <algorithm>
#include <map>
#include <set>

#include <spdlog/spdlog.h>

#include "core/config/config.h"
#include "core/util/error.h"
#include "data/audio_cache.h"
#include "data/feature_stats.h"
#include "data/motion_cache.h"
#include "data/text_cache.h"

namespace llanim::train {

using data::Role;

DataSources DataSources::from_config(const config::Config& cfg, bool use_audio, bool use_text) {
  DataSources s;
  if (cfg.is_null("train.cache"))
    fail_config("train.cache", "not set (the directory written by `llanim prepare`)");
  s.motion_cache = cfg.get_string("train.cache");
  s.audio_cache = cfg.is_null("train.audio_cache") ? s.motion_cache : fs::path(cfg.get_string("train.audio_cache"));
  s.text_cache = cfg.is_null("train.text_cache") ? s.motion_cache : fs::path(cfg.get_string("train.text_cache"));
  s.use_audio = use_audio;
  s.use_text = use_text;
  s.swap_roles = cfg.get_bool("data.swap_roles");
  s.speaker_id_offset = cfg.get_int("data.speaker_id_offset");
  const std::string inter = cfg.get_string("data.interlocutor_speaker");
  if (inter == "main") s.interlocutor_main_speaker = true;
  else if (inter != "own") fail_config("data.interlocutor_speaker", "expected own or main, got '" + inter + "'");
  s.lookahead = cfg.get_int("model.lookahead");
  if (s.lookahead < 0) fail_config("model.lookahead", "must be >= 0 frames, got " + std::to_string(s.lookahead));
  s.exclude = cfg.get_strings("data.exclude");
  s.trim_start = cfg.get_int("data.trim_start");
  if (s.trim_start < 0) fail_config("data.trim_start", "must be >= 0 frames, got " + std::to_string(s.trim_start));
  s.trim_multiple = cfg.get_bool("data.trim_to_segment") ? cfg.get_int("model.seg_len") : 0;
  return s;
}

void prepare_track(SpeakerTrack& t, const DataSources& sources) {
  const int64_t L = sources.lookahead;
  if (L > 0) {
    if (t.audio.defined() && t.audio.rows() > 0) t.audio = t.audio.shifted(L);   // the last row repeats
    if (t.frame_word.defined() && t.frame_word.size(0) > 0) {
      const int64_t N = t.frame_word.size(0), k = std::min(L, N);
      t.frame_word = torch::cat({t.frame_word.slice(0, k, N), torch::full({k}, -1, t.frame_word.options())}).contiguous();
    }
  }
  // Standardised audio is held in float16, the precision the audio cache stores it in; word
  // vectors in their own precision.
  if (sources.audio_stats && t.audio.defined())
    t.audio = t.audio.mapped(sources.audio_stats->center(), sources.audio_stats->scale(), /*round_to_half=*/true);
  if (sources.text_stats && t.text_words.defined() && t.text_words.rows() > 0)
    t.text_words = t.text_words.mapped(sources.text_stats->center(), sources.text_stats->scale(),
                                       /*round_to_half=*/t.text_words.stored_dtype() == torch::kFloat16);
}

void locate_run_caches(DataSources& sources, const fs::path& run_dir, bool need_motion) {
  const auto locate = [&](fs::path& dir, const char* key, bool needed) {
    std::error_code ec;
    if (dir.empty() || fs::is_directory(dir, ec)) return;
    if (dir.is_relative()) {
      for (fs::path base = fs::absolute(run_dir).lexically_normal().parent_path(); !base.empty();
           base = base.parent_path()) {
        if (fs::is_directory(base / dir, ec)) {
          dir = base / dir;
          return;
        }
        if (base == base.root_path()) break;
      }
    }
    if (needed)
      fail(run_dir / "config.yaml", std::string(key) + " is " + dir.string() + ", which is not a directory from " +
                                        fs::current_path().string() + " or beside the run; point at the cache with --set " +
                                        key + "=DIR");
  };
  // audio/text default to the motion cache; one key may stand for all three.
  const bool shared_audio = sources.audio_cache == sources.motion_cache, shared_text = sources.text_cache == sources.motion_cache;
  locate(sources.motion_cache, "train.cache", need_motion || (shared_audio && sources.use_audio) || (shared_text && sources.use_text));
  if (shared_audio) sources.audio_cache = sources.motion_cache;
  else locate(sources.audio_cache, "train.audio_cache", sources.use_audio);
  if (shared_text) sources.text_cache = sources.motion_cache;
  else locate(sources.text_cache, "train.text_cache", sources.use_text);
}

void load_run_standardisation(DataSources& sources, const config::Config& run_cfg, const fs::path& run_dir) {
  // A run's config holds the resolved choice (true/false); "auto" only in runs made before it existed.
  const auto on = [&](const char* key) {
    const std::string v = run_cfg.get_string(key);
    if (v == "true") return true;
    if (v == "false" || v == "auto") return false;   // auto: a run of a version before the resolved choice
    fail(run_dir / "config.yaml", std::string(key) + " must be true or false, not '" + v + "'");
  };
  const std::string how = "the run directory lacks the statistics it was trained with";
  if (sources.use_audio && on("features.audio_standardize"))
    sources.audio_stats = data::read_feature_stats(data::feature_stats_stem(run_dir, data::FeatureKind::Audio), how);
  if (sources.use_text && on("features.text_standardize"))
    sources.text_stats = data::read_feature_stats(data::feature_stats_stem(run_dir, data::FeatureKind::Text), how);
}

namespace {

struct Caches {
  data::MotionCache motion;
  std::optional<data::AudioFeatureCache> audio;
  std::optional<data::TextFeatureCache> text;
};

Caches open_caches(const DataSources& s) {
  Caches c{data::MotionCache::open(s.motion_cache), std::nullopt, std::nullopt};
  if (s.use_audio) c.audio.emplace(data::AudioFeatureCache::open(s.audio_cache));
  if (s.use_text) c.text.emplace(data::TextFeatureCache::open(s.text_cache));
  return c;
}

// The model's speaker index of a metadata speaker id (docs/data.md "Speaker ids").
int64_t speaker_index(const DataSources& s, const std::string& split, const std::string& prefix, int64_t id) {
  const int64_t index = id - s.speaker_id_offset;
  if (index < 0)
    throw Error(s.motion_cache.string() + ": " + split + "/" + prefix + ": speaker id " + std::to_string(id) +
                " minus data.speaker_id_offset " + std::to_string(s.speaker_id_offset) +
                " is negative (metadata ids start at the offset; set data.speaker_id_offset to the smallest id)");
  return index;
}

// One speaker's features for `frames` frames.
SpeakerTrack speaker_track(const Caches& c, const std::string& split, const std::string& prefix, Role role,
                           int64_t frames, int64_t speaker, const std::string& what) {
  SpeakerTrack t;
  t.speaker = speaker;
  if (c.audio) {
    t.audio = c.audio->feature_rows(split, prefix, role);   // read a segment at a time
    if (t.audio.rows() != frames)
      throw Error(c.audio->dir().string() + ": " + what + " " + role_name(role) + " has " +
                  std::to_string(t.audio.rows()) + " audio frames, the motion has " + std::to_string(frames) +
                  " (re-run `llanim embed-audio`)");
  }
  if (c.text) {
    const auto w = c.text->word_rows(split, prefix, role);
    t.text_words = w.rows;
    t.frame_word = frame_word_index(w.starts, w.ends, frames, c.motion.fps());
  }
  return t;
}

// The frames [lo, hi) of a clip (after the look-ahead shift, so that a kept frame still sees
// the features of the frames after it).
void keep_frames(TrainingClip& c, int64_t lo, int64_t hi) {
  c.pose = c.pose.window(lo, hi);
  for (SpeakerTrack* t : {&c.main, &c.interlocutor}) {
    if (t->audio.defined()) t->audio = t->audio.window(lo, hi);
    if (t->frame_word.defined()) t->frame_word = t->frame_word.slice(0, lo, hi).contiguous();
  }
}

}  // namespace

std::pair<int64_t, int64_t> kept_frames(const DataSources& s, int64_t n) {
  const int64_t hi = s.trim_multiple > 0 ? n / s.trim_multiple * s.trim_multiple : n;
  return {std::min(s.trim_start, hi), hi};
}

TrainingData load_training_data(const DataSources& sources, const std::string& split, bool with_swaps) {
  const Caches c = open_caches(sources);
  TrainingData out;
  out.normalizer = sources.normalizer ? *sources.normalizer : c.motion.normalizer();
  out.skeleton = c.motion.skeleton();
  out.fps = c.motion.fps();
  out.audio_dim = c.audio ? c.audio->dim() : 0;
  out.text_dim = c.text ? c.text->dim() : 0;
  const std::set<std::string> exclude(sources.exclude.begin(), sources.exclude.end());
  std::set<std::string> prefixes;
  for (const auto& e : c.motion.entries())
    if (e.split == split) prefixes.insert(e.prefix);
  if (prefixes.empty())
    throw Error(sources.motion_cache.string() + ": no clips of split '" + split + "' in the motion cache");
  for (const std::string& prefix : prefixes) {
    if (exclude.count(prefix)) continue;
    const auto& ma = c.motion.require(split, prefix, Role::MainAgent);
    const auto& il = c.motion.require(split, prefix, Role::Interlocutor);
    for (bool swapped : {false, true}) {
      if (swapped && !with_swaps) break;
      const auto& me = swapped ? il : ma;
      const auto& other = swapped ? ma : il;
      if (!me.has_motion()) {
        if (swapped) continue;  // nothing to predict
        throw Error(sources.motion_cache.string() + ": " + prefix + " " + role_name(me.role) +
                    " has no motion to train on");
      }
      TrainingClip clip;
      clip.name = prefix + (swapped ? " (swapped)" : "");
      clip.pose = c.motion.pose_rows(me).mapped(out.normalizer.center(), out.normalizer.scale(), /*round_to_half=*/false);
      const int64_t n = clip.pose.rows();
      clip.main = speaker_track(c, split, prefix, me.role, n, speaker_index(sources, split, prefix, me.speaker_id), prefix);
      const int64_t other_id = sources.interlocutor_main_speaker ? me.speaker_id : other.speaker_id;
      clip.interlocutor = speaker_track(c, split, prefix, other.role, n, speaker_index(sources, split, prefix, other_id), prefix);
      prepare_track(clip.main, sources);
      prepare_track(clip.interlocutor, sources);
      if (const int64_t top = std::max(clip.main.speaker, clip.interlocutor.speaker); top > out.max_speaker) {
        out.max_speaker = top;
        out.max_speaker_clip = split + "/" + clip.name;
      }
      if (const auto [lo, hi] = kept_frames(sources, n); lo > 0 || hi < n) {
        if (lo >= hi) {
          spdlog::warn("{}: {}/{}: {} frames, no frame left after data.trim_start {}{}: the clip is left out",
                       sources.motion_cache.string(), split, clip.name, n, sources.trim_start,
                       sources.trim_multiple > 0 ? " and data.trim_to_segment (multiples of " +
                                                       std::to_string(sources.trim_multiple) + " frames)"
                                                 : std::string());
          continue;
        }
        keep_frames(clip, lo, hi);
      }
      out.pose_dim = clip.pose.cols();
      out.clips.push_back(std::move(clip));
    }
  }
  if (out.clips.empty())
    throw Error(sources.motion_cache.string() + ": every clip of '" + split + "' is excluded (data.exclude) or shorter " +
                "than data.trim_start (" + std::to_string(sources.trim_start) + " frames)" +
                (sources.trim_multiple > 0 ? " after cutting it to a multiple of model.seg_len" : ""));
  return out;
}

std::vector<GenerationClip> load_generation_clips(const DataSources& sources, const std::string& split) {
  const Caches c = open_caches(sources);
  std::set<std::string> prefixes;
  for (const auto& e : c.motion.entries())
    if (e.split == split) prefixes.insert(e.prefix);
  if (prefixes.empty())
    throw Error(sources.motion_cache.string() + ": no clips of split '" + split + "' in the motion cache");
  std::vector<GenerationClip> out;
  for (const std::string& prefix : prefixes) {
    const auto& ma = c.motion.require(split, prefix, Role::MainAgent);
    const auto& il = c.motion.require(split, prefix, Role::Interlocutor);
    GenerationClip g;
    g.prefix = prefix;
    // The length to generate: the main agent's motion when known (val), else its audio (tst has
    // no main-agent BVH), else the interlocutor's motion.
    if (ma.has_motion()) g.frames = ma.frames;
    else if (c.audio && c.audio->has(split, prefix, Role::MainAgent))
      g.frames = c.audio->features(split, prefix, Role::MainAgent).size(0);
    else if (il.has_motion()) g.frames = il.frames;
    else throw Error(sources.motion_cache.string() + ": cannot tell the length of " + prefix);
    auto fit = [&](SpeakerTrack t) {
      // The interlocutor's audio may differ by the rounding of its own duration: pad (the last
      // row repeats) or crop.
      if (t.audio.defined() && t.audio.rows() != g.frames) t.audio = t.audio.resized(g.frames);
      return t;
    };
    auto track = [&](Role role, int64_t speaker) {
      SpeakerTrack t;
      t.speaker = speaker;
      if (c.audio) t.audio = c.audio->feature_rows(split, prefix, role);
      if (c.text) {
        const auto w = c.text->word_rows(split, prefix, role);
        t.text_words = w.rows;
        t.frame_word = frame_word_index(w.starts, w.ends, g.frames, c.motion.fps());
      }
      return fit(std::move(t));
    };
    g.main = track(Role::MainAgent, speaker_index(sources, split, prefix, ma.speaker_id));
    g.interlocutor = track(Role::Interlocutor, speaker_index(sources, split, prefix,
                                                             sources.interlocutor_main_speaker ? ma.speaker_id : il.speaker_id));
    prepare_track(g.main, sources);
    prepare_track(g.interlocutor, sources);
    out.push_back(std::move(g));
  }
  return out;
}

}  // namespace llanim::train
