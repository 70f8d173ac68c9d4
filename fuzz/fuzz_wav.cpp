// Fuzz target: audio files through libsndfile and llanim's checks (core/audio/audio_io.h).
#include "core/audio/audio_io.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = llanim::fuzz::write_input("fuzz.wav", data, size);
  llanim::fuzz::expect_only_llanim_errors([&] {
    const auto info = llanim::audio::read_audio_info(path);
    if (info.seconds() < 30.0) llanim::audio::read_audio_16k(path, llanim::audio::ResampleQuality::SincFastest);
  });
  return 0;
}
