// Clip plans of the synthetic corpus (see plan.h): turn-taking, transcript, stress and the
// gesture schedule. Times of words are whole milliseconds so that the TSV, the manifest and the
// audio sample positions agree exactly.
#include "data/synth/plan.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "core/util/error.h"
#include "data/genea.h"
#include "data/synth/rng.h"

namespace llanim::data::synth {

int SynthOptions::split_clips(int split) const {
  if (split == 0) return clips;
  const int n = split == 1 ? val_clips : tst_clips;
  return n > 0 ? n : std::max(2, clips / 4);
}

double SynthOptions::clip_seconds(int split, int index) const {
  if (!(seconds_max > seconds_min)) return seconds;
  Rng rng(derive_seed(seed, {0x5ecdull, static_cast<uint64_t>(split), static_cast<uint64_t>(index)}));
  // E[u^k] = 1 / (k + 1): k so that the mean is `seconds`.
  const double k = (seconds_max - seconds_min) / (seconds - seconds_min) - 1.0;
  const double s = seconds_min + (seconds_max - seconds_min) * std::pow(rng.uniform(0.0, 1.0), k);
  return std::round(s * 1000.0) / 1000.0;
}

int SynthOptions::clip_frames(int split, int index) const {
  return static_cast<int>(std::lround(clip_seconds(split, index) * 30.0));
}

int64_t SynthOptions::clip_samples(int split, int index) const {
  return std::llround(clip_seconds(split, index) * sample_rate);
}

void SynthOptions::validate() const {
  auto bad = [](const std::string& key, const std::string& what) {
    fail_config("synth." + key, what);
  };
  if (clips < 1) bad("clips", "must be >= 1, got " + std::to_string(clips));
  if (clips > 9999) bad("clips", "must be <= 9999, got " + std::to_string(clips));
  if (!(seconds >= 4.0 && seconds <= 3600.0))
    bad("seconds", "must be in [4, 3600], got " + std::to_string(seconds));
  if (seconds_min != 0.0 || seconds_max != 0.0) {
    if (!(seconds_min >= 4.0 && seconds_max <= 3600.0 && seconds_min < seconds && seconds < seconds_max))
      bad("seconds_range", "needs 4 <= min < synth.seconds (the mean) < max <= 3600, or [0, 0] for clips of one length");
  }
  if (val_clips < 0 || val_clips > 9999) bad("val_clips", "must be in [0, 9999] (0: clips / 4)");
  if (tst_clips < 0 || tst_clips > 9999) bad("tst_clips", "must be in [0, 9999] (0: clips / 4)");
  if (speakers < 1 || speakers > 1000) bad("speakers", "must be in [1, 1000], got " + std::to_string(speakers));
  if (sample_rate < 8000 || sample_rate > 48000)
    bad("sample_rate", "must be in [8000, 48000], got " + std::to_string(sample_rate));
  if (!(turn_min >= 1.0 && turn_max >= turn_min && turn_max <= 60.0))
    bad("turn_seconds", "needs 1 <= min <= max <= 60");
  for (auto [key, v] : {std::pair<const char*, double>{"trigger_rate", trigger_rate},
                        {"stress_rate", stress_rate}, {"laugh_rate", laugh_rate},
                        {"pair_rate", pair_rate}})
    if (!(v >= 0.0 && v <= 1.0)) bad(key, "must be in [0, 1], got " + std::to_string(v));
  if (monologue_every < 0) bad("monologue_every", "must be >= 0");
  if (censor_every < 0) bad("censor_every", "must be >= 0");
  if (bvh_precision < 1 || bvh_precision > 9) bad("bvh_precision", "must be in [1, 9]");
  if (threads < 1) bad("threads", "must be >= 1");
}

const char* gesture_name(GestureKind k) {
  switch (k) {
    case GestureKind::Beat: return "beat";
    case GestureKind::Nod: return "nod";
    case GestureKind::Shake: return "shake";
    case GestureKind::Wide: return "arms_wide";
    case GestureKind::HandToMouth: return "hand_to_mouth";
    case GestureKind::HandToChest: return "hand_to_chest";
    case GestureKind::Point: return "point";
    case GestureKind::Laugh: return "laugh";
  }
  return "?";
}

std::optional<GestureKind> parse_gesture(const std::string& name) {
  for (const GestureKind k : {GestureKind::Beat, GestureKind::Nod, GestureKind::Shake, GestureKind::Wide,
                              GestureKind::HandToMouth, GestureKind::HandToChest, GestureKind::Point, GestureKind::Laugh})
    if (name == gesture_name(k)) return k;
  return std::nullopt;
}

const char* hand_name(Hand h) {
  switch (h) {
    case Hand::None: return "none";
    case Hand::Right: return "right";
    case Hand::Left: return "left";
    case Hand::Both: return "both";
  }
  return "?";
}

const char* role_name(int role) { return role == kMainAgent ? "main-agent" : "interloctr"; }

std::vector<std::string> gesture_joints(GestureKind k, Hand h) {
  auto arm = [](char s) {
    const std::string p = std::string("b_") + s + "_";
    return std::vector<std::string>{p + "arm", p + "forearm", p + "wrist"};
  };
  switch (k) {
    case GestureKind::Beat: {
      const char s = h == Hand::Left ? 'l' : 'r';
      return {std::string("b_") + s + "_forearm", std::string("b_") + s + "_wrist"};
    }
    case GestureKind::Nod:
    case GestureKind::Shake: return {"b_neck0", "b_head"};
    case GestureKind::Wide: {
      auto r = arm('r'), l = arm('l');
      r.insert(r.end(), l.begin(), l.end());
      return r;
    }
    case GestureKind::HandToMouth:
    case GestureKind::HandToChest:
    case GestureKind::Point: return arm(h == Hand::Left ? 'l' : 'r');
    case GestureKind::Laugh:
      return {"b_spine1", "b_spine2", "b_spine3", "b_r_shoulder", "b_l_shoulder", "b_head"};
  }
  return {};
}

const std::vector<LexiconEntry>& lexicon() {
  static const std::vector<LexiconEntry> entries = {
      {"yes", GestureKind::Nod, "head nod: head/neck pitch (Xrotation) oscillation"},
      {"no", GestureKind::Shake, "head shake: head/neck yaw (Yrotation) oscillation"},
      {"big", GestureKind::Wide, "both arms abducted wide (b_*_arm Zrotation)"},
      {"eat", GestureKind::HandToMouth, "dominant hand to mouth: elbow flexed, upper arm forward"},
      {"me", GestureKind::HandToChest, "dominant hand to chest"},
      {"you", GestureKind::Point, "dominant arm pointing forward"},
      {"###", GestureKind::Laugh, "laughter: torso leans back, shoulders bounce"},
  };
  return entries;
}

const std::vector<std::string>& filler_words() {
  static const std::vector<std::string> words = {
      "so",    "well",  "I",       "think",  "that",  "the",    "and",   "really", "just",
      "like",  "we",    "was",     "going",  "to",    "it",     "know",  "mean",   "kind",
      "of",    "thing", "okay",    "right",  "actually", "because", "then", "maybe", "people",
      "time",  "good",  "there",   "um",     "uh",    "with",   "they",  "very",   "when"};
  return words;
}

std::string format_ms(int64_t ms) {
  char buf[32];
  const char* sign = ms < 0 ? "-" : "";
  const long long a = ms < 0 ? -ms : ms;
  std::snprintf(buf, sizeof buf, "%s%lld.%03lld", sign, a / 1000, a % 1000);
  return buf;
}

SpeakerStyle speaker_style(uint64_t seed, int id) {
  Rng rng(derive_seed(seed, {0x5bea4e7ull, static_cast<uint64_t>(id)}));
  SpeakerStyle s;
  s.id = id;
  s.amplitude = rng.uniform(0.75, 1.3);
  s.tempo = rng.uniform(0.85, 1.2);
  s.f0 = rng.uniform(100.0, 220.0);
  // Higher voices get shorter vocal tracts (higher formants), as on average in speech.
  s.formant_scale = 1.0 + 0.18 * (s.f0 - 100.0) / 120.0;
  s.sway = rng.uniform(0.6, 1.4);
  const bool left = rng.chance(0.3), fingers = rng.chance(0.5);
  // Speakers 0 and 1 differ in both so that every corpus with two speakers has both kinds.
  s.left_handed = id == 0 ? false : id == 1 ? true : left;
  s.has_fingers = id == 0 ? true : id == 1 ? false : fingers;
  return s;
}

namespace {

// The index of a split in kSplits; anything else is the test split, as before.
int split_id(const std::string& split) { return split == kTrainSplit ? 0 : split == kValSplit ? 1 : 2; }

int lexicon_index(const std::string& w) {
  const auto& lex = lexicon();
  for (size_t i = 0; i < lex.size(); ++i)
    if (lex[i].word == w) return static_cast<int>(i);
  return -1;
}

// When each body part is next free. Plans are built forward in time, so a gesture fits when its
// support starts after the previous gesture on the same parts ended.
struct Occupancy {
  enum Part { Head, RightArm, LeftArm, Torso, kParts };
  double free_at[kParts] = {0, 0, 0, 0};

  static std::vector<Part> parts(GestureKind k, Hand h) {
    switch (k) {
      case GestureKind::Nod:
      case GestureKind::Shake: return {Head};
      case GestureKind::Wide: return {RightArm, LeftArm};
      case GestureKind::Laugh: return {Torso, Head};
      default: return {h == Hand::Left ? LeftArm : RightArm};
    }
  }
  bool fits(const Gesture& g) const {
    for (Part p : parts(g.kind, g.hand))
      if (g.start < free_at[p]) return false;
    return g.start >= 0.0;
  }
  void take(const Gesture& g) {
    for (Part p : parts(g.kind, g.hand)) free_at[p] = g.end + 0.05;
  }
};

// The gesture a word triggers, timed on the word. `tempo` stretches the gesture like the speech.
Gesture make_gesture(GestureKind kind, Hand hand, const Word& w, const SpeakerStyle& st, Rng& rng) {
  const double k = st.tempo;
  Gesture g;
  g.kind = kind;
  g.hand = hand;
  g.onset = ms_to_s(w.start_ms);
  const double word_end = ms_to_s(w.end_ms);
  const double jitter = rng.uniform(0.85, 1.15);
  g.amplitude = st.amplitude * jitter;
  switch (kind) {
    case GestureKind::Beat:
      // Preparation (lift) 0.4 s, then a stroke of 0.2 s centred on the onset: the stroke's
      // peak velocity falls on the stressed syllable.
      g.start = g.onset - (0.4 + 0.1) / k;
      g.end = g.onset + 0.1 / k;
      break;
    case GestureKind::Nod:
      g.rate = 2.2 * k;
      g.start = g.onset - 0.1;
      g.end = g.start + 2.0 / g.rate;  // two nods
      g.ramp_in = g.ramp_out = 0.15;
      break;
    case GestureKind::Shake:
      g.rate = 1.8 * k;
      g.start = g.onset - 0.1;
      g.end = g.start + 2.0 / g.rate;
      g.ramp_in = g.ramp_out = 0.15;
      break;
    case GestureKind::Wide:
    case GestureKind::HandToMouth:
    case GestureKind::HandToChest:
    case GestureKind::Point:
      // Apex reached at the word onset, held through the word, then released.
      g.ramp_in = 0.35 / k;
      g.ramp_out = 0.45 / k;
      g.start = g.onset - g.ramp_in;
      g.end = std::max(word_end, g.onset + 0.3) + g.ramp_out;
      if (kind == GestureKind::HandToMouth || kind == GestureKind::HandToChest)
        g.amplitude = jitter;  // a target pose (mouth, chest): not scaled by style
      break;
    case GestureKind::Laugh:
      g.rate = 4.5;
      g.ramp_in = 0.25;
      g.ramp_out = 0.3;
      g.start = g.onset - 0.1;
      g.end = word_end + g.ramp_out;
      break;
  }
  return g;
}

Hand dominant(const SpeakerStyle& st) { return st.left_handed ? Hand::Left : Hand::Right; }
Hand other(Hand h) { return h == Hand::Left ? Hand::Right : Hand::Left; }

int64_t ms_uniform(Rng& rng, double lo_s, double hi_s) {
  return std::llround(rng.uniform(lo_s, hi_s) * 1000.0);
}

// Fills [t0, t1) ms of one speaker's turn with words, lines and gestures.
void fill_turn(RolePlan& rp, Occupancy& occ, int64_t t0, int64_t t1, int turn,
               const SynthOptions& opt, Rng& rng) {
  const auto& fill = filler_words();
  const auto& lex = lexicon();
  const SpeakerStyle& st = rp.style;
  int64_t t = t0;
  while (true) {
    // One transcript line: laughter, one word, or two words sharing the line's time evenly.
    std::vector<std::string> texts;
    int64_t d;  // per word
    if (rng.chance(opt.laugh_rate)) {
      texts = {"###"};
      d = ms_uniform(rng, 0.5, 1.0);
      Word probe;
      probe.start_ms = t;
      probe.end_ms = t + d;
      // No laughter while the torso or head is still busy: `###` always comes with its motion.
      if (!occ.fits(make_gesture(GestureKind::Laugh, Hand::None, probe, st, rng))) texts.clear();
    }
    if (texts.empty()) {
      const int n = rng.chance(opt.pair_rate) ? 2 : 1;
      for (int i = 0; i < n; ++i) {
        if (rng.chance(opt.trigger_rate)) {
          texts.push_back(lex[rng.below(static_cast<int>(lex.size()) - 1)].word);  // not ###
        } else {
          texts.push_back(fill[rng.below(static_cast<int>(fill.size()))]);
        }
      }
      d = std::clamp<int64_t>(std::llround(rng.uniform(0.2, 0.6) / st.tempo * 1000.0), 200, 600);
    }
    const int64_t n = static_cast<int64_t>(texts.size());
    if (t + n * d > t1) break;
    Line line{t, t + n * d, ""};
    for (int64_t i = 0; i < n; ++i) {
      Word w;
      w.start_ms = t + i * d;
      w.end_ms = w.start_ms + d;
      w.text = texts[i];
      w.turn = turn;
      w.second_of_pair = i > 0;
      const int li = lexicon_index(w.text);
      if (li >= 0) {
        const GestureKind kind = lex[li].gesture;
        const Hand hand = kind == GestureKind::Wide ? Hand::Both
                          : kind == GestureKind::Nod || kind == GestureKind::Shake || kind == GestureKind::Laugh
                              ? Hand::None
                              : dominant(st);
        Gesture g = make_gesture(kind, hand, w, st, rng);
        if (occ.fits(g)) {
          w.trigger = true;
          g.word = static_cast<int>(rp.words.size());
          occ.take(g);
          rp.gestures.push_back(g);
        } else if (w.text != "###") {
          // The body part is still busy: say a filler word instead, so that every lexicon word
          // in the transcript comes with its gesture.
          w.text = fill[rng.below(static_cast<int>(fill.size()))];
        }
      }
      // Stress only where a pause precedes the word: its energy onset is then unambiguous.
      if (!w.trigger && !w.second_of_pair && w.text != "###" && rng.chance(opt.stress_rate)) {
        Hand h = dominant(st);
        Gesture g = make_gesture(GestureKind::Beat, h, w, st, rng);
        if (!occ.fits(g) && rng.chance(0.5)) g.hand = h = other(h);
        if (occ.fits(g)) {
          w.stressed = true;
          g.word = static_cast<int>(rp.words.size());
          occ.take(g);
          rp.gestures.push_back(g);
        }
      }
      line.text += (i ? " " : "") + w.text;
      rp.words.push_back(w);
    }
    rp.lines.push_back(line);
    t = line.end_ms + (rng.chance(0.15) ? ms_uniform(rng, 0.4, 0.9) : ms_uniform(rng, 0.06, 0.25));
  }
}

}  // namespace

ClipPlan plan_clip(const SynthOptions& opt, const std::string& split, int index) {
  ClipPlan cp;
  cp.split = split;
  cp.index = index;
  char buf[64];
  std::snprintf(buf, sizeof buf, "%s_2023_v0_%03d", split.c_str(), index);
  cp.prefix = buf;
  const int sid = split_id(split);
  Rng rng(derive_seed(opt.seed, {0x91a4ull, static_cast<uint64_t>(sid), static_cast<uint64_t>(index)}));

  // Speakers: the main agent cycles through the ids so that each appears; the interlocutor is
  // another one.
  const int K = opt.speakers;
  const int main_id = (index + sid) % K;
  const int inter_id = K == 1 ? main_id : (main_id + 1 + rng.below(K - 1)) % K;
  cp.roles[kMainAgent].style = speaker_style(opt.seed, main_id);
  cp.roles[kInterlocutor].style = speaker_style(opt.seed, inter_id);
  const int n_global = index + (sid == 0 ? 0 : opt.clips + (sid - 1) * opt.split_clips(1));
  cp.monologue = opt.monologue_every > 0 && n_global % opt.monologue_every == 3 % opt.monologue_every;

  // Turn-taking: alternating turns of a few seconds with short gaps (longer pauses in a
  // monologue).
  cp.seconds = opt.clip_seconds(sid, index);
  const int64_t T = std::llround(cp.seconds * 1000.0);
  Occupancy occ[2];
  int role = cp.monologue ? kMainAgent : rng.below(2);
  int64_t t = ms_uniform(rng, 0.2, 1.0);
  int turn = 0;
  while (t < T - 1000) {
    const int64_t end = std::min<int64_t>(t + ms_uniform(rng, opt.turn_min, opt.turn_max), T - 300);
    RolePlan& rp = cp.roles[role];
    const size_t before = rp.words.size();
    fill_turn(rp, occ[role], t, end, turn, opt, rng);
    int64_t last = t;
    if (rp.words.size() > before) {
      rp.turns.emplace_back(rp.words[before].start_ms, rp.words.back().end_ms);
      last = rp.words.back().end_ms;
      ++turn;
    }
    t = last + (cp.monologue ? ms_uniform(rng, 0.8, 2.0) : ms_uniform(rng, 0.25, 0.9));
    if (!cp.monologue) role = 1 - role;
  }

  // Censoring: one plain word of one speaker becomes exact digital silence (as names are in
  // the GENEA audio); its transcript line stays.
  if (opt.censor_every > 0 && n_global % opt.censor_every == opt.censor_every - 1) {
    RolePlan& rp = cp.roles[cp.monologue ? kMainAgent : n_global / opt.censor_every % 2];
    std::vector<int> plain;
    for (size_t i = 0; i < rp.words.size(); ++i) {
      const Word& w = rp.words[i];
      if (!w.trigger && !w.stressed && w.text != "###") plain.push_back(static_cast<int>(i));
    }
    if (!plain.empty()) {
      const Word& w = rp.words[plain[rng.below(static_cast<int>(plain.size()))]];
      rp.censored.emplace_back(w.start_ms, w.end_ms);
    }
  }
  return cp;
}

}  // namespace llanim::data::synth
