// Rows of a 2-D array (a clip's poses, audio feature frames or word vectors) that a training or
// generation stream reads a segment at a time: held in memory, or read on demand from a .npy file
// of a cache (docs/data.md "Training data held in memory"), so that a corpus of GENEA 2023's size is not loaded
// whole. A source may be a window of another (frames dropped at the start or end of a clip),
// shifted with its last row repeated past the end (the look-ahead), and carry a per-column
// affine map (x - center) / scale applied on reading (pose normalisation, feature
// standardisation). Copies share the file or tensor; reading is thread-safe.
#pragma once

#include <filesystem>
#include <memory>

#include <torch/torch.h>

#include "core/util/npy.h"

namespace llanim {

class RowSource {
 public:
  RowSource() = default;
  // The rows of `rows` (N, D), kept as they are (no copy).
  RowSource(torch::Tensor rows);  // NOLINT: implicit, a tensor is a source
  // The rows of a 2-D .npy file; only the header is read now. Error naming the file when it
  // is not a 2-D .npy array.
  static RowSource npy_file(const std::filesystem::path& path);

  bool defined() const { return file_ != nullptr || tensor_.defined(); }
  int64_t rows() const { return count_; }
  int64_t cols() const { return cols_; }
  bool resident() const { return file_ == nullptr; }
  torch::ScalarType stored_dtype() const;   // of the tensor or file, before read()'s float32

  // Rows [lo, hi) (0 <= lo <= hi <= rows()) as float32 (hi - lo, cols()).
  torch::Tensor read(int64_t lo, int64_t hi) const;
  // Every row (for small sources and tests).
  torch::Tensor all() const { return read(0, rows()); }

  // This source's rows [lo, hi).
  RowSource window(int64_t lo, int64_t hi) const;
  // Row t of the result is row t + shift of this one, the last row repeated past the end
  // (rows() stays the same).
  RowSource shifted(int64_t shift) const;
  // The first n rows (n <= rows()) or every row and then the underlying array's last row
  // repeated up to n.
  RowSource resized(int64_t n) const;
  // Rows come out as (x - center) / scale (center, scale: (cols()) float32 arithmetic), then,
  // with `round_to_half`, rounded to float16 and back (the precision the features are held in).
  // Applied after any earlier map.
  RowSource mapped(const torch::Tensor& center, const torch::Tensor& scale, bool round_to_half) const;

 private:
  struct File {
    std::filesystem::path path;
    npy::Header header;
  };
  struct Map {
    torch::Tensor center, scale;   // (D) float32
    bool round_to_half = false;
  };
  torch::Tensor raw(int64_t lo, int64_t hi) const;   // stored rows [offset + lo, offset + hi), no map

  std::shared_ptr<const File> file_;
  torch::Tensor tensor_;
  int64_t offset_ = 0, count_ = 0, cols_ = 0, shift_ = 0;
  int64_t stored_ = 0;                 // rows of the underlying array
  std::vector<Map> maps_;
};

}  // namespace llanim
