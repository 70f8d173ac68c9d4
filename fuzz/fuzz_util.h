// Shared helpers of the fuzz targets (fuzz/README.md): the input as a file in a per-process
// scratch directory, for readers that take a path, and the rule every target checks: a reader
// may reject any input, but only with llanim::Error (a one-line message naming the file); any
// other exception, a crash, a leak or undefined behaviour is a finding.
#pragma once

#include <unistd.h>

#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "core/util/error.h"

namespace llanim::fuzz {

inline const std::filesystem::path& scratch() {
  static const std::filesystem::path dir = [] {
    const std::filesystem::path base = std::filesystem::exists("/dev/shm") ? "/dev/shm" : "/tmp";
    auto d = base / ("llanim-fuzz-" + std::to_string(::getpid()));
    std::filesystem::create_directories(d);
    return d;
  }();
  return dir;
}

inline std::filesystem::path write_input(const std::string& name, const uint8_t* data, size_t size) {
  const auto p = scratch() / name;
  std::ofstream(p, std::ios::binary).write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  return p;
}

// Runs `read`; an llanim::Error is the expected way to reject an input.
template <class F>
void expect_only_llanim_errors(F&& read) {
  try {
    read();
  } catch (const llanim::Error&) {
  }
}

}  // namespace llanim::fuzz
