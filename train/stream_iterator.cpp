// Transformer-XL style stream iterator over training clips (see stream_iterator.h).
#include "train/stream_iterator.h"

#include <algorithm>
#include <cmath>
#include <random>

#include "core/util/error.h"

namespace llanim::train {

torch::Tensor frame_word_index(const std::vector<double>& starts, const std::vector<double>& ends,
                               int64_t num_frames, double fps) {
  if (starts.size() != ends.size()) throw Error("frame_word_index: starts and ends differ in length");
  auto index = torch::full({num_frames}, -1, torch::kInt64);
  auto* out = index.data_ptr<int64_t>();
  for (size_t w = 0; w < starts.size(); ++w) {
    // Frames t with start <= t / fps < end, i.e. ceil(start * fps) <= t < ceil(end * fps). The
    // small epsilon keeps a word that starts exactly on a frame time (0.1 s at 30 fps is 3.0000004
    // frames in floating point) on that frame.
    const double eps = 1e-9;
    const int64_t t0 = std::max<int64_t>(0, static_cast<int64_t>(std::ceil(starts[w] * fps - eps)));
    const int64_t t1 = std::min<int64_t>(num_frames, static_cast<int64_t>(std::ceil(ends[w] * fps - eps)));
    for (int64_t t = t0; t < t1; ++t) out[t] = static_cast<int64_t>(w);  // later words win
  }
  return index;
}

torch::Tensor audio_frames(const SpeakerTrack& s, int64_t lo, int64_t hi) {
  const int64_t n = s.audio.rows(), end = std::min(hi, n);
  auto rows = s.audio.read(std::min(lo, n), end);
  if (end - lo < hi - lo) rows = torch::cat({rows, torch::zeros({hi - std::max(lo, end), s.audio.cols()})});
  return rows;
}

torch::Tensor text_frames(const SpeakerTrack& s, int64_t lo, int64_t hi) {
  const int64_t n = s.frame_word.size(0), end = std::min(hi, n);
  auto idx = s.frame_word.slice(0, std::min(lo, n), end);
  if (end - lo < hi - lo) idx = torch::cat({idx, torch::full({hi - std::max(lo, end)}, -1, torch::kInt64)});
  const auto spoken = idx.ge(0);
  if (s.text_words.rows() == 0 || !spoken.any().item<bool>()) return torch::zeros({hi - lo, s.text_words.cols()});
  // Only the words of these frames are read (they are consecutive).
  const int64_t first = idx.masked_select(spoken).min().item<int64_t>(), last = idx.max().item<int64_t>();
  const auto rows = s.text_words.read(first, last + 1).index_select(0, (idx - first).clamp_min(0));
  return rows * spoken.unsqueeze(1).to(torch::kFloat32);
}

StreamIterator::StreamIterator(std::vector<TrainingClip> clips, IteratorOptions options)
    : clips_(std::move(clips)), options_(options) {
  if (clips_.empty()) throw Error("training data: no clips");
  if (options_.batch < 1 || options_.segment < 1)
    throw Error("training data: batch and segment length must be positive");
  if (options_.shards < 1 || options_.shard < 0 || options_.shard >= options_.shards)
    throw Error("training data: shard " + std::to_string(options_.shard) + " of " + std::to_string(options_.shards) +
                " does not exist");
  if (options_.batch % options_.shards != 0)
    throw Error("training data: a batch of " + std::to_string(options_.batch) + " streams cannot be split evenly over " +
                std::to_string(options_.shards) + " processes (make train.batch a multiple of the world size)");
  pose_dim_ = clips_[0].pose.cols();
  for (const auto& c : clips_) {
    const int64_t n = c.frames();
    auto check_track = [&](const SpeakerTrack& s, const char* who) {
      if (options_.use_audio) {
        if (!s.audio.defined() || s.audio.rows() != n)
          throw Error(c.name + ": " + who + " audio features must be (" + std::to_string(n) +
                      ", D) to match the motion's frame count");
        if (audio_dim_ == 0) audio_dim_ = s.audio.cols();
        if (s.audio.cols() != audio_dim_)
          throw Error(c.name + ": audio feature dim " + std::to_string(s.audio.cols()) +
                      " differs from " + std::to_string(audio_dim_));
      }
      if (options_.use_text) {
        if (!s.text_words.defined() || !s.frame_word.defined() || s.frame_word.size(0) != n)
          throw Error(c.name + ": " + who + " text features need word embeddings and a frame index of " +
                      std::to_string(n) + " frames");
        if (text_dim_ == 0) text_dim_ = s.text_words.cols();
        if (s.text_words.cols() != text_dim_)
          throw Error(c.name + ": text feature dim " + std::to_string(s.text_words.cols()) +
                      " differs from " + std::to_string(text_dim_));
        if (n > 0 && s.frame_word.max().item<int64_t>() >= s.text_words.rows())
          throw Error(c.name + ": frame index points past the word embeddings");
      }
    };
    if (!c.pose.defined() || c.pose.cols() != pose_dim_)
      throw Error(c.name + ": pose must be (N, " + std::to_string(pose_dim_) + ")");
    check_track(c.main, "main agent");
    check_track(c.interlocutor, "interlocutor");
    total_frames_ += n;
  }
  stream_length_ = total_frames_ / options_.batch;  // the remainder is dropped, as in TXL
  if (stream_length_ < 1)
    throw Error("training data: " + std::to_string(total_frames_) + " frames cannot fill " +
                std::to_string(options_.batch) + " streams");
  steps_per_epoch_ = (stream_length_ + options_.segment - 1) / options_.segment - (options_.drop_last ? 1 : 0);
  if (steps_per_epoch_ < 1)
    throw Error("training data: " + std::to_string(total_frames_) + " frames in " + std::to_string(options_.batch) +
                " streams of " + std::to_string(stream_length_) + " frames leave no segment of " +
                std::to_string(options_.segment) + " frames once the last one is dropped (train.last_segment: drop)");
}

std::vector<int64_t> StreamIterator::epoch_order(int64_t epoch) const {
  std::vector<int64_t> order(clips_.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = static_cast<int64_t>(i);
  if (!options_.shuffle) return order;
  // Fisher-Yates with a 64-bit Mersenne twister seeded from (seed, epoch): the same order on
  // every platform and after a resume (std::shuffle's algorithm is implementation-defined).
  std::mt19937_64 rng(options_.seed * 0x9E3779B97F4A7C15ULL + static_cast<uint64_t>(epoch) + 1);
  for (size_t i = order.size(); i > 1; --i) {
    const size_t j = static_cast<size_t>(rng() % i);
    std::swap(order[i - 1], order[j]);
  }
  return order;
}

void StreamIterator::build_epoch(int64_t epoch) {
  if (built_epoch_ == epoch) return;
  spans_.clear();
  int64_t pos = 0, k = 0;
  for (int64_t c : epoch_order(epoch)) {
    const int64_t n = clips_[static_cast<size_t>(c)].frames();
    spans_.push_back({pos, pos + n, c, k++});
    pos += n;
  }
  built_epoch_ = epoch;
}

void StreamIterator::seek(int64_t epoch, int64_t step) {
  if (epoch < 0 || step < 0 || step >= steps_per_epoch_)
    throw Error("training data: cannot seek to epoch " + std::to_string(epoch) + " step " +
                std::to_string(step) + " (" + std::to_string(steps_per_epoch_) + " steps per epoch)");
  epoch_ = epoch;
  step_ = step;
}

Batch StreamIterator::next() {
  build_epoch(epoch_);
  const int64_t B = local_batch(), W = options_.segment, first_stream = options_.shard * B;
  Batch b;
  b.epoch = epoch_;
  b.step = step_;
  b.target = torch::zeros({B, W, pose_dim_});
  b.clip_ids = torch::full({B, W}, -1, torch::kInt64);
  b.valid = torch::zeros({B, W}, torch::kBool);
  b.main_speaker = torch::zeros({B, W}, torch::kInt64);
  b.inter_speaker = torch::zeros({B, W}, torch::kInt64);
  if (options_.use_audio) {
    b.main_audio = torch::zeros({B, W, audio_dim_});
    b.inter_audio = torch::zeros({B, W, audio_dim_});
  }
  if (options_.use_text) {
    b.main_text = torch::zeros({B, W, text_dim_});
    b.inter_text = torch::zeros({B, W, text_dim_});
  }
  const int64_t seg_begin = step_ * W;
  const int64_t seg_end = std::min(seg_begin + W, stream_length_);
  for (int64_t s = 0; s < B; ++s) {
    const int64_t stream = first_stream + s;
    const int64_t g0 = stream * stream_length_ + seg_begin, g1 = stream * stream_length_ + seg_end;
    // First span containing g0, then walk forward.
    auto it = std::upper_bound(spans_.begin(), spans_.end(), g0,
                               [](int64_t g, const Span& sp) { return g < sp.end; });
    for (int64_t g = g0; g < g1 && it != spans_.end(); ++it) {
      const int64_t lo = g - it->begin, hi = std::min(g1, it->end) - it->begin;
      const int64_t a = g - g0, len = hi - lo;
      const TrainingClip& clip = clips_[static_cast<size_t>(it->clip)];
      auto dst = [&](const torch::Tensor& t) { return t.select(0, s).slice(0, a, a + len); };
      dst(b.target).copy_(clip.pose.read(lo, hi));
      dst(b.clip_ids).fill_(it->order);
      dst(b.valid).fill_(true);
      dst(b.main_speaker).fill_(clip.main.speaker);
      dst(b.inter_speaker).fill_(clip.interlocutor.speaker);
      if (options_.use_audio) {
        dst(b.main_audio).copy_(audio_frames(clip.main, lo, hi));
        dst(b.inter_audio).copy_(audio_frames(clip.interlocutor, lo, hi));
      }
      if (options_.use_text) {
        dst(b.main_text).copy_(text_frames(clip.main, lo, hi));
        dst(b.inter_text).copy_(text_frames(clip.interlocutor, lo, hi));
      }
      g += len;
    }
  }
  if (++step_ == steps_per_epoch_) {
    step_ = 0;
    ++epoch_;
  }
  return b;
}

}  // namespace llanim::train
