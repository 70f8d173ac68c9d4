// Tests of the GENEA 2023 layout reader (data/genea.h): a tiny corpus is written file by file in
// a scratch directory, then each missing or inconsistent piece is checked for its error.
#include <gtest/gtest.h>

#include "core/config/config.h"
#include "core/util/error.h"
#include "data/genea.h"
#include "tests/genea_corpus.h"
#include "tests/test_util.h"

namespace llanim::data {
namespace {

using testing::clip_path;
using testing::CorpusRow;
using testing::ScratchDir;
using testing::write_clip;
using testing::write_metadata;

std::string read_error(const fs::path& root, const std::string& split) {
  try {
    read_split(root, split);
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

#define EXPECT_CONTAINS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << "message: " << (haystack)

// Three trn clips, written out of order in metadata.csv.
void write_trn(const fs::path& root) {
  write_metadata(root, "trn",
                 {{"trn_2023_v0_002", "5", "finger_incl", "7", "finger_excl"},
                  {"trn_2023_v0_000", "1", "finger_excl", "2", "finger_incl"},
                  {"trn_2023_v0_001", "3", "finger_incl", "4", "finger_incl"}});
  for (int i = 0; i < 3; ++i) write_clip(root, "trn", testing::genea_prefix("trn", i));
}

TEST(Genea, ReadsSplitSortedByPrefix) {
  ScratchDir dir;
  write_trn(dir.path());
  const auto clips = read_split(dir.path(), "trn");
  ASSERT_EQ(clips.size(), 3u);
  EXPECT_EQ(clips[0].prefix, "trn_2023_v0_000");
  EXPECT_EQ(clips[1].prefix, "trn_2023_v0_001");
  EXPECT_EQ(clips[2].prefix, "trn_2023_v0_002");
  const Clip& c = clips[2];
  EXPECT_EQ(c.split, "trn");
  EXPECT_EQ(c.main.speaker_id, 5);
  EXPECT_TRUE(c.main.has_fingers);
  EXPECT_EQ(c.interlocutor.speaker_id, 7);
  EXPECT_FALSE(c.interlocutor.has_fingers);
  EXPECT_FALSE(clips[0].main.has_fingers);
  EXPECT_TRUE(clips[0].interlocutor.has_fingers);
  EXPECT_EQ(c.main.bvh, dir / "trn/main-agent/bvh/trn_2023_v0_002_main-agent.bvh");
  EXPECT_EQ(c.main.wav, dir / "trn/main-agent/wav/trn_2023_v0_002_main-agent.wav");
  EXPECT_EQ(c.main.tsv, dir / "trn/main-agent/tsv/trn_2023_v0_002_main-agent.tsv");
  EXPECT_EQ(c.interlocutor.bvh, dir / "trn/interloctr/bvh/trn_2023_v0_002_interloctr.bvh");
  EXPECT_EQ(&c.track(Role::Interlocutor), &c.interlocutor);
  EXPECT_TRUE(c.main.has_bvh());
}

TEST(Genea, AcceptsCrlfBomShuffledColumnsAndQuotes) {
  ScratchDir dir;
  fs_util::write_file_atomic(dir / "val/metadata.csv",
                             "\xEF\xBB\xBFinterloctr_id, prefix ,main-agent_id,interloctr_has_fingers,"
                             "main-agent_has_fingers\r\n"
                             "12,\"val_2023_v0_000\",3,finger_excl,finger_incl\r\n\r\n");
  write_clip(dir.path(), "val", "val_2023_v0_000");
  const auto clips = read_split(dir.path(), "val");
  ASSERT_EQ(clips.size(), 1u);
  EXPECT_EQ(clips[0].prefix, "val_2023_v0_000");
  EXPECT_EQ(clips[0].main.speaker_id, 3);
  EXPECT_TRUE(clips[0].main.has_fingers);
  EXPECT_EQ(clips[0].interlocutor.speaker_id, 12);
  EXPECT_FALSE(clips[0].interlocutor.has_fingers);
}

TEST(Genea, IgnoresHiddenFilesAndOtherExtensions) {
  ScratchDir dir;
  write_trn(dir.path());
  fs_util::write_file_atomic(dir / "trn/main-agent/bvh/.trn_2023_v0_009_main-agent.bvh.swp", "x");
  fs_util::write_file_atomic(dir / "trn/main-agent/wav/notes.txt", "x");
  EXPECT_EQ(read_split(dir.path(), "trn").size(), 3u);
}

TEST(Genea, TstHasNoMainAgentBvh) {
  ScratchDir dir;
  write_metadata(dir.path(), "tst", {{"tst_2023_v0_000"}, {"tst_2023_v0_001"}});
  write_clip(dir.path(), "tst", "tst_2023_v0_000", /*main_bvh=*/false);
  write_clip(dir.path(), "tst", "tst_2023_v0_001", /*main_bvh=*/false);
  const auto clips = read_split(dir.path(), "tst");
  ASSERT_EQ(clips.size(), 2u);
  EXPECT_FALSE(clips[0].main.has_bvh());
  EXPECT_TRUE(clips[0].main.bvh.empty());
  EXPECT_TRUE(clips[0].interlocutor.has_bvh());
  // ... and cannot be a training pair.
  EXPECT_THROW(training_pairs(clips, {}), Error);
}

TEST(Genea, TstMainAgentBvhMustBeAllOrNone) {
  ScratchDir dir;
  write_metadata(dir.path(), "tst", {{"tst_2023_v0_000"}, {"tst_2023_v0_001"}});
  write_clip(dir.path(), "tst", "tst_2023_v0_000", /*main_bvh=*/true);
  write_clip(dir.path(), "tst", "tst_2023_v0_001", /*main_bvh=*/false);
  const auto msg = read_error(dir.path(), "tst");
  EXPECT_CONTAINS(msg, "tst/main-agent/bvh/tst_2023_v0_001_main-agent.bvh: missing");
}

TEST(Genea, MissingSplitDirectoryIsAnError) {
  ScratchDir dir;
  write_trn(dir.path());
  EXPECT_EQ(read_error(dir.path(), "val"), (dir / "val").string() + ": split directory not found");
  EXPECT_EQ(read_error(dir / "nope", "trn"), (dir / "nope").string() + ": dataset root directory not found");
}

TEST(Genea, MissingMetadataIsAnError) {
  ScratchDir dir;
  write_clip(dir.path(), "trn", "trn_2023_v0_000");
  EXPECT_EQ(read_error(dir.path(), "trn"),
            (dir / "trn/metadata.csv").string() + ": metadata.csv not found (every split needs one)");
}

TEST(Genea, MetadataRowWithoutFilesIsAnError) {
  ScratchDir dir;
  write_trn(dir.path());
  write_metadata(dir.path(), "trn", {{"trn_2023_v0_000"}, {"trn_2023_v0_001"}, {"trn_2023_v0_002"},
                                     {"trn_2023_v0_003"}});
  const auto msg = read_error(dir.path(), "trn");
  EXPECT_CONTAINS(msg, (dir / "trn/metadata.csv").string() + ":5: clip trn_2023_v0_003 is listed but its file is missing: ");
  EXPECT_CONTAINS(msg, "trn_2023_v0_003_main-agent.wav");
}

TEST(Genea, MissingBvhOutsideTstIsAnError) {
  ScratchDir dir;
  write_trn(dir.path());
  fs::remove(clip_path(dir.path(), "trn", "trn_2023_v0_001", Role::Interlocutor, "bvh"));
  EXPECT_CONTAINS(read_error(dir.path(), "trn"),
                  ":4: clip trn_2023_v0_001 is listed but its file is missing: " +
                      clip_path(dir.path(), "trn", "trn_2023_v0_001", Role::Interlocutor, "bvh").string());
}

TEST(Genea, BvhWithoutWavIsAnError) {
  ScratchDir dir;
  write_trn(dir.path());
  const auto wav = clip_path(dir.path(), "trn", "trn_2023_v0_001", Role::MainAgent, "wav");
  fs::remove(wav);
  EXPECT_EQ(read_error(dir.path(), "trn"),
            clip_path(dir.path(), "trn", "trn_2023_v0_001", Role::MainAgent, "bvh").string() +
                ": BVH has no matching WAV (expected " + wav.string() + ")");
}

TEST(Genea, BvhWithoutTsvIsAnError) {
  ScratchDir dir;
  write_trn(dir.path());
  const auto tsv = clip_path(dir.path(), "trn", "trn_2023_v0_002", Role::Interlocutor, "tsv");
  fs::remove(tsv);
  EXPECT_EQ(read_error(dir.path(), "trn"),
            clip_path(dir.path(), "trn", "trn_2023_v0_002", Role::Interlocutor, "bvh").string() +
                ": BVH has no matching TSV (expected " + tsv.string() + ")");
}

TEST(Genea, FilesNotInMetadataAreAnError) {
  ScratchDir dir;
  write_trn(dir.path());
  write_clip(dir.path(), "trn", "trn_2023_v0_007");
  const auto msg = read_error(dir.path(), "trn");
  EXPECT_CONTAINS(msg, "trn_2023_v0_007_");
  EXPECT_CONTAINS(msg, ": file is not listed in " + (dir / "trn/metadata.csv").string());

  // A lone stray WAV too.
  ScratchDir dir2;
  write_trn(dir2.path());
  fs_util::write_file_atomic(clip_path(dir2.path(), "trn", "trn_2023_v0_009", Role::Interlocutor, "wav"), "x");
  EXPECT_EQ(read_error(dir2.path(), "trn"),
            clip_path(dir2.path(), "trn", "trn_2023_v0_009", Role::Interlocutor, "wav").string() +
                ": file is not listed in " + (dir2 / "trn/metadata.csv").string());
}

TEST(Genea, FileOfTheWrongRoleIsAnError) {
  ScratchDir dir;
  write_trn(dir.path());
  const auto p = dir / "trn/main-agent/bvh/trn_2023_v0_000_interloctr.bvh";
  fs_util::write_file_atomic(p, "x");
  EXPECT_EQ(read_error(dir.path(), "trn"), p.string() + ": unexpected file name: expected <prefix>_main-agent.bvh");
}

TEST(Genea, BadFingerFlagIsAnError) {
  ScratchDir dir;
  write_trn(dir.path());
  write_metadata(dir.path(), "trn", {{"trn_2023_v0_000"}, {"trn_2023_v0_001", "3", "yes"}, {"trn_2023_v0_002"}});
  EXPECT_EQ(read_error(dir.path(), "trn"),
            (dir / "trn/metadata.csv").string() +
                ":3: main-agent_has_fingers 'yes' must contain exactly one of \"incl\" or \"excl\"");
  write_metadata(dir.path(), "trn",
                 {{"trn_2023_v0_000", "1", "finger_incl", "2", "incl_excl"}, {"trn_2023_v0_001"}, {"trn_2023_v0_002"}});
  EXPECT_CONTAINS(read_error(dir.path(), "trn"), ":2: interloctr_has_fingers 'incl_excl' must contain");
}

TEST(Genea, NonIntegerSpeakerIdIsAnError) {
  ScratchDir dir;
  write_trn(dir.path());
  for (const std::string bad : {"1.5", "abc", "", "7a"}) {
    write_metadata(dir.path(), "trn", {{"trn_2023_v0_000"}, {"trn_2023_v0_001"}, {"trn_2023_v0_002", "1", "finger_incl", bad}});
    EXPECT_EQ(read_error(dir.path(), "trn"),
              (dir / "trn/metadata.csv").string() + ":4: interloctr_id '" + bad + "' is not an integer speaker id");
  }
  write_metadata(dir.path(), "trn", {{"trn_2023_v0_000", "-1"}, {"trn_2023_v0_001"}, {"trn_2023_v0_002"}});
  EXPECT_CONTAINS(read_error(dir.path(), "trn"), ":2: main-agent_id -1 is negative");
}

TEST(Genea, MalformedMetadataIsAnError) {
  ScratchDir dir;
  write_trn(dir.path());
  const auto csv = dir / "trn/metadata.csv";
  fs_util::write_file_atomic(csv, "prefix,main-agent_id,main-agent_has_fingers,interloctr_id\n");
  EXPECT_CONTAINS(read_error(dir.path(), "trn"), csv.string() + ":1: header has no column 'interloctr_has_fingers'");
  fs_util::write_file_atomic(csv, "");
  EXPECT_CONTAINS(read_error(dir.path(), "trn"), csv.string() + ": empty file");
  fs_util::write_file_atomic(csv,
                             "prefix,main-agent_id,main-agent_has_fingers,interloctr_id,interloctr_has_fingers\n"
                             "trn_2023_v0_000,1,finger_incl,2\n");
  EXPECT_EQ(read_error(dir.path(), "trn"), csv.string() + ":2: expected 5 comma-separated fields, got 4");
  write_metadata(dir.path(), "trn", {{"trn_2023_v0_000"}, {"trn_2023_v0_001"}, {"trn_2023_v0_000"}});
  EXPECT_EQ(read_error(dir.path(), "trn"), csv.string() + ":4: duplicate prefix 'trn_2023_v0_000'");
  write_metadata(dir.path(), "trn", {{"val_2023_v0_000"}});
  EXPECT_EQ(read_error(dir.path(), "trn"), csv.string() + ":2: prefix 'val_2023_v0_000' does not belong to split 'trn'");
}

TEST(Genea, TrainingPairsSwapRolesAndExclude) {
  ScratchDir dir;
  write_trn(dir.path());
  const auto clips = read_split(dir.path(), "trn");

  PairOptions plain;
  plain.swap_roles = false;
  const auto p0 = training_pairs(clips, plain);
  ASSERT_EQ(p0.size(), 3u);
  EXPECT_FALSE(p0[0].swapped);

  PairOptions opts;
  opts.swap_roles = true;
  opts.exclude = {"trn_2023_v0_001", "trn_2023_v0_999"};  // the second matches nothing: ignored
  const auto pairs = training_pairs(clips, opts);
  ASSERT_EQ(pairs.size(), 4u);
  EXPECT_EQ(pairs[0].clip.prefix, "trn_2023_v0_000");
  EXPECT_EQ(pairs[1].clip.prefix, "trn_2023_v0_002");
  EXPECT_FALSE(pairs[0].swapped);
  EXPECT_FALSE(pairs[1].swapped);
  EXPECT_EQ(pairs[2].clip.prefix, "trn_2023_v0_000");
  EXPECT_EQ(pairs[3].clip.prefix, "trn_2023_v0_002");
  EXPECT_TRUE(pairs[2].swapped);
  EXPECT_TRUE(pairs[3].swapped);
  // Unswapped: the clip's own roles. Swapped: the interlocutor is predicted.
  EXPECT_EQ(pairs[1].main().speaker_id, 5);
  EXPECT_EQ(pairs[1].interlocutor().speaker_id, 7);
  EXPECT_EQ(pairs[1].main_role(), Role::MainAgent);
  EXPECT_EQ(pairs[3].main().speaker_id, 7);
  EXPECT_EQ(pairs[3].interlocutor().speaker_id, 5);
  EXPECT_EQ(pairs[3].main().bvh, clips[2].interlocutor.bvh);
  EXPECT_EQ(pairs[3].interlocutor().wav, clips[2].main.wav);
  EXPECT_FALSE(pairs[3].main().has_fingers);
  EXPECT_EQ(pairs[3].main_role(), Role::Interlocutor);
}

TEST(Genea, PairOptionsFromConfig) {
  const auto defaults = PairOptions::from_config(config::Config::defaults());
  EXPECT_FALSE(defaults.swap_roles);
  EXPECT_EQ(defaults.exclude, (std::vector<std::string>{"trn_2023_v0_139", "trn_2023_v0_181"}));
  const auto cfg = config::Config::load(std::nullopt, {"data.swap_roles=true", "data.exclude=[trn_2023_v0_000]"});
  const auto o = PairOptions::from_config(cfg);
  EXPECT_TRUE(o.swap_roles);
  EXPECT_EQ(o.exclude, (std::vector<std::string>{"trn_2023_v0_000"}));
}

}  // namespace
}  // namespace llanim::data
