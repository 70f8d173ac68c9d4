// NumPy .npy files (format 1.0/2.0, C order, little endian) <-> torch tensors, so caches and
// exported features open directly with numpy.load in Python.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include <torch/torch.h>

namespace llanim::npy {

// Supported dtypes: float16 (<f2), float32 (<f4), float64 (<f8), int32 (<i4), int64 (<i8),
// uint8 (|u1), bool (|b1). Errors name the file: bad magic, unsupported dtype, Fortran order,
// truncated data.
torch::Tensor load(const std::filesystem::path& path);
// Parses an in-memory .npy image; `name` is used in error messages.
torch::Tensor parse(const std::string& bytes, const std::string& name);

// The header of a .npy file: what `load` would read, without reading the data.
struct Header {
  torch::ScalarType dtype = torch::kFloat32;
  size_t item_size = 4;
  std::vector<int64_t> shape;
  size_t data_offset = 0;   // bytes before the first element
};
// Reads and checks the header of `path` (its data must fit the file); errors as `load`.
Header read_header(const std::filesystem::path& path);
// Rows [lo, hi) of the 2-D array of `path` (header `h`, from read_header), read with pread:
// (hi - lo, shape[1]) in the file's dtype. Error naming the file when it is shorter than its
// header says (changed since the header was read).
torch::Tensor read_rows(const std::filesystem::path& path, const Header& h, int64_t lo, int64_t hi);

// Writes atomically (temporary name, then rename). The tensor is made contiguous on CPU first.
void save(const std::filesystem::path& path, const torch::Tensor& tensor);
std::string serialize(const torch::Tensor& tensor);

}  // namespace llanim::npy
