// The GENEA 2023 dataset layout (docs/data.md):
//   <root>/<split>/metadata.csv
//   <root>/<split>/{main-agent,interloctr}/{bvh,wav,tsv}/<prefix>_<role>.<ext>
// with prefixes like "trn_2023_v0_000" and roles "main-agent" / "interloctr". metadata.csv has a
// header row naming the columns prefix, main-agent_id, main-agent_has_fingers, interloctr_id,
// interloctr_has_fingers (any order); finger flags contain "incl" or "excl".
//
// The reader checks the corpus as a whole, so that a long run never starts on a broken copy:
// every metadata row must have its WAV and TSV for both roles and its BVH for both roles
// (except the main agent in `tst`, whose BVH is absent in the release; if some tst clips have it,
// all must), and every .bvh/.wav/.tsv file in the role folders must belong to a metadata row.
// Files with other extensions and hidden files are ignored.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

namespace llanim::config {
class Config;
}

namespace llanim::data {

namespace fs = std::filesystem;

enum class Role { MainAgent, Interlocutor };

// The GENEA 2023 splits (docs/formats.md "Data layout"): the training split, the one the
// normaliser, the feature statistics and the speaker counts are fitted on and the only one that
// must exist; validation; and test, whose main agent has no motion.
inline const std::string kTrainSplit = "trn";
inline const std::string kValSplit = "val";
inline const std::string kTestSplit = "tst";
inline const std::vector<std::string> kSplits = {kTrainSplit, kValSplit, kTestSplit};
// "main-agent" / "interloctr": the folder name and file-name suffix of a role.
const char* role_name(Role role);
// The role of a role_name; Error "<source>: unknown role '<name>'" for any other text.
Role parse_role(const std::string& name, const fs::path& source);

// One speaker's side of a clip.
struct Track {
  int64_t speaker_id = -1;
  bool has_fingers = false;
  fs::path bvh;  // empty when the clip has no motion for this role (tst main agent)
  fs::path wav;
  fs::path tsv;
  bool has_bvh() const { return !bvh.empty(); }
};

struct Clip {
  std::string split;   // "trn", "val" or "tst"
  std::string prefix;  // "trn_2023_v0_000"
  Track main;          // the main agent
  Track interlocutor;
  const Track& track(Role role) const { return role == Role::MainAgent ? main : interlocutor; }
};

// Whether `name` (a clip prefix or split read from a file) can stand as one file-name component:
// non-empty, at most 200 bytes, no '/', '\\' or NUL, not starting with '.' (so never "." or
// ".."). Outputs are named after clips, so a name from a crafted index could otherwise write
// outside the output directory. Returns the reason it cannot, or empty when it can.
std::string clip_name_problem(const std::string& name);

// "<prefix>_<role>.<ext>", e.g. "trn_2023_v0_000_main-agent.bvh".
std::string clip_file_name(const std::string& prefix, Role role, const std::string& ext);

// Reads and checks one split; clips sorted by prefix. Errors name the offending path (and the
// metadata line): missing split directory or metadata.csv, bad header, wrong field count,
// non-integer speaker id, finger flag without "incl"/"excl", duplicate or foreign prefix, a
// clip's missing file, a BVH without its WAV or TSV, a data file not listed in metadata.csv.
std::vector<Clip> read_split(const fs::path& root, const std::string& split);

// A training example: the clip with the roles as used. When `swapped`, the clip's interlocutor
// is the agent whose motion is predicted and its main agent is the interlocutor.
struct TrainingPair {
  Clip clip;
  bool swapped = false;
  const Track& main() const { return swapped ? clip.interlocutor : clip.main; }
  const Track& interlocutor() const { return swapped ? clip.main : clip.interlocutor; }
  Role main_role() const { return swapped ? Role::Interlocutor : Role::MainAgent; }
};

struct PairOptions {
  bool swap_roles = false;            // data.swap_roles
  std::vector<std::string> exclude;   // data.exclude: prefixes left out
  static PairOptions from_config(const config::Config& cfg);
};

// Every clip not excluded, in order, then (with swap_roles) each again with roles swapped.
// Exclude entries that match no clip are ignored (the default list names real GENEA clips that
// a synthetic corpus does not have). Error naming the clip when a predicted role has no BVH.
std::vector<TrainingPair> training_pairs(const std::vector<Clip>& clips, const PairOptions& options);

}  // namespace llanim::data
