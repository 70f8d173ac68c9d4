// Reading a cache's previous index (cache_index.h).
#include "data/cache_index.h"

#include <spdlog/spdlog.h>

#include "core/util/error.h"
#include "core/util/json_file.h"
#include "data/genea.h"

namespace llanim::data {

std::optional<nlohmann::json> read_previous_index(const std::filesystem::path& path, const char* format, int version,
                                                  const char* what) {
  if (!std::filesystem::exists(path)) return std::nullopt;
  try {
    nlohmann::json j = read_json_file(path);
    if (j.is_object() && j.value("format", "") == format && j.value("version", 0) == version) return j;
  } catch (const Error& e) {
    spdlog::warn("{} (rebuilding {})", e.what(), what);
    return std::nullopt;
  }
  spdlog::warn("{}: not an index of this version (rebuilding {})", path.string(), what);
  return std::nullopt;
}

TrackId read_track_id(const nlohmann::json& entry, const std::filesystem::path& index) {
  TrackId id;
  id.split = entry.at("split").get<std::string>();
  id.prefix = entry.at("prefix").get<std::string>();
  for (const std::string* name : {&id.split, &id.prefix})
    if (const std::string why = clip_name_problem(*name); !why.empty()) fail(index, "track name '" + *name + "' " + why);
  id.role = parse_role(entry.at("role").get<std::string>(), index);
  return id;
}

std::string track_key(const std::string& split, const std::string& prefix, const std::string& role) {
  return split + "/" + prefix + "/" + role;
}

std::set<std::string> index_track_keys(const nlohmann::json& index) {
  std::set<std::string> keys;
  for (const auto& e : index.value("tracks", nlohmann::json::array()))
    if (e.is_object()) keys.insert(track_key(e.value("split", ""), e.value("prefix", ""), e.value("role", "")));
  return keys;
}

void remove_dropped_tracks(const std::filesystem::path& cache, const std::set<std::string>& old_keys,
                           const std::set<std::string>& live_keys, const std::vector<std::string>& suffixes) {
  for (const auto& key : old_keys) {
    if (live_keys.count(key)) continue;
    const auto a = key.find('/'), b = key.rfind('/');
    if (a == std::string::npos || a == b) continue;
    const std::string split = key.substr(0, a), prefix = key.substr(a + 1, b - a - 1), role = key.substr(b + 1);
    if (role != role_name(Role::MainAgent) && role != role_name(Role::Interlocutor)) continue;
    // The names come from a file on disk: one that is not a plain clip name ("..", a separator)
    // must not reach a path outside the cache.
    if (!clip_name_problem(split).empty() || !clip_name_problem(prefix).empty()) continue;
    const std::string stem = split + "/" + prefix + "_" + role;
    std::error_code ec;
    for (const auto& suffix : suffixes) std::filesystem::remove(cache / (stem + suffix), ec);
  }
}

nlohmann::json read_complete_index(const std::filesystem::path& dir, const CacheIndexSpec& spec) {
  const std::filesystem::path ipath = dir / spec.file;
  const std::string run = std::string("run `llanim ") + spec.command + "`";
  if (!std::filesystem::exists(ipath))
    fail(dir, std::string("no ") + spec.what + " here (" + spec.file + " missing): " + run);
  const nlohmann::json j = read_json_file(ipath);
  if (!j.is_object() || j.value("format", "") != spec.format || j.value("version", 0) != spec.version)
    fail(ipath, std::string("not the index of a ") + spec.what + " of version " + std::to_string(spec.version) +
                    " (an older llanim wrote it?): " + run + " again");
  if (!j.value("complete", false))
    fail(ipath, std::string("the ") + spec.what + " is incomplete (an earlier " + spec.command + " stopped): " + run +
                    " again");
  return j;
}

}  // namespace llanim::data
