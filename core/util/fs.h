// File helpers: whole-file reads with clear errors, and atomic writes (temporary name in the
// same directory, then rename) so that an interrupted run never leaves a half-written output.
#pragma once

#include <filesystem>
#include <functional>
#include <string>

namespace llanim::fs_util {

namespace fs = std::filesystem;

// Reads a whole file; Error "<path>: cannot open ..." when missing or unreadable.
std::string read_file(const fs::path& path);

// A temporary sibling name unique to this process and call: "<dir>/.<name>.tmp-<pid>-<n>".
fs::path temp_path_for(const fs::path& final_path);

// Writes `bytes` to a temporary sibling of `path`, flushes, then renames over `path`.
// Creates the parent directory when needed.
void write_file_atomic(const fs::path& path, const std::string& bytes);

// Calls `writer(tmp)` to produce a file (or directory) at a temporary sibling path, then renames
// it to `path`. If `writer` throws, the temporary is removed and the exception propagates.
void produce_atomic(const fs::path& path, const std::function<void(const fs::path& tmp)>& writer);

// 64-bit FNV-1a of bytes / of a file's contents, as 16 hex digits. Used as content keys in caches.
std::string hash_bytes(const std::string& bytes);
std::string hash_file(const fs::path& path);

}  // namespace llanim::fs_util
