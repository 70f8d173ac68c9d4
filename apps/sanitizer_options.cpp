// Default runtime options of the sanitizer build (CMake option LLANIM_SANITIZE, scripts/test.sh
// --sanitize) and of the fuzz targets (fuzz/CMakeLists.txt), compiled into those executables only.
// The sanitizer runtimes call these hooks at start-up; $ASAN_OPTIONS, $UBSAN_OPTIONS and
// $LSAN_OPTIONS still override them option by option.
// GCC says __SANITIZE_ADDRESS__; clang (the fuzz build) says __has_feature(address_sanitizer).
#if defined(__has_feature)
#if __has_feature(address_sanitizer)
#define LLANIM_ADDRESS_SANITIZER 1
#endif
#endif
#if defined(__SANITIZE_ADDRESS__) || defined(LLANIM_ADDRESS_SANITIZER)

extern "C" {

// Sanitizer hooks must be visible to the runtime even in a stripped executable.
__attribute__((visibility("default"), used)) const char* __asan_default_options() {
  // A finding ends the process with a non-zero status, so a test that triggers one fails.
  return "detect_leaks=1:halt_on_error=1:strict_string_checks=1:check_initialization_order=1";
}

__attribute__((visibility("default"), used)) const char* __ubsan_default_options() {
  return "print_stacktrace=1:halt_on_error=1";
}

// Allocations LibTorch and its libraries make once per process and keep for its lifetime
// (operator registries, thread pools, the OpenMP runtime, oneDNN's kernel cache): they are not
// leaks of llanim.
__attribute__((visibility("default"), used)) const char* __lsan_default_suppressions() {
  return "leak:libtorch_cpu.so\n"
         "leak:libc10.so\n"
         "leak:libgomp.so\n"
         "leak:libdnnl.so\n";
}

}  // extern "C"

#endif  // an address-sanitized build
