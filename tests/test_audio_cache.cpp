// Tests of the audio feature cache (data/audio_cache.h) and `llanim embed-audio`: small corpora
// with real WAVs at several rates and tiny BVHs are embedded with the built-in encoder, imported
// PASE+ .npy files and a TorchScript module; re-runs skip, changes recompute, bad inputs fail
// before anything is written, a new cache that fails leaves nothing, and an update that fails
// resumes where it stopped.
#include <cmath>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sndfile.h>
#include <torch/script.h>

#include "core/audio/audio_io.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/npy.h"
#include "data/audio_cache.h"
#include "data/synth/synth.h"
#include "tests/genea_corpus.h"
#include "tests/test_util.h"

namespace llanim::data {
namespace {

using json = nlohmann::json;
using testing::clip_path;
using testing::ScratchDir;
using testing::write_clip;
using testing::write_metadata;

// A BVH with `frames` frames on a one-joint skeleton (embed-audio reads only its frame count).
std::string tiny_bvh(int frames) {
  std::string s =
      "HIERARCHY\nROOT body_world\n{\nOFFSET 0.0 0.0 0.0\n"
      "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
      "End Site\n{\nOFFSET 0.0 5.0 0.0\n}\n}\n"
      "MOTION\nFrames: " + std::to_string(frames) + "\nFrame Time: 0.0333333\n";
  for (int f = 0; f < frames; ++f) s += "0 0 0 0 0 " + std::to_string(f) + "\n";
  return s;
}

// A voiced-ish test signal: a 150 Hz tone with a slow envelope.
std::vector<float> tone(double seconds, int rate, int channels) {
  const int64_t n = std::llround(seconds * rate);
  std::vector<float> x(static_cast<size_t>(n * channels));
  for (int64_t i = 0; i < n; ++i) {
    const double t = static_cast<double>(i) / rate;
    const float v = static_cast<float>(0.3 * (0.6 + 0.4 * std::sin(2 * M_PI * 0.7 * t)) * std::sin(2 * M_PI * 150.0 * t));
    for (int c = 0; c < channels; ++c) x[static_cast<size_t>(i * channels + c)] = v;
  }
  return x;
}

using ::llanim::testing::error_of;

// trn: two clips (30 and 45 motion frames), tst: one clip without the main agent's BVH.
struct AudioCorpus {
  ScratchDir dir;
  fs::path root() const { return dir / "genea"; }
  fs::path cache() const { return dir / "cache"; }
  fs::path wav(const std::string& split, const std::string& prefix, Role role) const {
    return clip_path(root(), split, prefix, role, "wav");
  }
  fs::path bvh(const std::string& split, const std::string& prefix, Role role) const {
    return clip_path(root(), split, prefix, role, "bvh");
  }
  AudioCorpus() {
    write_metadata(root(), "trn", {{"trn_2023_v0_000"}, {"trn_2023_v0_001"}});
    write_clip(root(), "trn", "trn_2023_v0_000", true, tiny_bvh(30), tiny_bvh(30));
    write_clip(root(), "trn", "trn_2023_v0_001", true, tiny_bvh(45), tiny_bvh(45));
    write_metadata(root(), "tst", {{"tst_2023_v0_000"}});
    write_clip(root(), "tst", "tst_2023_v0_000", false, "", tiny_bvh(40));
    // WAVs at several rates and channel counts; durations within a frame of the motion.
    audio::write_audio(wav("trn", "trn_2023_v0_000", Role::MainAgent), tone(1.0, 16000, 1), 1, 16000);
    audio::write_audio(wav("trn", "trn_2023_v0_000", Role::Interlocutor), tone(1.03, 44100, 2), 2, 44100);
    audio::write_audio(wav("trn", "trn_2023_v0_001", Role::MainAgent), tone(1.5, 48000, 2), 2, 48000);
    audio::write_audio(wav("trn", "trn_2023_v0_001", Role::Interlocutor), tone(1.49, 22050, 1), 1, 22050);
    audio::write_audio(wav("tst", "tst_2023_v0_000", Role::MainAgent), tone(1.37, 16000, 1), 1, 16000);  // 41 frames
    audio::write_audio(wav("tst", "tst_2023_v0_000", Role::Interlocutor), tone(1.3, 8000, 1), 1, 8000);   // 39 vs 40
  }
  EmbedAudioOptions options() const {
    EmbedAudioOptions o;
    o.data_root = root();
    o.cache_dir = cache();
    o.threads = 2;
    o.progress = false;
    return o;
  }
};

json read_index(const fs::path& cache) { return json::parse(fs_util::read_file(cache / "audio_index.json")); }

TEST(EmbedAudio, BuiltinFeaturesHaveTheMotionsFrameCount) {
  AudioCorpus c;
  const auto report = embed_audio(c.options());
  EXPECT_EQ(report.processed, 6);
  EXPECT_EQ(report.skipped, 0);
  EXPECT_EQ(report.dim, 249);
  EXPECT_NEAR(report.audio_seconds, 1.0 + 1.03 + 1.5 + 1.49 + 1.37 + 1.3, 1e-3);

  const json idx = read_index(c.cache());
  EXPECT_EQ(idx["format"], "llanim-audio-cache");
  EXPECT_TRUE(idx["complete"].get<bool>());
  EXPECT_EQ(idx["encoder"]["id"], "builtin");
  EXPECT_EQ(idx["encoder"]["dim"], 249);
  EXPECT_EQ(idx["fps"], 30.0);
  ASSERT_EQ(idx["tracks"].size(), 6u);
  for (const auto& t : idx["tracks"]) {
    EXPECT_EQ(t["wav_hash"].get<std::string>().size(), 16u);
    EXPECT_EQ(t["frames_from"], t["split"] == "tst" && t["role"] == "main-agent" ? "wav" : "bvh");
  }

  const AudioFeatureCache cache = AudioFeatureCache::open(c.cache());
  EXPECT_EQ(cache.dim(), 249);
  EXPECT_EQ(cache.encoder(), "builtin");
  const struct {
    const char* split;
    const char* prefix;
    Role role;
    int64_t frames;
  } expect[] = {{"trn", "trn_2023_v0_000", Role::MainAgent, 30},  {"trn", "trn_2023_v0_000", Role::Interlocutor, 30},
                {"trn", "trn_2023_v0_001", Role::MainAgent, 45},  {"trn", "trn_2023_v0_001", Role::Interlocutor, 45},
                {"tst", "tst_2023_v0_000", Role::MainAgent, 41},  {"tst", "tst_2023_v0_000", Role::Interlocutor, 40}};
  for (const auto& e : expect) {
    ASSERT_TRUE(cache.has(e.split, e.prefix, e.role));
    const torch::Tensor f = cache.features(e.split, e.prefix, e.role);
    EXPECT_EQ(f.scalar_type(), torch::kFloat32);
    ASSERT_EQ(f.sizes(), (std::vector<int64_t>{e.frames, 249})) << e.prefix << " " << role_name(e.role);
    EXPECT_TRUE(torch::isfinite(f).all().item<bool>());
    // Stored as float16.
    const torch::Tensor raw = npy::load(c.cache() / AudioFeatureCache::track_file(e.split, e.prefix, e.role));
    EXPECT_EQ(raw.scalar_type(), torch::kFloat16);
    // The 150 Hz tone is found in the middle of every track, whatever its rate and channels.
    EXPECT_NEAR(std::exp(f[e.frames / 2][83 + 81].item<float>()), 150.0, 1.5);
  }
  EXPECT_FALSE(cache.has("val", "val_2023_v0_000", Role::MainAgent));
  EXPECT_NE(error_of([&] { cache.features("val", "val_2023_v0_000", Role::MainAgent); }).find("no audio features"),
            std::string::npos);
}

TEST(EmbedAudio, RerunSkipsAndChangesRecompute) {
  AudioCorpus c;
  embed_audio(c.options());
  auto r = embed_audio(c.options());
  EXPECT_EQ(r.processed, 0);
  EXPECT_EQ(r.skipped, 6);

  // A changed WAV is re-encoded, nothing else.
  audio::write_audio(c.wav("trn", "trn_2023_v0_001", Role::Interlocutor), tone(1.5, 22050, 1), 1, 22050);
  r = embed_audio(c.options());
  EXPECT_EQ(r.processed, 1);
  EXPECT_EQ(r.skipped, 5);

  // A deleted output is recomputed.
  fs::remove(c.cache() / AudioFeatureCache::track_file("tst", "tst_2023_v0_000", Role::MainAgent));
  r = embed_audio(c.options());
  EXPECT_EQ(r.processed, 1);

  // Another encoder setting changes the encoder hash: everything is recomputed.
  auto o = c.options();
  o.builtin.mel_bands = 40;
  r = embed_audio(o);
  EXPECT_EQ(r.processed, 6);
  EXPECT_EQ(r.dim, 129);
  EXPECT_EQ(AudioFeatureCache::open(c.cache()).features("trn", "trn_2023_v0_000", Role::MainAgent).size(1), 129);

  // The motion cache's own files in the same directory are left alone.
  fs_util::write_file_atomic(c.cache() / "index.json", "{\"format\": \"llanim-motion-cache\"}\n");
  embed_audio(o);
  EXPECT_EQ(fs_util::read_file(c.cache() / "index.json"), "{\"format\": \"llanim-motion-cache\"}\n");
}

TEST(EmbedAudio, DurationDisagreeingWithTheMotionFailsBeforeWriting) {
  AudioCorpus c;
  audio::write_audio(c.wav("trn", "trn_2023_v0_000", Role::Interlocutor), tone(1.1, 16000, 1), 1, 16000);  // 33 vs 30
  const std::string e = error_of([&] { embed_audio(c.options()); });
  EXPECT_NE(e.find("trn_2023_v0_000_interloctr.wav"), std::string::npos) << e;
  EXPECT_NE(e.find("33 frames"), std::string::npos) << e;
  EXPECT_NE(e.find("has 30 frames"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(c.cache() / "audio_index.json"));

  // Two frames apart is within the default tolerance; a tolerance of 1 rejects it.
  audio::write_audio(c.wav("trn", "trn_2023_v0_000", Role::Interlocutor), tone(1.07, 16000, 1), 1, 16000);  // 32
  auto o = c.options();
  o.frame_tolerance = 1;
  EXPECT_NE(error_of([&] { embed_audio(o); }).find("audio.frame_tolerance = 1"), std::string::npos);
  EXPECT_EQ(embed_audio(c.options()).processed, 6);
  EXPECT_EQ(AudioFeatureCache::open(c.cache()).features("trn", "trn_2023_v0_000", Role::Interlocutor).size(0), 30);
}

TEST(EmbedAudio, CorruptEmptyOrTruncatedWavsAreErrors) {
  AudioCorpus c;
  const fs::path w = c.wav("trn", "trn_2023_v0_001", Role::MainAgent);
  fs_util::write_file_atomic(w, "RIFF\x24\x00\x00\x00WAVEjunkjunkjunk");
  std::string e = error_of([&] { embed_audio(c.options()); });
  EXPECT_NE(e.find(w.string() + ": cannot read audio"), std::string::npos) << e;

  audio::write_audio(w, {}, 1, 16000);
  e = error_of([&] { embed_audio(c.options()); });
  EXPECT_NE(e.find(w.string() + ": no audio samples"), std::string::npos) << e;

  // Cut in half: libsndfile reads what is there, and the short duration is caught.
  audio::write_audio(w, tone(1.5, 16000, 1), 1, 16000);
  const std::string bytes = fs_util::read_file(w);
  fs_util::write_file_atomic(w, bytes.substr(0, bytes.size() / 2));
  e = error_of([&] { embed_audio(c.options()); });
  EXPECT_NE(e.find(w.string()), std::string::npos) << e;
  EXPECT_NE(e.find("has 45 frames"), std::string::npos) << e;
  EXPECT_FALSE(fs::exists(c.cache() / "audio_index.json"));
}

// Writes PASE+-style features for every track: rows = the track's frame count + delta[track].
void write_pase(const fs::path& dir, const std::map<std::string, int64_t>& delta) {
  const std::map<std::string, int64_t> frames = {
      {"trn/trn_2023_v0_000_main-agent", 30}, {"trn/trn_2023_v0_000_interloctr", 30},
      {"trn/trn_2023_v0_001_main-agent", 45}, {"trn/trn_2023_v0_001_interloctr", 45},
      {"tst/tst_2023_v0_000_main-agent", 41}, {"tst/tst_2023_v0_000_interloctr", 40}};
  int64_t seed = 0;
  for (const auto& [stem, n] : frames) {
    const auto it = delta.find(stem);
    const int64_t rows = n + (it == delta.end() ? 0 : it->second);
    torch::manual_seed(++seed);
    npy::save(dir / (stem + ".npy"), torch::randn({rows, 768}));
  }
}

TEST(EmbedAudio, PaseNpyImportWithTheToleranceRule) {
  AudioCorpus c;
  const fs::path pase = c.dir / "pase";
  write_pase(pase, {{"trn/trn_2023_v0_000_main-agent", 2}, {"trn/trn_2023_v0_001_interloctr", -2}});
  auto o = c.options();
  o.encoder = AudioEncoderSpec::parse("pase-npy:" + pase.string());
  const auto r = embed_audio(o);
  EXPECT_EQ(r.processed, 6);
  EXPECT_EQ(r.dim, 768);
  const AudioFeatureCache cache = AudioFeatureCache::open(c.cache());
  EXPECT_EQ(cache.dim(), 768);
  EXPECT_EQ(cache.encoder(), "pase-npy:" + pase.string());
  // Two rows too many: the extra rows at the end are dropped.
  const torch::Tensor src_long = npy::load(pase / "trn/trn_2023_v0_000_main-agent.npy");
  const torch::Tensor long_f = cache.features("trn", "trn_2023_v0_000", Role::MainAgent);
  ASSERT_EQ(long_f.sizes(), (std::vector<int64_t>{30, 768}));
  EXPECT_TENSOR_NEAR(long_f, src_long.narrow(0, 0, 30).to(torch::kFloat16).to(torch::kFloat32), 0.0);
  // Two rows short: the last row is repeated.
  const torch::Tensor src_short = npy::load(pase / "trn/trn_2023_v0_001_interloctr.npy");
  const torch::Tensor short_f = cache.features("trn", "trn_2023_v0_001", Role::Interlocutor);
  ASSERT_EQ(short_f.sizes(), (std::vector<int64_t>{45, 768}));
  const torch::Tensor last = src_short[42].to(torch::kFloat16).to(torch::kFloat32);
  EXPECT_TENSOR_NEAR(short_f[43], last, 0.0);
  EXPECT_TENSOR_NEAR(short_f[44], last, 0.0);
  // Files straight in DIR (no split folder) are found too; the moved file has the same content,
  // so a re-run skips everything and only records the new source path.
  fs::rename(pase / "tst/tst_2023_v0_000_main-agent.npy", pase / "tst_2023_v0_000_main-agent.npy");
  const auto again = embed_audio(o);
  EXPECT_EQ(again.processed, 0);
  EXPECT_EQ(again.skipped, 6);
  bool found = false;
  const json idx = read_index(c.cache());
  for (const auto& t : idx["tracks"])
    if (t["prefix"] == "tst_2023_v0_000" && t["role"] == "main-agent") {
      EXPECT_EQ(t["source"], (pase / "tst_2023_v0_000_main-agent.npy").string());
      found = true;
    }
  EXPECT_TRUE(found);
  // Changed content is re-imported.
  npy::save(pase / "tst_2023_v0_000_main-agent.npy", torch::zeros({41, 768}));
  EXPECT_EQ(embed_audio(o).processed, 1);
  EXPECT_EQ(AudioFeatureCache::open(c.cache()).features("tst", "tst_2023_v0_000", Role::MainAgent).abs().max().item<float>(), 0.0f);
}

TEST(EmbedAudio, PaseNpyBeyondTheToleranceOrMissingFails) {
  AudioCorpus c;
  const fs::path pase = c.dir / "pase";
  write_pase(pase, {{"trn/trn_2023_v0_001_main-agent", 3}});
  auto o = c.options();
  o.encoder = AudioEncoderSpec::parse("pase-npy:" + pase.string());
  std::string e = error_of([&] { embed_audio(o); });
  EXPECT_NE(e.find("trn_2023_v0_001_main-agent.npy: 48 feature frames"), std::string::npos) << e;
  EXPECT_NE(e.find("has 45 frames"), std::string::npos) << e;
  EXPECT_NE(e.find("trn_2023_v0_001_main-agent.bvh"), std::string::npos) << e;
  EXPECT_THROW(AudioFeatureCache::open(c.cache()), Error);  // incomplete

  fs::remove(pase / "tst/tst_2023_v0_000_interloctr.npy");
  e = error_of([&] { embed_audio(o); });
  EXPECT_NE(e.find("tst_2023_v0_000_interloctr.npy: missing PASE+ features"), std::string::npos) << e;

  o.encoder = AudioEncoderSpec::parse("pase-npy:" + (c.dir / "nowhere").string());
  EXPECT_NE(error_of([&] { embed_audio(o); }).find("no such directory"), std::string::npos);
  EXPECT_NE(error_of([] { AudioEncoderSpec::parse("pase"); }).find("unknown encoder 'pase'"), std::string::npos);
  EXPECT_NE(error_of([] { AudioEncoderSpec::parse("torchscript:"); }).find("needs a path"), std::string::npos);
}

TEST(EmbedAudio, TorchScriptModuleThroughTheCache) {
  AudioCorpus c;
  // 100 fps: mean and mean square of every 160 samples.
  torch::jit::Module m("Stats");
  m.register_parameter("gain", torch::ones({1}), false);
  m.define(R"(
def forward(self, x):
    n = x.size(1) // 160
    f = x[:, : n * 160].reshape(1, n, 160)
    return torch.stack([f.mean(dim=2), (f * f).mean(dim=2)], dim=2) * self.gain
)");
  const fs::path module = c.dir / "stats.pt";
  m.save(module.string());
  auto o = c.options();
  o.encoder = AudioEncoderSpec::parse("torchscript:" + module.string());
  o.torchscript_stack = 3;
  const auto r = embed_audio(o);
  EXPECT_EQ(r.processed, 6);
  EXPECT_EQ(r.dim, 6);
  const AudioFeatureCache cache = AudioFeatureCache::open(c.cache());
  const torch::Tensor f = cache.features("trn", "trn_2023_v0_001", Role::MainAgent);
  ASSERT_EQ(f.sizes(), (std::vector<int64_t>{45, 6}));
  // Mean square of the tone, (0.3 * envelope)^2 / 2 with the envelope in [0.2, 1]: [0.0018, 0.045].
  const torch::Tensor ms = f.index({torch::indexing::Slice(), torch::tensor({1, 3, 5})});
  EXPECT_GT(ms.min().item<float>(), 0.0015f);
  EXPECT_LT(ms.max().item<float>(), 0.05f);
  EXPECT_EQ(read_index(c.cache())["encoder"]["settings"]["module_dim"], 2);
  // A changed module is a new encoder.
  m.define("def unused(self, x):\n    return x\n");
  m.save(module.string());
  EXPECT_EQ(embed_audio(o).processed, 6);
}

// ---- The command line, on the synthetic corpus ----

TEST(EmbedAudioCli, EmbedsResumesAfterAFailureAndSkips) {
  ScratchDir dir;
  const fs::path corpus = dir / "synth", cache = dir / "cache";
  synth::SynthOptions so;  // the `llanim synth` corpus, written in-process (one program start less)
  so.clips = 2;
  so.seconds = 4.0;
  synth::write_corpus(corpus, so);

  // Break a WAV in the middle of the run: NaN in an otherwise valid float WAV.
  const fs::path broken = corpus / "val/interloctr/wav/val_2023_v0_001_interloctr.wav";
  const std::string original = fs_util::read_file(broken);
  auto samples = audio::read_audio(broken).samples;
  samples[5000] = std::nanf("");
  audio::write_audio(broken, samples, 1, 16000, SF_FORMAT_WAV | SF_FORMAT_FLOAT);

  const std::string cmd = "--threads 1 embed-audio --data " + corpus.string() + " --out " + cache.string();
  auto r = testing::run_llanim(cmd);
  EXPECT_EQ(r.status, 1) << r.output;
  EXPECT_NE(r.output.find("llanim: error: " + broken.string() + ": non-finite sample"), std::string::npos) << r.output;
  // A new cache that fails leaves nothing.
  EXPECT_FALSE(fs::exists(cache));

  // Repaired, the whole cache is made; then the WAV breaks again and an update fails: the
  // existing cache keeps an index of its 11 consistent tracks, marked incomplete.
  fs_util::write_file_atomic(broken, original);
  r = testing::run_llanim(cmd);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("processed 12, skipped 0 tracks"), std::string::npos) << r.output;
  audio::write_audio(broken, samples, 1, 16000, SF_FORMAT_WAV | SF_FORMAT_FLOAT);
  r = testing::run_llanim(cmd);
  EXPECT_EQ(r.status, 1) << r.output;
  json idx = read_index(cache);
  EXPECT_FALSE(idx["complete"].get<bool>());
  EXPECT_EQ(idx["tracks"].size(), 11u);
  EXPECT_THROW(AudioFeatureCache::open(cache), Error);

  // Repaired again: the run resumes with the one track left.
  fs_util::write_file_atomic(broken, original);
  r = testing::run_llanim(cmd);
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("processed 1, skipped 11 tracks"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("embed-audio: 1/1 tracks"), std::string::npos) << r.output;  // progress line
  EXPECT_NE(r.output.find("encoder builtin, dim 249"), std::string::npos) << r.output;
  const AudioFeatureCache feats = AudioFeatureCache::open(cache);
  EXPECT_EQ(feats.entries().size(), 12u);
  for (const auto& e : feats.entries()) EXPECT_EQ(e.frames, 120);  // 4 s at 30 fps, BVH or not

  // Synthetic speech is voiced: some vectors of the corpus carry an F0 in the speakers' range.
  int64_t voiced = 0;
  for (const auto& e : feats.entries()) {
    const torch::Tensor v = feats.features(e.split, e.prefix, e.role).reshape({120 * 3, 83});
    const torch::Tensor is_voiced = v.select(1, 82) > 0.85;
    voiced += is_voiced.sum().item<int64_t>();
    const torch::Tensor f0 = v.select(1, 81).masked_select(is_voiced).exp();
    if (f0.numel() > 0) {
      EXPECT_GT(f0.median().item<float>(), 60.0f);
      EXPECT_LT(f0.median().item<float>(), 400.0f);
    }
  }
  EXPECT_GT(voiced, 30);

  r = testing::run_llanim(cmd + " --quiet --encoder wav2vec");
  EXPECT_EQ(r.status, 1);
  EXPECT_NE(r.output.find("llanim: error: config key 'audio.encoder': unknown encoder 'wav2vec'"), std::string::npos) << r.output;
}

TEST(BenchAudio, PrintsTheSpeedAsAMultipleOfRealTime) {
  const auto r = testing::run_llanim("--threads 1 bench audio --seconds 5 --repeats 1");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("x real time  (target 500x"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("249 per frame"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace llanim::data
