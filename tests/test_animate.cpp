// `llanim animate` (infer/animate.h) and its transcript reader (data/word_transcript.h): a tiny
// cross-variant run (audio + text) animates a WAV of the corpus from its TSV and from the same
// words as Whisper-style JSON; the output BVH's header is the training skeleton's, byte for byte,
// it reads back with the right frame count, and bad inputs are clear errors.
#include <gtest/gtest.h>

#include <fstream>

#include <nlohmann/json.hpp>

#include "core/audio/audio_io.h"
#include "core/motion/bvh.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/speech/speech.h"
#include "data/speech/synthetic_speech.h"
#include "data/tsv.h"
#include "data/word_transcript.h"
#include "test_util.h"

namespace llanim {
namespace {

namespace fs = std::filesystem;
using testing::run_llanim;

// ---- The transcript reader ----

TEST(WordTranscript, WhisperSegmentsFlatWordsAndTsvAgree) {
  const std::string tsv = "0.10\t0.40\tHello\n0.45\t0.90\tbig world\n";
  const std::string segments = R"({"text": " Hello big world", "segments": [
      {"text": " Hello", "words": [{"word": " Hello", "start": 0.10, "end": 0.40, "probability": 0.9}]},
      {"text": " big world", "words": [{"word": " big", "start": 0.45, "end": 0.675},
                                       {"word": " world", "start": 0.675, "end": 0.90}]}]})";
  const std::string flat = R"({"words": [{"text": "Hello", "start": 0.10, "end": 0.40},
                                         {"word": "big world", "start": 0.45, "end": 0.90}]})";
  for (const auto& text : {tsv, segments, flat}) {
    const auto w = data::parse_word_transcript(text, "t");
    ASSERT_EQ(w.size(), 3u) << text;
    EXPECT_EQ(w[0].text, "Hello");
    EXPECT_EQ(w[1].text, "big");
    EXPECT_EQ(w[2].text, "world");
    EXPECT_NEAR(w[1].end, 0.675, 1e-12);
    EXPECT_NEAR(w[2].start, 0.675, 1e-12);
    EXPECT_NEAR(w[2].end, 0.90, 1e-12);
  }
}

std::string error_of(const std::string& text) {
  try {
    data::parse_word_transcript(text, "words.json");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(WordTranscript, BadTranscriptsAreClearErrors) {
  EXPECT_NE(error_of("").find("words.json: empty transcript"), std::string::npos) << error_of("");
  EXPECT_NE(error_of(R"({"segments": [{"text": "no timings", "start": 0, "end": 1}]})").find("word timings are needed"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"words": [{"word": "a", "start": 0.5}]})").find("no \"end\" time"), std::string::npos);
  EXPECT_NE(error_of(R"({"text": "hello"})").find("word timings are needed"), std::string::npos);
  const std::string unsorted = R"({"words": [{"word": "a", "start": 1.0, "end": 1.2}, {"word": "b", "start": 0.5, "end": 0.7}]})";
  EXPECT_NE(error_of(unsorted).find("time order"), std::string::npos) << error_of(unsorted);
  const std::string overlap = R"({"words": [{"word": "a", "start": 0.0, "end": 1.0}, {"word": "b", "start": 0.5, "end": 1.5}]})";
  EXPECT_NE(error_of(overlap).find("overlaps the previous word ('a'"), std::string::npos) << error_of(overlap);
  // Recogniser jitter within the tolerance is accepted.
  EXPECT_EQ(error_of(R"({"words": [{"word": "a", "start": 0.0, "end": 1.0}, {"word": "b", "start": 0.97, "end": 1.5}]})"), "");
  EXPECT_NE(error_of(R"({"words": [{"word": "a", "start": 0.9, "end": 0.2}]})").find("after its end"), std::string::npos);
  EXPECT_NE(error_of("{not json").find("not valid JSON"), std::string::npos);
  EXPECT_NE(error_of("0.1\t0.2\n").find("expected 3 tab-separated columns"), std::string::npos);
}

// ---- The command, on a tiny trained run ----

const std::string kTinyCross = " --set model.variant=cross --set train.batch=4 --set train.epochs=1 --quiet";

class AnimateCommand : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new testing::ScratchDir();
    testing::build_tiny_corpus(root_->path(), {/*clips=*/4, /*seconds=*/8, /*speakers=*/2, /*text=*/true});
    testing::train_tiny_run(root_->path(), kTinyCross);
  }
  static void TearDownTestSuite() {
    delete root_;
    root_ = nullptr;
  }
  static fs::path corpus() { return *root_ / "corpus"; }
  static fs::path cache() { return *root_ / "cache"; }
  static fs::path run_dir() { return *root_ / "run"; }
  // The first val clip's main-agent files.
  static fs::path val(const std::string& kind, const std::string& ext) {
    for (const auto& e : fs::directory_iterator(corpus() / "val" / "main-agent" / kind))
      if (e.path().extension() == ext) return e.path();
    return {};
  }
  static std::string animate(const fs::path& wav, const fs::path& transcript, const fs::path& out,
                             const std::string& extra = "") {
    return "--threads 1 animate --run " + run_dir().string() + " --wav " + wav.string() + " --transcript " +
           transcript.string() + " --out " + out.string() + extra;
  }
  static testing::ScratchDir* root_;
  testing::ScratchDir dir_;
};
testing::ScratchDir* AnimateCommand::root_ = nullptr;

std::string header_of(const std::string& bvh) { return bvh.substr(0, bvh.find("MOTION")); }

void write(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary) << text;
}

TEST_F(AnimateCommand, WritesTheTrainingSkeletonFromTsvAndWhisperJson) {
  const fs::path wav = val("wav", ".wav"), tsv = val("tsv", ".tsv");
  ASSERT_FALSE(wav.empty());
  const auto r = run_llanim(animate(wav, tsv, dir_ / "out" / "mine.bvh"));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("model calls"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("tokens"), std::string::npos) << r.output;  // the cost line before the LLM runs

  // The header is the dataset's, byte for byte; the motion reads back at 30 fps with one frame per
  // 1/30 s of the WAV (the synthetic WAVs last exactly as long as their BVH).
  const std::string out = fs_util::read_file(dir_ / "out" / "mine.bvh");
  const fs::path real_bvh = corpus() / "trn" / "main-agent" / "bvh" / fs::directory_iterator(corpus() / "trn" / "main-agent" / "bvh")->path().filename();
  EXPECT_EQ(header_of(out), header_of(fs_util::read_file(real_bvh)));
  const auto motion = motion::read_bvh(dir_ / "out" / "mine.bvh");
  const auto real = motion::read_bvh(val("bvh", ".bvh"));
  EXPECT_EQ(motion.num_frames, real.num_frames);
  EXPECT_NEAR(motion.frame_time, 1.0 / 30.0, 1e-6);

  // The same words as Whisper-style JSON give the same motion.
  nlohmann::json words = nlohmann::json::array();
  for (const auto& w : data::read_transcript(tsv)) words.push_back({{"word", " " + w.text}, {"start", w.start}, {"end", w.end}});
  write(dir_ / "words.json", nlohmann::json({{"segments", {{{"text", "..."}, {"words", words}}}}}).dump());
  const auto j = run_llanim(animate(wav, dir_ / "words.json", dir_ / "json.bvh"));
  ASSERT_EQ(j.status, 0) << j.output;
  EXPECT_EQ(fs_util::read_file(dir_ / "json.bvh"), out);

  // The interlocutor conditions the cross variant: with its speech and words the motion changes.
  const fs::path iwav = corpus() / "val" / "interloctr" / "wav" / wav.filename().string().replace(wav.filename().string().find("main-agent"), 10, "interloctr");
  const fs::path itsv = corpus() / "val" / "interloctr" / "tsv" / tsv.filename().string().replace(tsv.filename().string().find("main-agent"), 10, "interloctr");
  const auto i = run_llanim(animate(wav, tsv, dir_ / "inter.bvh", " --interlocutor-wav " + iwav.string() +
                                                                    " --interlocutor-transcript " + itsv.string()));
  ASSERT_EQ(i.status, 0) << i.output;
  const std::string with_inter = fs_util::read_file(dir_ / "inter.bvh");
  EXPECT_EQ(header_of(with_inter), header_of(out));
  EXPECT_NE(with_inter, out);
  // Another speaker id changes the motion too (the synthetic corpus's ids are 1 and 2, as GENEA's start at 1).
  const auto s1 = run_llanim(animate(wav, tsv, dir_ / "spk1.bvh", " --speaker 1"));
  ASSERT_EQ(s1.status, 0) << s1.output;
  const auto s2 = run_llanim(animate(wav, tsv, dir_ / "spk2.bvh", " --speaker 2"));
  ASSERT_EQ(s2.status, 0) << s2.output;
  EXPECT_NE(fs_util::read_file(dir_ / "spk1.bvh"), fs_util::read_file(dir_ / "spk2.bvh"));
}

// Without a timed transcript: --text is aligned to the WAV, nothing at all is recognised; the
// words are written beside the BVH (data/speech/, docs/speech.md).
TEST_F(AnimateCommand, AlignsTextOrRecognisesWordsWithoutATranscript) {
  if (!fs::is_directory(data::speech::SpeechOptions{}.acoustic_model) || !data::speech::espeak_available())
    GTEST_SKIP() << "needs pocketsphinx-en-us and espeak-ng";
  const auto u = data::speech::speak_word_by_word({"we", "walked", "along", "the", "river"}, {0.1, 0.0, 0.2, 0.05},
                                                  dir_ / "espeak");
  const fs::path wav = dir_ / "speech.wav";
  audio::write_audio(wav, u.samples, 1, audio::kEncoderRate);
  const std::string base = "--threads 1 animate --run " + run_dir().string() + " --wav " + wav.string();
  const auto a = run_llanim(base + " --text \"We walked along the river.\" --out " + (dir_ / "out" / "text.bvh").string());
  ASSERT_EQ(a.status, 0) << a.output;
  EXPECT_NE(a.output.find("words aligned (5 words"), std::string::npos) << a.output;
  const auto words = data::read_word_transcript(dir_ / "out" / "text.words.tsv");
  ASSERT_EQ(words.size(), 5u);
  EXPECT_EQ(words.back().text, "river");
  EXPECT_NEAR(words.back().end, u.words.back().end, 0.05);
  EXPECT_EQ(motion::read_bvh(dir_ / "out" / "text.bvh").num_frames, std::lround(u.samples.size() * 30.0 / audio::kEncoderRate));

  const auto r = run_llanim(base + " --out " + (dir_ / "out" / "heard.bvh").string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("words recognised"), std::string::npos) << r.output;
  EXPECT_TRUE(fs::exists(dir_ / "out" / "heard.words.tsv"));
  // A transcript and a text at once is a usage error.
  EXPECT_NE(run_llanim(base + " --text hi --transcript " + (dir_ / "out" / "text.words.tsv").string() + " --out " +
                       (dir_ / "x.bvh").string()).status, 0);
}

TEST_F(AnimateCommand, BadInputsAreClearErrorsAndWriteNothing) {
  const fs::path wav = val("wav", ".wav"), tsv = val("tsv", ".tsv");
  const fs::path out = dir_ / "never.bvh";
  auto expect_error = [&](const std::string& args, const std::string& needle) {
    const auto r = run_llanim(args);
    EXPECT_NE(r.status, 0) << args;
    EXPECT_NE(r.output.find(needle), std::string::npos) << args << "\n" << r.output;
    EXPECT_FALSE(fs::exists(out)) << args;
  };
  write(dir_ / "late.tsv", "0.5\t1.0\thello\n99.0\t99.5\tlate\n");
  expect_error(animate(wav, dir_ / "late.tsv", out), "shorter than its transcript");
  write(dir_ / "overlap.tsv", "0.5\t2.0\thello\n1.0\t2.5\tthere\n");
  expect_error(animate(wav, dir_ / "overlap.tsv", out), "overlaps the previous word");
  write(dir_ / "unsorted.tsv", "2.0\t2.5\thello\n1.0\t1.5\tthere\n");
  expect_error(animate(wav, dir_ / "unsorted.tsv", out), "not in time order");
  write(dir_ / "empty.tsv", "");
  expect_error(animate(wav, dir_ / "empty.tsv", out), "empty transcript");
  write(dir_ / "segments.json", R"({"segments": [{"start": 0.0, "end": 2.0, "text": "hello there"}]})");
  expect_error(animate(wav, dir_ / "segments.json", out), "word timings are needed");
  expect_error(animate(wav, tsv, out, " --speaker 3"), "valid ids:");
  write(dir_ / "bad.wav", "RIFF....not audio");
  expect_error(animate(dir_ / "bad.wav", tsv, out), "bad.wav");
  fs::create_directories(dir_ / "emptyrun");
  fs::copy_file(run_dir() / "config.yaml", dir_ / "emptyrun" / "config.yaml");
  expect_error("animate --run " + (dir_ / "emptyrun").string() + " --wav " + wav.string() + " --transcript " +
                   tsv.string() + " --out " + out.string(),
               "checkpoint");
}

}  // namespace
}  // namespace llanim
