// The index file every cache of data/ keeps (index.json of the motion cache, audio_index.json of
// the audio feature cache; docs/formats.md): reading the previous one when a cache is updated.
#pragma once

#include <filesystem>
#include <optional>
#include <set>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "data/genea.h"

namespace llanim::data {

// The index a rebuild may reuse: its JSON when `path` exists, parses and has this "format" and
// "version"; otherwise nullopt (a warning says why, unless the file is simply absent), and the
// caller rebuilds every track. `what` names the cache in the warning ("the audio cache").
std::optional<nlohmann::json> read_previous_index(const std::filesystem::path& path, const char* format, int version,
                                                  const char* what);

// What a cache's reader checks before it reads the index: the file, the cache's name and the
// command that writes it (for the messages), and the format and version it reads.
struct CacheIndexSpec {
  const char* file;     // "audio_index.json"
  const char* what;     // "audio feature cache"
  const char* command;  // "embed-audio"
  const char* format;   // "llanim-audio-cache"
  int version;
};
// dir/<spec.file> as JSON, refused with an Error naming the folder or file and the command to run
// when it is missing, of another format or version, or marked incomplete (an interrupted run).
nlohmann::json read_complete_index(const std::filesystem::path& dir, const CacheIndexSpec& spec);

// Which track an index entry is about. `split` and `prefix` become file names, so they must be
// plain clip names (clip_name_problem, data/genea.h); Error naming `index` otherwise. A missing
// or mistyped field throws nlohmann::json::exception, for the caller to report.
struct TrackId {
  std::string split, prefix;
  Role role = Role::MainAgent;
};
TrackId read_track_id(const nlohmann::json& entry, const std::filesystem::path& index);

// The key of a track in an index: "<split>/<prefix>/<role name>".
std::string track_key(const std::string& split, const std::string& prefix, const std::string& role);
// The keys of the well-formed track entries of an index's "tracks" list.
std::set<std::string> index_track_keys(const nlohmann::json& index);

// Removes the files "<cache>/<split>/<prefix>_<role><suffix>" of every track in `old_keys` that is
// not in `live_keys` (tracks no longer in the corpus). Keys of another shape, or whose names are
// not plain clip names, are passed over.
void remove_dropped_tracks(const std::filesystem::path& cache, const std::set<std::string>& old_keys,
                           const std::set<std::string>& live_keys, const std::vector<std::string>& suffixes);

}  // namespace llanim::data
