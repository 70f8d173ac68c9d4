# Fuzz targets for llanim's readers: libFuzzer with clang, AddressSanitizer and
# UndefinedBehaviorSanitizer (fuzz/README.md). A project of its own, built by scripts/fuzz.sh into
# build-fuzz/: the reader sources are compiled again, instrumented, against the same libraries as
# the main build.
cmake_minimum_required(VERSION 3.18)
project(llanim_fuzz LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
if(NOT CMAKE_CXX_COMPILER_ID MATCHES "Clang")
  message(FATAL_ERROR "the fuzz targets need clang (scripts/fuzz.sh configures it)")
endif()
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo CACHE STRING "Build type" FORCE)
endif()

find_package(Torch REQUIRED)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(OpenMP REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(SAMPLERATE REQUIRED IMPORTED_TARGET samplerate)

get_filename_component(ROOT ${CMAKE_SOURCE_DIR}/.. ABSOLUTE)
# vptr checks need RTTI of every class on the path, and LibTorch's come without instrumentation.
set(SANITIZE -fsanitize=address,undefined -fno-sanitize=vptr -fno-sanitize-recover=undefined -fno-omit-frame-pointer)

set(DEFAULTS_CPP ${CMAKE_BINARY_DIR}/generated/default_config.cpp)
add_custom_command(
  OUTPUT ${DEFAULTS_CPP}
  COMMAND ${CMAKE_COMMAND} -DIN=${ROOT}/configs/default.yaml -DOUT=${DEFAULTS_CPP} -P ${ROOT}/cmake/embed_text.cmake
  DEPENDS ${ROOT}/configs/default.yaml ${ROOT}/cmake/embed_text.cmake)

# The readers and what they need, instrumented for coverage and the sanitizers.
add_library(llanim_readers STATIC
  ${ROOT}/core/util/error.cpp ${ROOT}/core/util/fs.cpp ${ROOT}/core/util/json_file.cpp ${ROOT}/core/util/npy.cpp
  ${ROOT}/core/util/dtype.cpp
  ${ROOT}/core/config/config.cpp ${DEFAULTS_CPP}
  ${ROOT}/core/motion/bvh.cpp ${ROOT}/core/motion/skeleton.cpp ${ROOT}/core/motion/rotations.cpp
  ${ROOT}/core/motion/forward_kinematics.cpp
  ${ROOT}/core/audio/audio_io.cpp
  ${ROOT}/core/llm/llama_weights.cpp ${ROOT}/core/llm/llama_weights_gguf.cpp ${ROOT}/core/llm/llama_weights_llama2c.cpp
  ${ROOT}/core/llm/llama_weights_safetensors.cpp ${ROOT}/core/model/bf16_gemm.cpp
  ${ROOT}/data/genea.cpp ${ROOT}/data/tsv.cpp ${ROOT}/data/word_transcript.cpp
  ${ROOT}/eval/torch_pickle.cpp ${ROOT}/eval/study.cpp ${ROOT}/eval/study_rating.cpp ${ROOT}/eval/text_format.cpp
  ${ROOT}/eval/statistics.cpp)
target_include_directories(llanim_readers PUBLIC ${ROOT})
target_compile_options(llanim_readers PUBLIC ${TORCH_CXX_FLAGS} ${SANITIZE} PRIVATE -fsanitize=fuzzer-no-link)
target_precompile_headers(llanim_readers PRIVATE ${ROOT}/core/pch.h)
target_link_libraries(llanim_readers PUBLIC ${TORCH_LIBRARIES} yaml-cpp spdlog::spdlog nlohmann_json::nlohmann_json
  PkgConfig::SNDFILE PkgConfig::SAMPLERATE OpenMP::OpenMP_CXX ${CMAKE_DL_LIBS})

set(LLANIM_FUZZ_TARGETS bvh tsv metadata config npy safetensors gguf llama2c torch_pickle wav study)
foreach(t ${LLANIM_FUZZ_TARGETS})
  # The sanitizer runtime options and leak suppressions of the sanitizer build, shared.
  add_executable(fuzz_${t} ${CMAKE_SOURCE_DIR}/fuzz_${t}.cpp ${ROOT}/apps/sanitizer_options.cpp)
  target_compile_options(fuzz_${t} PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_${t} PRIVATE -fsanitize=fuzzer ${SANITIZE})
  target_link_libraries(fuzz_${t} PRIVATE llanim_readers)
endforeach()
