// Semantic-gesture recall on the synthetic corpus (`llanim synth`): for every trigger word in
// manifest.json (yes, no, big, eat, me, you, ### laughter), does the gesture tied to it appear in
// the motion around the word's time? A detector per gesture decides from world joint positions
// alone (no reference motion is needed, so the ground truth itself can be scored).
//
// Body frame, per frame: lateral = the horizontal direction from the right to the left upper-arm
// root (b_r_arm -> b_l_arm), up = +Y, forward = lateral x up (the way the character faces). Arm
// measurements are in arm lengths L (median over the clip of |shoulder-elbow| + |elbow-wrist|,
// per side), so the thresholds do not depend on the skeleton's scale. The search window of a
// trigger is [word start - before, word end + after] (0.5 s, 1.0 s). "Held" means: true on at
// least min_hold (0.2 s) of consecutive frames; a held statistic is the best value kept that long.
//
//   nod            head pitch (eye midpoint relative to b_head, angle in the forward-up plane),
//                  high-passed by subtracting its oscillation_window (0.5 s) moving average; the
//                  RMS over the same window, maximum over the search window >= nod_degrees (5).
//   shake          the same on head yaw (forward-lateral plane) >= shake_degrees (5).
//   arms_wide      both wrists outward of their shoulders, held: min over the two hands of the
//                  lateral offset (outward positive) >= arms_wide_reach (0.5 L).
//   point          either wrist forward of its shoulder, held >= point_reach (0.7 L).
//   hand_to_mouth  either hand (b_*_middle1) held near the mouth (b_jaw): distance <=
//                  mouth_distance (0.8 L) while nearer the mouth than the chest (b_spine2).
//   hand_to_chest  either hand held near the chest: distance <= chest_distance (0.75 L) while
//                  nearer the chest than the mouth.
//   laugh          torso lean back (b_root -> b_neck0 from vertical, in the forward-up plane)
//                  above its median over `context` (3 s) on both sides outside the search window,
//                  held >= laugh_degrees (3).
//
// Recall = detected / triggers. The false-alarm rate of a detector is measured at control
// windows: the search windows of triggers of the other gestures that have no trigger of its own
// gesture within `control_gap` (3 s). Calibrated on the synthetic corpus: the ground truth gives
// recall 1 with every statistic clear of its threshold, motion with the semantic gestures removed
// or moved elsewhere gives about 0.
#pragma once

#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "data/synth/plan.h"

#include <torch/torch.h>

#include "core/motion/skeleton.h"

namespace llanim::config {
class Config;
}

namespace llanim::eval {

// The gestures the synthetic lexicon ties to words, in manifest spelling.
const std::vector<std::string>& semantic_gestures();

struct SemanticSettings {
  double before = 0.5, after = 1.0, context = 3.0, min_hold = 0.2, oscillation_window = 0.5;
  double control_gap = 3.0;
  double nod_degrees = 5.0, shake_degrees = 5.0, laugh_degrees = 3.0;
  double arms_wide_reach = 0.5, point_reach = 0.7, mouth_distance = 0.8, chest_distance = 0.75;
  // Joint names (GENEA 2023 defaults); pairs are {left, right}.
  std::string head = "b_head", mouth = "b_jaw", chest = "b_spine2", neck = "b_neck0", hips = "b_root";
  std::vector<std::string> eyes = {"b_l_eye", "b_r_eye"}, shoulders = {"b_l_arm", "b_r_arm"},
                           elbows = {"b_l_forearm", "b_r_forearm"}, wrists = {"b_l_wrist", "b_r_wrist"},
                           hands = {"b_l_middle1", "b_r_middle1"};
  static SemanticSettings from_config(const config::Config& cfg);  // `evaluate.semantic`
};

struct Trigger {
  std::string word, gesture, hand;
  double start = 0, end = 0;  // the word, seconds
};

// The triggers of manifest.json, by track: "<prefix>_<role>" and, for the main agent, "<prefix>".
class SemanticManifest {
 public:
  // Error naming the file when it is not a `llanim synth` manifest.
  static SemanticManifest load(const std::filesystem::path& path);
  // Triggers of a clip named by its BVH stem, or nullptr when the manifest does not list it.
  const std::vector<Trigger>* find(const std::string& stem) const;
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  std::map<std::string, std::vector<Trigger>> tracks_;
};

struct Detection {
  bool detected = false;
  double statistic = 0;  // degrees, or arm lengths (see above); NaN when the window is empty
  double threshold = 0;
};

// Per-clip features, computed once; detections for any gesture and window.
class GestureDetector {
 public:
  // world: (F, J, 3) positions of `skeleton`'s joints at `fps`. Error naming a missing joint.
  GestureDetector(const torch::Tensor& world, const motion::Skeleton& skeleton, double fps,
                  const SemanticSettings& settings);
  // Is `gesture` present around a word spoken over [start, end] s? Error for an unknown gesture.
  Detection detect(data::synth::GestureKind gesture, double start, double end) const;
  // The same by the manifest's name ("nod", "arms_wide", ...); Error for a name that is no
  // semantic gesture.
  Detection detect(const std::string& gesture, double start, double end) const;

 private:
  Detection held_max(const std::vector<double>& x, int64_t a, int64_t b, double threshold) const;
  Detection held_min(const std::vector<std::vector<double>>& xs, int64_t a, int64_t b, double threshold) const;
  SemanticSettings s_;
  double fps_;
  int64_t frames_;
  int hold_;
  std::vector<double> pitch_osc_, yaw_osc_, lean_;
  std::vector<double> lateral_[2], forward_[2], mouth_[2], chest_[2];  // per side; inf = not applicable
};

struct TriggerResult {
  Trigger trigger;
  Detection detection;
};
struct ControlResult {
  std::string gesture;  // the detector run
  double start = 0, end = 0;
  Detection detection;
};
struct ClipSemantic {
  std::vector<TriggerResult> triggers;
  std::vector<ControlResult> controls;
};

// Every trigger of a clip, and the control windows of every detector.
ClipSemantic score_clip(const GestureDetector& detector, const std::vector<Trigger>& triggers,
                        const SemanticSettings& settings);

}  // namespace llanim::eval
