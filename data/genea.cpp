// GENEA 2023 dataset layout reader (see genea.h).
#include "data/genea.h"

#include <algorithm>
#include <map>
#include <set>

#include "core/config/config.h"
#include "core/util/error.h"
#include "core/util/fs.h"

namespace llanim::data {

namespace {

constexpr Role kRoles[] = {Role::MainAgent, Role::Interlocutor};
const char* const kExts[] = {"bvh", "wav", "tsv"};

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t\r\n");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t\r\n");
  return s.substr(b, e - b + 1);
}

// Comma-separated fields, trimmed, optional surrounding double quotes removed. The GENEA files
// hold no quoted commas.
std::vector<std::string> split_csv(const std::string& line) {
  std::vector<std::string> out;
  size_t pos = 0;
  while (true) {
    const auto comma = line.find(',', pos);
    std::string f = trim(line.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos));
    if (f.size() >= 2 && f.front() == '"' && f.back() == '"') f = trim(f.substr(1, f.size() - 2));
    out.push_back(f);
    if (comma == std::string::npos) break;
    pos = comma + 1;
  }
  return out;
}

int64_t parse_speaker_id(const std::string& s, const fs::path& csv, long line, const std::string& column) {
  size_t i = 0;
  if (i < s.size() && (s[i] == '-' || s[i] == '+')) ++i;
  const bool digits = i < s.size() && std::all_of(s.begin() + static_cast<long>(i), s.end(),
                                                  [](char c) { return c >= '0' && c <= '9'; });
  if (!digits || s.size() > 18)
    fail_at(csv, line, column + " '" + s + "' is not an integer speaker id");
  const int64_t v = std::stoll(s);
  if (v < 0) fail_at(csv, line, column + " " + s + " is negative");
  return v;
}

bool parse_finger_flag(const std::string& s, const fs::path& csv, long line, const std::string& column) {
  std::string lower = s;
  std::transform(lower.begin(), lower.end(), lower.begin(), [](unsigned char c) { return std::tolower(c); });
  const bool incl = lower.find("incl") != std::string::npos;
  const bool excl = lower.find("excl") != std::string::npos;
  if (incl == excl)
    fail_at(csv, line, column + " '" + s + "' must contain exactly one of \"incl\" or \"excl\"");
  return incl;
}

struct Row {
  std::string prefix;
  long line;
  int64_t id[2];
  bool fingers[2];
};

std::vector<Row> read_metadata(const fs::path& csv, const std::string& split) {
  if (!fs::exists(csv)) fail(csv, "metadata.csv not found (every split needs one)");
  std::string text = fs_util::read_file(csv);
  if (text.rfind("\xEF\xBB\xBF", 0) == 0) text.erase(0, 3);  // UTF-8 BOM from spreadsheet exports

  static const char* const kColumns[] = {"prefix", "main-agent_id", "main-agent_has_fingers",
                                         "interloctr_id", "interloctr_has_fingers"};
  std::vector<Row> rows;
  std::vector<int> col(5, -1);
  size_t ncols = 0;
  bool header_seen = false;
  std::set<std::string> seen;
  long line_no = 0;
  size_t pos = 0;
  while (pos < text.size()) {
    auto nl = text.find('\n', pos);
    if (nl == std::string::npos) nl = text.size();
    const std::string line = trim(text.substr(pos, nl - pos));
    pos = nl + 1;
    ++line_no;
    if (line.empty()) continue;
    const auto fields = split_csv(line);
    if (!header_seen) {
      header_seen = true;
      ncols = fields.size();
      for (int c = 0; c < 5; ++c) {
        const auto it = std::find(fields.begin(), fields.end(), kColumns[c]);
        if (it == fields.end())
          fail_at(csv, line_no, std::string("header has no column '") + kColumns[c] +
                                    "' (expected prefix, main-agent_id, main-agent_has_fingers, "
                                    "interloctr_id, interloctr_has_fingers)");
        col[c] = static_cast<int>(it - fields.begin());
      }
      continue;
    }
    if (fields.size() != ncols)
      fail_at(csv, line_no, "expected " + std::to_string(ncols) + " comma-separated fields, got " +
                                std::to_string(fields.size()));
    Row r;
    r.line = line_no;
    r.prefix = fields[col[0]];
    if (r.prefix.empty()) fail_at(csv, line_no, "empty prefix");
    if (r.prefix.rfind(split + "_", 0) != 0)
      fail_at(csv, line_no, "prefix '" + r.prefix + "' does not belong to split '" + split + "'");
    if (const std::string why = clip_name_problem(r.prefix); !why.empty())
      fail_at(csv, line_no, "prefix '" + r.prefix + "' " + why);
    if (!seen.insert(r.prefix).second) fail_at(csv, line_no, "duplicate prefix '" + r.prefix + "'");
    for (int k = 0; k < 2; ++k) {
      r.id[k] = parse_speaker_id(fields[col[1 + 2 * k]], csv, line_no, kColumns[1 + 2 * k]);
      r.fingers[k] = parse_finger_flag(fields[col[2 + 2 * k]], csv, line_no, kColumns[2 + 2 * k]);
    }
    rows.push_back(std::move(r));
  }
  if (!header_seen) fail(csv, "empty file: expected a header row and one row per clip");
  return rows;
}

}  // namespace

const char* role_name(Role role) { return role == Role::MainAgent ? "main-agent" : "interloctr"; }

Role parse_role(const std::string& name, const fs::path& source) {
  if (name == role_name(Role::MainAgent)) return Role::MainAgent;
  if (name == role_name(Role::Interlocutor)) return Role::Interlocutor;
  fail(source, "unknown role '" + name + "'");
}

std::string clip_name_problem(const std::string& name) {
  if (name.empty()) return "is empty";
  if (name.size() > 200) return "is longer than 200 bytes";
  if (name.find_first_of(std::string("/\\\0", 3)) != std::string::npos) return "contains a path separator or NUL";
  if (name.front() == '.') return "starts with '.'";
  return "";
}

std::string clip_file_name(const std::string& prefix, Role role, const std::string& ext) {
  return prefix + "_" + role_name(role) + "." + ext;
}

std::vector<Clip> read_split(const fs::path& root, const std::string& split) {
  const fs::path dir = root / split;
  if (!fs::is_directory(dir)) {
    if (!fs::is_directory(root)) fail(root, "dataset root directory not found");
    fail(dir, "split directory not found");
  }
  const fs::path csv = dir / "metadata.csv";
  const auto rows = read_metadata(csv, split);

  std::vector<Clip> clips;
  std::set<std::string> listed;
  for (const auto& r : rows) {
    listed.insert(r.prefix);
    Clip c;
    c.split = split;
    c.prefix = r.prefix;
    for (int k = 0; k < 2; ++k) {
      const Role role = kRoles[k];
      Track& t = k == 0 ? c.main : c.interlocutor;
      t.speaker_id = r.id[k];
      t.has_fingers = r.fingers[k];
      const fs::path base = dir / role_name(role);
      t.bvh = base / "bvh" / clip_file_name(r.prefix, role, "bvh");
      t.wav = base / "wav" / clip_file_name(r.prefix, role, "wav");
      t.tsv = base / "tsv" / clip_file_name(r.prefix, role, "tsv");
      const bool bvh = fs::is_regular_file(t.bvh), wav = fs::is_regular_file(t.wav),
                 tsv = fs::is_regular_file(t.tsv);
      if (bvh && !wav) fail(t.bvh, "BVH has no matching WAV (expected " + t.wav.string() + ")");
      if (bvh && !tsv) fail(t.bvh, "BVH has no matching TSV (expected " + t.tsv.string() + ")");
      if (!wav)
        fail_at(csv, r.line, "clip " + r.prefix + " is listed but its file is missing: " + t.wav.string());
      if (!tsv)
        fail_at(csv, r.line, "clip " + r.prefix + " is listed but its file is missing: " + t.tsv.string());
      const bool bvh_optional = split == kTestSplit && role == Role::MainAgent;
      if (!bvh && !bvh_optional)
        fail_at(csv, r.line, "clip " + r.prefix + " is listed but its file is missing: " + t.bvh.string());
      if (!bvh) t.bvh.clear();
    }
    clips.push_back(std::move(c));
  }

  // tst main-agent motion: all clips or none, so a partial copy does not go unnoticed.
  if (split == kTestSplit && !clips.empty()) {
    const auto with = std::count_if(clips.begin(), clips.end(), [](const Clip& c) { return c.main.has_bvh(); });
    if (with != 0 && with != static_cast<long>(clips.size())) {
      const auto missing = std::find_if(clips.begin(), clips.end(), [](const Clip& c) { return !c.main.has_bvh(); });
      fail(dir / role_name(Role::MainAgent) / "bvh" / clip_file_name(missing->prefix, Role::MainAgent, "bvh"),
           "missing, while " + std::to_string(with) + " other tst clips have main-agent BVHs");
    }
  }

  // Every data file must belong to a listed clip of this role.
  for (const Role role : kRoles) {
    for (const char* ext : kExts) {
      const fs::path sub = dir / role_name(role) / ext;
      if (!fs::is_directory(sub)) continue;
      const std::string suffix = std::string("_") + role_name(role) + "." + ext;
      for (const auto& e : fs::directory_iterator(sub)) {
        const std::string name = e.path().filename().string();
        if (name.empty() || name[0] == '.' || e.path().extension() != std::string(".") + ext) continue;
        if (name.size() <= suffix.size() || name.compare(name.size() - suffix.size(), suffix.size(), suffix) != 0)
          fail(e.path(), std::string("unexpected file name: expected <prefix>") + suffix);
        const std::string prefix = name.substr(0, name.size() - suffix.size());
        if (!listed.count(prefix)) fail(e.path(), "file is not listed in " + csv.string());
      }
    }
  }

  std::sort(clips.begin(), clips.end(), [](const Clip& a, const Clip& b) { return a.prefix < b.prefix; });
  return clips;
}

PairOptions PairOptions::from_config(const config::Config& cfg) {
  PairOptions o;
  o.swap_roles = cfg.get_bool("data.swap_roles");
  o.exclude = cfg.get_strings("data.exclude");
  return o;
}

std::vector<TrainingPair> training_pairs(const std::vector<Clip>& clips, const PairOptions& options) {
  const std::set<std::string> exclude(options.exclude.begin(), options.exclude.end());
  std::vector<const Clip*> kept;
  for (const auto& c : clips)
    if (!exclude.count(c.prefix)) kept.push_back(&c);
  std::vector<TrainingPair> pairs;
  for (const Clip* c : kept) {
    if (!c->main.has_bvh())
      fail(c->prefix, "has no main-agent BVH (split " + c->split + "): cannot be a training pair");
    pairs.push_back({*c, false});
  }
  if (options.swap_roles) {
    for (const Clip* c : kept) {
      if (!c->interlocutor.has_bvh())
        fail(c->prefix, "has no interlocutor BVH: cannot be a swapped training pair");
      pairs.push_back({*c, true});
    }
  }
  return pairs;
}

}  // namespace llanim::data
