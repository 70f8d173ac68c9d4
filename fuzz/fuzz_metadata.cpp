// Fuzz target: a split's metadata.csv (data/genea.h, read_split) in an otherwise empty layout.
#include <filesystem>

#include "data/genea.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  namespace fs = std::filesystem;
  const fs::path root = llanim::fuzz::scratch() / "corpus";
  fs::create_directories(root / "trn");
  llanim::fuzz::write_input("corpus/trn/metadata.csv", data, size);
  llanim::fuzz::expect_only_llanim_errors([&] { llanim::data::read_split(root, "trn"); });
  return 0;
}
