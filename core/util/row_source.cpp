// Rows held in memory or read from a .npy file on demand (row_source.h).
#include "core/util/row_source.h"

#include <algorithm>

#include "core/util/error.h"

namespace llanim {

RowSource::RowSource(torch::Tensor rows) : tensor_(std::move(rows)) {
  if (!tensor_.defined()) return;
  if (tensor_.dim() != 2) throw Error("RowSource: expected (N, D) rows, got " + c10::str(tensor_.sizes()));
  count_ = stored_ = tensor_.size(0);
  cols_ = tensor_.size(1);
}

RowSource RowSource::npy_file(const std::filesystem::path& path) {
  auto f = std::make_shared<File>();
  f->path = path;
  f->header = npy::read_header(path);
  if (f->header.shape.size() != 2)
    fail(path, "expected a 2-D .npy array, got " + std::to_string(f->header.shape.size()) + "-D");
  RowSource r;
  r.count_ = r.stored_ = f->header.shape[0];
  r.cols_ = f->header.shape[1];
  r.file_ = std::move(f);
  return r;
}

torch::ScalarType RowSource::stored_dtype() const {
  return file_ ? file_->header.dtype : tensor_.defined() ? tensor_.scalar_type() : torch::kFloat32;
}

torch::Tensor RowSource::raw(int64_t lo, int64_t hi) const {
  // Result row t is stored row min(offset + t + shift, stored - 1).
  const int64_t a = offset_ + lo + shift_, b = offset_ + hi + shift_;
  const int64_t last = stored_ - 1, in_hi = std::min(b, stored_), in_lo = std::min(a, in_hi);
  torch::Tensor in;
  if (in_hi > in_lo) in = file_ ? npy::read_rows(file_->path, file_->header, in_lo, in_hi) : tensor_.slice(0, in_lo, in_hi);
  const int64_t repeat = (b - a) - (in_hi - in_lo);
  if (repeat <= 0) return in;
  const torch::Tensor tail = file_ ? npy::read_rows(file_->path, file_->header, last, last + 1) : tensor_.slice(0, last, last + 1);
  const torch::Tensor rep = tail.expand({repeat, cols_});
  return in.defined() ? torch::cat({in, rep}) : rep.contiguous();
}

torch::Tensor RowSource::read(int64_t lo, int64_t hi) const {
  if (!defined()) throw Error("RowSource: reading rows of an empty source");
  if (lo < 0 || hi < lo || hi > count_)
    throw Error("RowSource: rows [" + std::to_string(lo) + ", " + std::to_string(hi) + ") of " + std::to_string(count_));
  torch::Tensor x = hi > lo && stored_ > 0 ? raw(lo, hi).to(torch::kFloat32) : torch::zeros({hi - lo, cols_});
  for (const Map& m : maps_) {
    x = (x - m.center) / m.scale;
    if (m.round_to_half) x = x.to(torch::kFloat16).to(torch::kFloat32);
  }
  return x.is_contiguous() ? x : x.contiguous();
}

RowSource RowSource::window(int64_t lo, int64_t hi) const {
  if (lo < 0 || hi < lo || hi > count_)
    throw Error("RowSource: window [" + std::to_string(lo) + ", " + std::to_string(hi) + ") of " + std::to_string(count_));
  RowSource r = *this;
  r.offset_ += lo;
  r.count_ = hi - lo;
  return r;
}

RowSource RowSource::resized(int64_t n) const {
  if (n < 0) throw Error("RowSource: resized to " + std::to_string(n) + " rows");
  if (n <= count_) return window(0, n);
  if (count_ == 0) throw Error("RowSource: cannot repeat the last row of an empty source");
  RowSource r = *this;
  r.count_ = n;   // rows past the underlying array's end repeat its last row (raw())
  return r;
}

RowSource RowSource::shifted(int64_t shift) const {
  RowSource r = *this;
  r.shift_ += shift;
  return r;
}

RowSource RowSource::mapped(const torch::Tensor& center, const torch::Tensor& scale, bool round_to_half) const {
  if (center.numel() != cols_ || scale.numel() != cols_)
    throw Error("RowSource: a map of " + std::to_string(center.numel()) + " columns on rows of " + std::to_string(cols_));
  RowSource r = *this;
  r.maps_.push_back({center.to(torch::kFloat32).reshape({cols_}), scale.to(torch::kFloat32).reshape({cols_}), round_to_half});
  return r;
}

}  // namespace llanim
