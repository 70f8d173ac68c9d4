// Fuzz target: user-study response CSVs (eval/study.h), and the analysis of what is accepted.
#include "eval/study.h"
#include "fuzz/fuzz_util.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const auto path = llanim::fuzz::write_input("fuzz.csv", data, size);
  llanim::fuzz::expect_only_llanim_errors([&] {
    const auto responses = llanim::eval::read_study_responses(path);
    if (responses.size() <= 200) llanim::eval::analyse_study(responses, path);
  });
  return 0;
}
