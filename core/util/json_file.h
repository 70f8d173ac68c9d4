// Reading a whole JSON file, with the errors every reader of the project's JSON formats shares.
#pragma once

#include <filesystem>
#include <string>

#include <nlohmann/json.hpp>

namespace llanim {

// The parsed contents of `path`. Error "<path>: file not found" (or another fs_util::read_file
// error) when it cannot be read, "<path>: not valid JSON: <parser message>" when it does not parse.
// What the document must hold is the caller's to check.
nlohmann::json read_json_file(const std::filesystem::path& path);

// nlohmann's message without its "[json.exception.type_error.302] " tag, which means nothing to a
// user: "type must be boolean, but is string". Readers put the file and the field before it.
std::string json_error_text(const nlohmann::json::exception& e);

}  // namespace llanim
