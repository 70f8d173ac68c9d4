// Error helpers (see error.h).
#include "core/util/error.h"

namespace llanim {

void fail(const std::filesystem::path& path, const std::string& what) {
  throw Error(path.string() + ": " + what);
}

void fail_at(const std::filesystem::path& path, long line, const std::string& what) {
  throw Error(path.string() + ":" + std::to_string(line) + ": " + what);
}

std::string config_message(const std::string& key, const std::string& what) {
  return "config key '" + key + "': " + what;
}

void fail_config(const std::string& key, const std::string& what) { throw Error(config_message(key, what)); }

}  // namespace llanim
