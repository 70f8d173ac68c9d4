// NumPy .npy files (format 1.0/2.0, C order, little endian) <-> torch tensors, so caches and
// exported features open directly with numpy.load in Python.
#pragma once

#include <filesystem>
#include <string>

#include <torch/torch.h>

namespace llanim::npy {

// Supported dtypes: float16 (<f2), float32 (<f4), float64 (<f8), int32 (<i4), int64 (<i8),
// uint8 (|u1), bool (|b1). Errors name the file: bad magic, unsupported dtype, Fortran order,
// truncated data.
torch::Tensor load(const std::filesystem::path& path);
// Parses an in-memory .npy image; `name` is used in error messages.
torch::Tensor parse(const std::string& bytes, const std::string& name);

// Writes atomically (temporary name, then rename). The tensor is made contiguous on CPU first.
void save(const std::filesystem::path& path, const torch::Tensor& tensor);
std::string serialize(const torch::Tensor& tensor);

}  // namespace llanim::npy
