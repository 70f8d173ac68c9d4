# llanim: speech-to-gesture training and evaluation (LLAnimation) in C++17 / LibTorch.
#
# One static library per module (core, data, train, eval), one `llanim` executable with
# subcommands, one GoogleTest binary registered with CTest. Sources are globbed per module,
# so adding a file to a module needs no edit here.
cmake_minimum_required(VERSION 3.18)
project(llanim VERSION 0.1.0 LANGUAGES C CXX)

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

find_package(Torch REQUIRED)            # LibTorch (Debian libtorch-dev, CPU)
find_package(yaml-cpp REQUIRED)
find_package(spdlog REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(GTest REQUIRED)
find_package(Threads REQUIRED)
# at::parallel_for is a header template: it splits work over LibTorch's OpenMP threads only in
# translation units compiled with OpenMP (_OPENMP defined); without it every llanim kernel runs on
# one thread (docs/performance.md "Our own kernels and OpenMP").
find_package(OpenMP REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(SNDFILE REQUIRED IMPORTED_TARGET sndfile)
pkg_check_modules(SAMPLERATE REQUIRED IMPORTED_TARGET samplerate)
# Word timings from speech (data/speech/, docs/speech.md): Debian's pocketsphinx 0.8+5prealpha and
# sphinxbase. Unlike sentencepiece it shares no library with LibTorch, so it links directly
# (docs/platform.md "pocketsphinx lives beside LibTorch").
pkg_check_modules(POCKETSPHINX REQUIRED IMPORTED_TARGET pocketsphinx)
# Debian's pocketsphinx.pc names /usr/include/sphinxbase, which does not exist (the headers are
# under the multiarch directory), and CMake refuses an imported target with a missing directory.
set(LLANIM_POCKETSPHINX_INCLUDES "")
foreach(dir ${POCKETSPHINX_INCLUDE_DIRS})
  if(EXISTS ${dir})
    list(APPEND LLANIM_POCKETSPHINX_INCLUDES ${dir})
  endif()
endforeach()
set_target_properties(PkgConfig::POCKETSPHINX PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${LLANIM_POCKETSPHINX_INCLUDES}")

set(LLANIM_WARNINGS -Wall -Wextra -Wno-unused-parameter)

# Module libraries. Every torch-using translation unit gets <torch/torch.h> through one shared
# precompiled header (core/pch.h): built once for llanim_core, reused by the other targets.
function(llanim_module name dir)
  file(GLOB_RECURSE srcs CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/${dir}/*.cpp)
  add_library(${name} STATIC ${srcs})
  target_include_directories(${name} PUBLIC ${CMAKE_SOURCE_DIR})
  target_compile_options(${name} PRIVATE ${LLANIM_WARNINGS})
  target_link_libraries(${name} PUBLIC ${ARGN})
  if(name STREQUAL "llanim_core")
    target_precompile_headers(${name} PRIVATE ${CMAKE_SOURCE_DIR}/core/pch.h)
  else()
    target_precompile_headers(${name} REUSE_FROM llanim_core)
  endif()
endfunction()

# The documented default config is compiled in: it is the schema that every config is checked
# against (unknown keys, types).
set(LLANIM_DEFAULTS_YAML ${CMAKE_SOURCE_DIR}/configs/default.yaml)
set(LLANIM_DEFAULTS_CPP ${CMAKE_BINARY_DIR}/generated/default_config.cpp)
add_custom_command(
  OUTPUT ${LLANIM_DEFAULTS_CPP}
  COMMAND ${CMAKE_COMMAND} -DIN=${LLANIM_DEFAULTS_YAML} -DOUT=${LLANIM_DEFAULTS_CPP}
          -P ${CMAKE_SOURCE_DIR}/cmake/embed_text.cmake
  DEPENDS ${LLANIM_DEFAULTS_YAML} ${CMAKE_SOURCE_DIR}/cmake/embed_text.cmake
  COMMENT "Embedding configs/default.yaml")

# The look of the rendered body (web/src/body_style.json, which the report's three.js player reads
# too) is compiled into core/render, so `llanim render` draws the same body as the browser.
set(LLANIM_BODY_STYLE_JSON ${CMAKE_SOURCE_DIR}/web/src/body_style.json)
set(LLANIM_BODY_STYLE_CPP ${CMAKE_BINARY_DIR}/generated/body_style.cpp)
add_custom_command(
  OUTPUT ${LLANIM_BODY_STYLE_CPP}
  COMMAND ${CMAKE_COMMAND} -DIN=${LLANIM_BODY_STYLE_JSON} -DOUT=${LLANIM_BODY_STYLE_CPP}
          -DNAMESPACE=llanim::render -DFUNCTION=body_style_json -P ${CMAKE_SOURCE_DIR}/cmake/embed_text.cmake
  DEPENDS ${LLANIM_BODY_STYLE_JSON} ${CMAKE_SOURCE_DIR}/cmake/embed_text.cmake
  COMMENT "Embedding web/src/body_style.json")

llanim_module(llanim_core core
  ${TORCH_LIBRARIES} yaml-cpp spdlog::spdlog nlohmann_json::nlohmann_json
  PkgConfig::SNDFILE PkgConfig::SAMPLERATE Threads::Threads OpenMP::OpenMP_CXX ${CMAKE_DL_LIBS})
target_sources(llanim_core PRIVATE ${LLANIM_DEFAULTS_CPP} ${LLANIM_BODY_STYLE_CPP})
set_source_files_properties(${LLANIM_BODY_STYLE_CPP} PROPERTIES SKIP_PRECOMPILE_HEADERS ON)
target_compile_options(llanim_core PUBLIC ${TORCH_CXX_FLAGS})

# The module graph (cmake/module_graph.cmake, docs/architecture.md): each library links only the
# modules it may use. The libraries are static and the program links them all, so linking alone
# would not catch a call across a forbidden edge: the layering test (cmake/check_layering.cmake)
# checks the #include lines against the same graph.
#   core <- data <- train <- infer <- sweep        core <- data <- eval <- sweep
include(${CMAKE_SOURCE_DIR}/cmake/module_graph.cmake)
foreach(module ${LLANIM_MODULES})
  if(NOT module STREQUAL "core")
    list(TRANSFORM LLANIM_USES_${module} PREPEND llanim_ OUTPUT_VARIABLE uses)
    llanim_module(llanim_${module} ${module} ${uses})
  endif()
endforeach()
list(TRANSFORM LLANIM_MODULES PREPEND llanim_ OUTPUT_VARIABLE LLANIM_MODULES)
target_link_libraries(llanim_data PRIVATE PkgConfig::POCKETSPHINX)
# The speech files need no torch: compiled without the shared precompiled header (and so without
# sphinxbase's global typedefs meeting LibTorch's headers).
file(GLOB LLANIM_SPEECH_SRCS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/data/speech/*.cpp)
set_source_files_properties(${LLANIM_SPEECH_SRCS} PROPERTIES SKIP_PRECOMPILE_HEADERS ON)

# The report and study pages (web/): bundled with esbuild from npm on every build and compiled
# into llanim_eval (eval/report/web_assets.h).
set(LLANIM_WEB_CPP ${CMAKE_BINARY_DIR}/generated/web_assets.cpp)
add_custom_target(llanim_web ALL
  COMMAND ${CMAKE_COMMAND} -DWEB=${CMAKE_SOURCE_DIR}/web -DBUNDLE=${CMAKE_BINARY_DIR}/web/llanim-web.js
          -DOUT=${LLANIM_WEB_CPP} -P ${CMAKE_SOURCE_DIR}/cmake/bundle_web.cmake
  BYPRODUCTS ${LLANIM_WEB_CPP}
  COMMENT "Bundling web/ (three.js player, report and study pages)")
target_sources(llanim_eval PRIVATE ${LLANIM_WEB_CPP})
add_dependencies(llanim_eval llanim_web)
set_source_files_properties(${LLANIM_WEB_CPP} PROPERTIES SKIP_PRECOMPILE_HEADERS ON)

# A build against a CUDA LibTorch (-DTorch_DIR=<libtorch>/share/cmake/Torch -DLLANIM_CUDA=ON): the
# NCCL process group for data-parallel training with runtime.device cuda (train/distributed.cpp).
option(LLANIM_CUDA "Build against a CUDA LibTorch: NCCL process group (README \"Scaling out\")" OFF)
if(LLANIM_CUDA)
  target_compile_definitions(llanim_train PRIVATE LLANIM_CUDA)
endif()

# The command-line program. Subcommands register themselves (apps/llanim/command.h), so they are
# compiled straight into the executable, not into a static library the linker could drop.
file(GLOB LLANIM_APP_SRCS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/apps/llanim/*.cpp
     ${CMAKE_SOURCE_DIR}/apps/llanim/commands/*.cpp)
add_executable(llanim ${LLANIM_APP_SRCS})
target_compile_options(llanim PRIVATE ${LLANIM_WARNINGS})
target_link_libraries(llanim PRIVATE ${LLANIM_MODULES} CLI11::CLI11)
target_precompile_headers(llanim REUSE_FROM llanim_core)

# The sentencepiece shim (docs/platform.md): Debian's libsentencepiece carries its own protobuf and cannot
# be linked into a LibTorch program, so a small shared library that links only sentencepiece is
# built beside the executables and dlopen'ed (RTLD_DEEPBIND) by core/llm/tokenizer.cpp, which
# looks for it next to the running binary (or at $LLANIM_SPM_SHIM).
find_library(SENTENCEPIECE_LIB sentencepiece REQUIRED)
find_library(SENTENCEPIECE_TRAIN_LIB sentencepiece_train REQUIRED)
add_library(llanim_spm_shim SHARED ${CMAKE_SOURCE_DIR}/shim/sentencepiece/spm_shim.cpp)
target_include_directories(llanim_spm_shim PRIVATE ${CMAKE_SOURCE_DIR})
target_link_libraries(llanim_spm_shim PRIVATE ${SENTENCEPIECE_TRAIN_LIB} ${SENTENCEPIECE_LIB})
set_target_properties(llanim_spm_shim PROPERTIES CXX_VISIBILITY_PRESET hidden
                      LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR})
add_dependencies(llanim llanim_spm_shim)

# One GoogleTest binary for every module.
enable_testing()
file(GLOB_RECURSE LLANIM_TEST_SRCS CONFIGURE_DEPENDS ${CMAKE_SOURCE_DIR}/tests/*.cpp)
# Development aid: -DLLANIM_TEST_FILTER=regex builds only the matching test sources.
set(LLANIM_TEST_FILTER "" CACHE STRING "Only build test sources matching this regex")
if(LLANIM_TEST_FILTER)
  list(FILTER LLANIM_TEST_SRCS INCLUDE REGEX "${LLANIM_TEST_FILTER}")
endif()
add_executable(llanim_tests ${LLANIM_TEST_SRCS})
target_compile_options(llanim_tests PRIVATE ${LLANIM_WARNINGS})
target_link_libraries(llanim_tests PRIVATE ${LLANIM_MODULES} GTest::gtest GTest::gtest_main)
target_precompile_headers(llanim_tests REUSE_FROM llanim_core)
add_dependencies(llanim_tests llanim_spm_shim)
target_compile_definitions(llanim_tests PRIVATE
  LLANIM_SOURCE_DIR="${CMAKE_SOURCE_DIR}"
  LLANIM_BINARY="$<TARGET_FILE:llanim>")
if(NOT LLANIM_TEST_FILTER)
  add_dependencies(llanim_tests llanim)  # CLI tests run the real binary
endif()
include(GoogleTest)
gtest_discover_tests(llanim_tests WORKING_DIRECTORY ${CMAKE_BINARY_DIR} DISCOVERY_TIMEOUT 60)
# Every #include of every module against the module graph above.
add_test(NAME layering.IncludesFollowTheModuleGraph
         COMMAND ${CMAKE_COMMAND} -DROOT=${CMAKE_SOURCE_DIR} -P ${CMAKE_SOURCE_DIR}/cmake/check_layering.cmake)

# The browser tests of the report and study pages (web/tests/browser.test.mjs): Debian's chromium,
# headless, driven by playwright-core from npm. They skip (exit 77) when chromium or the npm
# packages are missing; scripts/setup.sh installs both.
find_program(LLANIM_NODE node)
if(LLANIM_NODE)
  add_test(NAME browser.ReportAndStudyPages
           COMMAND ${LLANIM_NODE} ${CMAKE_SOURCE_DIR}/web/tests/browser.test.mjs $<TARGET_FILE:llanim>)
  set_tests_properties(browser.ReportAndStudyPages PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 600)
else()
  message(STATUS "node not found: the browser tests of the report and study pages are not registered")
endif()

# The sanitizer build (scripts/test.sh --sanitize, README "Sanitizer build"): llanim's own code
# under AddressSanitizer and UndefinedBehaviorSanitizer, any finding fatal. LibTorch and the other
# Debian libraries stay uninstrumented. The sentencepiece shim is left uninstrumented too: ASan
# cannot dlopen with RTLD_DEEPBIND, so a sanitizer build loads the shim into a link namespace of
# its own with dlmopen, where no sanitizer runtime is present (docs/platform.md).
option(LLANIM_SANITIZE "Build with -fsanitize=address,undefined (scripts/test.sh --sanitize)" OFF)
if(LLANIM_SANITIZE)
  # vptr checks need RTTI of every polymorphic type, which LibTorch's uninstrumented objects cross.
  # -O1 (it comes after the build type's -O3) keeps the instrumented compile short; the tests'
  # heavy lifting happens in LibTorch, which is optimised either way.
  set(LLANIM_SANITIZE_FLAGS -fsanitize=address,undefined -fno-sanitize=vptr
      -fno-sanitize-recover=all -fno-omit-frame-pointer -g1 -O1)
  foreach(t ${LLANIM_MODULES} llanim llanim_tests)
    target_compile_options(${t} PRIVATE ${LLANIM_SANITIZE_FLAGS})
    target_link_options(${t} PRIVATE ${LLANIM_SANITIZE_FLAGS})
  endforeach()
  # The runtime options and leak suppressions live in the executables themselves, so every run
  # (CTest, test discovery at build time, the CLI tests' child processes) gets them.
  target_sources(llanim PRIVATE ${CMAKE_SOURCE_DIR}/apps/sanitizer_options.cpp)
  target_sources(llanim_tests PRIVATE ${CMAKE_SOURCE_DIR}/apps/sanitizer_options.cpp)
  set_source_files_properties(${CMAKE_SOURCE_DIR}/apps/sanitizer_options.cpp PROPERTIES
                              SKIP_PRECOMPILE_HEADERS ON)
endif()
