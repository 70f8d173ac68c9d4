// Tests of the synthetic GENEA-layout corpus (data/synth): skeleton table vs the real header,
// layout and metadata, file formats, determinism, and that the manifest's speech-gesture links
// really are in the files (trigger words in the TSV, beats at stressed onsets in the motion and
// the audio, semantic gestures in the listed joints).
#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>
#include <set>
#include <sstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>
#include <sndfile.h>

#include "core/motion/bvh.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/synth/genea_skeleton.h"
#include "data/synth/synth.h"
#include "test_util.h"

namespace llanim::data::synth {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using testing::ScratchDir;

// ---------------------------------------------------------------------------------------------
// Readers kept local to the test, so that it checks the files, not another module.

struct TsvRow {
  double start, end;
  std::vector<std::string> words;
};

std::vector<TsvRow> read_tsv(const fs::path& p) {
  std::ifstream in(p);
  EXPECT_TRUE(in.good()) << p;
  std::vector<TsvRow> rows;
  std::string line;
  while (std::getline(in, line)) {
    std::vector<std::string> f;
    std::stringstream ss(line);
    std::string tok;
    while (std::getline(ss, tok, '\t')) f.push_back(tok);
    EXPECT_EQ(f.size(), 3u) << p << ": " << line;
    if (f.size() != 3) continue;
    TsvRow r{std::stod(f[0]), std::stod(f[1]), {}};
    std::stringstream ws(f[2]);
    while (ws >> tok) r.words.push_back(tok);
    rows.push_back(r);
  }
  return rows;
}

struct Wav {
  int rate = 0, channels = 0, format = 0;
  std::vector<short> pcm;
};

Wav read_wav(const fs::path& p) {
  SF_INFO info{};
  SNDFILE* f = sf_open(p.c_str(), SFM_READ, &info);
  Wav w;
  if (!f) {
    ADD_FAILURE() << "cannot open " << p << ": " << sf_strerror(nullptr);
    return w;
  }
  w.rate = info.samplerate;
  w.channels = info.channels;
  w.format = info.format;
  w.pcm.resize(static_cast<size_t>(info.frames * info.channels));
  sf_read_short(f, w.pcm.data(), static_cast<sf_count_t>(w.pcm.size()));
  sf_close(f);
  return w;
}

double rms(const std::vector<short>& x, double t0, double t1, int rate) {
  const int64_t a = std::max<int64_t>(0, std::llround(t0 * rate));
  const int64_t b = std::min<int64_t>(static_cast<int64_t>(x.size()), std::llround(t1 * rate));
  double s = 0;
  for (int64_t i = a; i < b; ++i) s += static_cast<double>(x[i]) * x[i];
  return b > a ? std::sqrt(s / static_cast<double>(b - a)) / 32768.0 : 0.0;
}

int column(const motion::Skeleton& sk, const std::string& joint, motion::Channel c) {
  const int j = sk.require(joint);
  const auto& jt = sk.joints[j];
  for (size_t k = 0; k < jt.channels.size(); ++k)
    if (jt.channels[k] == c) return jt.first_channel + static_cast<int>(k);
  ADD_FAILURE() << joint << " has no channel " << motion::channel_name(c);
  return 0;
}

double value(const motion::BvhMotion& m, double t, int col) {
  const int64_t f = std::clamp<int64_t>(std::llround(t * 30.0), 0, m.num_frames - 1);
  return m.frame(f)[col];
}

// ---------------------------------------------------------------------------------------------
// Skeleton

TEST(SynthSkeleton, TableHasGeneaShape) {
  const auto sk = genea2023_skeleton();
  EXPECT_EQ(sk.num_joints(), kGeneaJoints + kGeneaEndSites);
  EXPECT_EQ(sk.num_channels, kGeneaChannels);
  EXPECT_EQ(static_cast<int>(sk.rotation_joints().size()), kGeneaJoints);
  int ends = 0, ch = 0;
  for (int j = 0; j < sk.num_joints(); ++j) {
    const auto& jt = sk.joints[j];
    EXPECT_LT(jt.parent, j);
    EXPECT_EQ(jt.first_channel, ch);
    ch += static_cast<int>(jt.channels.size());
    if (jt.end_site) {
      ++ends;
      EXPECT_TRUE(jt.channels.empty());
      EXPECT_EQ(jt.name, sk.joints[jt.parent].name + "_End");
    } else if (j > 0) {
      EXPECT_EQ(sk.euler_order(j), "ZXY") << jt.name;
    }
  }
  EXPECT_EQ(ends, kGeneaEndSites);
  using motion::Channel;
  EXPECT_EQ(sk.joints[0].name, "body_world");
  EXPECT_EQ(sk.joints[0].channels,
            (std::vector<Channel>{Channel::Xposition, Channel::Yposition, Channel::Zposition,
                                  Channel::Zrotation, Channel::Xrotation, Channel::Yrotation}));
  EXPECT_NEAR(sk.joints[sk.require("b_root")].offset[1], 91.6, 1e-9);
}

TEST(SynthSkeleton, MatchesRealHeader) {
  LLANIM_ASSET_OR_SKIP(path, "genea2023/skeleton_header.bvh");
  const auto real = motion::read_bvh_skeleton(path);
  const auto ours = genea2023_skeleton();
  ASSERT_EQ(ours.num_joints(), real.num_joints());
  EXPECT_EQ(ours.num_channels, real.num_channels);
  for (int j = 0; j < real.num_joints(); ++j) {
    const auto& a = ours.joints[j];
    const auto& b = real.joints[j];
    EXPECT_EQ(a.name, b.name) << j;
    EXPECT_EQ(a.parent, b.parent) << b.name;
    EXPECT_EQ(a.end_site, b.end_site) << b.name;
    EXPECT_EQ(a.channels, b.channels) << b.name;
    EXPECT_EQ(a.first_channel, b.first_channel) << b.name;
    for (int k = 0; k < 3; ++k) EXPECT_NEAR(a.offset[k], b.offset[k], 0.05 + 1e-9) << b.name;
  }
  EXPECT_TRUE(ours.same_as(real, 0.051));
}

// ---------------------------------------------------------------------------------------------
// A small corpus shared by the tests below.

SynthOptions small_options() {
  SynthOptions o;
  o.clips = 4;
  o.seconds = 8.0;
  o.speakers = 3;
  o.seed = 2;            // a seed whose small corpus has every gesture kind at least twice
  o.trigger_rate = 0.3;  // more semantic gestures to check in a small corpus
  o.threads = 2;
  return o;
}

class SynthCorpus : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(fs::temp_directory_path() / ("llanim-synth-corpus-" + std::to_string(::getpid())));
    fs::remove_all(*dir_);
    write_corpus(*dir_, small_options());
    manifest_ = new json(json::parse(fs_util::read_file(*dir_ / "manifest.json")));
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*dir_, ec);
    delete dir_;
    delete manifest_;
  }
  static fs::path file(const json& clip, const std::string& role, const std::string& kind) {
    return *dir_ / clip["split"].get<std::string>() / role / kind /
           (clip["prefix"].get<std::string>() + "_" + role + "." + kind);
  }
  static fs::path* dir_;
  static json* manifest_;
};
fs::path* SynthCorpus::dir_ = nullptr;
json* SynthCorpus::manifest_ = nullptr;

const char* const kRoles[2] = {"main-agent", "interloctr"};

TEST_F(SynthCorpus, LayoutAndMetadata) {
  const fs::path& d = *dir_;
  const std::map<std::string, int> counts = {{"trn", 4}, {"val", 2}, {"tst", 2}};
  EXPECT_TRUE(fs::exists(d / "manifest.json"));
  EXPECT_FALSE(fs::exists(d / "tst" / "main-agent" / "bvh"));
  int files = 0;
  for (const auto& e : fs::recursive_directory_iterator(d)) files += e.is_regular_file();
  // 8 clips x 2 roles x (wav, tsv) + 6 trn/val x 2 + 2 tst interlocutor BVH + 3 csv + manifest.
  EXPECT_EQ(files, 32 + 14 + 4);
  for (const auto& [split, n] : counts) {
    std::ifstream in(d / split / "metadata.csv");
    std::string line;
    ASSERT_TRUE(std::getline(in, line));
    EXPECT_EQ(line, "prefix,main-agent_id,main-agent_has_fingers,interloctr_id,interloctr_has_fingers");
    int rows = 0;
    while (std::getline(in, line)) {
      std::vector<std::string> f;
      std::stringstream ss(line);
      std::string tok;
      while (std::getline(ss, tok, ',')) f.push_back(tok);
      ASSERT_EQ(f.size(), 5u) << line;
      char prefix[32];
      std::snprintf(prefix, sizeof prefix, "%s_2023_v0_%03d", split.c_str(), rows);
      EXPECT_EQ(f[0], prefix);
      for (int k : {1, 3}) {   // 1-based speaker ids, as GENEA 2023's (docs/data.md "Speaker ids")
        EXPECT_GE(std::stoi(f[k]), 1);
        EXPECT_LE(std::stoi(f[k]), 3);
      }
      EXPECT_NE(f[1], f[3]) << "main agent and interlocutor are different speakers";
      for (int k : {2, 4})
        EXPECT_TRUE((f[k].find("incl") != std::string::npos) != (f[k].find("excl") != std::string::npos)) << f[k];
      for (const char* role : kRoles)
        for (const char* kind : {"bvh", "wav", "tsv"}) {
          const bool expect = !(split == "tst" && std::string(role) == "main-agent" && std::string(kind) == "bvh");
          EXPECT_EQ(fs::exists(d / split / role / kind / (f[0] + "_" + role + "." + kind)), expect)
              << f[0] << " " << role << " " << kind;
        }
      ++rows;
    }
    EXPECT_EQ(rows, n) << split;
  }
  EXPECT_TRUE(fs::exists(d / "trn/main-agent/bvh/trn_2023_v0_000_main-agent.bvh"));
  EXPECT_TRUE(fs::exists(d / "tst/interloctr/bvh/tst_2023_v0_001_interloctr.bvh"));
}

TEST_F(SynthCorpus, FilesParse) {
  const auto skeleton = genea2023_skeleton();
  int empty_tsv = 0, two_word_lines = 0, laughs = 0;
  for (const auto& clip : (*manifest_)["clips"]) {
    for (const char* role : kRoles) {
      const auto& r = clip["roles"][role];
      if (r["bvh"].get<bool>()) {
        const auto m = motion::read_bvh(file(clip, role, "bvh"));
        EXPECT_EQ(m.num_frames, 240);
        EXPECT_NEAR(m.frame_time, 1.0 / 30.0, 1e-6);
        EXPECT_TRUE(m.skeleton.same_as(skeleton));
      }
      const Wav w = read_wav(file(clip, role, "wav"));
      EXPECT_EQ(w.rate, 16000);
      EXPECT_EQ(w.channels, 1);
      EXPECT_EQ(w.format, SF_FORMAT_WAV | SF_FORMAT_PCM_16);
      EXPECT_EQ(w.pcm.size(), 8u * 16000u);
      const auto rows = read_tsv(file(clip, role, "tsv"));
      empty_tsv += rows.empty();
      double prev_end = 0;
      size_t words = 0;
      for (const auto& row : rows) {
        EXPECT_GE(row.start, prev_end);
        EXPECT_LT(row.start, row.end);
        EXPECT_LE(row.end, 8.0);
        ASSERT_FALSE(row.words.empty());
        const double per_word = (row.end - row.start) / static_cast<double>(row.words.size());
        if (row.words[0] == "###") {
          ++laughs;
        } else {
          EXPECT_GE(per_word, 0.2 - 1e-9);
          EXPECT_LE(per_word, 0.6 + 1e-9);
        }
        two_word_lines += row.words.size() == 2;
        prev_end = row.end;
        words += row.words.size();
      }
      EXPECT_EQ(words, r["words"].get<size_t>());
    }
  }
  EXPECT_GE(empty_tsv, 1) << "clip 3 is a monologue: its interlocutor TSV is empty";
  EXPECT_GE(two_word_lines, 1);
  (void)laughs;
}

TEST_F(SynthCorpus, CensoredAudioIsExactlyZero) {
  int censored = 0;
  for (const auto& clip : (*manifest_)["clips"])
    for (const char* role : kRoles) {
      const Wav w = read_wav(file(clip, role, "wav"));
      std::vector<bool> in_censor(w.pcm.size(), false);
      for (const auto& c : clip["roles"][role]["censored"]) {
        ++censored;
        const auto a = static_cast<size_t>(std::llround(c[0].get<double>() * 16000));
        const auto b = static_cast<size_t>(std::llround(c[1].get<double>() * 16000));
        ASSERT_LT(a, b);
        for (size_t i = a; i < b; ++i) {
          ASSERT_EQ(w.pcm[i], 0) << clip["prefix"] << " sample " << i;
          in_censor[i] = true;
        }
      }
      // Elsewhere the noise floor never gives a run of 100 exact zeros.
      size_t run = 0;
      for (size_t i = 0; i < w.pcm.size(); ++i) {
        run = (w.pcm[i] == 0 && !in_censor[i]) ? run + 1 : 0;
        ASSERT_LT(run, 100u) << clip["prefix"] << " " << role << " sample " << i;
      }
    }
  EXPECT_GE(censored, 2);  // clips 2 and 5 (every third)
}

TEST_F(SynthCorpus, TriggerWordsAreInTheTranscriptAtTheirTimes) {
  std::set<std::string> seen;
  for (const auto& clip : (*manifest_)["clips"])
    for (const char* role : kRoles) {
      const auto rows = read_tsv(file(clip, role, "tsv"));
      // The word spoken at `t` under the even split of each line.
      auto word_at = [&](double t, double* end) -> std::string {
        for (const auto& row : rows) {
          const double d = (row.end - row.start) / static_cast<double>(row.words.size());
          for (size_t i = 0; i < row.words.size(); ++i)
            if (std::abs(row.start + static_cast<double>(i) * d - t) < 5e-4) {
              *end = row.start + static_cast<double>(i + 1) * d;
              return row.words[i];
            }
        }
        return "";
      };
      const auto& r = clip["roles"][role];
      for (const auto& tr : r["triggers"]) {
        double end = -1;
        const std::string w = word_at(tr["start"].get<double>(), &end);
        EXPECT_EQ(w, tr["word"].get<std::string>()) << clip["prefix"] << " " << role << " at " << tr["start"];
        EXPECT_NEAR(end, tr["end"].get<double>(), 5e-4);
        const auto& lex = (*manifest_)["lexicon"];
        ASSERT_TRUE(lex.contains(w)) << w;
        EXPECT_EQ(lex[w]["gesture"], tr["gesture"]);
        EXPECT_FALSE(tr["joints"].empty());
        seen.insert(w);
      }
      for (const auto& b : r["beats"]) {
        double end = -1;
        EXPECT_EQ(word_at(b["time"].get<double>(), &end), b["word"].get<std::string>());
      }
    }
  for (const char* w : {"yes", "no", "big", "eat", "me", "you"}) EXPECT_TRUE(seen.count(w)) << w;
}

// The stroke of a beat has its peak velocity at the stressed onset.
TEST_F(SynthCorpus, BeatPeaksAtStressedOnset) {
  using motion::Channel;
  int beats = 0;
  for (const auto& clip : (*manifest_)["clips"])
    for (const char* role : kRoles) {
      const auto& r = clip["roles"][role];
      if (!r["bvh"].get<bool>()) continue;
      const auto m = motion::read_bvh(file(clip, role, "bvh"));
      for (const auto& b : r["beats"]) {
        const std::string wrist = b["hand"] == "left" ? "b_l_wrist" : "b_r_wrist";
        EXPECT_EQ(b["joints"][1].get<std::string>(), wrist);
        const int cols[3] = {column(m.skeleton, wrist, Channel::Zrotation),
                             column(m.skeleton, wrist, Channel::Xrotation),
                             column(m.skeleton, wrist, Channel::Yrotation)};
        const double t = b["time"].get<double>();
        double best = -1, best_t = 0;
        for (int64_t f = std::max<int64_t>(1, std::llround((t - 0.3) * 30));
             f <= std::min<int64_t>(m.num_frames - 2, std::llround((t + 0.3) * 30)); ++f) {
          double s2 = 0;
          for (int c : cols) {
            const double v = (m.frame(f + 1)[c] - m.frame(f - 1)[c]) * 15.0;  // deg/s
            s2 += v * v;
          }
          if (s2 > best) best = s2, best_t = f / 30.0;
        }
        if (t < 0.35 || t > 7.7) continue;  // window cut by the clip's ends
        EXPECT_NEAR(best_t, t, 0.1) << clip["prefix"] << " " << role << " beat at " << t;
        EXPECT_GT(std::sqrt(best), 60.0) << "a stroke, not idle drift";
        ++beats;
      }
    }
  EXPECT_GE(beats, 8);
}

// Words start with an energy rise; stressed words rise faster (the onset beats are aligned to).
TEST_F(SynthCorpus, AudioEnergyRisesAtWordOnsets) {
  int checked = 0;
  double stressed_attack = 0, plain_attack = 0;
  int n_stressed = 0, n_plain = 0;
  for (const auto& clip : (*manifest_)["clips"])
    for (const char* role : kRoles) {
      const Wav w = read_wav(file(clip, role, "wav"));
      std::set<long> stressed;
      for (const auto& b : clip["roles"][role]["beats"]) stressed.insert(std::lround(b["time"].get<double>() * 1000));
      std::vector<std::pair<double, double>> censored;
      for (const auto& c : clip["roles"][role]["censored"]) censored.emplace_back(c[0], c[1]);
      const auto rows = read_tsv(file(clip, role, "tsv"));
      double prev_end = -1;
      for (const auto& row : rows) {
        const double t = row.start;
        const bool cens = std::any_of(censored.begin(), censored.end(),
                                      [&](auto c) { return t >= c.first - 1e-6 && t < c.second; });
        if (t - prev_end >= 0.06 - 1e-6 && t >= 0.06 && !cens && row.words[0] != "###") {
          const double before = rms(w.pcm, t - 0.055, t - 0.005, 16000);
          const double after = rms(w.pcm, t + 0.005, t + 0.045, 16000);
          EXPECT_GT(after, 10 * before) << clip["prefix"] << " " << role << " at " << t;
          const double attack = rms(w.pcm, t, t + 0.01, 16000);
          if (stressed.count(std::lround(t * 1000))) {
            stressed_attack += attack, ++n_stressed;
          } else {
            plain_attack += attack, ++n_plain;
          }
          ++checked;
        }
        prev_end = row.end;
      }
    }
  EXPECT_GE(checked, 40);
  ASSERT_GT(n_stressed, 5);
  ASSERT_GT(n_plain, 5);
  EXPECT_GT(stressed_attack / n_stressed, 3.0 * plain_attack / n_plain);
}

// Each semantic gesture moves the joints the manifest names, the way the lexicon says.
TEST_F(SynthCorpus, SemanticGesturesArePresent) {
  using motion::Channel;
  std::map<std::string, int> checked;
  for (const auto& clip : (*manifest_)["clips"])
    for (const char* role : kRoles) {
      const auto& r = clip["roles"][role];
      if (!r["bvh"].get<bool>()) continue;
      const auto m = motion::read_bvh(file(clip, role, "bvh"));
      const auto& sk = m.skeleton;
      for (const auto& tr : r["triggers"]) {
        const std::string g = tr["gesture"];
        const double t = tr["start"], w0 = tr["window"][0], w1 = tr["window"][1];
        if (w1 > 7.95) continue;  // cut by the clip's end
        const std::string side = tr["hand"] == "left" ? "l" : "r";
        const double mir = side == "l" ? -1.0 : 1.0;
        auto range = [&](const std::string& joint, Channel c, double a, double b) {
          const int col = column(sk, joint, c);
          double lo = 1e9, hi = -1e9;
          for (double x = a; x <= b; x += 1.0 / 30) lo = std::min(lo, value(m, x, col)), hi = std::max(hi, value(m, x, col));
          return hi - lo;
        };
        auto delta = [&](const std::string& joint, Channel c) {  // at the onset vs before the gesture
          const int col = column(sk, joint, c);
          return value(m, t + 0.05, col) - value(m, w0 - 0.02, col);
        };
        if (g == "nod") {
          EXPECT_GT(range("b_head", Channel::Xrotation, w0, w1), 10.0) << clip["prefix"] << " at " << t;
          EXPECT_LT(range("b_head", Channel::Yrotation, w0, w1), 6.0);
          // Oscillation: the pitch velocity changes sign at least three times (two nods).
          const int col = column(sk, "b_head", Channel::Xrotation);
          int flips = 0;
          double prev = 0;
          for (double x = w0; x + 1.0 / 30 <= w1; x += 1.0 / 30) {
            const double v = value(m, x + 1.0 / 30, col) - value(m, x, col);
            if (std::abs(v) > 0.2) {
              if (prev * v < 0) ++flips;
              prev = v;
            }
          }
          EXPECT_GE(flips, 3);
        } else if (g == "shake") {
          EXPECT_GT(range("b_head", Channel::Yrotation, w0, w1), 14.0);
          EXPECT_LT(range("b_head", Channel::Xrotation, w0, w1), 6.0);
        } else if (g == "arms_wide") {
          EXPECT_LT(delta("b_r_arm", Channel::Zrotation), -25.0);
          EXPECT_GT(delta("b_l_arm", Channel::Zrotation), 25.0);
        } else if (g == "hand_to_mouth" || g == "hand_to_chest") {
          const int col = column(sk, "b_" + side + "_forearm", Channel::Yrotation);
          EXPECT_GT(mir * value(m, t + 0.05, col), 80.0) << g << " elbow flexed";
          EXPECT_GT(mir * delta("b_" + side + "_arm", Channel::Yrotation), 12.0) << g;
        } else if (g == "point") {
          EXPECT_GT(mir * delta("b_" + side + "_arm", Channel::Yrotation), 45.0) << "arm forward";
        } else if (g == "laugh") {
          EXPECT_LT(delta("b_spine2", Channel::Xrotation), -2.0) << "leans back";
        }
        EXPECT_EQ(tr["joints"][0].get<std::string>().substr(0, 2), "b_");
        ++checked[g];
      }
    }
  for (const char* g : {"nod", "shake", "arms_wide", "hand_to_mouth", "hand_to_chest", "point", "laugh"})
    EXPECT_GE(checked[g], 1) << g;
}

// ---------------------------------------------------------------------------------------------
// Determinism, errors, command line

std::map<std::string, std::string> hashes(const fs::path& dir) {
  std::map<std::string, std::string> h;
  for (const auto& e : fs::recursive_directory_iterator(dir))
    if (e.is_regular_file()) h[fs::relative(e.path(), dir).string()] = fs_util::hash_file(e.path());
  return h;
}

TEST(SynthDeterminism, SameSeedSameBytesAnyThreads) {
  ScratchDir tmp;
  SynthOptions o;
  o.clips = 2;
  o.seconds = 5.0;
  o.speakers = 2;
  o.seed = 3;
  o.threads = 1;
  write_corpus(tmp / "a", o);
  o.threads = 2;
  write_corpus(tmp / "b", o);
  const auto a = hashes(tmp / "a"), b = hashes(tmp / "b");
  EXPECT_EQ(a.size(), 3u * 2 * 2 * 3 - 2 + 3 + 1);
  EXPECT_EQ(a, b);
  o.seed = 4;
  write_corpus(tmp / "c", o);
  const auto c = hashes(tmp / "c");
  ASSERT_EQ(a.size(), c.size());
  int differ = 0;
  for (const auto& [k, v] : a) differ += c.at(k) != v;
  EXPECT_GE(differ, static_cast<int>(a.size()) - 4) << "a new seed changes (almost) every file";
}

TEST(SynthCorpusErrors, ExistingOutputAndBadOptions) {
  ScratchDir tmp;
  SynthOptions o;
  o.clips = 1;
  o.seconds = 4.0;
  o.speakers = 2;
  const fs::path other = tmp / "other";
  fs::create_directories(other);
  fs_util::write_file_atomic(other / "keep.txt", "x");
  EXPECT_THROW(write_corpus(other, o), Error);
  try {
    write_corpus(other, o, /*force=*/true);
    ADD_FAILURE() << "replaced a directory that is not a corpus";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("manifest.json"), std::string::npos) << e.what();
  }
  EXPECT_TRUE(fs::exists(other / "keep.txt"));

  const fs::path corpus = tmp / "corpus";
  write_corpus(corpus, o);
  EXPECT_THROW(write_corpus(corpus, o), Error);
  o.seed = 99;
  write_corpus(corpus, o, /*force=*/true);
  EXPECT_EQ(json::parse(fs_util::read_file(corpus / "manifest.json"))["seed"], 99);
  for (const auto& e : fs::directory_iterator(tmp.path()))  // no temporaries left behind
    EXPECT_NE(e.path().filename().string()[0], '.') << e.path();

  write_corpus(tmp.path().string() + "/slash/", o);  // a trailing separator names the same directory
  EXPECT_TRUE(fs::exists(tmp / "slash" / "manifest.json"));

  SynthOptions bad = o;
  bad.seconds = 1.0;
  try {
    write_corpus(tmp / "bad", bad);
    ADD_FAILURE() << "accepted 1 s clips";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("synth.seconds"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(tmp / "bad"));
}

TEST(SynthCommand, WritesCorpusAndHonoursFlags) {
  ScratchDir tmp;
  const std::string out = (tmp / "c").string();
  auto r = testing::run_llanim("synth --out " + out + " --clips 2 --seconds 4 --set synth.speakers=2 --seed 5");
  ASSERT_EQ(r.status, 0) << r.output;
  const auto m = json::parse(fs_util::read_file(fs::path(out) / "manifest.json"));
  EXPECT_EQ(m["seed"], 5);
  EXPECT_EQ(m["seconds"], 4.0);
  EXPECT_EQ(m["splits"]["trn"], 2);
  EXPECT_EQ(m["options"]["speakers"], 2);
  EXPECT_TRUE(fs::exists(fs::path(out) / "val/interloctr/wav/val_2023_v0_001_interloctr.wav"));
  r = testing::run_llanim("synth --out " + out + " --clips 2 --seconds 4");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--force"), std::string::npos) << r.output;
  // A flag beats --set; --set beats the defaults.
  r = testing::run_llanim("synth --out " + out + " --set synth.clips=5 --clips 1 --set synth.seconds=5 --force");
  ASSERT_EQ(r.status, 0) << r.output;
  const auto m2 = json::parse(fs_util::read_file(fs::path(out) / "manifest.json"));
  EXPECT_EQ(m2["splits"]["trn"], 1);
  EXPECT_EQ(m2["seconds"], 5.0);
}

TEST(SynthGeneaSize, ClipLengthsSpreadLikeGenea2023s) {
  // synth.seconds_range spreads the lengths over [min, max] around the mean `seconds`: with
  // GENEA 2023's 56-567 s and mean 183 s over 372 clips, every clip is inside the range, the
  // mean is near 183 s, and short and long clips both occur.
  SynthOptions o;
  o.clips = 372;
  o.val_clips = 41;
  o.tst_clips = 70;
  o.seconds = 183.0;
  o.seconds_min = 56.0;
  o.seconds_max = 567.0;
  o.validate();
  EXPECT_EQ(o.split_clips(0), 372);
  EXPECT_EQ(o.split_clips(1), 41);
  EXPECT_EQ(o.split_clips(2), 70);
  double sum = 0, lo = 1e9, hi = 0;
  for (int i = 0; i < 372; ++i) {
    const double s = o.clip_seconds(0, i);
    sum += s;
    lo = std::min(lo, s);
    hi = std::max(hi, s);
    EXPECT_EQ(o.clip_frames(0, i), std::lround(s * 30));
  }
  EXPECT_GE(lo, 56.0);
  EXPECT_LE(hi, 567.0);
  EXPECT_LT(lo, 70.0);
  EXPECT_GT(hi, 450.0);
  EXPECT_NEAR(sum / 372, 183.0, 12.0);
  SynthOptions fixed;  // [0, 0]: every clip `seconds` long
  EXPECT_EQ(fixed.clip_seconds(1, 3), fixed.seconds);
}

TEST(SynthGeneaSize, CommandWritesGeneaShape) {
  // --genea-size F: GENEA 2023's clip counts times F (at least 2 per split), 44.1 kHz audio,
  // lengths within 56-567 s; a fraction outside (0, 1] is an error naming the option.
  ScratchDir tmp;
  const fs::path out = tmp / "g";
  auto r = testing::run_llanim("synth --out " + out.string() + " --genea-size 0.006");
  ASSERT_EQ(r.status, 0) << r.output;
  const auto m = json::parse(fs_util::read_file(out / "manifest.json"));
  EXPECT_EQ(m["splits"]["trn"], 2);
  EXPECT_EQ(m["splits"]["val"], 2);
  EXPECT_EQ(m["splits"]["tst"], 2);
  int wavs = 0;
  for (const auto& e : fs::recursive_directory_iterator(out)) {
    if (e.path().extension() == ".wav") {
      SF_INFO info{};
      SNDFILE* f = sf_open(e.path().c_str(), SFM_READ, &info);
      ASSERT_NE(f, nullptr) << e.path();
      sf_close(f);
      EXPECT_EQ(info.samplerate, 44100) << e.path();
      EXPECT_GE(info.frames, 56LL * 44100) << e.path();
      EXPECT_LE(info.frames, 567LL * 44100) << e.path();
      ++wavs;
    }
  }
  EXPECT_EQ(wavs, 12);
  r = testing::run_llanim("synth --out " + (tmp / "h").string() + " --genea-size 2");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--genea-size"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace llanim::data::synth
