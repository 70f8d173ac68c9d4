// BVH reader/writer and skeleton helpers (core/motion/bvh.h, core/motion/skeleton.h): the real
// GENEA 2023 header and a real-skeleton clip, hand-written files with unusual layouts, round
// trips, and one error test per kind of bad input.
#include <cmath>
#include <random>

#include "core/motion/bvh.h"
#include "core/motion/skeleton.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "tests/test_util.h"

namespace llanim::motion {
namespace {

using Ch = Channel;

// Replaces the first occurrence of `from` (which must exist) in `s`.
std::string replace_once(std::string s, const std::string& from, const std::string& to) {
  const size_t i = s.find(from);
  EXPECT_NE(i, std::string::npos) << "test bug: '" << from << "' not in the text";
  if (i != std::string::npos) s.replace(i, from.size(), to);
  return s;
}

// Message of the Error that parse_bvh throws for `text` (fails the test when none is thrown).
std::string parse_error(const std::string& text, const std::string& name = "bad.bvh") {
  try {
    parse_bvh(text, name);
  } catch (const Error& e) {
    return e.what();
  }
  ADD_FAILURE() << "no error for:\n" << text;
  return "";
}

#define EXPECT_CONTAINS(haystack, needle)                                              \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos)                     \
      << "message: " << (haystack) << "\nexpected to contain: " << (needle)

// 9 channels: root with 6, Chest with 3, one end site. Line numbers: MOTION is line 16, the
// frame lines are 19 and 20.
const std::string kSmall =
    "HIERARCHY\n"
    "ROOT Hips\n"
    "{\n"
    "OFFSET 0 0 0\n"
    "CHANNELS 6 Xposition Yposition Zposition Zrotation Xrotation Yrotation\n"
    "JOINT Chest\n"
    "{\n"
    "OFFSET 0 10 0\n"
    "CHANNELS 3 Zrotation Xrotation Yrotation\n"
    "End Site\n"
    "{\n"
    "OFFSET 0 5 0\n"
    "}\n"
    "}\n"
    "}\n"
    "MOTION\n"
    "Frames: 2\n"
    "Frame Time: 0.04\n"
    "1 2 3 4 5 6 7 8 9\n"
    "-1 -2 -3 -4 -5 -6 -7 -8 -9\n";

TEST(BvhGenea, ReadsRealSkeletonHeader) {
  LLANIM_ASSET_OR_SKIP(path, "genea2023/skeleton_header.bvh");
  const Skeleton sk = read_bvh_skeleton(path);
  EXPECT_EQ(sk.num_channels, 252);
  EXPECT_EQ(sk.rotation_joints().size(), 83u);
  int end_sites = 0, with_channels = 0;
  for (const Joint& j : sk.joints) {
    end_sites += j.end_site;
    with_channels += !j.channels.empty();
    if (j.end_site) {
      EXPECT_TRUE(j.channels.empty());
      EXPECT_EQ(j.name, sk.joints[j.parent].name + "_End");
    }
  }
  EXPECT_EQ(end_sites, 27);
  EXPECT_EQ(with_channels, 83);
  EXPECT_EQ(sk.num_joints(), 83 + 27);

  const Joint& root = sk.joints[0];
  EXPECT_EQ(root.name, "body_world");
  EXPECT_EQ(root.parent, -1);
  EXPECT_EQ(root.channels, (std::vector<Ch>{Ch::Xposition, Ch::Yposition, Ch::Zposition,
                                             Ch::Zrotation, Ch::Xrotation, Ch::Yrotation}));
  EXPECT_EQ(sk.euler_order(0), "ZXY");
  for (int j : sk.rotation_joints()) EXPECT_EQ(sk.euler_order(j), "ZXY") << sk.joints[j].name;

  // Second joint of the file: "JOINT b_root / OFFSET 0.0 91.593 0.0 / CHANNELS 3 ...".
  const int b_root = sk.require("b_root");
  EXPECT_EQ(b_root, 1);
  EXPECT_EQ(sk.joints[b_root].parent, 0);
  EXPECT_EQ(sk.joints[b_root].offset[1], 91.593);
  EXPECT_EQ(sk.joints[b_root].first_channel, 6);
  EXPECT_EQ(sk.joints[2].first_channel, 9);
  EXPECT_GE(sk.find("b_head_null_End"), 0);
  EXPECT_TRUE(sk.joints[sk.find("b_head_null_End")].end_site);
  // A parent always precedes its children.
  for (int j = 1; j < sk.num_joints(); ++j) EXPECT_LT(sk.joints[j].parent, j);
}

TEST(BvhGenea, HeaderIsReproducedByteForByte) {
  LLANIM_ASSET_OR_SKIP(path, "genea2023/skeleton_header.bvh");
  const std::string text = fs_util::read_file(path);
  // The asset is the hierarchy followed by a bare "MOTION" line (no Frames).
  EXPECT_EQ(format_bvh_header(read_bvh_skeleton(path)) + "MOTION\n", text);
}

TEST(BvhGenea, HeaderWithoutFramesIsNotAMotionFile) {
  LLANIM_ASSET_OR_SKIP(path, "genea2023/skeleton_header.bvh");
  try {
    read_bvh(path);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_CONTAINS(e.what(), path.string());
    EXPECT_CONTAINS(e.what(), "Frames:");
  }
  // A header without even the MOTION line.
  const std::string hier = format_bvh_header(read_bvh_skeleton(path));
  EXPECT_CONTAINS(parse_error(hier, "hdr.bvh"), "hdr.bvh: missing MOTION");
}

TEST(BvhGenea, ReadsRealClipAndWritesItBackIdentically) {
  LLANIM_ASSET_OR_SKIP(path, "genea2023/fgd_reference/real/v0.bvh");
  const BvhMotion m = read_bvh(path);
  EXPECT_EQ(m.num_frames, 300);
  EXPECT_EQ(m.frame_time, 0.0333333);
  EXPECT_EQ(m.skeleton.num_channels, 252);
  ASSERT_EQ(m.values.size(), 300u * 252u);
  // First values of the first frame line: "0.359265 3.117885 -0.344756".
  EXPECT_EQ(m.frame(0)[0], 0.359265);
  EXPECT_EQ(m.frame(0)[1], 3.117885);
  EXPECT_EQ(m.frame(0)[2], -0.344756);
  // Last value of the file.
  EXPECT_EQ(m.frame(299)[251], 0.066557);
  // The file was written with 6 decimals and single spaces, exactly as format_bvh writes.
  EXPECT_EQ(format_bvh(m, 6), fs_util::read_file(path));

  LLANIM_ASSET_OR_SKIP(header, "genea2023/skeleton_header.bvh");
  EXPECT_TRUE(m.skeleton.same_as(read_bvh_skeleton(header)));
  // read_bvh_skeleton stops at MOTION and gives the same hierarchy.
  EXPECT_TRUE(read_bvh_skeleton(path).same_as(m.skeleton));
}

TEST(BvhGenea, RandomFramesRoundTripThroughAFile) {
  LLANIM_ASSET_OR_SKIP(path, "genea2023/skeleton_header.bvh");
  testing::ScratchDir dir;
  BvhMotion m;
  m.skeleton = read_bvh_skeleton(path);
  m.frame_time = 1.0 / 30.0;
  m.num_frames = 40;
  std::mt19937 rng(7);
  std::uniform_real_distribution<double> angle(-180.0, 180.0);
  m.values.resize(static_cast<size_t>(m.num_frames * m.skeleton.num_channels));
  for (double& v : m.values) v = angle(rng);

  for (int precision : {6, 3}) {
    const auto out = dir / ("clip" + std::to_string(precision) + ".bvh");
    write_bvh(out, m, precision);
    const std::string text = fs_util::read_file(out);
    const std::string header = format_bvh_header(m.skeleton);
    EXPECT_EQ(text.substr(0, header.size()), header);
    EXPECT_NE(text.find("\nMOTION\nFrames: 40\nFrame Time: 0.0333333\n"), std::string::npos);

    const BvhMotion back = read_bvh(out);
    EXPECT_TRUE(back.skeleton.same_as(m.skeleton, 0.0));
    EXPECT_EQ(back.num_frames, 40);
    EXPECT_EQ(back.frame_time, 0.0333333);
    ASSERT_EQ(back.values.size(), m.values.size());
    // Correctly rounded printing, then the nearest double to the printed decimal.
    const double tol = 0.5 * std::pow(10.0, -precision) + 1e-12;
    double worst = 0;
    for (size_t i = 0; i < m.values.size(); ++i)
      worst = std::max(worst, std::abs(back.values[i] - m.values[i]));
    EXPECT_LE(worst, tol) << "precision " << precision;
    // Writing what was read gives the same bytes again.
    EXPECT_EQ(format_bvh(back, precision), text);
  }
}

TEST(BvhReader, UnusualLayoutPositionChannelsAndOrders) {
  // Tabs, indentation, CRLF, blank lines, braces on the keyword's line, lower-case channel
  // names, a non-root joint with position channels, XYZ and YZX orders, two end sites.
  const std::string text =
      "HIERARCHY\r\n"
      "ROOT Hips\r\n"
      "{\r\n"
      "\tOFFSET\t1.5 -2 +3e-1\r\n"
      "\tCHANNELS 3 Xrotation Yrotation Zrotation\r\n"
      "\r\n"
      "\tJOINT Chest {\r\n"
      "\t\tOFFSET 0 10.25 0\r\n"
      "\t\tCHANNELS 6 Yrotation Zrotation Xrotation Xposition zposition Yposition\r\n"
      "\t\tEnd Site\r\n"
      "\t\t{\r\n"
      "\t\t\tOFFSET 0 5 0\r\n"
      "\t\t}\r\n"
      "\t}\r\n"
      "  JOINT Leg\r\n"
      "  {\r\n"
      "    OFFSET 0 -10 0\r\n"
      "    CHANNELS 1 Xrotation\r\n"
      "    End Site { OFFSET 0 -40 0 }\r\n"
      "  }\r\n"
      "}\r\n"
      "MOTION\r\n"
      "Frames:\t3\r\n"
      "Frame Time:   0.008333\r\n"
      "0 1 2 3 4 5 6 7 8 9\r\n"
      "\r\n"
      "\t 10  11 12 13 14 15 16 17 18 19 \r\n"
      "-1e1 +2.5 .5 3. 4 5 6 7 8 9\r\n"
      "\r\n";
  const BvhMotion m = parse_bvh(text, "odd.bvh");
  const Skeleton& sk = m.skeleton;
  ASSERT_EQ(sk.num_joints(), 5);
  EXPECT_EQ(sk.joints[0].name, "Hips");
  EXPECT_EQ(sk.joints[1].name, "Chest");
  EXPECT_EQ(sk.joints[2].name, "Chest_End");
  EXPECT_EQ(sk.joints[3].name, "Leg");
  EXPECT_EQ(sk.joints[4].name, "Leg_End");
  EXPECT_EQ((std::vector<int>{sk.joints[0].parent, sk.joints[1].parent, sk.joints[2].parent,
                              sk.joints[3].parent, sk.joints[4].parent}),
            (std::vector<int>{-1, 0, 1, 0, 3}));
  EXPECT_EQ(sk.joints[0].offset, (std::array<double, 3>{1.5, -2.0, 0.3}));
  EXPECT_EQ(sk.joints[1].offset, (std::array<double, 3>{0.0, 10.25, 0.0}));
  EXPECT_EQ(sk.joints[4].offset, (std::array<double, 3>{0.0, -40.0, 0.0}));
  EXPECT_EQ(sk.joints[1].channels, (std::vector<Ch>{Ch::Yrotation, Ch::Zrotation, Ch::Xrotation,
                                                    Ch::Xposition, Ch::Zposition, Ch::Yposition}));
  EXPECT_EQ(sk.num_channels, 10);
  EXPECT_EQ(sk.joints[0].first_channel, 0);
  EXPECT_EQ(sk.joints[1].first_channel, 3);
  EXPECT_EQ(sk.joints[2].first_channel, 9);
  EXPECT_EQ(sk.joints[3].first_channel, 9);
  EXPECT_EQ(sk.euler_order(0), "XYZ");
  EXPECT_EQ(sk.euler_order(1), "YZX");
  EXPECT_EQ(sk.euler_order(2), "");  // end site
  EXPECT_THROW(sk.euler_order(3), Error);  // one rotation channel is no Euler order
  EXPECT_EQ(sk.rotation_joints(), (std::vector<int>{0, 1, 3}));
  EXPECT_TRUE(sk.joints[2].end_site);
  EXPECT_FALSE(sk.joints[3].end_site);

  EXPECT_EQ(m.frame_time, 0.008333);
  ASSERT_EQ(m.num_frames, 3);
  ASSERT_EQ(m.values.size(), 30u);
  for (int c = 0; c < 10; ++c) {
    EXPECT_EQ(m.frame(0)[c], c);
    EXPECT_EQ(m.frame(1)[c], 10 + c);
  }
  EXPECT_EQ(m.frame(2)[0], -10.0);
  EXPECT_EQ(m.frame(2)[1], 2.5);
  EXPECT_EQ(m.frame(2)[2], 0.5);
  EXPECT_EQ(m.frame(2)[3], 3.0);

  // Written back in the canonical layout, and read again to the same thing.
  const std::string canon = format_bvh(m, 2);
  EXPECT_NE(canon.find("ROOT Hips\n{\nOFFSET 1.5 -2.0 0.3\nCHANNELS 3 Xrotation Yrotation Zrotation\n"
                       "JOINT Chest\n{\nOFFSET 0.0 10.25 0.0\n"
                       "CHANNELS 6 Yrotation Zrotation Xrotation Xposition Zposition Yposition\n"
                       "End Site\n{\nOFFSET 0.0 5.0 0.0\n}\n}\nJOINT Leg\n"),
            std::string::npos)
      << canon;
  EXPECT_NE(canon.find("Frame Time: 0.008333\n0.00 1.00 2.00"), std::string::npos) << canon;
  EXPECT_NE(canon.find("\n-10.00 2.50 0.50 3.00 4.00"), std::string::npos) << canon;
  const BvhMotion again = parse_bvh(canon, "canon.bvh");
  EXPECT_TRUE(again.skeleton.same_as(sk));
  EXPECT_EQ(again.values, m.values);
}

TEST(BvhReader, SkeletonOnlyIgnoresBrokenFrames) {
  testing::ScratchDir dir;
  const auto p = dir / "truncated.bvh";
  fs_util::write_file_atomic(p, replace_once(kSmall, "Frames: 2", "Frames: 500"));
  EXPECT_EQ(read_bvh_skeleton(p).num_channels, 9);
  try {
    read_bvh(p);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_CONTAINS(e.what(), p.string());
    EXPECT_CONTAINS(e.what(), "Frames: says 500, found 2 frame lines");
  }
  // A header-only file with no MOTION line at all is a skeleton too.
  const auto h = dir / "header.bvh";
  fs_util::write_file_atomic(h, kSmall.substr(0, kSmall.find("MOTION")));
  EXPECT_EQ(read_bvh_skeleton(h).num_joints(), 3);
}

TEST(BvhReader, ZeroFramesAndLastLineWithoutNewline) {
  const BvhMotion zero = parse_bvh(replace_once(kSmall.substr(0, kSmall.find("1 2 3")),
                                                "Frames: 2", "Frames: 0"),
                                   "zero.bvh");
  EXPECT_EQ(zero.num_frames, 0);
  EXPECT_TRUE(zero.values.empty());
  std::string no_nl = kSmall;
  no_nl.pop_back();
  EXPECT_EQ(parse_bvh(no_nl, "x.bvh").frame(1)[8], -9.0);
}

TEST(BvhErrors, FileNotFound) {
  for (bool skeleton_only : {false, true}) {
    try {
      if (skeleton_only)
        read_bvh_skeleton("/nonexistent/dir/missing.bvh");
      else
        read_bvh("/nonexistent/dir/missing.bvh");
      FAIL() << "expected an error";
    } catch (const Error& e) {
      EXPECT_CONTAINS(e.what(), "/nonexistent/dir/missing.bvh");
      EXPECT_CONTAINS(e.what(), "not found");
    }
  }
}

TEST(BvhErrors, HierarchyProblems) {
  EXPECT_CONTAINS(parse_error(""), "bad.bvh: empty file: missing HIERARCHY");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "HIERARCHY\n", "")),
                  "bad.bvh:1: missing HIERARCHY");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "ROOT Hips", "JOINT Hips")),
                  "bad.bvh:2: expected ROOT");
  EXPECT_CONTAINS(parse_error(kSmall.substr(0, kSmall.find("MOTION"))), "bad.bvh: missing MOTION");
  // Unbalanced braces: a '}' missing before MOTION, at the end of the file, or one too many.
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "}\n}\nMOTION", "}\nMOTION")),
                  "bad.bvh:15: unexpected MOTION: joint 'Hips' opened at line 2 is not closed");
  EXPECT_CONTAINS(parse_error(kSmall.substr(0, kSmall.find("}\n}\n}\n"))),
                  "bad.bvh: unexpected end of file: joint 'Chest_End' opened at line 10 is never "
                  "closed (unbalanced braces)");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "}\nMOTION", "}\n}\nMOTION")),
                  "bad.bvh:16: unbalanced braces");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "JOINT Chest\n{", "JOINT Chest\n{\n{")),
                  "bad.bvh:8: unexpected '{'");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "JOINT Chest\n{", "JOINT Chest\nOFFSET")),
                  "bad.bvh:7: expected '{' after joint 'Chest'");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "OFFSET 0 10 0\n", "")),
                  "bad.bvh:6: joint 'Chest' has no OFFSET");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "OFFSET 0 10 0", "OFFSET 0 ten 0")),
                  "bad.bvh:8: invalid OFFSET value 'ten'");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "OFFSET 0 10 0", "OFFSET 0 nan 0")),
                  "bad.bvh:8: NaN or Inf OFFSET value");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "OFFSET 0 5 0\n}", "OFFSET 0 5 0\nCHANNELS 1 Xrotation\n}")),
                  "bad.bvh:13: End Site of 'Chest_End' cannot have CHANNELS");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "}\nMOTION", "}\nROOT Other\n{\nOFFSET 0 0 0\n}\nMOTION")),
                  "bad.bvh:16: a second ROOT");
}

TEST(BvhErrors, ChannelsAndNames) {
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "CHANNELS 3 Zrotation Xrotation Yrotation",
                                           "CHANNELS 3 Zrotation Xrotation")),
                  "bad.bvh:9: CHANNELS 3 of joint 'Chest' lists only 2 channel names");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "CHANNELS 3 Zrotation Xrotation Yrotation",
                                           "CHANNELS 2 Zrotation Xrotation Yrotation")),
                  "bad.bvh:9: CHANNELS 2 of joint 'Chest' lists more channel names");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "CHANNELS 3 Zrotation Xrotation Yrotation",
                                           "CHANNELS 3 Zrotation Xrot Yrotation")),
                  "bad.bvh:9: unknown channel name 'Xrot'");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "CHANNELS 3 Zrotation", "CHANNELS three Zrotation")),
                  "bad.bvh:9: invalid CHANNELS count 'three'");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "CHANNELS 3 Zrotation Xrotation Yrotation",
                                           "CHANNELS 3 Zrotation Xrotation Zrotation")),
                  "bad.bvh:9: joint 'Chest' lists Zrotation twice");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "JOINT Chest", "JOINT Hips")),
                  "bad.bvh:6: duplicate joint name 'Hips' (first at line 2)");
}

TEST(BvhErrors, MotionHeader) {
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "Frames: 2\n", "")),
                  "bad.bvh:17: missing 'Frames:'");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "Frames: 2", "Frames: two")),
                  "bad.bvh:17: invalid 'Frames:' value 'two'");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "Frames: 2", "Frames: -2")),
                  "bad.bvh:17: invalid 'Frames:' value '-2'");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "Frame Time: 0.04\n", "")),
                  "bad.bvh:18: missing 'Frame Time:'");
  for (const char* bad : {"0", "-0.04", "abc", "nan", "inf"})
    EXPECT_CONTAINS(parse_error(replace_once(kSmall, "Frame Time: 0.04", std::string("Frame Time: ") + bad)),
                    "bad.bvh:18: invalid 'Frame Time:' value '" + std::string(bad) + "'");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "Frame Time: 0.04", "Frame Time:")),
                  "bad.bvh:18: 'Frame Time:' without a value");
  EXPECT_CONTAINS(parse_error(kSmall.substr(0, kSmall.find("Frames:"))),
                  "bad.bvh: unexpected end of file after MOTION");
}

TEST(BvhErrors, FrameLines) {
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "-1 -2 -3 -4 -5 -6 -7 -8 -9", "-1 -2 -3 -4 -5 -6 -7")),
                  "bad.bvh:20: expected 9 values, got 7");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "1 2 3 4 5 6 7 8 9", "1 2 3 4 5 6 7 8 9 10 11")),
                  "bad.bvh:19: expected 9 values, got 11");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "-1 -2 -3", "-1 abc -3")),
                  "bad.bvh:20: non-numeric value 'abc' (value 2 of the line)");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "-1 -2 -3", "-1 -2 1.5x")),
                  "bad.bvh:20: non-numeric value '1.5x'");
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "-1 -2 -3", "-1 -2 1,5")),
                  "bad.bvh:20: non-numeric value '1,5'");
  for (const char* bad : {"nan", "NaN", "inf", "-inf", "1e999"})
    EXPECT_CONTAINS(parse_error(replace_once(kSmall, "1 2 3 4", std::string("1 2 3 ") + bad)),
                    "bad.bvh:19: NaN or Inf value '" + std::string(bad) + "'");
  // Truncated file / too many frame lines.
  EXPECT_CONTAINS(parse_error(replace_once(kSmall, "Frames: 2", "Frames: 300")),
                  "bad.bvh: Frames: says 300, found 2 frame lines");
  EXPECT_CONTAINS(parse_error(kSmall.substr(0, kSmall.find("1 2 3"))),
                  "bad.bvh: Frames: says 2, found 0 frame lines");
  EXPECT_CONTAINS(parse_error(kSmall + "\n1 1 1 1 1 1 1 1 1\n"),
                  "bad.bvh:22: more frame lines than 'Frames: 2' says");
}

// A hierarchy without channels has empty frame lines, so nothing bounded "Frames:" (a 5 KB file
// asked for 2.6 TB of positions downstream).
TEST(BvhErrors, NoChannelsAtAll) {
  const std::string text =
      "HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 0\n  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\n"
      "MOTION\nFrames: 1000000000\nFrame Time: 0.0333333\n";
  EXPECT_CONTAINS(parse_error(text), "bad.bvh: the hierarchy declares no channels");
}

TEST(BvhErrors, ReadBvhNamesTheFile) {
  testing::ScratchDir dir;
  const auto p = dir / "short_line.bvh";
  fs_util::write_file_atomic(p, replace_once(kSmall, "1 2 3 4 5 6 7 8 9", "1 2 3 4 5 6 7 8"));
  try {
    read_bvh(p);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()), p.string() + ":19: expected 9 values, got 8");
  }
}

TEST(BvhWriter, NumberFormats) {
  BvhMotion m = parse_bvh(kSmall, "small.bvh");
  m.skeleton.joints[1].offset = {1e-5, 100.0, -0.125};
  m.skeleton.joints[2].offset = {-2.92039, 0.1 + 0.2, 1e21};
  const std::string header = format_bvh_header(m.skeleton);
  EXPECT_CONTAINS(header, "OFFSET 0.00001 100.0 -0.125\n");
  EXPECT_CONTAINS(header, "OFFSET -2.92039 0.30000000000000004 1000000000000000000000.0\n");
  EXPECT_EQ(parse_bvh(header + "MOTION\nFrames: 0\nFrame Time: 1\n", "h.bvh").skeleton.joints[2].offset,
            m.skeleton.joints[2].offset);

  const auto frame_time_line = [&](double t) {
    m.frame_time = t;
    const std::string s = format_bvh(m, 1);
    const size_t i = s.find("Frame Time: ");
    return s.substr(i, s.find('\n', i) - i);
  };
  EXPECT_EQ(frame_time_line(1.0 / 30.0), "Frame Time: 0.0333333");
  EXPECT_EQ(frame_time_line(0.0333333), "Frame Time: 0.0333333");
  EXPECT_EQ(frame_time_line(0.04), "Frame Time: 0.04");
  EXPECT_EQ(frame_time_line(1.0 / 120.0), "Frame Time: 0.0083333");
  EXPECT_EQ(frame_time_line(1.0), "Frame Time: 1.0");
  EXPECT_EQ(frame_time_line(1e-9), "Frame Time: 1e-09");

  m.frame(0)[0] = 1.25;     // exactly halfway: correctly rounded to even at 1 decimal
  m.frame(0)[1] = -0.04;    // rounds to "-0.0"
  m.frame(0)[2] = 123456.789;
  m.frame_time = 0.04;
  EXPECT_CONTAINS(format_bvh(m, 1), "Frame Time: 0.04\n1.2 -0.0 123456.8 4.0 5.0");
  EXPECT_CONTAINS(format_bvh(m, 0), "\n1 -0 123457 4 5 6 7 8 9\n-1 -2");
}

TEST(BvhWriter, RejectsInconsistentMotion) {
  const BvhMotion good = parse_bvh(kSmall, "small.bvh");
  BvhMotion m = good;
  m.values.pop_back();
  EXPECT_THROW(format_bvh(m), Error);
  m = good;
  m.frame(1)[3] = std::nan("");
  EXPECT_THROW(format_bvh(m), Error);
  m = good;
  m.skeleton.joints[1].channels.pop_back();  // num_channels not re-indexed
  EXPECT_THROW(format_bvh(m), Error);
  m = good;
  EXPECT_THROW(format_bvh(m, 18), Error);
  m = good;
  m.frame_time = 0;
  EXPECT_THROW(format_bvh(m), Error);
  m = good;
  std::swap(m.skeleton.joints[1], m.skeleton.joints[2]);  // child before its parent
  EXPECT_THROW(format_bvh_header(m.skeleton), Error);
  // write_bvh names the target file in its error and leaves nothing behind.
  testing::ScratchDir dir;
  m = good;
  m.values.pop_back();
  try {
    write_bvh(dir / "out.bvh", m);
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_CONTAINS(e.what(), (dir / "out.bvh").string());
  }
  EXPECT_FALSE(std::filesystem::exists(dir / "out.bvh"));
}

TEST(BvhSkeleton, Helpers) {
  EXPECT_STREQ(channel_name(Ch::Xrotation), "Xrotation");
  EXPECT_STREQ(channel_name(Ch::Zposition), "Zposition");
  EXPECT_TRUE(is_rotation(Ch::Yrotation));
  EXPECT_FALSE(is_rotation(Ch::Yposition));

  const Skeleton sk = parse_bvh(kSmall, "small.bvh").skeleton;
  EXPECT_EQ(sk.find("Chest"), 1);
  EXPECT_EQ(sk.find("chest"), -1);
  EXPECT_EQ(sk.require("Chest_End"), 2);
  try {
    sk.require("Chset");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_CONTAINS(e.what(), "'Chset'");
    EXPECT_CONTAINS(e.what(), "3 joints");
    EXPECT_CONTAINS(e.what(), "did you mean 'Chest'?");
  }
  try {
    sk.require("LeftFoot");
    FAIL() << "expected an error";
  } catch (const Error& e) {
    EXPECT_EQ(std::string(e.what()).find("did you mean"), std::string::npos) << e.what();
  }
  EXPECT_THROW(sk.euler_order(3), Error);

  Skeleton other = sk;
  EXPECT_TRUE(sk.same_as(other));
  other.joints[1].offset[1] += 1e-9;
  EXPECT_TRUE(sk.same_as(other));
  EXPECT_FALSE(sk.same_as(other, 0.0));
  other = sk;
  other.joints[1].name = "Torso";
  EXPECT_FALSE(sk.same_as(other));
  other = sk;
  std::swap(other.joints[1].channels[0], other.joints[1].channels[1]);
  EXPECT_FALSE(sk.same_as(other));

  other = sk;
  other.joints[1].channels.push_back(Ch::Xposition);
  other.index_channels();
  EXPECT_EQ(other.num_channels, 10);
  EXPECT_EQ(other.joints[2].first_channel, 10);
  EXPECT_FALSE(sk.same_as(other));
}

}  // namespace
}  // namespace llanim::motion
