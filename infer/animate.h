// `llanim animate`: a trained run applied to a user's own recording (a speech WAV and its
// word-timed transcript, its plain text to align, or nothing: its words recognised) instead of a
// corpus split. The features are computed the way the run's
// training features were:
//   - audio: the encoder recorded in the run's audio cache (audio_index.json), rebuilt from the
//     run's config and checked against the cache's encoder hash (so a changed setting is an error,
//     not silently different features); runs trained on imported PASE+ features (pase-npy) need
//     --audio-features FILE.npy, (frames, D) computed with scripts/extract_pase_plus.py;
//   - text: the Llama model and tokenizer recorded in the run's text cache (text_index.json, or
//     --model / --tokenizer when they moved), checked by fingerprint and tokenizer hash, with the
//     cache's layer and window settings; fp16 word vectors as in the cache.
// Frames: N = round(WAV seconds * fps). The model runs exactly as in `llanim generate`
// (infer/generator.h: windows of W, memory carried, Savitzky-Golay, the run's skeleton header).
// Without an interlocutor its inputs are silence (the audio encoder applied to N frames of zero
// samples: what censored/silent audio gives in training) and no words (zero text vectors). An
// interlocutor WAV of another length is cut or padded with silence to N frames.
// Speaker ids: by default the id with the most training frames in the run's motion cache (for the
// interlocutor: the next most frequent one); an id never seen in training is an error listing the
// valid ones.
#pragma once

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

namespace llanim::infer {

namespace fs = std::filesystem;

struct AnimateRequest {
  fs::path run_dir;
  std::string checkpoint = "best";            // best | last | a checkpoint directory or model.pt
  fs::path wav;                               // the main speaker (required)
  // Its words: a word-timed transcript (GENEA TSV / Whisper JSON), or plain text to align to the WAV
  // (`text`, with `has_text`, or `text_file`), or none of them: the words are recognised
  // (data/speech/speech.h). Aligned or recognised words are written beside the BVH
  // (words_file_for(out)).
  fs::path transcript;
  std::string text;
  bool has_text = false;
  fs::path text_file;
  fs::path interlocutor_wav, interlocutor_transcript;  // optional
  std::optional<int64_t> speaker, interlocutor_speaker;
  fs::path audio_features, interlocutor_audio_features;  // optional (frames, D) .npy instead of the encoder
  fs::path model, tokenizer;                  // optional: the LLM instead of the paths in the text cache
  std::vector<std::string> overrides;         // "key=value" applied to the run's config (animate.*, llm.*, ...)
  fs::path out;                               // the BVH to write (atomically)
};

struct AnimateReport {
  int64_t frames = 0, model_calls = 0, words = 0, interlocutor_words = 0, tokens = 0;
  int64_t speaker = 0, interlocutor_speaker = 0;
  double seconds_audio = 0, seconds_text = 0, seconds_model = 0, seconds = 0;
  std::string words_from;      // "aligned" or "recognised"; empty with a transcript
  fs::path words_file;         // where those words were written
  std::string speech_summary;  // data::speech::SpeechReport::summary()
  std::string summary() const;
};

// `<out stem>.words.tsv` beside the BVH `out`: the aligned or recognised words.
fs::path words_file_for(const fs::path& bvh);

// `info` receives progress and the cost estimate (printed before the LLM runs).
AnimateReport animate(const AnimateRequest& request, const std::function<void(const std::string&)>& info = {});

}  // namespace llanim::infer
