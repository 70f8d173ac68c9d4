// Motion layers of the synthetic corpus (see motion_synth.h). Conventions on the GENEA skeleton
// (Y up, the character faces +Z, Euler ZXY per joint): the upper arms hang down at Zrotation
// +/-75; Yrotation of upper arm and forearm swings forward (right +, left -); Xrotation of the
// head pitches it forward (a nod), Yrotation turns it (a shake); Xrotation of the jaw opens it.
#include "data/synth/motion_synth.h"

#include <algorithm>
#include <cmath>
#include <string>

#include "core/util/error.h"
#include "data/synth/rng.h"

namespace llanim::data::synth {
namespace {

constexpr double kTwoPi = 6.283185307179586;
constexpr double kPi = 3.141592653589793;

// 0 -> 1 over x in [0, 1], zero slope at both ends.
double rise(double x) {
  if (x <= 0) return 0;
  if (x >= 1) return 1;
  return 0.5 - 0.5 * std::cos(kPi * x);
}

// Plateau with raised-cosine ramps on [start, end].
double held(double t, double start, double end, double ramp_in, double ramp_out) {
  if (t <= start || t >= end) return 0;
  return std::min(ramp_in > 0 ? rise((t - start) / ramp_in) : 1.0,
                  ramp_out > 0 ? rise((end - t) / ramp_out) : 1.0);
}

// Beat displacement profile: lift during the preparation [start, onset - half], then a stroke
// back down over [onset - half, onset + half] whose speed peaks exactly at the onset.
double beat_profile(double t, const Gesture& g) {
  const double half = g.end - g.onset;
  const double stroke_start = g.onset - half;
  if (t <= g.start || t >= g.end) return 0;
  if (t < stroke_start) return rise((t - g.start) / (stroke_start - g.start));
  return 1.0 - rise((t - stroke_start) / (2 * half));
}

// Slowly varying idle signal: a few incommensurate sines with random phases, amplitude ~1.
struct Drift {
  double f[3], p[3], a[3];
  Drift() = default;
  Drift(Rng& rng, double fmin, double fmax) {
    for (int i = 0; i < 3; ++i) {
      f[i] = rng.uniform(fmin, fmax);
      p[i] = rng.uniform(0, kTwoPi);
      a[i] = i == 0 ? 0.6 : 0.3;
    }
  }
  double operator()(double t) const {
    double v = 0;
    for (int i = 0; i < 3; ++i) v += a[i] * std::sin(kTwoPi * f[i] * t + p[i]);
    return v;
  }
};

class ChannelMap {
 public:
  explicit ChannelMap(const motion::Skeleton& sk) : sk_(sk) {}
  // Column of joint `name`'s channel `c`.
  int operator()(const std::string& name, motion::Channel c) const {
    for (const auto& j : sk_.joints) {
      if (j.name != name) continue;
      for (size_t k = 0; k < j.channels.size(); ++k)
        if (j.channels[k] == c) return j.first_channel + static_cast<int>(k);
      break;
    }
    throw Error("synthetic motion: skeleton has no channel " + std::string(motion::channel_name(c)) +
                " on joint " + name + " (expected the GENEA 2023 skeleton)");
  }
  // Rotation columns (Z, X, Y) of a joint.
  std::array<int, 3> zxy(const std::string& name) const {
    using motion::Channel;
    return {(*this)(name, Channel::Zrotation), (*this)(name, Channel::Xrotation),
            (*this)(name, Channel::Yrotation)};
  }

 private:
  const motion::Skeleton& sk_;
};

bool is_arm_gesture(GestureKind k) {
  return k == GestureKind::Wide || k == GestureKind::HandToMouth || k == GestureKind::HandToChest ||
         k == GestureKind::Point;
}

// Index 0 right, 1 left; mirror sign for Z and Y rotations.
constexpr double kMirror[2] = {1.0, -1.0};

// Channel columns of the joints the layers drive: (Z, X, Y) rotation columns per joint, pairs
// indexed as kMirror.
struct BodyColumns {
  int root_px, root_py, root_pz;
  std::array<int, 3> root;
  std::array<int, 3> spine[4];
  std::array<int, 3> neck, head, jaw;
  std::array<int, 3> arm[2], forearm[2], wrist[2], clavicle[2];
  std::vector<std::pair<int, double>> fingers[2];  // (Z column, curl) per hand
};

BodyColumns body_columns(const ChannelMap& ch) {
  using motion::Channel;
  BodyColumns c;
  c.root_px = ch("body_world", Channel::Xposition);
  c.root_py = ch("body_world", Channel::Yposition);
  c.root_pz = ch("body_world", Channel::Zposition);
  c.root = ch.zxy("body_world");
  for (int i = 0; i < 4; ++i) c.spine[i] = ch.zxy("b_spine" + std::to_string(i));
  c.neck = ch.zxy("b_neck0");
  c.head = ch.zxy("b_head");
  c.jaw = ch.zxy("b_jaw");
  c.arm[0] = ch.zxy("b_r_arm");
  c.arm[1] = ch.zxy("b_l_arm");
  c.forearm[0] = ch.zxy("b_r_forearm");
  c.forearm[1] = ch.zxy("b_l_forearm");
  c.wrist[0] = ch.zxy("b_r_wrist");
  c.wrist[1] = ch.zxy("b_l_wrist");
  c.clavicle[0] = ch.zxy("b_r_shoulder");
  c.clavicle[1] = ch.zxy("b_l_shoulder");
  for (int s = 0; s < 2; ++s) {
    const std::string p = s == 0 ? "b_r_" : "b_l_";
    for (const char* f : {"index", "middle", "ring", "pinky", "thumb"})
      for (int k = f[0] == 't' ? 0 : 1; k <= 3; ++k) {
        const std::string name = p + f + std::to_string(k);
        c.fingers[s].emplace_back(ch(name, Channel::Zrotation), f[0] == 't' ? 5.0 : 8.0 + 4.0 * k);
      }
  }
  return c;
}

// Idle layers: breathing (spine pitch), sway (root, spine), head drift, arm drift.
struct IdleLayers {
  double breath_f, breath_p;
  Drift root_x, root_z, root_yaw;
  Drift spine_z, spine_y, spine_x;
  Drift head_x, head_y, head_z;
  Drift arm[2], fore[2], wrist[2];
  double rest_arm_z;
};

// The seed's only use: the corpus depends on these draws staying in this order.
IdleLayers draw_idle_layers(Rng& rng) {
  IdleLayers l;
  l.breath_f = rng.uniform(0.2, 0.3);
  l.breath_p = rng.uniform(0, kTwoPi);
  l.root_x = Drift(rng, 0.03, 0.1);
  l.root_z = Drift(rng, 0.03, 0.1);
  l.root_yaw = Drift(rng, 0.02, 0.08);
  l.spine_z = Drift(rng, 0.06, 0.2);
  l.spine_y = Drift(rng, 0.05, 0.2);
  l.spine_x = Drift(rng, 0.05, 0.15);
  l.head_x = Drift(rng, 0.08, 0.35);
  l.head_y = Drift(rng, 0.05, 0.3);
  l.head_z = Drift(rng, 0.05, 0.25);
  for (int s = 0; s < 2; ++s) l.arm[s] = Drift(rng, 0.05, 0.2);
  for (int s = 0; s < 2; ++s) l.fore[s] = Drift(rng, 0.08, 0.3);
  for (int s = 0; s < 2; ++s) l.wrist[s] = Drift(rng, 0.1, 0.4);
  l.rest_arm_z = rng.uniform(72.0, 78.0);
  return l;
}

// v: one frame's channels, at t seconds. The root position and yaw are set, the rest added to.
void add_idle_pose(double* v, double t, const BodyColumns& c, const IdleLayers& idle, const SpeakerStyle& st) {
  const double sway = st.sway;
  const double breath = std::sin(kTwoPi * idle.breath_f * t + idle.breath_p);
  v[c.root_px] = 1.5 * sway * idle.root_x(t);
  v[c.root_pz] = 1.0 * sway * idle.root_z(t);
  v[c.root_py] = 0.2 * breath;
  v[c.root[2]] = 3.0 * sway * idle.root_yaw(t);
  for (int i = 0; i < 4; ++i) {
    v[c.spine[i][1]] += 0.4 * breath + 0.5 * sway * idle.spine_x(t);
    v[c.spine[i][0]] += 0.6 * sway * idle.spine_z(t);
    v[c.spine[i][2]] += 0.6 * sway * idle.spine_y(t);
  }
  v[c.neck[1]] += 1.0 * idle.head_x(t);
  v[c.head[1]] += 1.5 * idle.head_x(t + 0.3);
  v[c.head[2]] += 2.0 * sway * idle.head_y(t);
  v[c.head[0]] += 1.0 * idle.head_z(t);
  for (int s = 0; s < 2; ++s) {
    v[c.clavicle[s][0]] += kMirror[s] * -0.3 * breath;
    v[c.arm[s][0]] += kMirror[s] * (idle.rest_arm_z + 2.0 * idle.arm[s](t));
    v[c.forearm[s][2]] += kMirror[s] * (15.0 + 3.0 * idle.fore[s](t));
    v[c.wrist[s][2]] += kMirror[s] * 2.0 * idle.wrist[s](t);
    v[c.wrist[s][0]] += kMirror[s] * 1.5 * idle.wrist[s](t + 1.7);
    if (st.has_fingers)
      for (auto [col, curl] : c.fingers[s]) v[col] += kMirror[s] * curl * (1.0 + 0.1 * idle.wrist[s](t + 0.5));
  }
}

// Gesture space: the forearms come up while speaking. 0..1 at t seconds.
double speaking_weight(double t, const RolePlan& plan) {
  double speaking = 0;
  for (const auto& [s_ms, e_ms] : plan.turns)
    speaking = std::max(speaking, held(t, ms_to_s(s_ms) - 0.5, ms_to_s(e_ms) + 0.6, 0.5, 0.6));
  return speaking;
}

void add_beat(double* v, double t, const Gesture& g, const BodyColumns& c) {
  const int s = g.hand == Hand::Left ? 1 : 0;
  const double p = beat_profile(t, g), A = 25.0 * g.amplitude;
  v[c.forearm[s][2]] += kMirror[s] * A * p;
  v[c.arm[s][2]] += kMirror[s] * 0.2 * A * p;
  v[c.wrist[s][2]] += kMirror[s] * 0.7 * A * p;
  v[c.wrist[s][1]] += 0.2 * A * p;
}

void add_nod_or_shake(double* v, double t, const Gesture& g, const BodyColumns& c) {
  const double w = held(t, g.start, g.end, g.ramp_in, g.ramp_out);
  const double osc = std::sin(kTwoPi * g.rate * (t - g.start)) * w;
  if (g.kind == GestureKind::Nod) {
    v[c.head[1]] += 10.0 * g.amplitude * osc;
    v[c.neck[1]] += 4.0 * g.amplitude * osc;
  } else {
    v[c.head[2]] += 14.0 * g.amplitude * osc;
    v[c.neck[2]] += 4.0 * g.amplitude * osc;
  }
}

void add_laugh(double* v, double t, const Gesture& g, const BodyColumns& c) {
  const double w = held(t, g.start, g.end, g.ramp_in, g.ramp_out);
  const double bounce = w * (0.5 - 0.5 * std::cos(kTwoPi * g.rate * (t - g.start)));
  for (int i = 1; i < 4; ++i) v[c.spine[i][1]] += -4.0 * g.amplitude * w - 1.0 * bounce;
  v[c.head[1]] += -5.0 * w;
  v[c.jaw[1]] += 8.0 * w;
  for (int s = 0; s < 2; ++s) v[c.clavicle[s][0]] += kMirror[s] * -5.0 * g.amplitude * bounce;
}

// The held arm gestures of one frame, summed before they are applied: per arm, how far its
// gesture-space raise is blended out, and the right-arm offsets (arm, forearm, wrist) x (Z, X, Y).
struct HeldArmPoses {
  double weight[2] = {0, 0};
  double off[2][3][3] = {};
};

void add_held_arm_gesture(HeldArmPoses& held_arms, double t, const Gesture& g) {
  const double w = held(t, g.start, g.end, g.ramp_in, g.ramp_out);
  const ArmPose pose = arm_gesture_pose(g.kind);
  for (int s = 0; s < 2; ++s) {
    const bool on = g.hand == Hand::Both || (s == 1) == (g.hand == Hand::Left);
    if (!on) continue;
    held_arms.weight[s] = std::max(held_arms.weight[s], w);
    const double* src[3] = {pose.arm, pose.forearm, pose.wrist};
    for (int b = 0; b < 3; ++b)
      for (int a = 0; a < 3; ++a) held_arms.off[s][b][a] += w * g.amplitude * src[b][a];
  }
}

// Adds the beats, head gestures and laughter active at t to v; returns the held arm gestures.
HeldArmPoses add_gestures(double* v, double t, const std::vector<Gesture>& gestures, const BodyColumns& c) {
  HeldArmPoses held_arms;
  for (const Gesture& g : gestures) {
    if (t <= g.start || t >= g.end) continue;
    switch (g.kind) {
      case GestureKind::Beat: add_beat(v, t, g, c); break;
      case GestureKind::Nod:
      case GestureKind::Shake: add_nod_or_shake(v, t, g, c); break;
      case GestureKind::Laugh: add_laugh(v, t, g, c); break;
      default:
        if (is_arm_gesture(g.kind)) add_held_arm_gesture(held_arms, t, g);
    }
  }
  return held_arms;
}

// The gesture-space raise (more on the dominant side), blended out under held arm gestures,
// and the held gestures' offsets, mirrored for the left arm.
void add_arm_poses(double* v, double speaking, const HeldArmPoses& held_arms, const SpeakerStyle& st,
                   const BodyColumns& c) {
  const int dom = st.left_handed ? 1 : 0;
  for (int s = 0; s < 2; ++s) {
    const double raise = (s == dom ? 25.0 : 12.0) * st.amplitude * speaking;
    v[c.forearm[s][2]] += kMirror[s] * raise * (1.0 - held_arms.weight[s]);
    const std::array<int, 3>* cols[3] = {&c.arm[s], &c.forearm[s], &c.wrist[s]};
    for (int b = 0; b < 3; ++b) {
      v[(*cols[b])[0]] += kMirror[s] * held_arms.off[s][b][0];
      v[(*cols[b])[1]] += held_arms.off[s][b][1];
      v[(*cols[b])[2]] += kMirror[s] * held_arms.off[s][b][2];
    }
  }
}

// Jaw: opens once per syllable while a word is spoken (laughter is handled with the gestures).
// out: (frames, C); jaw_x: the jaw's Xrotation column.
void add_jaw_syllables(std::vector<double>& out, int frames, int C, int jaw_x, const std::vector<Word>& words) {
  for (const Word& w : words) {
    if (w.text == "###") continue;
    const double s = ms_to_s(w.start_ms), e = ms_to_s(w.end_ms), d = e - s;
    const int syl = std::max(1, static_cast<int>(std::lround(d / 0.2)));
    for (int f = std::max(0, static_cast<int>(std::ceil(s * kFps))); f < frames && f / kFps < e; ++f) {
      const double x = (f / kFps - s) / d;
      out[static_cast<size_t>(f) * C + jaw_x] += 6.0 * (0.5 - 0.5 * std::cos(kTwoPi * syl * x));
    }
  }
}

}  // namespace

ArmPose arm_gesture_pose(GestureKind kind) {
  switch (kind) {
    case GestureKind::Wide: return {{-50, 0, 15}, {0, 0, 10}, {0, 0, 0}};
    case GestureKind::HandToMouth: return {{-10, 20, 40}, {0, 0, 105}, {0, 0, 15}};
    case GestureKind::HandToChest: return {{-5, 40, 20}, {0, 0, 85}, {0, 0, 10}};
    case GestureKind::Point: return {{-15, 0, 75}, {0, 0, -20}, {0, 0, 0}};
    default: return {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
  }
}

std::vector<double> synthesize_motion(const motion::Skeleton& sk, const RolePlan& plan, int frames,
                                      uint64_t seed) {
  const BodyColumns cols = body_columns(ChannelMap(sk));
  const int C = sk.num_channels;
  std::vector<double> out(static_cast<size_t>(frames) * C, 0.0);
  Rng rng(seed);
  const IdleLayers idle = draw_idle_layers(rng);
  for (int f = 0; f < frames; ++f) {
    const double t = f / kFps;
    double* v = out.data() + static_cast<size_t>(f) * C;
    add_idle_pose(v, t, cols, idle, plan.style);
    const double speaking = speaking_weight(t, plan);
    const HeldArmPoses held_arms = add_gestures(v, t, plan.gestures, cols);
    add_arm_poses(v, speaking, held_arms, plan.style, cols);
  }
  add_jaw_syllables(out, frames, C, cols.jaw[1], plan.words);
  return out;
}

}  // namespace llanim::data::synth
