// Reading a whole JSON file (json_file.h).
#include "core/util/json_file.h"

#include "core/util/error.h"
#include "core/util/fs.h"

namespace llanim {

nlohmann::json read_json_file(const std::filesystem::path& path) {
  const std::string text = fs_util::read_file(path);
  try {
    return nlohmann::json::parse(text);
  } catch (const nlohmann::json::exception& e) {
    fail(path, std::string("not valid JSON: ") + e.what());
  }
}

}  // namespace llanim
