// `llanim animate`: a trained run turned onto your own recording, a speech WAV and its word-timed
// transcript (GENEA TSV or Whisper-style JSON), its plain text (aligned), or nothing (its words
// recognised), written as one BVH (infer/animate.h).
#include <cstdio>

#include <spdlog/spdlog.h>

#include "apps/llanim/command.h"
#include "infer/animate.h"

namespace llanim::cli {
namespace {

struct AnimateArgs {
  infer::AnimateRequest req;
  std::string run, wav, transcript, text_file, iwav, itranscript, afeat, iafeat, model, tokenizer, out;
  int64_t speaker = -1, ispeaker = -1;
};

Registrar reg("animate", "Animate your own recording (WAV + transcript, text, or neither) with a trained run",
              [](CLI::App& sub) {
  auto a = std::make_shared<AnimateArgs>();
  sub.add_option("--run", a->run, "run directory written by `llanim train`")->required();
  sub.add_option("--checkpoint", a->req.checkpoint, "best, last, or a checkpoint directory / model.pt")
      ->capture_default_str();
  sub.add_option("--wav", a->wav, "the speaker's speech (any rate and channel count libsndfile reads)")->required();
  auto* transcript = sub.add_option("--transcript", a->transcript,
                 "its words with times: GENEA TSV (start<TAB>end<TAB>word) or Whisper-style JSON");
  auto* text = sub.add_option("--text", a->req.text,
                              "its words without times, aligned to the WAV (default without --transcript: recognised)");
  auto* text_file = sub.add_option("--text-file", a->text_file, "the same from a plain-text file");
  transcript->excludes(text)->excludes(text_file);
  text->excludes(text_file);
  sub.add_option("--speaker", a->speaker, "speaker id (default: the run's most frequent training speaker)");
  sub.add_option("--interlocutor-wav", a->iwav, "the other person's speech (default: silence)");
  sub.add_option("--interlocutor-transcript", a->itranscript, "the other person's words (default: none)");
  sub.add_option("--interlocutor-speaker", a->ispeaker, "interlocutor speaker id (default: the next most frequent)");
  sub.add_option("--audio-features", a->afeat,
                 "(frames, D) .npy audio features instead of the run's encoder (needed for runs on imported PASE+)");
  sub.add_option("--interlocutor-audio-features", a->iafeat, "the same for the interlocutor");
  sub.add_option("--model", a->model, "the run's Llama checkpoint, when it moved (default: the path in its text cache)");
  sub.add_option("--tokenizer", a->tokenizer, "its sentencepiece model (default: beside --model, else the cache's)");
  sub.add_option("--set", a->req.overrides, "key=value on top of the run's config (animate.*, llm.*), repeatable");
  sub.add_option("--out", a->out, "BVH file to write")->required();
  sub.callback([a, text] {
    infer::AnimateRequest req = a->req;
    req.has_text = text->count() > 0;
    req.text_file = a->text_file;
    req.run_dir = a->run;
    req.wav = a->wav;
    req.transcript = a->transcript;
    req.interlocutor_wav = a->iwav;
    req.interlocutor_transcript = a->itranscript;
    req.audio_features = a->afeat;
    req.interlocutor_audio_features = a->iafeat;
    req.model = a->model;
    req.tokenizer = a->tokenizer;
    req.out = a->out;
    if (a->speaker >= 0) req.speaker = a->speaker;
    if (a->ispeaker >= 0) req.interlocutor_speaker = a->ispeaker;
    const auto r = infer::animate(req, [](const std::string& s) { spdlog::info("{}", s); });
    std::printf("animate: %s -> %s\n", r.summary().c_str(), req.out.string().c_str());
  });
}, 42);

}  // namespace
}  // namespace llanim::cli
