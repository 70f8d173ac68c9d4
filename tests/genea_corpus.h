// Test helper: writes small corpora in the GENEA 2023 layout (data/genea.h) file by file, so that
// tests of the dataset reader and of `prepare` can break one piece at a time.
#pragma once

#include <filesystem>
#include <string>
#include <vector>

#include "core/util/fs.h"
#include "data/genea.h"

namespace llanim::testing {

struct CorpusRow {
  std::string prefix;
  std::string main_id = "1", main_fingers = "finger_incl";
  std::string inter_id = "2", inter_fingers = "finger_excl";
};

inline void write_metadata(const std::filesystem::path& root, const std::string& split,
                           const std::vector<CorpusRow>& rows) {
  std::string csv = "prefix,main-agent_id,main-agent_has_fingers,interloctr_id,interloctr_has_fingers\n";
  for (const auto& r : rows)
    csv += r.prefix + "," + r.main_id + "," + r.main_fingers + "," + r.inter_id + "," + r.inter_fingers + "\n";
  fs_util::write_file_atomic(root / split / "metadata.csv", csv);
}

// Path of one file of a clip.
inline std::filesystem::path clip_path(const std::filesystem::path& root, const std::string& split,
                                       const std::string& prefix, data::Role role, const std::string& ext) {
  return root / split / data::role_name(role) / ext / data::clip_file_name(prefix, role, ext);
}

// All files of one clip (both roles); the main agent's BVH is left out when `main_bvh` is false.
inline void write_clip(const std::filesystem::path& root, const std::string& split, const std::string& prefix,
                       bool main_bvh = true, const std::string& bvh_main = "bvh main\n",
                       const std::string& bvh_inter = "bvh inter\n",
                       const std::string& tsv = "0.0\t0.5\thello\n") {
  for (const auto role : {data::Role::MainAgent, data::Role::Interlocutor}) {
    if (role == data::Role::Interlocutor || main_bvh)
      fs_util::write_file_atomic(clip_path(root, split, prefix, role, "bvh"),
                                 role == data::Role::MainAgent ? bvh_main : bvh_inter);
    fs_util::write_file_atomic(clip_path(root, split, prefix, role, "wav"), "RIFF fake wav");
    fs_util::write_file_atomic(clip_path(root, split, prefix, role, "tsv"), tsv);
  }
}

// "<split>_2023_v0_<NNN>".
inline std::string genea_prefix(const std::string& split, int n) {
  char buf[8];
  std::snprintf(buf, sizeof buf, "%03d", n);
  return split + "_2023_v0_" + buf;
}

}  // namespace llanim::testing
