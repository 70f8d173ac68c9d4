// `llanim bench align`: accuracy of the speech module (data/speech/, docs/speech.md "Accuracy")
// on speech whose word spans nobody typed in: espeak-ng sentences spoken word by word and joined
// with known pauses (some words joined tightly), each word's true span known to the sample;
// the median and 95th percentile of the word-boundary errors of `align` (targets: <= 50 ms and
// <= 150 ms over starts and ends), and the word error rate of `transcribe` (reported). Then, when
// Debian's pocketsphinx-testdata is installed, a few recorded utterances: goforward.raw and the
// LibriVox excerpts with their `transcription` file (alignment confidence, recognition WER).
#include <chrono>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <unistd.h>

#include "apps/llanim/commands/bench.h"
#include "core/audio/audio_io.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/speech/accuracy.h"
#include "data/speech/speech.h"
#include "data/speech/synthetic_speech.h"
#include "data/speech/text_normalise.h"

namespace llanim::cli::bench {
namespace {

namespace fs = std::filesystem;
namespace sp = data::speech;

constexpr double kMedianTarget = 0.050, kP95Target = 0.150;

// The sentences of the benchmark (and of tests/test_speech.cpp's first two).
const char* const kSentences[] = {
    "the quick brown fox jumps over the lazy dog",
    "please call stella and ask her to bring these things with her from the store",
    "she sells sea shells by the sea shore",
    "we walked along the river until the sun went down",
    "my friend told me a long story about his summer holiday",
    "the weather today is cold and windy with a little rain",
    "could you open the window a little before the meeting starts",
    "they built a small wooden house near the edge of the forest",
};
// Pauses between words, seconds, cycled: 0 joins two words sample to sample.
const double kPauses[] = {0.0, 0.05, 0.12, 0.25, 0.0, 0.08, 0.4, 0.02, 0.15, 0.0};

std::vector<std::string> split_words(const std::string& s) {
  std::istringstream is(s);
  std::vector<std::string> w;
  std::string t;
  while (is >> t) w.push_back(t);
  return w;
}

std::vector<std::string> spoken_words(const std::string& text) {
  std::vector<std::string> out;
  for (const auto& t : sp::normalise_transcript(text)) out.insert(out.end(), t.spoken.begin(), t.spoken.end());
  return out;
}

std::vector<std::string> texts(const std::vector<sp::TimedWord>& words) {
  std::vector<std::string> out;
  for (const auto& w : words) out.push_back(w.text);
  return out;
}

std::vector<float> read_raw16(const fs::path& path) {
  const std::string bytes = fs_util::read_file(path);
  std::vector<float> x(bytes.size() / 2);
  for (size_t i = 0; i < x.size(); ++i) {
    const int16_t v = static_cast<int16_t>(static_cast<uint8_t>(bytes[2 * i]) | (static_cast<uint8_t>(bytes[2 * i + 1]) << 8));
    x[i] = static_cast<float>(v) / 32768.0f;
  }
  return x;
}

BenchRegistrar reg("align", "Speech alignment accuracy (word-boundary errors) and recognition WER", [](CLI::App& sub) {
  auto opts = std::make_shared<ConfigOptions>();
  auto work = std::make_shared<std::string>();
  auto sentences = std::make_shared<int>(8);
  add_config_options(sub, *opts);
  sub.add_option("--work", *work, "folder for espeak-ng's word WAVs (default: a temporary folder)");
  sub.add_option("--sentences", *sentences, "espeak-ng sentences to use (1-8)")->check(CLI::Range(1, 8));
  sub.callback([opts, work, sentences] {
    if (!sp::espeak_available()) throw Error("bench align: needs the espeak-ng program (Debian package espeak-ng)");
    const sp::SpeechOptions options = sp::SpeechOptions::from_config(opts->resolve());
    const fs::path dir = work->empty() ? fs::temp_directory_path() / ("llanim-bench-align-" + std::to_string(::getpid()))
                                       : fs::path(*work);
    sp::SpeechDecoder decoder(options);
    std::printf("espeak-ng sentences, word by word (true spans known to the sample)\n");
    std::printf("%-3s %5s %7s %10s %8s %8s %6s %8s\n", "#", "words", "seconds", "median ms", "p95 ms", "max ms", "conf", "rec WER");
    std::vector<double> all;
    sp::WordErrors wer_total;
    double audio_seconds = 0, align_seconds = 0, rec_seconds = 0;
    size_t pause_i = 0;
    for (int s = 0; s < *sentences; ++s) {
      const auto words = split_words(kSentences[s]);
      std::vector<double> pauses;
      for (size_t i = 0; i + 1 < words.size(); ++i) pauses.push_back(kPauses[pause_i++ % std::size(kPauses)]);
      const sp::SyntheticUtterance u = sp::speak_word_by_word(words, pauses, dir);
      const sp::SpeechReport a = decoder.align(u.samples, u.text, "sentence " + std::to_string(s + 1), "its text");
      const auto e = sp::boundary_errors(a.words, u.words);
      all.insert(all.end(), e.begin(), e.end());
      const sp::SpeechReport r = decoder.recognise(u.samples, "sentence " + std::to_string(s + 1));
      const sp::WordErrors we = sp::word_errors(words, texts(r.words));
      wer_total.errors += we.errors;
      wer_total.reference_words += we.reference_words;
      audio_seconds += a.audio_seconds;
      align_seconds += a.seconds;
      rec_seconds += r.seconds;
      std::printf("%-3d %5zu %7.2f %10.1f %8.1f %8.1f %6.2f %7.1f%%\n", s + 1, words.size(), a.audio_seconds,
                  1000 * sp::percentile(e, 50), 1000 * sp::percentile(e, 95), 1000 * sp::percentile(e, 100),
                  a.mean_confidence(), 100 * we.rate());
    }
    const double med = sp::percentile(all, 50), p95 = sp::percentile(all, 95);
    std::printf("all %5zu %7.2f %10.1f %8.1f %8.1f %6s %7.1f%%\n", all.size() / 2, audio_seconds, 1000 * med,
                1000 * p95, 1000 * sp::percentile(all, 100), "", 100 * wer_total.rate());
    std::printf("alignment: median %.1f ms (target <= %.0f: %s), 95th percentile %.1f ms (target <= %.0f: %s) over %zu boundaries\n",
                1000 * med, 1000 * kMedianTarget, med <= kMedianTarget ? "met" : "MISSED", 1000 * p95, 1000 * kP95Target,
                p95 <= kP95Target ? "met" : "MISSED", all.size());
    std::printf("speed: alignment %.0fx real time, recognition %.0fx real time\n", audio_seconds / align_seconds,
                audio_seconds / rec_seconds);
    if (work->empty()) fs::remove_all(dir);

    const fs::path data = "/usr/share/pocketsphinx/test/data";
    if (!fs::exists(data / "goforward.raw")) {
      std::printf("\npocketsphinx-testdata not installed (%s): recorded utterances skipped\n", data.c_str());
      return;
    }
    std::printf("\nrecorded utterances (Debian pocketsphinx-testdata: aligned to their transcripts, and recognised)\n");
    std::printf("%-44s %5s %7s %6s %8s\n", "utterance", "words", "seconds", "conf", "rec WER");
    std::vector<std::pair<std::string, std::string>> items = {{"goforward.raw", "go forward ten meters"}};
    std::ifstream tr(data / "librivox" / "transcription");
    for (std::string line; std::getline(tr, line);) {
      const size_t open = line.rfind('('), close = line.rfind(')');
      if (open == std::string::npos || close == std::string::npos) continue;
      std::string text = line.substr(0, open);
      for (const char* tag : {"<s>", "</s>"})
        for (size_t p; (p = text.find(tag)) != std::string::npos;) text.erase(p, std::string(tag).size());
      items.emplace_back("librivox/" + line.substr(open + 1, close - open - 1) + ".wav", text);
    }
    sp::WordErrors rec_total;
    for (const auto& [file, text] : items) {
      const fs::path path = data / file;
      const std::vector<float> x = path.extension() == ".raw" ? read_raw16(path)
                                                              : audio::read_audio_16k(path, options.resample_quality).samples;
      const sp::SpeechReport a = decoder.align(x, text, path.string(), "its transcription");
      const sp::SpeechReport r = decoder.recognise(x, path.string());
      const sp::WordErrors we = sp::word_errors(spoken_words(text), texts(r.words));
      rec_total.errors += we.errors;
      rec_total.reference_words += we.reference_words;
      std::printf("%-44s %5zu %7.2f %6.2f %7.1f%%\n", file.c_str(), a.words.size(), a.audio_seconds, a.mean_confidence(),
                  100 * we.rate());
    }
    std::printf("recognition WER over the recorded utterances: %.1f%% (%lld errors in %lld words)\n", 100 * rec_total.rate(),
                static_cast<long long>(rec_total.errors), static_cast<long long>(rec_total.reference_words));
  });
});

}  // namespace
}  // namespace llanim::cli::bench
