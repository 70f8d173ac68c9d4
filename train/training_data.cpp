// Joins the motion, audio and text caches into training examples (see training_data.h).
#include "train/training_data.h"

#include <algorithm>
#include <map>
#include <set>

#include "core/config/config.h"
#include "core/util/error.h"
#include "data/audio_cache.h"
#include "data/motion_cache.h"
#include "data/text_cache.h"

namespace llanim::train {

using data::Role;

DataSources DataSources::from_config(const config::Config& cfg, bool use_audio, bool use_text) {
  DataSources s;
  if (cfg.is_null("train.cache"))
    throw Error("config: train.cache is not set (the directory written by `llanim prepare`)");
  s.motion_cache = cfg.get_string("train.cache");
  s.audio_cache = cfg.is_null("train.audio_cache") ? s.motion_cache : fs::path(cfg.get_string("train.audio_cache"));
  s.text_cache = cfg.is_null("train.text_cache") ? s.motion_cache : fs::path(cfg.get_string("train.text_cache"));
  s.use_audio = use_audio;
  s.use_text = use_text;
  s.swap_roles = cfg.get_bool("data.swap_roles");
  s.exclude = cfg.get_strings("data.exclude");
  return s;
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

// One speaker's features for `frames` frames.
SpeakerTrack speaker_track(const Caches& c, const std::string& split, const std::string& prefix, Role role,
                           int64_t frames, int64_t speaker, const std::string& what) {
  SpeakerTrack t;
  t.speaker = speaker;
  if (c.audio) {
    torch::Tensor a = c.audio->features(split, prefix, role);
    if (a.size(0) != frames)
      throw Error(c.audio->dir().string() + ": " + what + " " + role_name(role) + " has " +
                  std::to_string(a.size(0)) + " audio frames, the motion has " + std::to_string(frames) +
                  " (re-run `llanim embed-audio`)");
    t.audio = a.to(torch::kFloat16);  // storage precision; expanded to fp32 per segment
  }
  if (c.text) {
    const data::WordEmbeddings w = c.text->words(split, prefix, role);
    t.text_words = w.emb;
    t.frame_word = frame_word_index(w.starts, w.ends, frames, c.motion.fps());
  }
  return t;
}

}  // namespace

TrainingData load_training_data(const DataSources& sources, const std::string& split, bool with_swaps) {
  const Caches c = open_caches(sources);
  TrainingData out;
  out.normalizer = c.motion.normalizer();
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
      clip.pose = out.normalizer.normalize(c.motion.pose(me)).to(torch::kFloat32);
      const int64_t n = clip.pose.size(0);
      clip.main = speaker_track(c, split, prefix, me.role, n, me.speaker_id, prefix);
      clip.interlocutor = speaker_track(c, split, prefix, other.role, n, other.speaker_id, prefix);
      out.max_speaker = std::max({out.max_speaker, me.speaker_id, other.speaker_id});
      out.pose_dim = clip.pose.size(1);
      out.clips.push_back(std::move(clip));
    }
  }
  if (out.clips.empty()) throw Error(sources.motion_cache.string() + ": every clip of '" + split + "' is excluded");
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
      // The interlocutor's audio may differ by the rounding of its own duration: pad/crop.
      if (t.audio.defined() && t.audio.size(0) != g.frames) {
        const int64_t n = t.audio.size(0);
        if (n > g.frames) t.audio = t.audio.slice(0, 0, g.frames);
        else t.audio = torch::cat({t.audio, t.audio.slice(0, n - 1, n).expand({g.frames - n, t.audio.size(1)})});
      }
      return t;
    };
    auto track = [&](Role role, int64_t speaker) {
      SpeakerTrack t;
      t.speaker = speaker;
      if (c.audio) t.audio = c.audio->features(split, prefix, role).to(torch::kFloat16);
      if (c.text) {
        const data::WordEmbeddings w = c.text->words(split, prefix, role);
        t.text_words = w.emb;
        t.frame_word = frame_word_index(w.starts, w.ends, g.frames, c.motion.fps());
      }
      return fit(std::move(t));
    };
    g.main = track(Role::MainAgent, ma.speaker_id);
    g.interlocutor = track(Role::Interlocutor, il.speaker_id);
    out.push_back(std::move(g));
  }
  return out;
}

}  // namespace llanim::train
