// Synthetic GENEA-2023-layout corpus writer (see synth.h): plans every clip, renders motion and
// audio per role, writes BVH/WAV/TSV, metadata.csv and manifest.json into a temporary sibling
// directory, and renames it into place. Clips are independent (own seeds), so they are rendered
// in parallel and the output does not depend on the thread count.
#include "data/synth/synth.h"

#include <cmath>
#include <cstdio>

#include "core/motion/bvh.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/thread_pool.h"
#include "data/genea.h"
#include "data/synth/audio_synth.h"
#include "data/synth/genea_skeleton.h"
#include "data/synth/motion_synth.h"
#include "data/synth/rng.h"

namespace llanim::data::synth {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// Plain write: the file lives in the temporary corpus directory, which is renamed as a whole.
void write_plain(const fs::path& path, const std::string& bytes) {
  std::FILE* f = std::fopen(path.c_str(), "wb");
  if (!f) fail(path, "cannot open for writing");
  const bool ok = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
  if (std::fclose(f) != 0 || !ok) fail(path, "write failed (disk full?)");
}

double ms3(double s) { return std::round(s * 1000.0) / 1000.0; }

const char* finger_flag(bool has) { return has ? "includes_fingers" : "excludes_fingers"; }

std::string tsv_text(const RolePlan& rp) {
  std::string out;
  for (const Line& l : rp.lines) out += format_ms(l.start_ms) + "\t" + format_ms(l.end_ms) + "\t" + l.text + "\n";
  return out;
}

// The speaker id written to metadata.csv and the manifest: 1-based, as GENEA 2023's ids are
// (docs/data.md "Speaker ids"), so `data.speaker_id_offset: 1` maps both corpora alike.
int metadata_id(const SpeakerStyle& s) { return s.id + 1; }

json role_manifest(const RolePlan& rp, bool has_bvh) {
  json r;
  r["speaker"] = metadata_id(rp.style);
  r["has_fingers"] = rp.style.has_fingers;
  r["left_handed"] = rp.style.left_handed;
  r["bvh"] = has_bvh;
  r["words"] = rp.words.size();
  json turns = json::array(), cens = json::array(), trig = json::array(), beats = json::array();
  for (const auto& [a, b] : rp.turns) turns.push_back({ms_to_s(a), ms_to_s(b)});
  for (const auto& [a, b] : rp.censored) cens.push_back({ms_to_s(a), ms_to_s(b)});
  for (const Gesture& g : rp.gestures) {
    const Word& w = rp.words[static_cast<size_t>(g.word)];
    json e;
    e["word"] = w.text;
    if (g.kind == GestureKind::Beat) {
      e["time"] = ms_to_s(w.start_ms);
    } else {
      e["start"] = ms_to_s(w.start_ms);
      e["end"] = ms_to_s(w.end_ms);
      e["gesture"] = gesture_name(g.kind);
    }
    e["hand"] = hand_name(g.hand);
    e["joints"] = gesture_joints(g.kind, g.hand);
    e["window"] = {ms3(g.start), ms3(g.end)};
    (g.kind == GestureKind::Beat ? beats : trig).push_back(std::move(e));
  }
  r["turns"] = std::move(turns);
  r["censored"] = std::move(cens);
  r["triggers"] = std::move(trig);
  r["beats"] = std::move(beats);
  return r;
}

json style_manifest(const SpeakerStyle& s) {
  return json{{"id", metadata_id(s)}, {"amplitude", ms3(s.amplitude)}, {"tempo", ms3(s.tempo)},
              {"f0", ms3(s.f0)},      {"sway", ms3(s.sway)},           {"left_handed", s.left_handed},
              {"has_fingers", s.has_fingers}};
}

bool dir_nonempty(const fs::path& p) { return fs::directory_iterator(p) != fs::directory_iterator(); }

// Whether a split holds this role's motion: the test split's main agent has none, as in GENEA.
bool has_motion(const std::string& split, int role) { return !(split == kTestSplit && role == kMainAgent); }

}  // namespace

json lexicon_manifest() {
  json lex = json::object();
  for (const LexiconEntry& e : lexicon()) {
    const Hand h = e.gesture == GestureKind::Wide ? Hand::Both
                   : e.gesture == GestureKind::Nod || e.gesture == GestureKind::Shake ||
                           e.gesture == GestureKind::Laugh
                       ? Hand::None
                       : Hand::Right;
    json j{{"gesture", gesture_name(e.gesture)},
           {"joints", gesture_joints(e.gesture, h)},
           {"description", e.description}};
    if (h == Hand::Right) j["note"] = "dominant hand: the b_l_* joints for left-handed speakers";
    lex[e.word] = std::move(j);
  }
  lex["<stressed>"] = json{{"gesture", "beat"},
                           {"joints", gesture_joints(GestureKind::Beat, Hand::Right)},
                           {"description", "stressed word (sharp energy onset): wrist/forearm stroke "
                                           "whose peak velocity is at the word onset; dominant hand "
                                           "unless it is busy"}};
  return lex;
}

json clip_manifest(const ClipPlan& cp, const SynthOptions& opt) {
  json c;
  c["prefix"] = cp.prefix;
  c["split"] = cp.split;
  c["seconds"] = cp.seconds;
  c["frames"] = std::lround(cp.seconds * 30.0);
  c["samples"] = std::llround(cp.seconds * opt.sample_rate);
  c["monologue"] = cp.monologue;
  json roles = json::object();
  for (int r = 0; r < 2; ++r)
    roles[role_name(r)] = role_manifest(cp.roles[r], has_motion(cp.split, r));
  c["roles"] = std::move(roles);
  return c;
}

namespace {

// "dir/" names the directory "dir": the temporary sibling must not land inside it. Refuses a
// file, a non-empty directory without --force, and a non-empty directory that is not a corpus.
fs::path corpus_destination(const fs::path& out_arg, bool force) {
  fs::path out = fs::absolute(out_arg).lexically_normal();
  if (out.filename().empty()) out = out.parent_path();
  if (out == out.root_path()) fail(out_arg, "cannot write a corpus over the file-system root");
  if (fs::exists(out)) {
    if (!fs::is_directory(out)) fail(out, "exists and is not a directory");
    if (dir_nonempty(out)) {
      if (!force) fail(out, "exists and is not empty (pass --force to replace it)");
      if (!fs::exists(out / "manifest.json"))
        fail(out, "is not empty and holds no manifest.json (not a synthetic corpus): refusing to replace it");
    }
  }
  return out;
}

void make_split_directories(const fs::path& tmp) {
  for (const std::string& split : kSplits)
    for (int r = 0; r < 2; ++r)
      for (const char* kind : {"bvh", "wav", "tsv"}) {
        if (!has_motion(split, r) && std::string(kind) == "bvh") continue;
        fs::create_directories(tmp / split / role_name(r) / kind);
      }
}

struct ClipJob {
  int split, index;
};

// What writing one clip produced: its metadata.csv row, its manifest entry, and its files.
struct WrittenClip {
  std::string metadata_row;
  json manifest;
  int64_t bytes = 0;
  int files = 0;
};

// Synthesises one clip (both roles' BVH, WAV and TSV) into tmp/<split>/<role>/. Each file's random
// stream is keyed by (split, clip, role), so clips can be written in any order or in parallel.
WrittenClip write_clip(const fs::path& tmp, const SynthOptions& opt, const motion::Skeleton& skeleton,
                       const ClipJob& job) {
  const std::string& split = kSplits[job.split];
  const ClipPlan cp = plan_clip(opt, split, job.index);
  const int frames = opt.clip_frames(job.split, job.index);
  const int64_t samples = opt.clip_samples(job.split, job.index);
  WrittenClip out;
  for (int r = 0; r < 2; ++r) {
    const RolePlan& rp = cp.roles[r];
    const std::string stem = cp.prefix + "_" + role_name(r);
    const fs::path dir = tmp / split / role_name(r);
    const uint64_t key[3] = {static_cast<uint64_t>(job.split), static_cast<uint64_t>(job.index),
                             static_cast<uint64_t>(r)};
    if (has_motion(split, r)) {
      motion::BvhMotion m;
      m.skeleton = skeleton;
      m.frame_time = 1.0 / kFps;
      m.num_frames = frames;
      m.values = synthesize_motion(skeleton, rp, frames, derive_seed(opt.seed, {0xb0d7ull, key[0], key[1], key[2]}));
      const std::string text = motion::format_bvh(m, opt.bvh_precision);
      write_plain(dir / "bvh" / (stem + ".bvh"), text);
      out.bytes += static_cast<int64_t>(text.size());
      ++out.files;
    }
    const auto pcm =
        synthesize_audio(rp, samples, opt.sample_rate, derive_seed(opt.seed, {0xa0d1ull, key[0], key[1], key[2]}));
    const fs::path wav = dir / "wav" / (stem + ".wav");
    write_wav_pcm16(wav, pcm, opt.sample_rate);
    out.bytes += static_cast<int64_t>(fs::file_size(wav));
    const std::string tsv = tsv_text(rp);
    write_plain(dir / "tsv" / (stem + ".tsv"), tsv);
    out.bytes += static_cast<int64_t>(tsv.size());
    out.files += 2;
  }
  const RolePlan& ma = cp.roles[kMainAgent];
  const RolePlan& il = cp.roles[kInterlocutor];
  out.metadata_row = cp.prefix + "," + std::to_string(metadata_id(ma.style)) + "," +
                     finger_flag(ma.style.has_fingers) + "," + std::to_string(metadata_id(il.style)) + "," +
                     finger_flag(il.style.has_fingers) + "\n";
  out.manifest = clip_manifest(cp, opt);
  return out;
}

// The corpus-level manifest.json: generator options, lexicon, speaker styles and every clip.
json corpus_manifest(const SynthOptions& opt, const CorpusSummary& sum, std::vector<json> clips) {
  json manifest;
  manifest["generator"] = "llanim synth";
  manifest["format"] = 1;
  manifest["seed"] = opt.seed;
  manifest["fps"] = static_cast<int>(kFps);
  manifest["sample_rate"] = opt.sample_rate;
  manifest["seconds"] = opt.seconds;   // every clip's length, or their mean with seconds_range
  if (opt.seconds_max > opt.seconds_min) manifest["seconds_range"] = {opt.seconds_min, opt.seconds_max};
  manifest["splits"] = json::object();
  for (int s = 0; s < 3; ++s) manifest["splits"][kSplits[s]] = sum.clips[s];
  manifest["options"] = {{"clips", opt.clips},
                         {"speakers", opt.speakers},
                         {"turn_seconds", {opt.turn_min, opt.turn_max}},
                         {"trigger_rate", opt.trigger_rate},
                         {"stress_rate", opt.stress_rate},
                         {"laugh_rate", opt.laugh_rate},
                         {"pair_rate", opt.pair_rate},
                         {"monologue_every", opt.monologue_every},
                         {"censor_every", opt.censor_every},
                         {"bvh_precision", opt.bvh_precision}};
  manifest["lexicon"] = lexicon_manifest();
  json styles = json::array();
  for (int id = 0; id < opt.speakers; ++id) styles.push_back(style_manifest(speaker_style(opt.seed, id)));
  manifest["speakers"] = std::move(styles);
  manifest["clips"] = std::move(clips);
  return manifest;
}

}  // namespace

CorpusSummary write_corpus(const fs::path& out_arg, const SynthOptions& opt, bool force) {
  opt.validate();
  const fs::path out = corpus_destination(out_arg, force);
  std::vector<ClipJob> jobs;
  CorpusSummary sum;
  for (int s = 0; s < 3; ++s) sum.clips[s] = opt.split_clips(s);
  for (int s = 0; s < 3; ++s)
    for (int i = 0; i < sum.clips[s]; ++i) jobs.push_back({s, i});

  const motion::Skeleton skeleton = genea2023_skeleton();
  std::vector<WrittenClip> written(jobs.size());
  fs_util::produce_atomic(out, [&](const fs::path& tmp) {
    make_split_directories(tmp);
    // Workers take clips in order; the first error stops them and is rethrown here.
    run_indexed(jobs.size(), opt.threads, [&](size_t k) { written[k] = write_clip(tmp, opt, skeleton, jobs[k]); });

    for (int s = 0; s < 3; ++s) {
      std::string csv = "prefix,main-agent_id,main-agent_has_fingers,interloctr_id,interloctr_has_fingers\n";
      for (size_t k = 0; k < jobs.size(); ++k)
        if (jobs[k].split == s) csv += written[k].metadata_row;
      write_plain(tmp / kSplits[s] / "metadata.csv", csv);
      sum.bytes += static_cast<int64_t>(csv.size());
      ++sum.files;
    }
    std::vector<json> clips;
    for (WrittenClip& w : written) clips.push_back(std::move(w.manifest));
    const std::string text = corpus_manifest(opt, sum, std::move(clips)).dump(1) + "\n";
    write_plain(tmp / "manifest.json", text);
    sum.bytes += static_cast<int64_t>(text.size());
    ++sum.files;
  });
  for (const WrittenClip& w : written) {
    sum.bytes += w.bytes;
    sum.files += w.files;
  }
  return sum;
}

}  // namespace llanim::data::synth
