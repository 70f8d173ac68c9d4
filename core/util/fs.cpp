// File helpers (see fs.h).
#include "core/util/fs.h"

#include <cerrno>
#include <cstring>

#include <atomic>
#include <cstdio>
#include <fstream>
#include <sstream>
#include <system_error>
#include <unistd.h>

#include "core/util/error.h"

namespace llanim::fs_util {

std::string read_file(const fs::path& path) {
  // An ifstream opens a directory and reads it as empty: a config or index given as a directory
  // would pass as an empty file.
  std::error_code ec;
  if (fs::is_directory(path, ec)) fail(path, "is a directory, not a file");
  std::ifstream in(path, std::ios::binary);
  if (!in) {
    if (!fs::exists(path)) fail(path, "file not found");
    fail(path, "cannot open for reading");
  }
  std::ostringstream ss;
  ss << in.rdbuf();
  if (in.bad()) fail(path, "read error");
  return ss.str();
}

fs::path temp_path_for(const fs::path& final_path) {
  static std::atomic<unsigned> counter{0};
  const auto name = "." + final_path.filename().string() + ".tmp-" + std::to_string(::getpid()) +
                    "-" + std::to_string(counter++);
  return final_path.parent_path() / name;
}

void produce_atomic(const fs::path& path, const std::function<void(const fs::path& tmp)>& writer) {
  if (path.has_parent_path()) {
    std::error_code ec;
    fs::create_directories(path.parent_path(), ec);
    if (ec) throw WriteError(path.parent_path().string() + ": cannot create directory: " + ec.message());
  }
  const fs::path tmp = temp_path_for(path);
  try {
    writer(tmp);
    std::error_code ec;
    if (fs::is_directory(path) && fs::is_directory(tmp)) fs::remove_all(path, ec);
    fs::rename(tmp, path, ec);
    if (ec) throw WriteError(path.string() + ": cannot rename temporary output into place: " + ec.message());
  } catch (...) {
    std::error_code ec;
    fs::remove_all(tmp, ec);
    throw;
  }
}

void write_file_atomic(const fs::path& path, const std::string& bytes) {
  produce_atomic(path, [&](const fs::path& tmp) {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) throw WriteError(tmp.string() + ": cannot open for writing: " + std::strerror(errno));
    errno = 0;
    const bool ok = std::fwrite(bytes.data(), 1, bytes.size(), f) == bytes.size();
    const bool flushed = ok && std::fflush(f) == 0 && ::fsync(fileno(f)) == 0;
    const int err = errno;
    std::fclose(f);
    if (!ok || !flushed)
      throw WriteError(path.string() + ": write failed: " + (err ? std::strerror(err) : "disk full?"));
  });
}

namespace {
constexpr uint64_t kFnvOffset = 1469598103934665603ull;
constexpr uint64_t kFnvPrime = 1099511628211ull;

uint64_t fnv1a(uint64_t h, const char* data, size_t n) {
  for (size_t i = 0; i < n; ++i) {
    h ^= static_cast<unsigned char>(data[i]);
    h *= kFnvPrime;
  }
  return h;
}

std::string hex16(uint64_t h) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(h));
  return buf;
}
}  // namespace

std::string hash_bytes(const std::string& bytes) {
  return hex16(fnv1a(kFnvOffset, bytes.data(), bytes.size()));
}

std::string hash_file(const fs::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) fail(path, fs::exists(path) ? "cannot open for reading" : "file not found");
  uint64_t h = kFnvOffset;
  std::string buf(1 << 20, '\0');
  while (in) {
    in.read(buf.data(), static_cast<std::streamsize>(buf.size()));
    h = fnv1a(h, buf.data(), static_cast<size_t>(in.gcount()));
  }
  return hex16(h);
}

}  // namespace llanim::fs_util
