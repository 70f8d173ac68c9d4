// Word timings from a recording (docs/speech.md), with Debian's pocketsphinx (CMU Sphinx, the
// en-us continuous acoustic model, cmudict and the en-us trigram LM):
//   - forced alignment: a known transcript, as a linear grammar of its words in order with optional
//     silences and fillers between them, decoded over the audio (align);
//   - recognition: the n-gram LM and the dictionary, no transcript (recognise).
// Words missing from the dictionary get pronunciations from our letter-to-sound rules
// (letter_to_sound.h), and the report lists them. Every word gets a confidence: its acoustic
// likelihood against that of a free phone loop over the same 10 ms frames, per frame (1 = as good
// as the best free sequence of phones; docs/speech.md "Confidence"). A transcript that does not
// match the speech (a word below speech.min_confidence, a frame-weighted mean below
// speech.min_mean_confidence, or a grammar whose end the decoder cannot reach) is an error naming
// the words that could not be placed; audio without speech (too little voiced sound) is an error
// saying so.
#pragma once

#include <filesystem>
#include <memory>
#include <string>
#include <vector>

#include "core/audio/audio_io.h"
#include "data/tsv.h"

namespace llanim::config {
class Config;
}

namespace llanim::data::speech {

namespace fs = std::filesystem;

// The `speech:` section of the config.
struct SpeechOptions {
  fs::path acoustic_model = "/usr/share/pocketsphinx/model/en-us/en-us";
  fs::path dictionary = "/usr/share/pocketsphinx/model/en-us/cmudict-en-us.dict";
  fs::path language_model = "/usr/share/pocketsphinx/model/en-us/en-us.lm.bin";
  fs::path phone_language_model = "/usr/share/pocketsphinx/model/en-us/en-us-phone.lm.bin";  // the confidence's phone loop
  double min_confidence = 0.001;      // an aligned word below it was not found in the audio
  double min_mean_confidence = 0.1;   // a transcript whose frame-weighted mean is below it does not match
  double min_judged_seconds = 0.2;    // words shorter than this are not judged alone (only in the mean)
  double min_voiced_seconds = 0.3;    // less voiced sound than this is "no speech"
  double silence_probability = 0.1;   // of a silence between two words of the alignment grammar
  audio::ResampleQuality resample_quality = audio::ResampleQuality::SincMedium;  // audio.resample_quality
  static SpeechOptions from_config(const config::Config& cfg);
};

struct TimedWord {
  std::string text;          // as typed (alignment) or the dictionary word (recognition)
  double start = 0, end = 0; // seconds
  double confidence = 0;     // (0, 1]
  bool letter_to_sound = false;  // a pronunciation from the rules, not the dictionary
};

struct SpeechReport {
  std::vector<TimedWord> words;
  std::vector<std::string> letter_to_sound_words;  // the distinct spoken words given rule pronunciations
  double frame_mean_confidence = 0;  // alignment: the words' confidences weighted by their frames
  double audio_seconds = 0, voiced_seconds = 0, seconds = 0;  // seconds: wall time of the decoding
  double mean_confidence() const;
  std::string summary() const;  // "N words, mean confidence C, letter-to-sound: ..., A s audio in S s"
};

// The voiced seconds of 16 kHz audio: 30 ms frames (10 ms hop) louder than -50 dBFS whose
// normalised autocorrelation peaks above 0.5 at a pitch of 60-400 Hz. White or pink noise and
// silence have (almost) none; speech has voiced vowels every syllable.
// samples: (n) at 16 kHz in [-1, 1].
double voiced_seconds(const std::vector<float>& samples);

// One loaded decoder (acoustic model and dictionary: about a second to load), for many utterances.
class SpeechDecoder {
 public:
  explicit SpeechDecoder(const SpeechOptions& options);
  ~SpeechDecoder();
  SpeechDecoder(const SpeechDecoder&) = delete;
  SpeechDecoder& operator=(const SpeechDecoder&) = delete;

  // samples: (n) 16 kHz mono in [-1, 1]; `name` (the WAV) and `text_name` (the text's source) are
  // used in errors. Every typed token (text_normalise.h) gets one TimedWord.
  SpeechReport align(const std::vector<float>& samples, const std::string& text, const std::string& name,
                     const std::string& text_name);
  // The recognised words, fillers and silences dropped; an error when none is found.
  SpeechReport recognise(const std::vector<float>& samples, const std::string& name);

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Reads `wav` (any format audio::read_audio reads, resampled to 16 kHz) and aligns / recognises.
SpeechReport align_wav(const fs::path& wav, const std::string& text, const std::string& text_name,
                       const SpeechOptions& options);
SpeechReport transcribe_wav(const fs::path& wav, const SpeechOptions& options);

// `llanim align` / `llanim transcribe` / animate's own timings: the words of `wav` aligned to
// `text` (or the text of `text_file`), or recognised when neither is given, written to `out` as
// GENEA TSV (atomically; nothing is written on an error).
struct WordTimingRequest {
  fs::path wav;
  std::string text;           // the words, as typed
  bool has_text = false;      // text given (even when empty: that is an error, not recognition)
  fs::path text_file;         // the words in a file (UTF-8 plain text)
  fs::path out;               // GENEA TSV to write; empty: nothing written
  bool aligned() const { return has_text || !text_file.empty(); }
};
SpeechReport word_timings(const WordTimingRequest& request, const SpeechOptions& options);

// The words as GENEA TSV (start<TAB>end<TAB>word, seconds with 3 decimals), written atomically;
// data::read_word_transcript reads it back.
void write_words_tsv(const fs::path& path, const std::vector<TimedWord>& words);
// The same words as the transcript readers return them (data/tsv.h).
std::vector<Word> transcript_words(const std::vector<TimedWord>& words);

}  // namespace llanim::data::speech
