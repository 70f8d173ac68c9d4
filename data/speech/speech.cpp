// Forced alignment and recognition with pocketsphinx (see speech.h; docs/speech.md).
#include "data/speech/speech.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <mutex>
#include <set>
#include <sstream>

#include <pocketsphinx.h>
#include <sphinxbase/ckd_alloc.h>
#include <sphinxbase/err.h>
#include <sphinxbase/fsg_model.h>
#include <spdlog/spdlog.h>

#include "core/config/config.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/speech/letter_to_sound.h"
#include "data/speech/text_normalise.h"

namespace llanim::data::speech {

namespace {

using clock_type = std::chrono::steady_clock;

// pocketsphinx's frame rate (-frate 100, the en-us model's): segments are counted in 10 ms frames.
constexpr double kFrameSeconds = 0.01;
// Acoustic scores in segments are logs in the decoder's logmath base, shifted right by 10 bits
// (pocketsphinx's SENSCR_SHIFT; docs/speech.md "Confidence").
constexpr double kScoreShift = 1024.0;
// A skipped word in the diagnostic grammar (probability of the null arc): cheap enough to stay
// within the decoder's beams, dear enough that a word the audio holds is always placed.
constexpr double kSkipProbability = 1e-8;

std::string fmt(const char* f, double v) {
  char buf[64];
  std::snprintf(buf, sizeof buf, f, v);
  return buf;
}

// pocketsphinx and sphinxbase log through one global callback, a message often in several calls
// (a table row by row): joined up to each newline, into the debug log.
void log_to_debug(void*, err_lvl_t, const char* format, ...) {
  static std::mutex mutex;
  static std::string pending;
  char buf[1024];
  va_list ap;
  va_start(ap, format);
  std::vsnprintf(buf, sizeof buf, format, ap);
  va_end(ap);
  const std::lock_guard<std::mutex> lock(mutex);
  pending += buf;
  for (size_t nl; (nl = pending.find('\n')) != std::string::npos;) {
    std::string line = pending.substr(0, nl);
    pending.erase(0, nl + 1);
    while (!line.empty() && (line.back() == '\r' || line.back() == ' ')) line.pop_back();
    if (!line.empty()) spdlog::debug("pocketsphinx: {}", line);
  }
}

void route_logging() {
  static std::once_flag once;
  std::call_once(once, [] {
    // No log file first (the decoder prints its configuration straight to it), then the callback.
    err_set_logfp(nullptr);
    err_set_callback(log_to_debug, nullptr);
  });
}

bool is_filler(const std::string& w) {
  return w.empty() || w[0] == '<' || w[0] == '[' || w[0] == '+' || w == "(NULL)";
}

// "word(2)" (an alternative pronunciation) -> "word".
std::string base_word(const std::string& w) {
  const size_t p = w.find('(');
  return (p != std::string::npos && p > 0 && w.back() == ')') ? w.substr(0, p) : w;
}

std::vector<int16_t> to_pcm16(const std::vector<float>& x) {
  std::vector<int16_t> out(x.size());
  for (size_t i = 0; i < x.size(); ++i)
    out[i] = static_cast<int16_t>(std::lround(std::clamp(x[i], -1.0f, 1.0f) * 32767.0f));
  return out;
}

std::string quoted_list(const std::vector<std::string>& words, size_t max_listed = 12) {
  std::string s;
  for (size_t i = 0; i < words.size() && i < max_listed; ++i) s += (i ? ", '" : "'") + words[i] + "'";
  if (words.size() > max_listed) s += ", ... (" + std::to_string(words.size()) + " in all)";
  return s;
}

// One decoded word: its frames [first, last] and acoustic score.
struct Segment {
  std::string word;  // base word
  int first = 0, last = 0;
  int32_t ascr = 0;
};

}  // namespace

SpeechOptions SpeechOptions::from_config(const config::Config& cfg) {
  SpeechOptions o;
  o.acoustic_model = cfg.get_string("speech.acoustic_model");
  o.dictionary = cfg.get_string("speech.dictionary");
  o.language_model = cfg.get_string("speech.language_model");
  o.phone_language_model = cfg.get_string("speech.phone_language_model");
  o.min_confidence = cfg.get_double("speech.min_confidence");
  o.min_mean_confidence = cfg.get_double("speech.min_mean_confidence");
  o.min_voiced_seconds = cfg.get_double("speech.min_voiced_seconds");
  o.min_judged_seconds = cfg.get_double("speech.min_judged_seconds");
  if (!(o.min_judged_seconds >= 0)) fail_config("speech.min_judged_seconds", "must be >= 0");
  o.silence_probability = cfg.get_double("speech.silence_probability");
  if (!(o.min_confidence >= 0 && o.min_confidence < 1)) fail_config("speech.min_confidence", "must be in [0, 1)");
  if (!(o.min_mean_confidence >= 0 && o.min_mean_confidence < 1))
    fail_config("speech.min_mean_confidence", "must be in [0, 1)");
  if (!(o.min_voiced_seconds >= 0)) fail_config("speech.min_voiced_seconds", "must be >= 0");
  if (!(o.silence_probability > 0 && o.silence_probability <= 1))
    fail_config("speech.silence_probability", "must be in (0, 1]");
  o.resample_quality = audio::parse_resample_quality(cfg.get_string("audio.resample_quality"));
  return o;
}

double SpeechReport::mean_confidence() const {
  if (words.empty()) return 0.0;
  double s = 0;
  for (const auto& w : words) s += w.confidence;
  return s / static_cast<double>(words.size());
}

std::string SpeechReport::summary() const {
  std::string s = std::to_string(words.size()) + " words, mean confidence " + fmt("%.2f", mean_confidence()) +
                  ", letter-to-sound: " + (letter_to_sound_words.empty() ? "none" : quoted_list(letter_to_sound_words)) +
                  ", " + fmt("%.1f", audio_seconds) + " s of audio in " + fmt("%.2f", seconds) + " s";
  return s;
}

double voiced_seconds(const std::vector<float>& x) {
  constexpr int kRate = audio::kEncoderRate, kWin = 480, kHop = 160;
  constexpr int kMinLag = kRate / 400, kMaxLag = kRate / 60;
  const double min_energy = std::pow(10.0, -50.0 / 10.0);  // mean square of -50 dBFS
  int64_t voiced = 0;
  std::vector<double> f(kWin + kMaxLag);
  for (size_t start = 0; start + kWin + kMaxLag <= x.size(); start += kHop) {
    double mean = 0;
    for (size_t i = 0; i < f.size(); ++i) mean += x[start + i];
    mean /= static_cast<double>(f.size());
    for (size_t i = 0; i < f.size(); ++i) f[i] = x[start + i] - mean;
    double e0 = 0;
    for (int i = 0; i < kWin; ++i) e0 += f[i] * f[i];
    if (e0 / kWin < min_energy) continue;
    double best = 0;
    for (int lag = kMinLag; lag <= kMaxLag; ++lag) {
      double c = 0, el = 0;
      for (int i = 0; i < kWin; ++i) {
        c += f[i] * f[i + lag];
        el += f[i + lag] * f[i + lag];
      }
      if (el > 0) best = std::max(best, c / std::sqrt(e0 * el));
    }
    if (best > 0.5) ++voiced;
  }
  return static_cast<double>(voiced) * kHop / kRate;
}

struct SpeechDecoder::Impl {
  SpeechOptions opt;
  ps_decoder_t* ps = nullptr;
  bool lm_loaded = false, phones_loaded = false;
  std::vector<Segment> phone_loop;  // of the utterance being decoded
  std::set<std::string> rule_words;  // words this decoder was given rule pronunciations for

  ~Impl() {
    if (ps) ps_free(ps);
  }

  // Decodes the whole utterance with the named search; false when no hypothesis reaches its end.
  bool decode(const char* search, const std::vector<int16_t>& pcm, std::vector<Segment>& out, bool keep_fillers = false) {
    out.clear();
    if (ps_set_search(ps, search) < 0) throw Error("pocketsphinx: cannot select the search '" + std::string(search) + "'");
    if (ps_start_utt(ps) < 0) throw Error("pocketsphinx: cannot start an utterance");
    const int r = ps_process_raw(ps, pcm.data(), pcm.size(), FALSE, TRUE);
    ps_end_utt(ps);
    if (r < 0) throw Error("pocketsphinx: decoding failed");
    int32 score = 0;
    if (!ps_get_hyp(ps, &score)) return false;
    for (ps_seg_t* seg = ps_seg_iter(ps); seg; seg = ps_seg_next(seg)) {
      const char* w = ps_seg_word(seg);
      if (!w || (!keep_fillers && is_filler(w))) continue;
      Segment s;
      s.word = base_word(w);
      ps_seg_frames(seg, &s.first, &s.last);
      int32 ascr = 0, lscr = 0, lback = 0;
      ps_seg_prob(seg, &ascr, &lscr, &lback);
      s.ascr = ascr;
      out.push_back(s);
    }
    return true;
  }

  // The free phone loop's decoding of the utterance (every phone and silence, in order): what the
  // best sounds of the model make of the audio, whatever the words.
  void decode_phone_loop(const std::vector<int16_t>& pcm) {
    if (!phones_loaded) {
      if (!fs::is_regular_file(opt.phone_language_model))
        fail_config("speech.phone_language_model", "no such file: " + opt.phone_language_model.string() +
                                                       " (Debian package pocketsphinx-en-us)");
      if (ps_set_allphone_file(ps, "llanim_phones", opt.phone_language_model.c_str()) < 0)
        fail_config("speech.phone_language_model", "pocketsphinx cannot read " + opt.phone_language_model.string());
      phones_loaded = true;
    }
    if (!decode("llanim_phones", pcm, phone_loop, /*keep_fillers=*/true)) phone_loop.clear();
  }

  // A word's confidence (docs/speech.md "Confidence"): its acoustic score against the phone loop's
  // over the same frames [first, last], per frame, as a likelihood ratio in (0, 1]; 1 when the
  // word's sounds are as good as the best free sequence of phones.
  double confidence(int32_t ascr, int first, int last) const {
    double loop = 0;
    for (const Segment& p : phone_loop) {
      const int overlap = std::min(last, p.last) - std::max(first, p.first) + 1;
      if (overlap > 0) loop += static_cast<double>(p.ascr) * overlap / (p.last - p.first + 1);
    }
    const double ln_base = std::log(logmath_get_base(ps_get_logmath(ps)));
    const double nats = (static_cast<double>(ascr) - loop) * kScoreShift * ln_base / std::max(last - first + 1, 1);
    return std::clamp(std::exp(nats), 1e-6, 1.0);
  }

  // Gives words missing from the dictionary rule pronunciations; returns those that needed one.
  std::vector<std::string> ensure_pronunciations(const std::vector<std::string>& words) {
    std::vector<std::string> added;
    for (const std::string& w : words) {
      char* found = ps_lookup_word(ps, w.c_str());
      if (found) {
        ckd_free(found);
        if (rule_words.count(w) && std::find(added.begin(), added.end(), w) == added.end()) added.push_back(w);
        continue;
      }
      std::string phones;
      for (const auto& p : letter_to_sound(w)) phones += (phones.empty() ? "" : " ") + p;
      if (ps_add_word(ps, w.c_str(), phones.c_str(), TRUE) < 0)
        throw Error("pocketsphinx: cannot add the word '" + w + "' as /" + phones + "/");
      rule_words.insert(w);
      added.push_back(w);
    }
    return added;
  }

  // The linear grammar of `words` with optional silences (and fillers: the decoder's -fsgusefiller)
  // between and around them; with `skippable`, a dear null arc past each word as well.
  void set_grammar(const char* name, const std::vector<std::string>& words, bool skippable) {
    logmath_t* lmath = ps_get_logmath(ps);
    const int n = static_cast<int>(words.size());
    fsg_model_t* fsg = fsg_model_init(name, lmath, 1.0f, n + 1);
    fsg->start_state = 0;
    fsg->final_state = n;
    for (int i = 0; i < n; ++i) {
      const int wid = fsg_model_word_add(fsg, words[static_cast<size_t>(i)].c_str());
      fsg_model_trans_add(fsg, i, i + 1, 0, wid);
      // Skipping one word, or all the rest at once: the usual mismatch is a transcript longer than
      // the speech, and a path past many words one by one would fall out of the decoder's beam.
      if (skippable) {
        fsg_model_null_trans_add(fsg, i, i + 1, logmath_log(lmath, kSkipProbability));
        if (i + 1 < n) fsg_model_null_trans_add(fsg, i, n, logmath_log(lmath, kSkipProbability));
      }
    }
    fsg_model_add_silence(fsg, "<sil>", -1, static_cast<float32>(opt.silence_probability));
    // Wide beams for this search only (a search reads them when it is built; docs/speech.md): the
    // linear grammar's one path must not be pruned, while recognition and the phone loop keep
    // pocketsphinx's defaults (wide beams there cost several times real time).
    cmd_ln_t* config = ps_get_config(ps);
    const char* beams[] = {"-beam", "-wbeam", "-pbeam"};
    const double wide[] = {1e-80, 1e-60, 1e-80};
    double saved[3];
    for (int k = 0; k < 3; ++k) {
      saved[k] = cmd_ln_float_r(config, beams[k]);
      cmd_ln_set_float_r(config, beams[k], wide[k]);
    }
    const int r = ps_set_fsg(ps, name, fsg);
    for (int k = 0; k < 3; ++k) cmd_ln_set_float_r(config, beams[k], saved[k]);
    fsg_model_free(fsg);  // the search keeps its own reference
    if (r < 0) throw Error("pocketsphinx: cannot build the alignment grammar");
  }
};

namespace {

// The recording's length and voiced sound into `report`; "no speech found" (naming `name`) below
// speech.min_voiced_seconds, before either decoder runs.
void measure_speech(const std::vector<float>& samples, const std::string& name, const SpeechOptions& opt,
                    SpeechReport& report) {
  report.audio_seconds = static_cast<double>(samples.size()) / audio::kEncoderRate;
  report.voiced_seconds = voiced_seconds(samples);
  if (report.voiced_seconds < opt.min_voiced_seconds)
    fail(name, "no speech found (" + fmt("%.2f", report.voiced_seconds) + " s of voiced sound, less than speech.min_voiced_seconds " +
                   fmt("%g", opt.min_voiced_seconds) + ")");
}

}  // namespace

SpeechDecoder::SpeechDecoder(const SpeechOptions& options) : impl_(std::make_unique<Impl>()) {
  route_logging();
  impl_->opt = options;
  if (!fs::is_directory(options.acoustic_model))
    fail_config("speech.acoustic_model", "no such directory: " + options.acoustic_model.string() +
                                             " (Debian package pocketsphinx-en-us)");
  if (!fs::is_regular_file(options.dictionary))
    fail_config("speech.dictionary", "no such file: " + options.dictionary.string() + " (Debian package pocketsphinx-en-us)");
  const std::string hmm = options.acoustic_model.string(), dict = options.dictionary.string();
  // -remove_silence no: pocketsphinx's voice-activity filter would drop frames and shift every
  // later time; -dither with a fixed seed: exact digital silence (zeros) has no log spectrum;
  // -allphone_ci: the phone loop of the confidence over context-independent phones (the triphone
  // loop has two million arcs and decodes at a fraction of real time).
  cmd_ln_t* cfg = cmd_ln_init(nullptr, ps_args(), TRUE, "-hmm", hmm.c_str(), "-dict", dict.c_str(), "-bestpath", "no",
                              "-remove_silence", "no", "-dither", "yes", "-seed", "1", "-allphone_ci", "yes", nullptr);
  if (!cfg) throw Error("pocketsphinx: cannot set up the decoder's configuration");
  impl_->ps = ps_init(cfg);
  cmd_ln_free_r(cfg);  // the decoder holds its own reference
  if (!impl_->ps)
    fail_config("speech.acoustic_model", "pocketsphinx cannot load " + hmm + " with " + dict +
                                             " (run with --log-level debug for its messages)");
}

SpeechDecoder::~SpeechDecoder() = default;

SpeechReport SpeechDecoder::align(const std::vector<float>& samples, const std::string& text, const std::string& name,
                                  const std::string& text_name) {
  const auto t0 = clock_type::now();
  const std::vector<TranscriptToken> tokens = normalise_transcript(text);
  if (tokens.empty()) fail(text_name, "no words to align");
  SpeechReport report;
  measure_speech(samples, name, impl_->opt, report);

  std::vector<std::string> spoken;
  std::vector<size_t> token_of;  // spoken word -> its token
  for (size_t t = 0; t < tokens.size(); ++t)
    for (const auto& w : tokens[t].spoken) {
      spoken.push_back(w);
      token_of.push_back(t);
    }
  report.letter_to_sound_words = impl_->ensure_pronunciations(spoken);
  const std::set<std::string> rules(report.letter_to_sound_words.begin(), report.letter_to_sound_words.end());
  const std::vector<int16_t> pcm = to_pcm16(samples);
  impl_->decode_phone_loop(pcm);

  // Strict pass: every word, in order.
  impl_->set_grammar("llanim_align", spoken, /*skippable=*/false);
  std::vector<Segment> segs;
  const bool reached = impl_->decode("llanim_align", pcm, segs) && segs.size() == spoken.size();

  std::vector<bool> placed(tokens.size(), true);
  std::vector<TimedWord> out(tokens.size());
  std::vector<int64_t> frames(tokens.size(), 0);
  std::vector<double> log_conf(tokens.size(), 0.0), token_confidence(tokens.size(), 0.0);
  if (reached) {
    for (size_t i = 0; i < spoken.size(); ++i) {
      TimedWord& w = out[token_of[i]];
      const Segment& s = segs[i];
      if (frames[token_of[i]] == 0) w.start = s.first * kFrameSeconds;
      w.end = (s.last + 1) * kFrameSeconds;
      frames[token_of[i]] += s.last - s.first + 1;
      // A token of several words (a number): the frame-weighted geometric mean of theirs.
      log_conf[token_of[i]] += std::log(impl_->confidence(s.ascr, s.first, s.last)) * (s.last - s.first + 1);
      if (rules.count(spoken[i])) w.letter_to_sound = true;
    }
    for (size_t t = 0; t < tokens.size(); ++t) {
      out[t].text = tokens[t].text;
      token_confidence[t] = std::exp(log_conf[t] / static_cast<double>(std::max<int64_t>(frames[t], 1)));
      out[t].confidence = token_confidence[t];
      // A short word's score is erratic even when it is right (docs/speech.md "Confidence"): it is
      // judged only through the transcript's mean.
      if (out[t].confidence < impl_->opt.min_confidence &&
          static_cast<double>(frames[t]) * kFrameSeconds >= impl_->opt.min_judged_seconds)
        placed[t] = false;
    }
    // The whole transcript: the frame-weighted mean confidence. Short words score erratically, so
    // one word's low score says little; a transcript of other words scores low almost throughout.
    double weighted = 0, total = 0;
    for (size_t t = 0; t < tokens.size(); ++t) {
      weighted += out[t].confidence * static_cast<double>(frames[t]);
      total += static_cast<double>(frames[t]);
    }
    report.frame_mean_confidence = total > 0 ? weighted / total : 0.0;
    if (report.frame_mean_confidence < impl_->opt.min_mean_confidence)
      for (size_t t = 0; t < tokens.size(); ++t)
        if (out[t].confidence < impl_->opt.min_mean_confidence) placed[t] = false;
  } else {
    // Diagnostic pass: each word may be skipped at a price; the words it skips (or places badly)
    // are the ones the audio does not hold.
    impl_->set_grammar("llanim_align_skip", spoken, /*skippable=*/true);
    std::vector<int> found(tokens.size(), 0), needed(tokens.size(), 0);
    for (size_t i = 0; i < spoken.size(); ++i) ++needed[token_of[i]];
    if (impl_->decode("llanim_align_skip", pcm, segs)) {
      size_t next = 0;  // the decoded words are a subsequence of the transcript's
      for (const Segment& s : segs) {
        while (next < spoken.size() && spoken[next] != s.word) ++next;
        if (next == spoken.size()) break;
        if (impl_->confidence(s.ascr, s.first, s.last) >= impl_->opt.min_confidence) ++found[token_of[next]];
        ++next;
      }
    }
    // A token is placed only when all its words are.
    for (size_t t = 0; t < tokens.size(); ++t) placed[t] = found[t] == needed[t];
    if (std::all_of(placed.begin(), placed.end(), [](bool b) { return b; }))
      std::fill(placed.begin(), placed.end(), false);  // cannot tell which: the strict pass failed
  }
  for (size_t t = 0; t < tokens.size() && reached; ++t)
    spdlog::debug("align: {:.3f} {:.3f} {} confidence {:.3f}", out[t].start, out[t].end, out[t].text, out[t].confidence);
  std::vector<std::string> missing;
  for (size_t t = 0; t < tokens.size(); ++t)
    if (!placed[t]) missing.push_back(tokens[t].text);
  if (!missing.empty()) {
    std::string why = reached ? "confidence below speech.min_confidence " + fmt("%g", impl_->opt.min_confidence) +
                                    " or, with the transcript's mean " + fmt("%.3f", report.frame_mean_confidence) +
                                    " below speech.min_mean_confidence " + fmt("%g", impl_->opt.min_mean_confidence) +
                                    ", below that"
                              : "the decoder cannot reach the transcript's end: these words are not in the audio";
    fail(name, "does not match the transcript " + text_name + ": could not place " + std::to_string(missing.size()) + " of " +
                   std::to_string(tokens.size()) + " words: " + quoted_list(missing) + " (" + why + ")");
  }
  report.words = std::move(out);
  report.seconds = std::chrono::duration<double>(clock_type::now() - t0).count();
  return report;
}

SpeechReport SpeechDecoder::recognise(const std::vector<float>& samples, const std::string& name) {
  const auto t0 = clock_type::now();
  SpeechReport report;
  measure_speech(samples, name, impl_->opt, report);
  if (!impl_->lm_loaded) {
    if (!fs::is_regular_file(impl_->opt.language_model))
      fail_config("speech.language_model", "no such file: " + impl_->opt.language_model.string() +
                                               " (Debian package pocketsphinx-en-us)");
    if (ps_set_lm_file(impl_->ps, "llanim_lm", impl_->opt.language_model.c_str()) < 0)
      fail_config("speech.language_model", "pocketsphinx cannot read " + impl_->opt.language_model.string());
    impl_->lm_loaded = true;
  }
  std::vector<Segment> segs;
  const std::vector<int16_t> pcm = to_pcm16(samples);
  impl_->decode_phone_loop(pcm);
  impl_->decode("llanim_lm", pcm, segs);
  for (const Segment& s : segs) {
    TimedWord w;
    w.text = s.word;
    w.start = s.first * kFrameSeconds;
    w.end = (s.last + 1) * kFrameSeconds;
    w.confidence = impl_->confidence(s.ascr, s.first, s.last);
    report.words.push_back(w);
  }
  if (report.words.empty()) fail(name, "no words recognised in the speech");
  report.seconds = std::chrono::duration<double>(clock_type::now() - t0).count();
  return report;
}

SpeechReport align_wav(const fs::path& wav, const std::string& text, const std::string& text_name,
                       const SpeechOptions& options) {
  const audio::Audio a = audio::read_audio_16k(wav, options.resample_quality);
  SpeechDecoder decoder(options);
  return decoder.align(a.samples, text, wav.string(), text_name);
}

SpeechReport transcribe_wav(const fs::path& wav, const SpeechOptions& options) {
  const audio::Audio a = audio::read_audio_16k(wav, options.resample_quality);
  SpeechDecoder decoder(options);
  return decoder.recognise(a.samples, wav.string());
}

SpeechReport word_timings(const WordTimingRequest& req, const SpeechOptions& options) {
  if (req.wav.empty()) throw Error("speech: no recording (--wav FILE)");
  if (req.has_text && !req.text_file.empty()) throw Error("speech: give the words with --text or --text-file, not both");
  std::string text;
  std::string text_name = "--text";
  if (!req.text_file.empty()) {
    text = fs_util::read_file(req.text_file);
    text_name = req.text_file.string();
  } else {
    text = req.text;
  }
  const SpeechReport r = req.aligned() ? align_wav(req.wav, text, text_name, options) : transcribe_wav(req.wav, options);
  if (!req.out.empty()) write_words_tsv(req.out, r.words);
  return r;
}

void write_words_tsv(const fs::path& path, const std::vector<TimedWord>& words) {
  std::ostringstream os;
  for (const auto& w : words) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3f\t%.3f\t", w.start, w.end);
    os << buf << w.text << '\n';
  }
  fs_util::write_file_atomic(path, os.str());
}

std::vector<Word> transcript_words(const std::vector<TimedWord>& words) {
  std::vector<Word> out;
  out.reserve(words.size());
  for (const auto& w : words) out.push_back({w.start, w.end, w.text});
  return out;
}

}  // namespace llanim::data::speech
