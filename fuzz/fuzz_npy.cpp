// Fuzz target: .npy arrays (core/util/npy.h).
#include "core/util/npy.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  llanim::fuzz::expect_only_llanim_errors(
      [&] { llanim::npy::parse(std::string(reinterpret_cast<const char*>(data), size), "fuzz.npy"); });
  return 0;
}
