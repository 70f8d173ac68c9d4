// Input preparation shared by training, generation and animation (train/training_data.h
// prepare_track, data/feature_stats.h): the look-ahead shift, per-dimension standardisation of
// audio rows and word vectors with silence kept at zero, the auto rule of
// features.audio_standardize, and the statistics files written and read back.
#include <gtest/gtest.h>

#include "core/config/config.h"
#include "core/util/error.h"
#include "data/feature_stats.h"
#include "test_util.h"
#include "train/training_data.h"

namespace llanim::train {
namespace {

using ::llanim::testing::max_abs_diff;

SpeakerTrack track() {
  SpeakerTrack t;
  t.audio = torch::arange(12, torch::kFloat32).view({6, 2}).to(torch::kFloat16);   // rows (0,1) (2,3) ...
  t.text_words = torch::tensor({{1.0f, 2.0f}, {3.0f, 4.0f}});
  t.frame_word = torch::tensor({-1, 0, 0, -1, 1, 1}, torch::kInt64);
  return t;
}

TEST(PrepareTrack, LookAheadShiftsFeaturesEarlier) {
  DataSources s;
  s.lookahead = 2;
  SpeakerTrack t = track();
  prepare_track(t, s);
  // Frame f now has frame f + 2's features; the last two repeat the last audio row, no word.
  EXPECT_TENSOR_NEAR(t.audio.all().select(1, 0), torch::tensor({4.0f, 6.0f, 8.0f, 10.0f, 10.0f, 10.0f}), 0);
  EXPECT_TRUE(t.frame_word.equal(torch::tensor({0, -1, 1, 1, -1, -1}, torch::kInt64)));
  // A look-ahead longer than the clip leaves only the last row and no words.
  SpeakerTrack u = track();
  s.lookahead = 50;
  prepare_track(u, s);
  EXPECT_EQ(u.audio.rows(), 6);
  EXPECT_TRUE(u.frame_word.eq(-1).all().item<bool>());
}

TEST(PrepareTrack, StandardisesAudioRowsAndWordVectorsButNotSilence) {
  DataSources s;
  s.audio_stats = motion::Normalizer::fit(motion::Normalizer::Kind::Standard, torch::tensor({{0.0, 10.0}, {2.0, 30.0}}));
  s.text_stats = motion::Normalizer::fit(motion::Normalizer::Kind::Standard, torch::tensor({{1.0, 2.0}, {3.0, 6.0}}));
  SpeakerTrack t = track();
  prepare_track(t, s);
  // audio: (x - (1, 20)) / (1, 10)
  EXPECT_NEAR(t.audio.all()[0][0].item<float>(), -1.0, 1e-3);
  EXPECT_NEAR(t.audio.all()[0][1].item<float>(), (1.0 - 20.0) / 10.0, 1e-3);
  // words: (x - (2, 4)) / (1, 2); silent frames stay exactly zero.
  const auto frames = text_frames(t, 0, 6);
  EXPECT_TENSOR_NEAR(frames[1], torch::tensor({-1.0f, -1.0f}), 1e-6);
  EXPECT_TENSOR_NEAR(frames[4], torch::tensor({1.0f, 0.0f}), 1e-6);
  EXPECT_EQ(frames[0].abs().sum().item<float>(), 0.0f);
  EXPECT_EQ(frames[3].abs().sum().item<float>(), 0.0f);
}

TEST(FeatureStats, AutoStandardisesTheBuiltinEncoderOnly) {
  const auto cfg = config::Config::defaults();
  EXPECT_TRUE(data::Standardisation::from_config(cfg, /*builtin_audio_encoder=*/true).audio);
  EXPECT_FALSE(data::Standardisation::from_config(cfg, /*builtin_audio_encoder=*/false).audio);
  EXPECT_FALSE(data::Standardisation::from_config(cfg, /*builtin_audio_encoder=*/true).text);
  const auto on = config::Config::load(std::nullopt, {"features.audio_standardize=true", "features.text_standardize=true"});
  EXPECT_TRUE(data::Standardisation::from_config(on, /*builtin_audio_encoder=*/false).audio);
  EXPECT_TRUE(data::Standardisation::from_config(on, /*builtin_audio_encoder=*/true).text);
  const auto bad = config::Config::load(std::nullopt, {"features.audio_standardize=sometimes"});
  EXPECT_THROW(data::Standardisation::from_config(bad, /*builtin_audio_encoder=*/true), Error);
}

TEST(FeatureStats, MissingStatisticsNameTheFileAndTheFix) {
  testing::ScratchDir dir;
  try {
    data::read_feature_stats(data::feature_stats_stem(dir.path(), data::FeatureKind::Audio), "run `llanim embed-audio` again");
    FAIL() << "no error";
  } catch (const Error& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("audio_stats.json"), std::string::npos) << m;
    EXPECT_NE(m.find("embed-audio"), std::string::npos) << m;
  }
  const auto n = motion::Normalizer::fit(motion::Normalizer::Kind::Standard, torch::tensor({{0.0, 1.0}, {2.0, 5.0}}));
  n.save(data::feature_stats_stem(dir.path(), data::FeatureKind::Text));
  const auto back = data::read_feature_stats(data::feature_stats_stem(dir.path(), data::FeatureKind::Text), "");
  EXPECT_LT(max_abs_diff(back.center(), n.center()), 1e-12);
}

}  // namespace
}  // namespace llanim::train
