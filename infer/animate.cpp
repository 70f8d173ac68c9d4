// `llanim animate`: features of a user's recording computed as the run's were, then the run's
// model (see animate.h).
#include "infer/animate.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <optional>

#include <spdlog/spdlog.h>

#include "core/audio/audio_io.h"
#include "core/audio/builtin_encoder.h"
#include "core/audio/frames.h"
#include "core/audio/torchscript_encoder.h"
#include "core/config/config.h"
#include "core/llm/llama.h"
#include "core/llm/text_embedder.h"
#include "core/llm/tokenizer.h"
#include "core/model/model_config.h"
#include "core/motion/bvh.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/npy.h"
#include "core/util/system_info.h"
#include "data/audio_cache.h"
#include "data/genea.h"
#include "data/motion_cache.h"
#include "data/text_cache.h"
#include "data/speech/speech.h"
#include "data/word_transcript.h"
#include "infer/generator.h"
#include "train/stream_iterator.h"
#include "train/training_data.h"

namespace llanim::infer {

// The run's data sources and the per-speaker track are the training module's formats.
using train::DataSources;
using train::frame_word_index;
using train::load_run_standardisation;
using train::locate_run_caches;
using train::SpeakerTrack;

namespace {

using clock_type = std::chrono::steady_clock;

double since(clock_type::time_point t) { return std::chrono::duration<double>(clock_type::now() - t).count(); }

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// Speaker ids (metadata.csv's) seen in training, with their frame counts (both roles of the trn split).
struct SpeakerTable {
  std::map<int64_t, int64_t> frames;
  std::string source;
  std::string valid() const {
    std::string s;
    for (const auto& [id, n] : frames) s += (s.empty() ? "" : ", ") + std::to_string(id);
    return s;
  }
  // The most frequent id other than `not_this` (any when there is no other).
  int64_t most_used(std::optional<int64_t> not_this = std::nullopt) const {
    int64_t best = -1, best_n = -1;
    for (const auto& [id, n] : frames)
      if ((!not_this || id != *not_this) && n > best_n) best = id, best_n = n;
    return best >= 0 ? best : (not_this ? *not_this : 0);
  }
  int64_t pick(std::optional<int64_t> requested, std::optional<int64_t> not_this, const char* option) const {
    if (!requested) return most_used(not_this);
    if (!frames.count(*requested))
      throw Error(std::string(option) + " " + std::to_string(*requested) + ": the run never saw this speaker in training (" +
                  source + "); valid ids: " + valid());
    return *requested;
  }
};

SpeakerTable training_speakers(const DataSources& sources, int64_t n_speakers) {
  SpeakerTable t;
  try {
    const auto cache = data::MotionCache::open(sources.motion_cache);
    for (const auto& e : cache.entries())
      if (e.split == data::kTrainSplit && e.has_motion() && e.speaker_id >= 0) t.frames[e.speaker_id] += e.frames;
    t.source = "motion cache " + sources.motion_cache.string();
  } catch (const Error& e) {
    spdlog::warn("animate: cannot read the run's motion cache ({}); any speaker id below {} is accepted", e.what(),
                 n_speakers);
  }
  if (t.frames.empty()) {
    for (int64_t i = 0; i < n_speakers; ++i) t.frames[i + sources.speaker_id_offset] = 0;
    t.source = "model.n_speakers = " + std::to_string(n_speakers);
  }
  return t;
}

// The last word's end must lie within the recording.
void check_covers(const fs::path& wav, double wav_seconds, const fs::path& transcript,
                  const std::vector<data::Word>& words, double tolerance) {
  double end = 0.0;
  const data::Word* last = nullptr;
  for (const auto& w : words)
    if (w.end >= end) end = w.end, last = &w;
  if (last && end > wav_seconds + tolerance)
    fail(wav, "lasts " + fmt("%.3f", wav_seconds) + " s, shorter than its transcript " + transcript.string() +
                  ", whose last word ('" + last->text + "') ends at " + fmt("%.3f", end) + " s");
}

// Samples of exactly N frames at 16 kHz: cut, or padded with silence.
std::vector<float> fit_samples(std::vector<float> x, int64_t frames, double fps) {
  x.resize(static_cast<size_t>(audio::frame_start_sample(frames, audio::BuiltinEncoder::kRate, fps)), 0.0f);
  return x;
}

// The audio encoder of the run's audio cache, rebuilt from the run's config.
class RunAudioEncoder {
 public:
  RunAudioEncoder(const config::Config& cfg, const fs::path& cache_dir, double fps) {
    const auto cache = data::AudioFeatureCache::open(cache_dir);
    const fs::path index = cache.index_path();
    spec_text_ = cache.encoder();
    options_ = data::EmbedAudioOptions::from_config(cfg);
    options_.encoder = data::AudioEncoderSpec::parse(spec_text_);
    options_.fps = fps;
    dim_ = cache.dim();
    if (options_.encoder.kind == data::AudioEncoderSpec::Kind::PaseNpy) return;
    if (options_.encoder.kind == data::AudioEncoderSpec::Kind::TorchScript && !fs::exists(options_.encoder.path))
      fail(options_.encoder.path, "the run's TorchScript audio encoder (recorded in " + index.string() + ") is missing");
    if (data::audio_encoder_hash(options_) != cache.encoder_hash())
      fail(index, "the run's audio features were computed with other encoder settings (" + cache.encoder_settings() +
                      ") than its config gives; animate would compute different features (fix the run's config.yaml "
                      "audio section or pass --set audio.*)");
    if (options_.encoder.kind == data::AudioEncoderSpec::Kind::Builtin)
      builtin_.emplace(options_.builtin, fps);
    else
      script_.emplace(options_.encoder.path, options_.torchscript_stack, fps);
  }

  bool imported() const { return options_.encoder.kind == data::AudioEncoderSpec::Kind::PaseNpy; }
  const std::string& spec() const { return spec_text_; }
  int64_t tolerance() const { return options_.frame_tolerance; }
  audio::ResampleQuality quality() const { return options_.resample_quality; }

  // samples: exactly N frames' worth at 16 kHz -> (N, D) float16 (the cache's precision).
  torch::Tensor encode(const std::vector<float>& samples, int64_t frames, const std::string& name) const {
    const torch::Tensor f = builtin_ ? builtin_->encode_tensor(samples, frames) : script_->encode(samples, frames, name);
    const torch::Tensor half = f.contiguous().to(torch::kFloat16);
    if (!torch::isfinite(half).all().item<bool>()) fail(name, "audio features are NaN/Inf");
    return half;
  }

  torch::Tensor imported_features(const fs::path& npy_file, int64_t frames, const std::string& reference) const {
    torch::Tensor raw = npy::load(npy_file);
    if (!raw.is_floating_point() || raw.dim() != 2) fail(npy_file, "expected a 2-D floating-point array (frames, D)");
    if (raw.size(1) == 0) fail(npy_file, "0 features per frame (expected (frames, D) with D > 0)");
    if (dim_ > 0 && raw.size(1) != dim_)
      fail(npy_file, std::to_string(raw.size(1)) + " features per frame, the run's audio cache has " + std::to_string(dim_));
    return audio::fit_frame_count(raw.to(torch::kFloat32), frames, options_.frame_tolerance, npy_file, reference)
        .to(torch::kFloat16);
  }

 private:
  std::string spec_text_;
  data::EmbedAudioOptions options_;
  int64_t dim_ = 0;
  std::optional<audio::BuiltinEncoder> builtin_;
  std::optional<audio::TorchScriptEncoder> script_;
};

// The recording's inputs, all checked before the expensive work: transcripts, WAV lengths, the
// frame count.
struct Recording {
  std::vector<data::Word> words, interlocutor_words;
  int64_t frames = 0;
  std::string words_source;                    // the transcript's path, or what gave the words
  std::vector<data::speech::TimedWord> timed;  // aligned or recognised words (none with --transcript)
  std::string speech_summary;
};

Recording read_recording(const AnimateRequest& req, const config::Config& cfg, double fps) {
  data::TranscriptCheck tcheck;
  tcheck.max_overlap = cfg.get_double("animate.max_overlap");
  const double end_tolerance = cfg.get_double("animate.end_tolerance");
  Recording r;
  if (!req.transcript.empty()) {
    r.words = data::read_word_transcript(req.transcript, tcheck);
    r.words_source = req.transcript.string();
  } else {
    // No timed transcript: the words aligned to --text / --text-file, or recognised (docs/speech.md).
    data::speech::WordTimingRequest sreq;
    sreq.wav = req.wav;
    sreq.text = req.text;
    sreq.has_text = req.has_text;
    sreq.text_file = req.text_file;
    const auto sr = data::speech::word_timings(sreq, data::speech::SpeechOptions::from_config(cfg));
    r.timed = sr.words;
    r.words = data::speech::transcript_words(sr.words);
    r.speech_summary = sr.summary();
    r.words_source = sreq.aligned() ? "the words aligned to " + (req.text_file.empty() ? std::string("--text") : req.text_file.string())
                                    : "the recognised words";
  }
  if (!req.interlocutor_transcript.empty())
    r.interlocutor_words = data::read_word_transcript(req.interlocutor_transcript, tcheck);
  const audio::AudioInfo main_info = audio::read_audio_info(req.wav);
  r.frames = audio::frames_for_duration(main_info.frames, main_info.sample_rate, fps);
  if (r.frames < 1) fail(req.wav, "too short: no motion frame at " + fmt("%g", fps) + " fps");
  check_covers(req.wav, main_info.seconds(), r.words_source, r.words, end_tolerance);
  if (!req.interlocutor_wav.empty()) {
    const audio::AudioInfo ii = audio::read_audio_info(req.interlocutor_wav);
    if (!r.interlocutor_words.empty())
      check_covers(req.interlocutor_wav, ii.seconds(), req.interlocutor_transcript, r.interlocutor_words, end_tolerance);
  }
  return r;
}

// Audio features of both speakers, encoded as the run's audio cache was (or imported files).
void add_audio_features(const AnimateRequest& req, const config::Config& cfg, const DataSources& sources, double fps,
                        GenerationClip& clip) {
  const int64_t N = clip.frames;
  const RunAudioEncoder enc(cfg, sources.audio_cache, fps);
  const std::string reference = "the recording (" + req.wav.string() + ", " + std::to_string(N) + " frames)";
  if (enc.imported() && req.audio_features.empty())
    throw Error(req.run_dir.string() + ": the run was trained on imported audio features (" + enc.spec() +
                "); give --audio-features FILE.npy ((frames, D), e.g. PASE+ from scripts/extract_pase_plus.py)");
  if (!req.audio_features.empty()) {
    clip.main.audio = enc.imported_features(req.audio_features, N, reference);
  } else {
    const auto a = audio::read_audio_16k(req.wav, enc.quality());
    clip.main.audio = enc.encode(fit_samples(a.samples, N, fps), N, req.wav.string());
  }
  if (!req.interlocutor_audio_features.empty()) {
    clip.interlocutor.audio = enc.imported_features(req.interlocutor_audio_features, N, reference);
  } else if (enc.imported()) {
    throw Error(req.run_dir.string() + ": the run was trained on imported audio features (" + enc.spec() +
                "); the interlocutor needs --interlocutor-audio-features FILE.npy as well (of silence, "
                "when there is no interlocutor)");
  } else {
    std::vector<float> samples;
    if (!req.interlocutor_wav.empty()) samples = audio::read_audio_16k(req.interlocutor_wav, enc.quality()).samples;
    const std::string name = req.interlocutor_wav.empty() ? "silence" : req.interlocutor_wav.string();
    clip.interlocutor.audio = enc.encode(fit_samples(std::move(samples), N, fps), N, name);
  }
}

// The run's text model and tokenizer as its text cache recorded them (--model / --tokenizer when
// they moved), checked to be the ones the features were made with.
llm::TextEmbedder run_text_embedder(const AnimateRequest& req, const config::Config& cfg, const fs::path& text_cache) {
  const auto cache = data::TextFeatureCache::open(text_cache);
  const auto& rec = cache.provenance();
  const fs::path& index_path = cache.index_path();
  const fs::path model_path = !req.model.empty() ? req.model : rec.model;
  if (model_path.empty() || !fs::exists(model_path))
    fail(model_path.empty() ? index_path : model_path,
         "the run's text model is not there (recorded in " + index_path.string() + "); give --model PATH");
  fs::path tok_path = !req.tokenizer.empty() ? req.tokenizer : rec.tokenizer;
  if (!req.model.empty() && req.tokenizer.empty()) {
    const fs::path beside = llm::default_tokenizer_for(req.model);
    if (!beside.empty()) tok_path = beside;
  }
  if (tok_path.empty() || !fs::exists(tok_path))
    fail(tok_path.empty() ? index_path : tok_path, "the run's tokenizer is not there; give --tokenizer PATH");
  const auto model = llm::LlamaModel::open(model_path, llm::LlamaOptions::from_config(cfg));
  if (model->checkpoint().fingerprint() != rec.model_fingerprint)
    fail(model_path, "is not the model the run's text features were made with (fingerprint " +
                         model->checkpoint().fingerprint() + ", the run's " + rec.model_fingerprint + ", " +
                         index_path.string() + ")");
  llm::Tokenizer tokenizer = llm::Tokenizer::load(tok_path);
  if (tokenizer.hash() != rec.tokenizer_hash)
    fail(tok_path, "is not the tokenizer the run's text features were made with (" + index_path.string() + ")");
  llm::TextEmbedOptions topt = llm::TextEmbedOptions::from_config(cfg);
  topt.layer = rec.layer.value_or(topt.layer);
  topt.window = rec.window.value_or(topt.window);
  topt.window_overlap = rec.window_overlap.value_or(topt.window_overlap);
  topt.strip_punctuation = rec.strip_punctuation.value_or(topt.strip_punctuation);
  llm::TextEmbedder embedder(model, std::move(tokenizer), topt);
  if (!rec.key.empty() && embedder.key() != rec.key)
    fail(index_path, "the text feature settings of the run's cache do not match the model (key " + embedder.key() + ")");
  return embedder;
}

// Says what the text model's pass will cost before it runs: products at a measured fraction of
// this machine's matrix peak, plus reading the weights once (layer by layer for models above
// llm.resident_mb).
void announce_text_cost(const llm::TextEmbedder& embedder, int64_t tokens, const std::function<void(const std::string&)>& say) {
  const llm::LlamaModel& model = embedder.model();
  const auto& lc = model.config();
  const std::string model_path = model.checkpoint().path().string();
  const double flops = lc.flops_per_token(std::min<int64_t>(tokens, embedder.window())) * static_cast<double>(tokens);
  const double bytes = static_cast<double>(model.checkpoint().stored_bytes());
  if (flops > 1e10) {
    const double peak = sysinfo::measure_matmul_gflops(512, 1024, 1024);
    // Reading and converting bf16 weights ran at about 0.15 GB/s here (`llanim bench llm`: 2.7 s per
    // 0.4 GB layer, page-fault bound).
    const double est = flops / (0.6 * peak * 1e9) + bytes / 0.15e9;
    say("animate: text model " + model_path + " (" + lc.describe() + ", " + fmt("%.1f", bytes / 1e9) + " GB): " +
        std::to_string(tokens) + " tokens, " + fmt("%.1f", flops / 1e12) + " TFLOP; estimate about " + fmt("%.0f", est) +
        " s on this machine (" + fmt("%.0f", peak) + " GFLOP/s measured peak at 60%, plus reading the weights at "
        "~0.15 GB/s)");
  } else {
    say("animate: text model " + model_path + " (" + lc.describe() + "): " + std::to_string(tokens) + " tokens, " +
        fmt("%.2f", flops / 1e9) + " GFLOP: well under a second");
  }
}

// Text features of both transcripts with the run's LLM, expanded to the clip's frames as in training.
void add_text_features(const AnimateRequest& req, const config::Config& cfg, const DataSources& sources, double fps,
                       const Recording& rec, GenerationClip& clip, AnimateReport& report,
                       const std::function<void(const std::string&)>& say) {
  const llm::TextEmbedder embedder = run_text_embedder(req, cfg, sources.text_cache);
  auto texts = [](const std::vector<data::Word>& ws) {
    std::vector<std::string> t;
    for (const auto& w : ws) t.push_back(w.text);
    return t;
  };
  std::vector<llm::WordAlignment> aligned;
  const std::string& strip = embedder.options().strip_punctuation;
  const auto words = data::strip_word_characters(rec.words, strip);
  const auto inter_words = data::strip_word_characters(rec.interlocutor_words, strip);
  aligned.push_back(llm::align_words(embedder.tokenizer(), texts(words)));
  if (!inter_words.empty()) aligned.push_back(llm::align_words(embedder.tokenizer(), texts(inter_words)));
  int64_t tokens = 0;
  for (const auto& a : aligned) tokens += static_cast<int64_t>(a.ids.size()) + 1;
  report.tokens = tokens;
  announce_text_cost(embedder, tokens, say);
  const auto states = embedder.word_states(aligned);
  auto track_text = [&](SpeakerTrack& t, const std::vector<data::Word>& ws, const torch::Tensor* emb) {
    std::vector<double> starts, ends;
    for (const auto& w : ws) {
      starts.push_back(w.start);
      ends.push_back(w.end);
    }
    t.text_words = emb ? emb->to(torch::kFloat16) : torch::zeros({0, embedder.dim()}, torch::kFloat16);
    t.frame_word = frame_word_index(starts, ends, clip.frames, fps);
  };
  track_text(clip.main, words, &states[0]);
  track_text(clip.interlocutor, inter_words, inter_words.empty() ? nullptr : &states[1]);
}

}  // namespace

fs::path words_file_for(const fs::path& bvh) { return bvh.parent_path() / (bvh.stem().string() + ".words.tsv"); }

std::string AnimateReport::summary() const {
  char buf[320];
  std::snprintf(buf, sizeof buf,
                "%lld frames (%.1f s), %lld + %lld words, speaker %lld (interlocutor %lld), %lld model calls; "
                "audio %.2f s, text %.2f s, model %.2f s, total %.2f s",
                static_cast<long long>(frames), static_cast<double>(frames) / 30.0, static_cast<long long>(words),
                static_cast<long long>(interlocutor_words), static_cast<long long>(speaker),
                static_cast<long long>(interlocutor_speaker), static_cast<long long>(model_calls), seconds_audio,
                seconds_text, seconds_model, seconds);
  std::string s = buf;
  if (!words_file.empty()) s += "; words " + words_from + " (" + speech_summary + ") -> " + words_file.string();
  return s;
}

AnimateReport animate(const AnimateRequest& req, const std::function<void(const std::string&)>& info) {
  const auto t_start = clock_type::now();
  const auto say = [&](const std::string& s) {
    if (info) info(s);
  };
  if (req.out.empty()) throw Error("animate: no output file (--out FILE.bvh)");
  if (req.wav.empty()) throw Error("animate: the main speaker needs --wav");
  if (int(!req.transcript.empty()) + int(req.has_text) + int(!req.text_file.empty()) > 1)
    throw Error("animate: give the words once: --transcript, --text or --text-file");
  if (!req.interlocutor_transcript.empty() && req.interlocutor_wav.empty() && req.interlocutor_audio_features.empty())
    throw Error("animate: --interlocutor-transcript needs --interlocutor-wav (the interlocutor's speech)");

  // 1. The run (model, skeleton; an error here names the run directory) and its config.
  const GestureGenerator gen(req.run_dir, req.checkpoint, req.overrides);
  const config::Config& cfg = gen.config();
  say(gen.precision_reason());
  const model::ModelConfig& mcfg = gen.model_config();
  const double fps = gen.fps();
  DataSources sources = DataSources::from_config(cfg, mcfg.uses_audio(), mcfg.uses_text());
  locate_run_caches(sources, req.run_dir, /*need_motion=*/false);
  load_run_standardisation(sources, cfg, req.run_dir);

  // 2. Inputs and speakers, checked before the expensive work.
  const Recording rec = read_recording(req, cfg, fps);
  const SpeakerTable speakers = training_speakers(sources, mcfg.n_speakers);
  AnimateReport report;
  report.frames = rec.frames;
  report.words = static_cast<int64_t>(rec.words.size());
  report.interlocutor_words = static_cast<int64_t>(rec.interlocutor_words.size());
  report.speaker = speakers.pick(req.speaker, std::nullopt, "--speaker");
  report.interlocutor_speaker = speakers.pick(req.interlocutor_speaker, report.speaker, "--interlocutor-speaker");
  if (sources.interlocutor_main_speaker && report.interlocutor_speaker != report.speaker) {
    say("the run was trained with data.interlocutor_speaker: main: the interlocutor takes the main agent's speaker " +
        std::to_string(report.speaker) + ", not " + std::to_string(report.interlocutor_speaker));
    report.interlocutor_speaker = report.speaker;
  }

  GenerationClip clip;
  clip.prefix = req.out.stem().string();
  clip.frames = rec.frames;
  // The model's embedding index of a metadata id (docs/data.md "Speaker ids").
  clip.main.speaker = report.speaker - sources.speaker_id_offset;
  clip.interlocutor.speaker = report.interlocutor_speaker - sources.speaker_id_offset;

  // 3. Audio features, as the run's audio cache computed them.
  if (mcfg.uses_audio()) {
    const auto t0 = clock_type::now();
    add_audio_features(req, cfg, sources, fps, clip);
    report.seconds_audio = since(t0);
  }
  // 4. Text features with the run's LLM.
  if (mcfg.uses_text()) {
    const auto t0 = clock_type::now();
    add_text_features(req, cfg, sources, fps, rec, clip, report, say);
    report.seconds_text = since(t0);
  }

  // 5. The model, as `llanim generate` runs it; the BVH with the run's skeleton header.
  const auto t0 = clock_type::now();
  gen.check(clip, req.wav.string(), rec.words_source);
  prepare_track(clip.main, sources);   // look-ahead and standardisation, as in training
  prepare_track(clip.interlocutor, sources);
  const auto motions = gen.run({&clip}, &report.model_calls);
  report.seconds_model = since(t0);
  if (req.out.has_parent_path()) fs::create_directories(req.out.parent_path());
  motion::write_bvh(req.out, motions.front());
  if (req.transcript.empty()) {
    // What was aligned or recognised, beside the BVH, so that the words the motion was made from
    // can be checked and reused (--transcript).
    report.words_file = words_file_for(req.out);
    data::speech::write_words_tsv(report.words_file, rec.timed);
    report.words_from = req.has_text || !req.text_file.empty() ? "aligned" : "recognised";
    report.speech_summary = rec.speech_summary;
  }
  report.seconds = since(t_start);
  return report;
}

}  // namespace llanim::infer
