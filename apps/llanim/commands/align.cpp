// `llanim align` and `llanim transcribe`: word timings of a recording, as the GENEA TSV that
// `llanim animate --transcript` reads: its known words aligned to the audio, or the words
// recognised in it (data/speech/speech.h, docs/speech.md).
#include <cstdio>

#include "apps/llanim/command.h"
#include "core/config/config.h"
#include "core/util/error.h"
#include "data/speech/speech.h"

namespace llanim::cli {
namespace {

struct SpeechArgs {
  ConfigOptions config;
  data::speech::WordTimingRequest req;
  std::string wav, text_file, out;
};

void run(const SpeechArgs& a, const char* command) {
  data::speech::WordTimingRequest req = a.req;
  req.wav = a.wav;
  req.text_file = a.text_file;
  req.out = a.out;
  const auto options = data::speech::SpeechOptions::from_config(a.config.resolve());
  const auto r = data::speech::word_timings(req, options);
  std::printf("%s: %s -> %s\n", command, r.summary().c_str(), req.out.string().c_str());
}

Registrar align_reg("align", "Word timings of a recording from its known text (forced alignment) as GENEA TSV",
                    [](CLI::App& sub) {
  auto a = std::make_shared<SpeechArgs>();
  sub.add_option("--wav", a->wav, "the speech (any rate and channel count libsndfile reads)")->required();
  auto* text = sub.add_option("--text", a->req.text, "the words spoken, e.g. \"hello there\"");
  auto* file = sub.add_option("--text-file", a->text_file, "a plain-text file of the words spoken");
  text->excludes(file);
  sub.add_option("--out", a->out, "GENEA TSV to write (start<TAB>end<TAB>word)")->required();
  add_config_options(sub, a->config);
  sub.callback([a, text, file] {
    if (text->count() == 0 && file->count() == 0) throw Error("align: give the words with --text or --text-file");
    a->req.has_text = text->count() > 0;
    run(*a, "align");
  });
}, 43);

Registrar transcribe_reg("transcribe", "Word timings of a recording by speech recognition (no transcript) as GENEA TSV",
                         [](CLI::App& sub) {
  auto a = std::make_shared<SpeechArgs>();
  sub.add_option("--wav", a->wav, "the speech (any rate and channel count libsndfile reads)")->required();
  sub.add_option("--out", a->out, "GENEA TSV to write (start<TAB>end<TAB>word)")->required();
  add_config_options(sub, a->config);
  sub.callback([a] { run(*a, "transcribe"); });
}, 44);

}  // namespace
}  // namespace llanim::cli
