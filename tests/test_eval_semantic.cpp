// Semantic-gesture recall (eval/semantic.h): on the synthetic corpus's ground-truth motion every
// trigger's gesture is found; with the gestures removed or moved elsewhere they are not; the
// manifest reader and the error paths.
#include <cmath>
#include <map>

#include "core/motion/bvh.h"
#include "core/motion/forward_kinematics.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "data/synth/genea_skeleton.h"
#include "data/synth/motion_synth.h"
#include "data/synth/plan.h"
#include "eval/semantic.h"
#include "tests/test_util.h"

namespace llanim {
namespace {

using namespace data::synth;
using eval::GestureDetector;
using eval::SemanticSettings;
using eval::Trigger;

SynthOptions options() {
  SynthOptions o;
  o.clips = 6;
  o.seconds = 30.0;
  o.speakers = 4;
  o.seed = 2;
  o.trigger_rate = 0.3;
  return o;
}

torch::Tensor world_of(const RolePlan& plan, int frames) {
  motion::BvhMotion m;
  m.skeleton = genea2023_skeleton();
  m.num_frames = frames;
  m.values = synthesize_motion(m.skeleton, plan, frames, 5);
  return motion::world_positions(m);
}

std::vector<Trigger> triggers_of(const RolePlan& plan) {
  std::vector<Trigger> t;
  for (const Gesture& g : plan.gestures) {
    if (g.kind == GestureKind::Beat) continue;
    const Word& w = plan.words[static_cast<size_t>(g.word)];
    t.push_back({w.text, gesture_name(g.kind), hand_name(g.hand), ms_to_s(w.start_ms), ms_to_s(w.end_ms)});
  }
  return t;
}

enum class Variant { Truth, Removed, Moved };

// Detections over all roles of the first clips of `trn`, with the plan's semantic gestures kept,
// removed, or moved 7 s later (wrapping around the clip).
struct Tally {
  std::map<std::string, std::pair<int, int>> per;  // gesture -> (triggers, detected)
  int triggers = 0, detected = 0, controls = 0, false_alarms = 0;
  std::string misses, alarms;  // for failure messages
  double recall() const { return double(detected) / triggers; }
};

Tally run(Variant v) {
  const auto o = options();
  const SemanticSettings s;
  const auto sk = genea2023_skeleton();
  Tally tally;
  for (int c = 0; c < o.clips; ++c) {
    const ClipPlan cp = plan_clip(o, "trn", c);
    for (const RolePlan& truth : cp.roles) {
      const auto triggers = triggers_of(truth);
      RolePlan plan = truth;
      if (v != Variant::Truth) {
        std::vector<Gesture> kept;
        for (Gesture g : plan.gestures) {
          if (g.kind != GestureKind::Beat) {
            if (v == Variant::Removed) continue;
            double shift = 7.0;
            if (g.end + shift > o.seconds - 0.5) shift -= o.seconds - 1.0;
            g.onset += shift;
            g.start += shift;
            g.end += shift;
          }
          kept.push_back(g);
        }
        plan.gestures = kept;
      }
      const GestureDetector det(world_of(plan, o.clip_frames(0, c)), sk, 30.0, s);
      const auto r = eval::score_clip(det, triggers, s);
      for (const auto& t : r.triggers) {
        auto& p = tally.per[t.trigger.gesture];
        ++p.first;
        ++tally.triggers;
        if (t.detection.detected) ++p.second, ++tally.detected;
        else tally.misses += " " + t.trigger.gesture + "@" + std::to_string(t.trigger.start) + "=" +
                             std::to_string(t.detection.statistic);
      }
      for (const auto& c2 : r.controls) {
        ++tally.controls;
        tally.false_alarms += c2.detection.detected;
        if (c2.detection.detected)
          tally.alarms += " " + c2.gesture + "@" + std::to_string(c2.start) + "=" + std::to_string(c2.detection.statistic);
      }
    }
  }
  return tally;
}

TEST(SemanticRecall, GroundTruthMotionShowsEveryGesture) {
  Tally t = run(Variant::Truth);
  ASSERT_GT(t.triggers, 40);
  for (const auto& g : eval::semantic_gestures()) {
    ASSERT_GT(t.per[g].first, 0) << "no " << g << " in the test corpus";
    EXPECT_EQ(t.per[g].second, t.per[g].first) << g << ", missed:" << t.misses;
  }
  EXPECT_EQ(t.recall(), 1.0);
  ASSERT_GT(t.controls, 100);
  EXPECT_LE(double(t.false_alarms) / t.controls, 0.02) << t.alarms;
}

TEST(SemanticRecall, RemovedGesturesAreNotFound) {
  const Tally t = run(Variant::Removed);
  EXPECT_LE(t.recall(), 0.05) << t.detected << " of " << t.triggers << ":" << t.misses;
}

TEST(SemanticRecall, GesturesAtOtherTimesAreNotFound) {
  const Tally t = run(Variant::Moved);
  EXPECT_LE(t.recall(), 0.15) << t.detected << " of " << t.triggers;
}

TEST(SemanticRecall, DetectorStatisticsAndErrors) {
  const auto o = options();
  const ClipPlan cp = plan_clip(o, "trn", 0);
  const auto sk = genea2023_skeleton();
  const SemanticSettings s;
  const GestureDetector det(world_of(cp.roles[0], o.clip_frames(0, 0)), sk, 30.0, s);
  const auto d = det.detect("nod", 100.0, 101.0);  // beyond the clip: an empty window
  EXPECT_FALSE(d.detected);
  EXPECT_TRUE(std::isnan(d.statistic));
  // Every detector, laugh's context window included, with triggers past the end, straddling it
  // and absurdly far (these read out of bounds before).
  for (const char* g : {"nod", "shake", "arms_wide", "point", "hand_to_mouth", "hand_to_chest", "laugh"})
    for (const auto& [a, b] : {std::pair{100.0, 101.0}, std::pair{o.seconds - 0.2, o.seconds + 5.0}, std::pair{1e300, 1e301}}) {
      const auto r = det.detect(g, a, b);
      if (a > o.seconds) {
        EXPECT_FALSE(r.detected) << g;
      }
    }
  EXPECT_THROW(det.detect("nod", std::nan(""), 1.0), Error);
  EXPECT_THROW(det.detect("wave", 1.0, 2.0), Error);
  motion::Skeleton other = sk;
  other.joints[7].name = "head";  // b_head renamed
  EXPECT_THROW(GestureDetector(world_of(cp.roles[0], 60).slice(0, 0, 60), other, 30.0, s), Error);
}

TEST(SemanticManifest, ReadsTracksByStemAndRejectsOtherFiles) {
  testing::ScratchDir dir;
  const auto path = dir / "manifest.json";
  fs_util::write_file_atomic(path, R"({"generator": "llanim synth", "lexicon": {}, "clips": [
    {"prefix": "val_2023_v0_000", "roles": {
      "main-agent": {"triggers": [{"word": "yes", "gesture": "nod", "hand": "none", "start": 1.5, "end": 1.8}]},
      "interloctr": {"triggers": []}}}]})");
  const auto m = eval::SemanticManifest::load(path);
  ASSERT_NE(m.find("val_2023_v0_000_main-agent"), nullptr);
  ASSERT_NE(m.find("val_2023_v0_000"), nullptr);
  EXPECT_EQ(m.find("val_2023_v0_000")->at(0).gesture, "nod");
  EXPECT_DOUBLE_EQ(m.find("val_2023_v0_000")->at(0).end, 1.8);
  ASSERT_NE(m.find("val_2023_v0_000_interloctr"), nullptr);
  EXPECT_TRUE(m.find("val_2023_v0_000_interloctr")->empty());
  EXPECT_EQ(m.find("val_2023_v0_001"), nullptr);
  fs_util::write_file_atomic(dir / "other.json", R"({"clips": 3})");
  try {
    eval::SemanticManifest::load(dir / "other.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("other.json"), std::string::npos);
  }
  fs_util::write_file_atomic(dir / "broken.json", "{");
  EXPECT_THROW(eval::SemanticManifest::load(dir / "broken.json"), Error);
  fs_util::write_file_atomic(dir / "backwards.json", R"({"lexicon": {}, "clips": [
    {"prefix": "val_2023_v0_000", "roles": {"main-agent": {"triggers": [
      {"word": "yes", "gesture": "nod", "start": 2.0, "end": 1.0}]}}}]})");
  try {
    eval::SemanticManifest::load(dir / "backwards.json");
    FAIL();
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("backwards.json"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("need 0 <= start <= end"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace llanim
