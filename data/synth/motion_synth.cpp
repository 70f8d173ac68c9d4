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
  using motion::Channel;
  const ChannelMap ch(sk);
  const int C = sk.num_channels;
  std::vector<double> out(static_cast<size_t>(frames) * C, 0.0);
  Rng rng(seed);
  const SpeakerStyle& st = plan.style;
  const double sway = st.sway;

  // Columns used below.
  const int root_px = ch("body_world", Channel::Xposition), root_py = ch("body_world", Channel::Yposition),
            root_pz = ch("body_world", Channel::Zposition);
  const auto root = ch.zxy("body_world");
  const std::array<int, 3> spine[4] = {ch.zxy("b_spine0"), ch.zxy("b_spine1"), ch.zxy("b_spine2"),
                                       ch.zxy("b_spine3")};
  const auto neck = ch.zxy("b_neck0"), head = ch.zxy("b_head"), jaw = ch.zxy("b_jaw");
  // Index 0 right, 1 left; mirror sign for Z and Y rotations.
  const std::array<int, 3> arm[2] = {ch.zxy("b_r_arm"), ch.zxy("b_l_arm")};
  const std::array<int, 3> forearm[2] = {ch.zxy("b_r_forearm"), ch.zxy("b_l_forearm")};
  const std::array<int, 3> wrist[2] = {ch.zxy("b_r_wrist"), ch.zxy("b_l_wrist")};
  const std::array<int, 3> clavicle[2] = {ch.zxy("b_r_shoulder"), ch.zxy("b_l_shoulder")};
  const double mirror[2] = {1.0, -1.0};
  std::vector<std::pair<int, double>> fingers[2];  // (Z column, curl) per hand
  for (int s = 0; s < 2; ++s) {
    const std::string p = s == 0 ? "b_r_" : "b_l_";
    for (const char* f : {"index", "middle", "ring", "pinky", "thumb"})
      for (int k = f[0] == 't' ? 0 : 1; k <= 3; ++k) {
        const std::string name = p + f + std::to_string(k);
        fingers[s].emplace_back(ch(name, Channel::Zrotation), f[0] == 't' ? 5.0 : 8.0 + 4.0 * k);
      }
  }

  // Idle layers: breathing (spine pitch), sway (root, spine), head drift, arm drift.
  const double breath_f = rng.uniform(0.2, 0.3), breath_p = rng.uniform(0, kTwoPi);
  const Drift d_root_x(rng, 0.03, 0.1), d_root_z(rng, 0.03, 0.1), d_root_yaw(rng, 0.02, 0.08);
  const Drift d_spine_z(rng, 0.06, 0.2), d_spine_y(rng, 0.05, 0.2), d_spine_x(rng, 0.05, 0.15);
  const Drift d_head_x(rng, 0.08, 0.35), d_head_y(rng, 0.05, 0.3), d_head_z(rng, 0.05, 0.25);
  const Drift d_arm[2] = {Drift(rng, 0.05, 0.2), Drift(rng, 0.05, 0.2)};
  const Drift d_fore[2] = {Drift(rng, 0.08, 0.3), Drift(rng, 0.08, 0.3)};
  const Drift d_wrist[2] = {Drift(rng, 0.1, 0.4), Drift(rng, 0.1, 0.4)};
  const double rest_arm_z = rng.uniform(72.0, 78.0);
  const int dom = st.left_handed ? 1 : 0;

  for (int f = 0; f < frames; ++f) {
    const double t = f / kFps;
    double* v = out.data() + static_cast<size_t>(f) * C;
    const double breath = std::sin(kTwoPi * breath_f * t + breath_p);

    v[root_px] = 1.5 * sway * d_root_x(t);
    v[root_pz] = 1.0 * sway * d_root_z(t);
    v[root_py] = 0.2 * breath;
    v[root[2]] = 3.0 * sway * d_root_yaw(t);
    for (int i = 0; i < 4; ++i) {
      v[spine[i][1]] += 0.4 * breath + 0.5 * sway * d_spine_x(t);
      v[spine[i][0]] += 0.6 * sway * d_spine_z(t);
      v[spine[i][2]] += 0.6 * sway * d_spine_y(t);
    }
    v[neck[1]] += 1.0 * d_head_x(t);
    v[head[1]] += 1.5 * d_head_x(t + 0.3);
    v[head[2]] += 2.0 * sway * d_head_y(t);
    v[head[0]] += 1.0 * d_head_z(t);
    for (int s = 0; s < 2; ++s) {
      v[clavicle[s][0]] += mirror[s] * -0.3 * breath;
      v[arm[s][0]] += mirror[s] * (rest_arm_z + 2.0 * d_arm[s](t));
      v[forearm[s][2]] += mirror[s] * (15.0 + 3.0 * d_fore[s](t));
      v[wrist[s][2]] += mirror[s] * 2.0 * d_wrist[s](t);
      v[wrist[s][0]] += mirror[s] * 1.5 * d_wrist[s](t + 1.7);
      if (st.has_fingers)
        for (auto [col, curl] : fingers[s]) v[col] += mirror[s] * curl * (1.0 + 0.1 * d_wrist[s](t + 0.5));
    }

    // Gesture space: the forearms come up while speaking (more on the dominant side).
    double speaking = 0;
    for (const auto& [s_ms, e_ms] : plan.turns)
      speaking = std::max(speaking, held(t, ms_to_s(s_ms) - 0.5, ms_to_s(e_ms) + 0.6, 0.5, 0.6));

    // Held arm gestures blend out the gesture-space raise on their arm.
    double arm_weight[2] = {0, 0};
    double arm_off[2][3][3] = {};
    for (const Gesture& g : plan.gestures) {
      if (t <= g.start || t >= g.end) continue;
      switch (g.kind) {
        case GestureKind::Beat: {
          const int s = g.hand == Hand::Left ? 1 : 0;
          const double p = beat_profile(t, g), A = 25.0 * g.amplitude;
          v[forearm[s][2]] += mirror[s] * A * p;
          v[arm[s][2]] += mirror[s] * 0.2 * A * p;
          v[wrist[s][2]] += mirror[s] * 0.7 * A * p;
          v[wrist[s][1]] += 0.2 * A * p;
          break;
        }
        case GestureKind::Nod:
        case GestureKind::Shake: {
          const double w = held(t, g.start, g.end, g.ramp_in, g.ramp_out);
          const double osc = std::sin(kTwoPi * g.rate * (t - g.start)) * w;
          if (g.kind == GestureKind::Nod) {
            v[head[1]] += 10.0 * g.amplitude * osc;
            v[neck[1]] += 4.0 * g.amplitude * osc;
          } else {
            v[head[2]] += 14.0 * g.amplitude * osc;
            v[neck[2]] += 4.0 * g.amplitude * osc;
          }
          break;
        }
        case GestureKind::Laugh: {
          const double w = held(t, g.start, g.end, g.ramp_in, g.ramp_out);
          const double bounce = w * (0.5 - 0.5 * std::cos(kTwoPi * g.rate * (t - g.start)));
          for (int i = 1; i < 4; ++i) v[spine[i][1]] += -4.0 * g.amplitude * w - 1.0 * bounce;
          v[head[1]] += -5.0 * w;
          v[jaw[1]] += 8.0 * w;
          for (int s = 0; s < 2; ++s) v[clavicle[s][0]] += mirror[s] * -5.0 * g.amplitude * bounce;
          break;
        }
        default: {
          if (!is_arm_gesture(g.kind)) break;
          const double w = held(t, g.start, g.end, g.ramp_in, g.ramp_out);
          const ArmPose pose = arm_gesture_pose(g.kind);
          for (int s = 0; s < 2; ++s) {
            const bool on = g.hand == Hand::Both || (s == 1) == (g.hand == Hand::Left);
            if (!on) continue;
            arm_weight[s] = std::max(arm_weight[s], w);
            const double* src[3] = {pose.arm, pose.forearm, pose.wrist};
            for (int b = 0; b < 3; ++b)
              for (int a = 0; a < 3; ++a) arm_off[s][b][a] += w * g.amplitude * src[b][a];
          }
        }
      }
    }
    for (int s = 0; s < 2; ++s) {
      const double raise = (s == dom ? 25.0 : 12.0) * st.amplitude * speaking;
      v[forearm[s][2]] += mirror[s] * raise * (1.0 - arm_weight[s]);
      const std::array<int, 3>* cols[3] = {&arm[s], &forearm[s], &wrist[s]};
      for (int b = 0; b < 3; ++b) {
        v[(*cols[b])[0]] += mirror[s] * arm_off[s][b][0];
        v[(*cols[b])[1]] += arm_off[s][b][1];
        v[(*cols[b])[2]] += mirror[s] * arm_off[s][b][2];
      }
    }
  }

  // Jaw: opens once per syllable while a word is spoken (laughter is handled above).
  for (const Word& w : plan.words) {
    if (w.text == "###") continue;
    const double s = ms_to_s(w.start_ms), e = ms_to_s(w.end_ms), d = e - s;
    const int syl = std::max(1, static_cast<int>(std::lround(d / 0.2)));
    for (int f = std::max(0, static_cast<int>(std::ceil(s * kFps))); f < frames && f / kFps < e; ++f) {
      const double x = (f / kFps - s) / d;
      out[static_cast<size_t>(f) * C + jaw[1]] += 6.0 * (0.5 - 0.5 * std::cos(kTwoPi * syl * x));
    }
  }
  return out;
}

}  // namespace llanim::data::synth
