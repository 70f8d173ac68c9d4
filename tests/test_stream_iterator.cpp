// Tests of the Transformer-XL style training iterator: stream layout, clip ids at boundaries,
// per-epoch shuffles that depend only on (seed, epoch), seeking, and word-to-frame expansion.
#include <gtest/gtest.h>

#include <set>

#include "core/util/error.h"
#include "test_util.h"
#include "train/stream_iterator.h"

namespace llanim::train {
namespace {

// Clip c has N frames whose pose values encode (clip, frame) so that batches can be decoded.
TrainingClip make_clip(int64_t c, int64_t n, int64_t text_dim = 2) {
  TrainingClip clip;
  clip.name = "clip" + std::to_string(c);
  clip.pose = torch::stack({torch::full({n}, static_cast<float>(c)),
                            torch::arange(n, torch::kFloat32)}, 1);
  for (SpeakerTrack* s : {&clip.main, &clip.interlocutor}) {
    s->audio = torch::full({n, 3}, static_cast<float>(c), torch::kFloat16);
    s->text_words = torch::arange(4 * text_dim, torch::kFloat32).reshape({4, text_dim}).to(torch::kFloat16);
    s->frame_word = torch::arange(n, torch::kInt64).remainder(5) - 1;  // -1, 0, 1, 2, 3, -1, ...
  }
  clip.main.speaker = c;
  clip.interlocutor.speaker = 100 + c;
  return clip;
}

TEST(FrameWordIndex, HalfOpenIntervalsAtThirtyFps) {
  // word 0 covers [0.1, 0.2): frames 3, 4, 5; word 1 [0.2, 0.25): frames 6, 7; gap; word 2 from 0.3.
  auto idx = frame_word_index({0.1, 0.2, 0.3}, {0.2, 0.25, 0.4}, 14, 30.0);
  std::vector<int64_t> want = {-1, -1, -1, 0, 0, 0, 1, 1, -1, 2, 2, 2, -1, -1};
  ASSERT_EQ(idx.numel(), 14);
  for (int64_t t = 0; t < 14; ++t) EXPECT_EQ(idx[t].item<int64_t>(), want[t]) << "frame " << t;
}

TEST(FrameWordIndex, LaterOverlappingWordWinsAndEndIsClipped) {
  auto idx = frame_word_index({0.0, 0.05}, {0.1, 10.0}, 4, 30.0);
  EXPECT_EQ(idx[0].item<int64_t>(), 0);
  EXPECT_EQ(idx[1].item<int64_t>(), 0);
  EXPECT_EQ(idx[2].item<int64_t>(), 1);  // 2/30 = 0.067 >= 0.05: word 1 overrides
  EXPECT_EQ(idx[3].item<int64_t>(), 1);
}

TEST(StreamIterator, StreamsAreContiguousAndCoverTheEpoch) {
  std::vector<TrainingClip> clips;
  for (int64_t c = 0; c < 5; ++c) clips.push_back(make_clip(c, 17 + 3 * c));  // 17..29: 115 frames
  IteratorOptions opt;
  opt.batch = 3;
  opt.segment = 10;
  opt.seed = 4;
  StreamIterator it(clips, opt);
  EXPECT_EQ(it.stream_length(), 115 / 3);
  EXPECT_EQ(it.steps_per_epoch(), 4);
  const auto order = it.epoch_order(0);
  // The epoch's frames in concatenated order, decoded as (clip, frame).
  std::vector<std::pair<int64_t, int64_t>> concat;
  for (int64_t c : order)
    for (int64_t f = 0; f < clips[c].frames(); ++f) concat.push_back({c, f});
  for (int64_t step = 0; step < it.steps_per_epoch(); ++step) {
    ASSERT_TRUE(step > 0 || it.at_epoch_start());
    Batch b = it.next();
    EXPECT_EQ(b.step, step);
    for (int64_t s = 0; s < 3; ++s) {
      for (int64_t w = 0; w < 10; ++w) {
        const int64_t pos = step * 10 + w;
        const bool valid = pos < it.stream_length();
        ASSERT_EQ(b.valid[s][w].item<bool>(), valid);
        if (!valid) {
          EXPECT_EQ(b.clip_ids[s][w].item<int64_t>(), -1);
          continue;
        }
        const auto [c, f] = concat[s * it.stream_length() + pos];
        EXPECT_EQ(b.target[s][w][0].item<float>(), c);
        EXPECT_EQ(b.target[s][w][1].item<float>(), f);
        // clip id = position of the clip in the epoch order
        const int64_t k = std::find(order.begin(), order.end(), c) - order.begin();
        EXPECT_EQ(b.clip_ids[s][w].item<int64_t>(), k);
        EXPECT_EQ(b.main_speaker[s][w].item<int64_t>(), c);
        EXPECT_EQ(b.inter_speaker[s][w].item<int64_t>(), 100 + c);
        EXPECT_EQ(b.main_audio[s][w][1].item<float>(), c);
        const int64_t word = (f % 5) - 1;
        const float want = word < 0 ? 0.f : static_cast<float>(2 * word + 1);
        EXPECT_EQ(b.main_text[s][w][1].item<float>(), want) << "clip " << c << " frame " << f;
      }
    }
  }
  EXPECT_TRUE(it.at_epoch_start());
  EXPECT_EQ(it.epoch(), 1);
}

TEST(StreamIterator, ShuffleDependsOnlyOnSeedAndEpochAndSeekReproduces) {
  std::vector<TrainingClip> clips;
  for (int64_t c = 0; c < 12; ++c) clips.push_back(make_clip(c, 20));
  IteratorOptions opt;
  opt.batch = 2;
  opt.segment = 7;
  StreamIterator a(clips, opt), b(clips, opt);
  EXPECT_NE(a.epoch_order(0), a.epoch_order(1));
  const auto order3 = a.epoch_order(3);
  std::set<int64_t> seen(order3.begin(), order3.end());
  EXPECT_EQ(seen.size(), 12u);  // a permutation
  opt.seed = 2;
  StreamIterator c(clips, opt);
  EXPECT_NE(a.epoch_order(0), c.epoch_order(0));
  // Walk a to epoch 2 step 5; seek b there directly: the same batch follows.
  while (!(a.epoch() == 2 && a.step() == 5)) a.next();
  b.seek(2, 5);
  Batch x = a.next(), y = b.next();
  EXPECT_TRUE(torch::equal(x.target, y.target));
  EXPECT_TRUE(torch::equal(x.clip_ids, y.clip_ids));
  EXPECT_TRUE(torch::equal(x.main_text, y.main_text));
  EXPECT_THROW(b.seek(0, b.steps_per_epoch()), Error);
}

TEST(StreamIterator, UnshuffledDropLastIsTheAuthorsIterator) {
  // train.shuffle: false, train.last_segment: drop: the clips in their order every epoch, and
  // Transformer-XL's range(0, L - W, W): streams of L = 40 frames in segments of 10 give 3 steps,
  // not 4, and L = 41 gives 4 (the 41st frame never trains).
  std::vector<TrainingClip> clips;
  for (int64_t c = 0; c < 4; ++c) clips.push_back(make_clip(c, 20));
  IteratorOptions opt;
  opt.batch = 2;
  opt.segment = 10;
  opt.shuffle = false;
  opt.drop_last = true;
  StreamIterator it(clips, opt);
  EXPECT_EQ(it.stream_length(), 40);
  EXPECT_EQ(it.steps_per_epoch(), 3);
  EXPECT_EQ(it.epoch_order(0), (std::vector<int64_t>{0, 1, 2, 3}));
  EXPECT_EQ(it.epoch_order(7), it.epoch_order(0));
  for (int64_t step = 0; step < 3; ++step) {
    const Batch b = it.next();
    EXPECT_TRUE(b.valid.all().item<bool>()) << "every dropped-last segment is full";
    // stream 1 starts at frame 40 of the concatenation: clip 2, frame 0.
    EXPECT_EQ(b.target[1][0][0].item<float>(), 2 + (step * 10) / 20);
    EXPECT_EQ(b.target[1][0][1].item<float>(), (step * 10) % 20);
  }
  EXPECT_TRUE(it.at_epoch_start());
  clips.push_back(make_clip(4, 2));   // 82 frames: streams of 41
  StreamIterator longer(clips, opt);
  EXPECT_EQ(longer.steps_per_epoch(), 4);
  opt.drop_last = false;
  EXPECT_EQ(StreamIterator(clips, opt).steps_per_epoch(), 5);
  // Streams shorter than one segment leave nothing once the last is dropped.
  opt.drop_last = true;
  opt.segment = 50;
  try {
    StreamIterator none(clips, opt);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("train.last_segment"), std::string::npos) << e.what();
  }
}

TEST(StreamIterator, RejectsMisalignedFeatures) {
  std::vector<TrainingClip> clips = {make_clip(0, 20), make_clip(1, 20)};
  clips[1].interlocutor.audio = torch::zeros({19, 3});
  IteratorOptions opt;
  opt.batch = 2;
  try {
    StreamIterator it(clips, opt);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("clip1"), std::string::npos) << e.what();
  }
  opt.use_audio = false;
  EXPECT_NO_THROW(StreamIterator(clips, opt));
  opt.batch = 100;
  EXPECT_THROW(StreamIterator(clips, opt), Error);
}

TEST(StreamIterator, ShardsTogetherAreTheSingleProcessBatch) {
  std::vector<TrainingClip> clips;
  for (int64_t c = 0; c < 5; ++c) clips.push_back(make_clip(c, 30 + 7 * c));
  IteratorOptions opt;
  opt.batch = 4;
  opt.segment = 9;
  opt.seed = 3;
  StreamIterator whole(clips, opt);
  std::vector<StreamIterator> shards;
  for (int64_t r = 0; r < 2; ++r) {
    IteratorOptions o = opt;
    o.shard = r;
    o.shards = 2;
    shards.emplace_back(clips, o);
    EXPECT_EQ(shards.back().local_batch(), 2);
    EXPECT_EQ(shards.back().steps_per_epoch(), whole.steps_per_epoch());
  }
  for (int64_t s = 0; s < whole.steps_per_epoch() + 2; ++s) {   // into the next epoch's new order
    const Batch w = whole.next();
    const Batch a = shards[0].next(), b = shards[1].next();
    for (auto field : {&Batch::target, &Batch::main_audio, &Batch::inter_text, &Batch::clip_ids, &Batch::valid,
                       &Batch::main_speaker}) {
      ASSERT_EQ((a.*field).size(0), 2);
      EXPECT_TRUE(torch::equal(torch::cat({a.*field, b.*field}), w.*field)) << "step " << s;
    }
  }
  IteratorOptions odd = opt;
  odd.shards = 3;
  try {
    StreamIterator bad(clips, odd);
    FAIL() << "a batch of 4 over 3 shards must be an error";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("cannot be split evenly over 3"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace llanim::train
