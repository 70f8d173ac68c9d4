// Error type for everything a user can get wrong: bad files, bad configs, shape mismatches.
// The command-line program prints `what()` as one line and exits non-zero, so messages name the
// file (or key) and what is wrong with it, e.g. "data/x.bvh:12: expected 252 values, got 250".
#pragma once

#include <filesystem>
#include <stdexcept>
#include <string>

namespace llanim {

class Error : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// An output that could not be written (disk full, a file-size limit, an I/O error): the inputs
// were fine, so a cache build keeps what it finished and the next run resumes.
class WriteError : public Error {
 public:
  using Error::Error;
};

// Throws Error("<path>: <what>").
[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what);
// Throws Error("<path>:<line>: <what>").
[[noreturn]] void fail_at(const std::filesystem::path& path, long line, const std::string& what);

// "config key '<key>': <what>": the one form of every message about a config value, whichever
// module checks it (Config's own type checks use it too).
std::string config_message(const std::string& key, const std::string& what);
// Throws Error(config_message(key, what)).
[[noreturn]] void fail_config(const std::string& key, const std::string& what);

}  // namespace llanim
