// Fuzz target: the torch checkpoint reader (eval/torch_pickle.h). The input is data.pkl of a
// torch zip archive whose record data/0 holds 64 bytes, so the pickle interpreter, the storage
// and the tensor view checks are what is fuzzed (the zip container is LibTorch's own reader).
#include <caffe2/serialize/inline_container.h>

#include "eval/torch_pickle.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = llanim::fuzz::scratch() / "fuzz.pt";
  {
    caffe2::serialize::PyTorchStreamWriter writer(path.string());
    writer.writeRecord("data.pkl", data, size);
    const std::string storage(64, '\x01');
    writer.writeRecord("data/0", storage.data(), storage.size());
    writer.writeEndOfFile();
  }
  llanim::fuzz::expect_only_llanim_errors([&] {
    const auto v = llanim::eval::read_torch_pickle(path);
    v.repr();
    llanim::fuzz::expect_only_llanim_errors([&] { llanim::eval::state_dict(v); });
  });
  return 0;
}
