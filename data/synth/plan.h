// The plan of one synthetic dyadic clip: who speaks when (turn-taking), which words are said
// (transcript lines with exact times), which are stressed, and which gestures the words trigger.
// Motion (motion_synth.h) and audio (audio_synth.h) are both rendered from this plan, which is
// what ties gestures to speech; the manifest lists it so that evaluation can score it.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

namespace llanim::data::synth {

// Knobs of the generator (config section `synth`, see configs/default.yaml).
struct SynthOptions {
  int clips = 40;              // training clips
  int val_clips = 0, tst_clips = 0;  // 0: max(2, clips / 4) each
  double seconds = 30.0;       // clip length; with seconds_min < seconds_max the mean length
  // Clip lengths spread over [seconds_min, seconds_max] with mean `seconds` (0, 0: every clip
  // `seconds` long): length = min + (max - min) u^k, u uniform from the clip's seed, k chosen for
  // the mean (GENEA 2023's clips run from 56 to 567 s, mean 183 s).
  double seconds_min = 0.0, seconds_max = 0.0;
  int speakers = 4;            // distinct speaker ids
  uint64_t seed = 7;
  int sample_rate = 16000;
  double turn_min = 2.0, turn_max = 6.0;  // seconds per speaking turn
  double trigger_rate = 0.3;   // chance that a word comes from the gesture lexicon
  double stress_rate = 0.35;   // chance that a filler word is stressed (beat + sharp onset)
  double laugh_rate = 0.03;    // chance that a word slot is laughter `###`
  double pair_rate = 0.08;     // chance that a transcript line holds two words
  int monologue_every = 7;     // every n-th clip the interlocutor is silent; 0 = never
  int censor_every = 3;        // every n-th clip has a zeroed audio stretch; 0 = never
  int bvh_precision = 4;       // decimals of BVH frame values
  int threads = 1;             // clips generated in parallel

  int split_clips(int split) const;   // clips of split 0 trn, 1 val, 2 tst
  // The length of one clip (split 0/1/2), in seconds rounded to whole milliseconds, and its
  // frames (round(seconds * 30)) and samples (round(seconds * sample_rate)).
  double clip_seconds(int split, int index) const;
  int clip_frames(int split, int index) const;
  int64_t clip_samples(int split, int index) const;
  // Error naming the offending `synth.*` key.
  void validate() const;
};

enum class GestureKind { Beat, Nod, Shake, Wide, HandToMouth, HandToChest, Point, Laugh };
enum class Hand { None, Right, Left, Both };

const char* gesture_name(GestureKind k);   // "beat", "nod", ...
std::optional<GestureKind> parse_gesture(const std::string& name);   // gesture_name's inverse; nullopt for others
const char* hand_name(Hand h);             // "none", "right", "left", "both"
// Joints a gesture moves (BVH names), for the given hand.
std::vector<std::string> gesture_joints(GestureKind k, Hand h);

// Words that trigger a semantic gesture, `###` (laughter) included.
struct LexiconEntry {
  std::string word;
  GestureKind gesture;
  std::string description;
};
const std::vector<LexiconEntry>& lexicon();
// Non-triggering vocabulary.
const std::vector<std::string>& filler_words();

// A speaker's style; derived from the corpus seed and the speaker id only.
struct SpeakerStyle {
  int id = 0;
  double amplitude = 1.0;      // gesture amplitude scale
  double tempo = 1.0;          // > 1: faster speech and gestures
  double f0 = 150.0;           // mean fundamental frequency, Hz
  double formant_scale = 1.0;  // vocal-tract length factor on formant frequencies
  double sway = 1.0;           // idle sway amplitude scale
  bool left_handed = false;
  bool has_fingers = true;
};
SpeakerStyle speaker_style(uint64_t seed, int id);

struct Word {
  int64_t start_ms = 0, end_ms = 0;
  std::string text;
  bool stressed = false;       // sharp energy onset in the audio, beat gesture at start
  bool trigger = false;        // lexicon word (or `###`) with its semantic gesture
  bool second_of_pair = false; // follows another word of the same line without a pause
  int turn = 0;
};

struct Line {                  // one TSV row
  int64_t start_ms = 0, end_ms = 0;
  std::string text;
};

struct Gesture {
  GestureKind kind = GestureKind::Beat;
  Hand hand = Hand::None;
  int word = -1;               // index into RolePlan::words
  double onset = 0;            // word onset, s (beats: stroke peak velocity here)
  double start = 0, end = 0;   // the motion's support, s
  double ramp_in = 0, ramp_out = 0;  // raised-cosine ramps (held gestures), s
  double amplitude = 1.0;      // scale on the gesture's nominal angles
  double rate = 0;             // oscillation frequency (nod, shake, laugh bounce), Hz
};

struct RolePlan {
  SpeakerStyle style;
  std::vector<Word> words;     // by start time
  std::vector<Line> lines;
  std::vector<Gesture> gestures;
  std::vector<std::pair<int64_t, int64_t>> turns;     // ms
  std::vector<std::pair<int64_t, int64_t>> censored;  // ms; audio is exactly zero there
};

enum Role { kMainAgent = 0, kInterlocutor = 1 };
const char* role_name(int role);   // "main-agent", "interloctr"

struct ClipPlan {
  std::string split;           // trn | val | tst
  int index = 0;
  double seconds = 0;          // SynthOptions::clip_seconds
  std::string prefix;          // trn_2023_v0_000
  bool monologue = false;      // the interlocutor never speaks
  RolePlan roles[2];
};

// Deterministic in (options, split, index).
ClipPlan plan_clip(const SynthOptions& opt, const std::string& split, int index);

inline double ms_to_s(int64_t ms) { return static_cast<double>(ms) / 1000.0; }
// "1.230": exact decimal text of a millisecond time.
std::string format_ms(int64_t ms);

}  // namespace llanim::data::synth
