// YAML configuration checked against a schema: the documented defaults in configs/default.yaml
// (compiled in). Every key a config may set exists there with its default, and the default's
// type is the key's type. Loading merges defaults <- file(s) <- `--set a.b=value` overrides.
// An unknown key is an error naming the key and the closest valid one; a wrong type names the
// key and the expected type.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include <yaml-cpp/yaml.h>

namespace llanim::config {

// Text of configs/default.yaml, embedded at build time (generated source).
const std::string& default_yaml();

class Config {
 public:
  Config() = default;
  // Copies are deep: a yaml-cpp node copy shares its tree, so without this a run's config
  // (`Config rc = cfg; rc.set(...)`) would also change the config it was copied from.
  Config(const Config& other);
  Config& operator=(const Config& other);

  // The defaults alone.
  static Config defaults();
  // defaults <- `file` (when given; its `inherit: other.yaml` is applied first, relative to the
  // file) <- overrides ("a.b=value", value parsed as a YAML scalar or flow sequence).
  static Config load(const std::optional<std::filesystem::path>& file,
                     const std::vector<std::string>& overrides = {});

  // Applies one "a.b=value" override (checked like a file entry).
  void set(const std::string& assignment);
  // Typed setters (checked the same way), with no YAML quoting of the value to get right.
  void set_string(const std::string& key, const std::string& value);
  void set_int(const std::string& key, int64_t value);
  void set_double(const std::string& key, double value);
  void set_bool(const std::string& key, bool value);

  // Typed access by dotted key; Error naming the key when absent or of another type.
  int64_t get_int(const std::string& key) const;
  double get_double(const std::string& key) const;
  bool get_bool(const std::string& key) const;
  std::string get_string(const std::string& key) const;
  std::vector<std::string> get_strings(const std::string& key) const;
  std::vector<double> get_doubles(const std::string& key) const;
  std::vector<int64_t> get_ints(const std::string& key) const;
  bool is_null(const std::string& key) const;
  YAML::Node node(const std::string& key) const;  // a copy of the subtree

  // Where the value of `key` came from: "<file>" for a config file (or one it inherits), "--set
  // <assignment>" for an override; "" for a default or a value a command set itself. For a key
  // inside a section set as a whole, the section's source.
  std::string source_of(const std::string& key) const;
  // `message` with " (set in FILE)" or " (from --set ...)" appended when it is about a config
  // value ("config key 'a.b': ...") whose source is known, so the user knows which line to fix.
  std::string with_source(const std::string& message) const;

  // The resolved config as YAML text, and saved atomically next to an output.
  std::string to_yaml() const;
  void save(const std::filesystem::path& path) const;

 private:
  void assign(const std::string& key, const YAML::Node& value, const std::string& where);
  YAML::Node root_;
  std::map<std::string, std::string> sources_;   // dotted key -> file or "--set ..." (source_of)
};

}  // namespace llanim::config
