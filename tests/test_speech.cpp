// The speech module (data/speech/): text normalisation, letter-to-sound rules, forced alignment of
// espeak-ng speech with known word spans against the accuracy targets (docs/speech.md "Accuracy"),
// the words outside the dictionary, the mismatch and no-speech errors, and the two commands.
// Tests that speak need the espeak-ng program and pocketsphinx's en-us model; they skip without.
#include <gtest/gtest.h>

#include <random>
#include <set>

#include "core/audio/audio_io.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/speech/accuracy.h"
#include "data/speech/letter_to_sound.h"
#include "data/speech/speech.h"
#include "data/speech/synthetic_speech.h"
#include "data/speech/text_normalise.h"
#include "data/word_transcript.h"
#include "test_util.h"

namespace llanim {
namespace {

namespace fs = std::filesystem;
namespace sp = data::speech;
using testing::run_llanim;

// Whether the tests that speak can run here; the reason to skip otherwise.
std::string cannot_speak() {
  const sp::SpeechOptions o;
  if (!fs::is_directory(o.acoustic_model)) return "pocketsphinx-en-us not installed";
  if (!sp::espeak_available()) return "espeak-ng not installed";
  return "";
}

std::string error_of(const std::function<void()>& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(SpeechText, NormalisationKeepsTheTypedWordsAndSpellsNumbers) {
  const auto t = sp::normalise_transcript("Hello, World!  It's 42 -- (really) well-known; 1,000 \xE2\x80\x94 ok");
  std::vector<std::string> typed, spoken;
  for (const auto& x : t) {
    typed.push_back(x.text);
    for (const auto& s : x.spoken) spoken.push_back(s);
  }
  EXPECT_EQ(typed, (std::vector<std::string>{"Hello", "World", "It's", "42", "really", "well", "known", "1,000", "ok"}));
  EXPECT_EQ(spoken, (std::vector<std::string>{"hello", "world", "it's", "forty", "two", "really", "well", "known", "one",
                                              "thousand", "ok"}));
  EXPECT_EQ(sp::number_words(123456789).size(), 14u);  // one hundred twenty three million four hundred fifty six thousand ...
  EXPECT_EQ(sp::number_words(2024), (std::vector<std::string>{"two", "thousand", "twenty", "four"}));
  EXPECT_TRUE(sp::normalise_transcript(" ... -- !").empty());
}

TEST(SpeechText, LetterToSoundGivesCmuPhones) {
  const std::set<std::string> cmu = {"AA", "AE", "AH", "AO", "AW", "AY", "B",  "CH", "D",  "DH", "EH", "ER", "EY",
                                     "F",  "G",  "HH", "IH", "IY", "JH", "K",  "L",  "M",  "N",  "NG", "OW", "OY",
                                     "P",  "R",  "S",  "SH", "T",  "TH", "UH", "UW", "V",  "W",  "Y",  "Z",  "ZH"};
  for (const std::string w : {"zorblat", "quintessa", "xylophonic", "gnarbleworth", "shmoo", "a", "h'"}) {
    const auto p = sp::letter_to_sound(w);
    ASSERT_FALSE(p.empty()) << w;
    for (const auto& ph : p) EXPECT_TRUE(cmu.count(ph)) << w << ": " << ph;
  }
  EXPECT_EQ(sp::letter_to_sound("make"), (std::vector<std::string>{"M", "EY", "K"}));
  EXPECT_EQ(sp::letter_to_sound("ship"), (std::vector<std::string>{"SH", "IH", "P"}));
  EXPECT_EQ(sp::letter_to_sound("city"), (std::vector<std::string>{"S", "IH", "T", "IY"}));
}

TEST(SpeechAccuracy, WordErrorsAndPercentiles) {
  EXPECT_EQ(sp::word_errors({"a", "b", "c"}, {"a", "x", "c", "d"}).errors, 2);
  EXPECT_EQ(sp::word_errors({"a", "b"}, {}).errors, 2);
  EXPECT_DOUBLE_EQ(sp::percentile({1, 2, 3, 4}, 50), 2.5);
  EXPECT_DOUBLE_EQ(sp::percentile({1, 2, 3, 4, 5}, 95), 4.8);
}

class SpeechAlign : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string why = cannot_speak();
    if (!why.empty()) GTEST_SKIP() << why;
  }
  sp::SyntheticUtterance speak(const std::string& text, const std::vector<double>& pauses) {
    std::vector<std::string> words;
    for (const auto& t : sp::normalise_transcript(text)) words.push_back(t.text);
    return sp::speak_word_by_word(words, pauses, dir_ / "espeak");
  }
  testing::ScratchDir dir_;
};

TEST_F(SpeechAlign, EspeakSentencesMeetTheBoundaryTargets) {
  sp::SpeechDecoder decoder{sp::SpeechOptions{}};
  // Two sentences of `llanim bench align`, with short, long and no pauses between the words.
  const auto a = speak("the quick brown fox jumps over the lazy dog", {0.0, 0.05, 0.12, 0.25, 0.0, 0.08, 0.4, 0.02});
  const auto b = speak("please call stella and ask her to bring these things with her from the store",
                       {0.15, 0.0, 0.0, 0.05, 0.12, 0.25, 0.0, 0.08, 0.4, 0.02, 0.15, 0.0, 0.0, 0.05});
  std::vector<double> errors;
  for (const auto* u : {&a, &b}) {
    const sp::SpeechReport r = decoder.align(u->samples, u->text, "espeak", "its text");
    ASSERT_EQ(r.words.size(), u->words.size());
    const auto e = sp::boundary_errors(r.words, u->words);
    errors.insert(errors.end(), e.begin(), e.end());
    EXPECT_TRUE(r.letter_to_sound_words.empty());
    EXPECT_GT(r.mean_confidence(), 0.1);
  }
  const double median = sp::percentile(errors, 50), p95 = sp::percentile(errors, 95);
  EXPECT_LE(median, 0.050) << "median word-boundary error " << median << " s";
  EXPECT_LE(p95, 0.150) << "95th percentile " << p95 << " s";
}

// A right transcript of continuous speech (one espeak-ng sentence, words run together) is
// accepted: with the decoder's default beams its one path was pruned and it was refused.
TEST_F(SpeechAlign, AContinuousSentenceWithItsTextIsAccepted) {
  const std::string text = "Yes, I think you should see it. No, it was really big, and then you came to me and we "
                           "laughed about it for a long time.";
  const fs::path wav = dir_ / "sentence.wav";
  ASSERT_EQ(testing::run_command("espeak-ng -v en-us -s 140 -w " + wav.string() + " \"" + text + "\"").status, 0);
  sp::SpeechDecoder decoder{sp::SpeechOptions{}};
  const auto audio = audio::read_audio_16k(wav, audio::ResampleQuality::SincMedium);
  const sp::SpeechReport r = decoder.align(audio.samples, text, wav.string(), "its text");
  ASSERT_EQ(r.words.size(), 27u);
  EXPECT_EQ(r.words.front().text, "Yes");
  EXPECT_EQ(r.words.back().text, "time");
  for (size_t i = 1; i < r.words.size(); ++i) EXPECT_GE(r.words[i].start, r.words[i - 1].end - 1e-9) << i;
  EXPECT_GT(r.mean_confidence(), 0.1);
}

TEST_F(SpeechAlign, WordsOutsideTheDictionaryGetRulePronunciations) {
  sp::SpeechDecoder decoder{sp::SpeechOptions{}};
  const auto u = speak("please tell zorblat about the meeting", {0.1, 0.1, 0.1, 0.1, 0.1});
  const sp::SpeechReport r = decoder.align(u.samples, "Please tell Zorblat about the meeting.", "espeak", "its text");
  EXPECT_EQ(r.letter_to_sound_words, (std::vector<std::string>{"zorblat"}));
  ASSERT_EQ(r.words.size(), 6u);
  EXPECT_EQ(r.words[2].text, "Zorblat");
  EXPECT_TRUE(r.words[2].letter_to_sound);
  EXPECT_FALSE(r.words[1].letter_to_sound);
  EXPECT_EQ(r.words[5].text, "meeting");  // the typed word, its punctuation removed
  const auto e = sp::boundary_errors(r.words, u.words);
  EXPECT_LE(sp::percentile(e, 50), 0.050);
  EXPECT_NE(r.summary().find("letter-to-sound: 'zorblat'"), std::string::npos) << r.summary();
}

TEST_F(SpeechAlign, AnotherTranscriptIsAnErrorNamingTheWords) {
  sp::SpeechDecoder decoder{sp::SpeechOptions{}};
  const auto u = speak("we walked along the river until the sun went down", {});
  // Other words of about the same length: placed, but scoring low throughout.
  const std::string other = error_of([&] {
    decoder.align(u.samples, "my friend told me a long story about his summer holiday", "speech.wav", "words.txt");
  });
  EXPECT_NE(other.find("speech.wav: does not match the transcript words.txt: could not place"), std::string::npos) << other;
  // Words the audio cannot hold: more than it has time for.
  const std::string longer = error_of([&] {
    decoder.align(u.samples, u.text + " and then we all went home to have a very long dinner together with friends",
                  "speech.wav", "words.txt");
  });
  EXPECT_NE(longer.find("could not place"), std::string::npos) << longer;
  EXPECT_NE(longer.find("'dinner'"), std::string::npos) << longer;
  EXPECT_EQ(longer.find("'walked'"), std::string::npos) << longer;  // the words that are there are not blamed
}

TEST_F(SpeechAlign, AudioWithoutSpeechIsAnError) {
  sp::SpeechDecoder decoder{sp::SpeechOptions{}};
  const std::vector<float> silence(3 * audio::kEncoderRate, 0.0f);
  std::vector<float> noise(3 * audio::kEncoderRate);  // white noise at -20 dBFS
  std::mt19937 rng(3);
  std::normal_distribution<float> g(0.0f, 0.1f);
  for (auto& v : noise) v = g(rng);
  for (const std::vector<float>* x : {&silence, static_cast<const std::vector<float>*>(&noise)}) {
    const std::string a = error_of([&] { decoder.align(*x, "hello there", "quiet.wav", "--text"); });
    EXPECT_NE(a.find("quiet.wav: no speech found"), std::string::npos) << a;
    const std::string r = error_of([&] { decoder.recognise(*x, "quiet.wav"); });
    EXPECT_NE(r.find("quiet.wav: no speech found"), std::string::npos) << r;
  }
  EXPECT_LT(sp::voiced_seconds(noise), 0.1);
}

TEST_F(SpeechAlign, CommandsWriteTsvThatAnimateReads) {
  const auto u = speak("she sells sea shells by the sea shore", {0.1, 0.0, 0.2, 0.05, 0.1, 0.0, 0.15});
  const fs::path wav = dir_ / "speech.wav";
  audio::write_audio(wav, u.samples, 1, audio::kEncoderRate);
  fs_util::write_file_atomic(dir_ / "words.txt", "She sells sea-shells\nby the sea shore.\n");
  const auto a = run_llanim("align --wav " + wav.string() + " --text-file " + (dir_ / "words.txt").string() + " --out " +
                            (dir_ / "out" / "aligned.tsv").string());
  ASSERT_EQ(a.status, 0) << a.output;
  EXPECT_NE(a.output.find("align: 8 words, mean confidence"), std::string::npos) << a.output;
  const auto words = data::read_word_transcript(dir_ / "out" / "aligned.tsv");
  ASSERT_EQ(words.size(), 8u);
  EXPECT_EQ(words.front().text, "She");
  EXPECT_NEAR(words.front().start, u.words.front().start, 0.05);
  EXPECT_NEAR(words.back().end, u.words.back().end, 0.05);

  const auto t = run_llanim("transcribe --wav " + wav.string() + " --out " + (dir_ / "out" / "heard.tsv").string());
  ASSERT_EQ(t.status, 0) << t.output;
  EXPECT_NE(t.output.find("transcribe: "), std::string::npos) << t.output;
  EXPECT_FALSE(data::read_word_transcript(dir_ / "out" / "heard.tsv").empty());
}

}  // namespace
}  // namespace llanim
