// The training data iterator: Transformer-XL's language-model iterator applied to motion. The
// clips of an epoch (in a seeded per-epoch shuffled order, or in their order) are concatenated into one long
// sequence of frames and cut into B contiguous streams of equal length; each step takes the next
// W frames of every stream. A stream that crosses a clip boundary inside or between segments
// keeps its memory: the model masks memory frames of another clip (clip ids), it is not zeroed.
//
// Features are held per clip at their storage resolution (audio per frame, text per word with a
// frame -> word index) as RowSources (core/util/row_source.h): read from the caches' .npy files a
// segment at a time (or held in memory) and expanded to (B, W, D) float32 only for the current
// segment, so that a corpus of GENEA 2023's size is never loaded whole (docs/performance.md
// "Memory").
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include <torch/torch.h>

#include "core/util/row_source.h"

namespace llanim::train {

// One speaker's inputs for a whole clip.
struct SpeakerTrack {
  RowSource audio;           // (N, Da) rows; undefined when audio is not used
  RowSource text_words;      // (n_words, Dt) rows; undefined when text is not used
  torch::Tensor frame_word;  // (N,) int64: word index of each frame, -1 where no word is spoken
  int64_t speaker = 0;       // speaker id
};

// One training example: the predicted agent's motion and both speakers' inputs, frame-aligned.
struct TrainingClip {
  std::string name;          // e.g. "trn_2023_v0_000" or "trn_2023_v0_000 (swapped)"
  RowSource pose;            // (N, P) rows, normalised when read
  SpeakerTrack main, interlocutor;
  int64_t frames() const { return pose.rows(); }
};

// Frame -> word index for N frames at `fps`: frame t gets word w when start_w <= t/fps < end_w;
// where words overlap (ASR timings) the later word wins; -1 where no word is spoken.
// starts, ends: seconds, one per word, in time order.
torch::Tensor frame_word_index(const std::vector<double>& starts, const std::vector<double>& ends,
                               int64_t num_frames, double fps);

// Frames [lo, hi) of a speaker's features as (hi - lo, D) float32: audio rows, and word
// embeddings expanded to frames (zeros where no word is spoken). Frames past the end are zero.
torch::Tensor audio_frames(const SpeakerTrack& s, int64_t lo, int64_t hi);
torch::Tensor text_frames(const SpeakerTrack& s, int64_t lo, int64_t hi);

// One segment for all B streams (for this shard's B / shards streams).
struct Batch {
  torch::Tensor main_audio, main_text;   // (B, W, Da), (B, W, Dt) float32 (undefined if unused)
  torch::Tensor inter_audio, inter_text; // the interlocutor's, same shapes
  torch::Tensor main_speaker, inter_speaker;  // (B, W) int64 speaker id per frame
  torch::Tensor target;     // (B, W, P) float32 normalised pose
  torch::Tensor clip_ids;   // (B, W) int64: position of the frame's clip in the epoch order, -1 pad
  torch::Tensor valid;      // (B, W) bool: false on padding after the end of a stream
  int64_t epoch = 0, step = 0;
};

struct IteratorOptions {
  int64_t batch = 32;       // B streams
  int64_t segment = 90;     // W frames per step
  bool shuffle = true;      // per-epoch shuffle of the clip order (train.shuffle); false: the clips' order
  // train.last_segment: drop = the last segment of every stream is left out, full or not, as
  // Transformer-XL's language-model iterator (and the authors' code) does: steps =
  // ceil(L / W) - 1 for streams of L frames; pad = every frame is trained, the last segment
  // padded (invalid frames) when L is not a multiple of W.
  bool drop_last = false;
  uint64_t seed = 1;        // the order of epoch e depends only on (seed, e)
  bool use_audio = true, use_text = true;
  // Data-parallel shard: the B streams are laid out as for one process and this iterator yields
  // only the contiguous block [shard * B / shards, (shard + 1) * B / shards) of them, so the
  // shards of one step together are exactly the single-process batch. B must divide evenly.
  int64_t shard = 0, shards = 1;
};

class StreamIterator {
 public:
  // Error when there are fewer frames than streams, or the clips disagree on feature dims.
  StreamIterator(std::vector<TrainingClip> clips, IteratorOptions options);

  // Positions the iterator at (epoch, step); step 0 starts the epoch (and reshuffles).
  void seek(int64_t epoch, int64_t step);
  // The next segment; moves to the next epoch after the last step of one.
  Batch next();
  // True when the next call to next() starts a new epoch (the memory must be reset).
  bool at_epoch_start() const { return step_ == 0; }

  int64_t epoch() const { return epoch_; }
  int64_t step() const { return step_; }
  int64_t steps_per_epoch() const { return steps_per_epoch_; }
  int64_t stream_length() const { return stream_length_; }  // frames per stream per epoch
  int64_t frames_per_epoch() const { return stream_length_ * options_.batch; }  // all shards
  int64_t local_batch() const { return options_.batch / options_.shards; }     // streams of this shard
  const std::vector<TrainingClip>& clips() const { return clips_; }
  // The clip order of an epoch (indices into clips()).
  std::vector<int64_t> epoch_order(int64_t epoch) const;

 private:
  struct Span {              // frames [begin, end) of the concatenated epoch are clip `clip`
    int64_t begin, end, clip, order;
  };
  void build_epoch(int64_t epoch);

  std::vector<TrainingClip> clips_;
  IteratorOptions options_;
  std::vector<Span> spans_;  // of the current epoch, in order
  int64_t built_epoch_ = -1;
  int64_t epoch_ = 0, step_ = 0;
  int64_t total_frames_ = 0, stream_length_ = 0, steps_per_epoch_ = 0;
  int64_t audio_dim_ = 0, text_dim_ = 0, pose_dim_ = 0;
};

}  // namespace llanim::train
