// Fuzz target: GENEA transcripts (data/tsv.h) and word-timed JSON / TSV (data/word_transcript.h).
#include "data/tsv.h"
#include "data/word_transcript.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  llanim::fuzz::expect_only_llanim_errors([&] { llanim::data::parse_transcript(text, "fuzz.tsv"); });
  llanim::fuzz::expect_only_llanim_errors([&] { llanim::data::parse_word_transcript(text, "fuzz.json"); });
  return 0;
}
