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
    fail(path, "not valid JSON: " + json_error_text(e));
  }
}

std::string json_error_text(const nlohmann::json::exception& e) {
  std::string text = e.what();
  if (text.rfind("[json.exception.", 0) == 0) {
    const auto end = text.find("] ");
    if (end != std::string::npos) text.erase(0, end + 2);
  }
  return text;
}

}  // namespace llanim
