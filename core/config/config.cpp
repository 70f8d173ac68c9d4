// Schema-checked YAML configuration (see config.h). The schema is the defaults tree itself: a
// scalar's type is read off its default (quoted = string, true/false = bool, digits = integer,
// otherwise number; null = optional string), a sequence's element type off its first element,
// and an empty map `{}` accepts any keys.
#include "core/config/config.h"

#include <algorithm>
#include <cmath>
#include <cerrno>
#include <cstdlib>
#include <limits>
#include <sstream>
#include <functional>
#include <regex>

#include "core/util/error.h"
#include "core/util/fs.h"

namespace llanim::config {

namespace {

enum class Type { Null, Bool, Int, Float, String, Sequence, Map };

bool is_bool_text(const std::string& s) {
  static const char* words[] = {"true", "false", "True", "False", "TRUE", "FALSE"};
  return std::any_of(std::begin(words), std::end(words), [&](const char* w) { return s == w; });
}

bool is_int_text(const std::string& s) {
  static const std::regex re("[-+]?[0-9]+");
  return std::regex_match(s, re);
}

bool is_float_text(const std::string& s) {
  static const std::regex re("[-+]?(\\.inf|\\.Inf|\\.INF)|\\.nan|\\.NaN|\\.NAN");
  if (std::regex_match(s, re)) return true;
  if (s.empty()) return false;
  char* end = nullptr;
  std::strtod(s.c_str(), &end);
  return end == s.c_str() + s.size();
}

Type type_of(const YAML::Node& n) {
  switch (n.Type()) {
    case YAML::NodeType::Null:
    case YAML::NodeType::Undefined:
      return Type::Null;
    case YAML::NodeType::Sequence:
      return Type::Sequence;
    case YAML::NodeType::Map:
      return Type::Map;
    case YAML::NodeType::Scalar:
      break;
  }
  if (n.Tag() == "!") return Type::String;  // quoted
  const auto& s = n.Scalar();
  if (s == "~" || s == "null") return Type::Null;
  if (is_bool_text(s)) return Type::Bool;
  if (is_int_text(s)) return Type::Int;
  if (is_float_text(s)) return Type::Float;
  return Type::String;
}

const char* type_name(Type t) {
  switch (t) {
    case Type::Null: return "null";
    case Type::Bool: return "a boolean (true/false)";
    case Type::Int: return "an integer";
    case Type::Float: return "a number";
    case Type::String: return "a string";
    case Type::Sequence: return "a list";
    case Type::Map: return "a mapping";
  }
  return "?";
}

// Whether a value of type `got` may stand where the schema has type `want`.
bool compatible(Type want, Type got) {
  if (want == got) return true;
  if (got == Type::Null) return want == Type::Null || want == Type::String;  // optional
  switch (want) {
    case Type::Null: return got != Type::Map && got != Type::Sequence;  // optional scalar
    case Type::Float: return got == Type::Int;
    case Type::String: return got == Type::Int || got == Type::Float || got == Type::Bool;
    default: return false;
  }
}

size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j)
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1)});
    std::swap(prev, cur);
  }
  return prev[b.size()];
}

void collect_keys(const YAML::Node& n, const std::string& prefix, std::vector<std::string>& out) {
  if (!n.IsMap()) return;
  for (const auto& kv : n) {
    const std::string key = prefix.empty() ? kv.first.Scalar() : prefix + "." + kv.first.Scalar();
    out.push_back(key);
    collect_keys(kv.second, key, out);
  }
}

const YAML::Node& schema() {
  static const YAML::Node node = [] {
    try {
      return YAML::Load(default_yaml());
    } catch (const YAML::Exception& e) {
      throw Error(std::string("configs/default.yaml (built in): ") + e.what());
    }
  }();
  return node;
}

std::string closest_key(const std::string& key) {
  std::vector<std::string> keys;
  collect_keys(schema(), "", keys);
  std::string best;
  size_t best_d = SIZE_MAX;
  for (const auto& k : keys) {
    const size_t d = edit_distance(key, k);
    if (d < best_d) best_d = d, best = k;
  }
  return best;
}

[[noreturn]] void unknown_key(const std::string& where, const std::string& key) {
  throw Error(where + ": unknown key '" + key + "' (did you mean '" + closest_key(key) + "'?)");
}

// Checks `value` against `schema_node` at dotted `key`; `where` prefixes errors (file or --set).
void check(const YAML::Node& schema_node, const YAML::Node& value, const std::string& key,
           const std::string& where) {
  const Type want = type_of(schema_node), got = type_of(value);
  if (want == Type::Map) {
    if (got != Type::Map) throw Error(where + ": key '" + key + "' expects a mapping, got " + type_name(got));
    if (schema_node.size() == 0) return;  // free-form
    for (const auto& kv : value) {
      const std::string k = kv.first.Scalar();
      const std::string sub = key.empty() ? k : key + "." + k;
      const YAML::Node s = schema_node[k];
      if (!s.IsDefined()) unknown_key(where, sub);
      check(s, kv.second, sub, where);
    }
    return;
  }
  if (!compatible(want, got))
    throw Error(where + ": key '" + key + "' expects " + type_name(want) + ", got " +
                (value.IsScalar() ? "'" + value.Scalar() + "'" : std::string(type_name(got))));
  if (want == Type::Sequence && schema_node.size() > 0) {
    const Type elem = type_of(schema_node[0]);
    for (size_t i = 0; i < value.size(); ++i)
      if (!compatible(elem, type_of(value[i])))
        throw Error(where + ": key '" + key + "[" + std::to_string(i) + "]' expects " + type_name(elem));
  }
}

// Copies `value` into `target` (a clone of the schema shape), maps merged key by key.
void merge(YAML::Node target, const YAML::Node& value) {
  for (const auto& kv : value) {
    const std::string k = kv.first.Scalar();
    if (kv.second.IsMap() && target[k].IsMap() && target[k].size() > 0)
      merge(target[k], kv.second);
    else
      target[k] = YAML::Clone(kv.second);
  }
}

YAML::Node load_yaml_file(const std::filesystem::path& path) {
  const std::string text = fs_util::read_file(path);
  try {
    YAML::Node n = YAML::Load(text);
    if (n.IsNull()) return YAML::Node(YAML::NodeType::Map);
    if (!n.IsMap()) fail(path, "a config must be a YAML mapping at the top level");
    return n;
  } catch (const YAML::Exception& e) {
    fail(path, std::string("YAML syntax error: ") + e.what());
  }
}

// Records `source` for every leaf key of `node` (a sequence counts as a leaf).
void record_sources(const YAML::Node& node, const std::string& prefix, const std::string& source,
                    std::map<std::string, std::string>& sources) {
  if (!node.IsMap()) {
    if (!prefix.empty()) sources[prefix] = source;
    return;
  }
  for (const auto& kv : node) record_sources(kv.second, prefix.empty() ? kv.first.Scalar() : prefix + "." + kv.first.Scalar(),
                                             source, sources);
}

void apply_file(YAML::Node& root, const std::filesystem::path& path, int depth, std::map<std::string, std::string>& sources) {
  if (depth > 16) fail(path, "inherit: chain deeper than 16 files (a cycle?)");
  YAML::Node file = load_yaml_file(path);
  if (file["inherit"]) {
    const YAML::Node inh = file["inherit"];
    std::vector<std::string> bases;
    if (inh.IsSequence())
      for (const auto& b : inh) bases.push_back(b.Scalar());
    else if (inh.IsScalar())
      bases.push_back(inh.Scalar());
    else
      fail(path, "inherit: expects a file name or a list of file names");
    for (const auto& b : bases) {
      std::filesystem::path base = b;
      if (base.is_relative()) base = path.parent_path() / base;
      // Said here, naming the inheriting file: the base's own reader would name only the base.
      std::error_code ec;
      if (std::filesystem::is_directory(base, ec))
        fail(path, "inherit: '" + b + "' is a directory (" + base.string() + "), not a config file");
      if (!std::filesystem::exists(base, ec)) fail(path, "inherit: '" + b + "' not found (looked for " + base.string() + ")");
      apply_file(root, base, depth + 1, sources);
    }
    file.remove("inherit");
  }
  check(schema(), file, "", path.string());
  merge(root, file);
  record_sources(file, "", path.string(), sources);
}

YAML::Node lookup(const YAML::Node& root, const std::string& key) {
  YAML::Node n;
  n.reset(root);
  size_t pos = 0;
  while (true) {
    const size_t dot = key.find('.', pos);
    const std::string part = key.substr(pos, dot == std::string::npos ? std::string::npos : dot - pos);
    if (!n.IsMap() || !n[part].IsDefined()) unknown_key("config", key);
    n.reset(n[part]);  // rebind: yaml-cpp's operator= would overwrite the node's value
    if (dot == std::string::npos) return n;
    pos = dot + 1;
  }
}

// The scalar of an integer-typed node; Error naming the key when it does not fit int64 (no raw
// std::stoll exception).
int64_t scalar_int(const YAML::Node& n, const std::string& key) {
  const std::string& t = n.Scalar();
  errno = 0;
  char* end = nullptr;
  const long long v = std::strtoll(t.c_str(), &end, 10);
  if (errno == ERANGE || end != t.c_str() + t.size())
    fail_config(key, t + " does not fit a 64-bit integer");
  return v;
}

// The scalar of a number-typed node (YAML's .inf / .nan included); Error naming the key.
double scalar_double(const YAML::Node& n, const std::string& key) {
  const std::string& t = n.Scalar();
  if (t == ".inf" || t == ".Inf" || t == ".INF" || t == "+.inf" || t == "+.Inf" || t == "+.INF")
    return std::numeric_limits<double>::infinity();
  if (t == "-.inf" || t == "-.Inf" || t == "-.INF") return -std::numeric_limits<double>::infinity();
  if (t == ".nan" || t == ".NaN" || t == ".NAN") return std::numeric_limits<double>::quiet_NaN();
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(t.c_str(), &end);
  if (end != t.c_str() + t.size() || (errno == ERANGE && std::isinf(v)))
    fail_config(key, t + " is not a representable number");
  return v;
}

}  // namespace

Config Config::defaults() {
  Config c;
  c.root_ = YAML::Clone(schema());
  return c;
}

Config Config::load(const std::optional<std::filesystem::path>& file, const std::vector<std::string>& overrides) {
  Config c = defaults();
  if (file) apply_file(c.root_, *file, 0, c.sources_);
  for (const auto& o : overrides) c.set(o);
  return c;
}

void Config::set(const std::string& assignment) {
  const std::string where = "--set " + assignment;
  const auto eq = assignment.find('=');
  if (eq == std::string::npos || eq == 0) throw Error(where + ": expected KEY=VALUE, e.g. runtime.threads=2");
  const std::string key = assignment.substr(0, eq), text = assignment.substr(eq + 1);
  YAML::Node value;
  try {
    value = YAML::Load(text);
  } catch (const YAML::Exception&) {
    value = YAML::Node(text);
  }
  if (!value.IsDefined() || (value.IsNull() && text.empty())) value = YAML::Node(YAML::NodeType::Null);
  assign(key, value, where);
  sources_[key] = where;
}

void Config::set_string(const std::string& key, const std::string& value) {
  assign(key, YAML::Node(value), "set " + key);
}
void Config::set_int(const std::string& key, int64_t value) { assign(key, YAML::Node(std::to_string(value)), "set " + key); }
void Config::set_bool(const std::string& key, bool value) { assign(key, YAML::Node(value ? "true" : "false"), "set " + key); }
void Config::set_double(const std::string& key, double value) {
  std::ostringstream os;
  os.precision(17);
  os << value;
  std::string text = os.str();
  if (std::isfinite(value) && text.find_first_of(".eE") == std::string::npos) text += ".0";
  assign(key, YAML::Node(text), "set " + key);
}

void Config::assign(const std::string& key, const YAML::Node& value, const std::string& where) {
  // The value no longer comes from where the key (or anything below it) was set before.
  for (auto it = sources_.lower_bound(key); it != sources_.end() && it->first.rfind(key, 0) == 0;)
    it = (it->first.size() == key.size() || it->first[key.size()] == '.') ? sources_.erase(it) : std::next(it);
  // Build the nested mapping {a: {b: value}} and check it like a file.
  YAML::Node wrapped = YAML::Clone(value);
  std::vector<std::string> parts;
  size_t pos = 0;
  while (true) {
    const size_t dot = key.find('.', pos);
    parts.push_back(key.substr(pos, dot == std::string::npos ? std::string::npos : dot - pos));
    if (dot == std::string::npos) break;
    pos = dot + 1;
  }
  for (auto it = parts.rbegin(); it != parts.rend(); ++it) {
    YAML::Node m(YAML::NodeType::Map);
    m[*it] = wrapped;
    wrapped.reset(m);
  }
  // A string key given a number keeps the text as written.
  const YAML::Node target_schema = [&] {
    YAML::Node n;
    n.reset(schema());
    for (const auto& p : parts) {
      if (!n.IsMap() || !n[p].IsDefined()) unknown_key(where, key);
      n.reset(n[p]);
    }
    return n;
  }();
  check(schema(), wrapped, "", where);
  YAML::Node target = root_;
  for (size_t i = 0; i + 1 < parts.size(); ++i) target.reset(target[parts[i]]);
  if (type_of(target_schema) == Type::String && value.IsScalar())
    target[parts.back()] = YAML::Node(value.Scalar());
  else
    target[parts.back()] = YAML::Clone(value);
}

int64_t Config::get_int(const std::string& key) const {
  const YAML::Node n = lookup(root_, key);
  if (type_of(n) != Type::Int) fail_config(key, "not an integer");
  return scalar_int(n, key);
}

double Config::get_double(const std::string& key) const {
  const YAML::Node n = lookup(root_, key);
  const Type t = type_of(n);
  if (t != Type::Int && t != Type::Float) fail_config(key, "not a number");
  return scalar_double(n, key);
}

bool Config::get_bool(const std::string& key) const {
  const YAML::Node n = lookup(root_, key);
  if (type_of(n) != Type::Bool) fail_config(key, "not a boolean");
  const std::string& t = n.Scalar();
  return t == "true" || t == "True" || t == "TRUE";
}

std::string Config::get_string(const std::string& key) const {
  const YAML::Node n = lookup(root_, key);
  if (type_of(n) == Type::Null) fail_config(key, "not set");
  if (!n.IsScalar()) fail_config(key, "not a string");
  return n.Scalar();
}

std::vector<std::string> Config::get_strings(const std::string& key) const {
  const YAML::Node n = lookup(root_, key);
  if (type_of(n) == Type::Null) return {};
  if (!n.IsSequence()) fail_config(key, "not a list");
  std::vector<std::string> out;
  for (size_t i = 0; i < n.size(); ++i) {
    if (!n[i].IsScalar() || type_of(n[i]) == Type::Null)
      fail_config(key + "[" + std::to_string(i) + "]", "not a string");
    out.push_back(n[i].Scalar());
  }
  return out;
}

std::vector<double> Config::get_doubles(const std::string& key) const {
  const YAML::Node n = lookup(root_, key);
  if (!n.IsSequence()) fail_config(key, "not a list");
  std::vector<double> out;
  for (size_t i = 0; i < n.size(); ++i) {
    const std::string k = key + "[" + std::to_string(i) + "]";
    const Type t = type_of(n[i]);
    if (t != Type::Int && t != Type::Float) fail_config(k, "not a number");
    out.push_back(scalar_double(n[i], k));
  }
  return out;
}

std::vector<int64_t> Config::get_ints(const std::string& key) const {
  const YAML::Node n = lookup(root_, key);
  if (!n.IsSequence()) fail_config(key, "not a list");
  std::vector<int64_t> out;
  for (size_t i = 0; i < n.size(); ++i) {
    const std::string k = key + "[" + std::to_string(i) + "]";
    if (type_of(n[i]) != Type::Int) fail_config(k, "not an integer");
    out.push_back(scalar_int(n[i], k));
  }
  return out;
}

bool Config::is_null(const std::string& key) const { return type_of(lookup(root_, key)) == Type::Null; }

Config::Config(const Config& other) : root_(YAML::Clone(other.root_)), sources_(other.sources_) {}

Config& Config::operator=(const Config& other) {
  // reset, not operator=: yaml-cpp's assignment would write into the tree this node shares.
  if (this != &other) {
    root_.reset(YAML::Clone(other.root_));
    sources_ = other.sources_;
  }
  return *this;
}

std::string Config::source_of(const std::string& key) const {
  // The key itself, else the closest enclosing key that was set as a whole.
  for (std::string k = key;;) {
    if (const auto it = sources_.find(k); it != sources_.end()) return it->second;
    const auto dot = k.rfind('.');
    if (dot == std::string::npos) return "";
    k.resize(dot);
  }
}

std::string Config::with_source(const std::string& message) const {
  const std::string tag = "config key '";
  const auto at = message.find(tag);
  if (at == std::string::npos) return message;
  const auto end = message.find('\'', at + tag.size());
  if (end == std::string::npos) return message;
  const std::string source = source_of(message.substr(at + tag.size(), end - at - tag.size()));
  if (source.empty() || message.find(source) != std::string::npos) return message;
  return message + (source.rfind("--set ", 0) == 0 ? " (from " + source + ")" : " (set in " + source + ")");
}

YAML::Node Config::node(const std::string& key) const { return YAML::Clone(lookup(root_, key)); }

std::string Config::to_yaml() const {
  YAML::Emitter out;
  out << root_;
  return std::string("# Resolved llanim configuration (defaults <- config file <- --set).\n") + out.c_str() + "\n";
}

void Config::save(const std::filesystem::path& path) const { fs_util::write_file_atomic(path, to_yaml()); }

}  // namespace llanim::config
