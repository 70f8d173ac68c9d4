// Semantic-gesture detectors and the synthetic corpus's manifest (see semantic.h).
#include "eval/semantic.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include <nlohmann/json.hpp>

#include "core/config/config.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/median.h"
#include "core/util/json_file.h"
#include "data/genea.h"
#include "eval/beat_alignment.h"

namespace llanim::eval {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
constexpr double kDeg = 180.0 / M_PI;

struct Vec {
  double x = 0, y = 0, z = 0;
};
Vec sub(Vec a, Vec b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
Vec mid(Vec a, Vec b) { return {0.5 * (a.x + b.x), 0.5 * (a.y + b.y), 0.5 * (a.z + b.z)}; }
double dot(Vec a, Vec b) { return a.x * b.x + a.y * b.y + a.z * b.z; }
double norm(Vec a) { return std::sqrt(dot(a, a)); }

// Centred moving average over w frames, edges padded with the end values (numpy mode 'edge').
std::vector<double> moving_average(const std::vector<double>& x, int w) {
  const int64_t n = static_cast<int64_t>(x.size()), h = w / 2;
  std::vector<double> out(x.size());
  for (int64_t i = 0; i < n; ++i) {
    double s = 0;
    for (int64_t j = i - h; j < i - h + w; ++j) s += x[static_cast<size_t>(std::clamp<int64_t>(j, 0, n - 1))];
    out[static_cast<size_t>(i)] = s / w;
  }
  return out;
}

// Short-time RMS of the high-passed signal: sqrt(MA_w((x - MA_w(x))^2)).
std::vector<double> oscillation(const std::vector<double>& x, int w) {
  const auto avg = moving_average(x, w);
  std::vector<double> sq(x.size());
  for (size_t i = 0; i < x.size(); ++i) sq[i] = (x[i] - avg[i]) * (x[i] - avg[i]);
  auto r = moving_average(sq, w);
  for (double& v : r) v = std::sqrt(v);
  return r;
}

std::vector<std::string> pair_of(const config::Config& cfg, const std::string& key) {
  auto v = cfg.get_strings(key);
  if (v.size() != 2) throw Error(key + " must list two joints: [left, right]");
  return v;
}

}  // namespace

const std::vector<std::string>& semantic_gestures() {
  static const std::vector<std::string> g = {"nod",           "shake",         "arms_wide", "hand_to_mouth",
                                             "hand_to_chest", "point",         "laugh"};
  return g;
}

SemanticSettings SemanticSettings::from_config(const config::Config& cfg) {
  const std::string p = "evaluate.semantic.";
  SemanticSettings s;
  s.before = cfg.get_double(p + "before");
  s.after = cfg.get_double(p + "after");
  s.context = cfg.get_double(p + "context");
  s.min_hold = cfg.get_double(p + "min_hold");
  s.oscillation_window = cfg.get_double(p + "oscillation_window");
  s.control_gap = cfg.get_double(p + "control_gap");
  s.nod_degrees = cfg.get_double(p + "nod_degrees");
  s.shake_degrees = cfg.get_double(p + "shake_degrees");
  s.laugh_degrees = cfg.get_double(p + "laugh_degrees");
  s.arms_wide_reach = cfg.get_double(p + "arms_wide_reach");
  s.point_reach = cfg.get_double(p + "point_reach");
  s.mouth_distance = cfg.get_double(p + "mouth_distance");
  s.chest_distance = cfg.get_double(p + "chest_distance");
  const std::string j = p + "joints.";
  s.head = cfg.get_string(j + "head");
  s.mouth = cfg.get_string(j + "mouth");
  s.chest = cfg.get_string(j + "chest");
  s.neck = cfg.get_string(j + "neck");
  s.hips = cfg.get_string(j + "hips");
  s.eyes = pair_of(cfg, j + "eyes");
  s.shoulders = pair_of(cfg, j + "shoulders");
  s.elbows = pair_of(cfg, j + "elbows");
  s.wrists = pair_of(cfg, j + "wrists");
  s.hands = pair_of(cfg, j + "hands");
  if (s.before < 0 || s.after < 0 || s.context <= 0 || s.min_hold < 0 || s.oscillation_window <= 0)
    fail_config("evaluate.semantic", "before/after/min_hold must be >= 0, context and oscillation_window > 0");
  return s;
}

SemanticManifest SemanticManifest::load(const std::filesystem::path& path) {
  const nlohmann::json j = read_json_file(path);
  if (!j.is_object() || !j.contains("clips") || !j["clips"].is_array() || !j.contains("lexicon"))
    fail(path, "not a `llanim synth` manifest (no clips / lexicon)");
  SemanticManifest m;
  m.path_ = path;
  try {
    for (const auto& c : j["clips"]) {
      const std::string prefix = c.at("prefix").get<std::string>();
      for (const auto& [role, r] : c.at("roles").items()) {
        std::vector<Trigger> trig;
        for (const auto& t : r.at("triggers")) {
          Trigger x;
          x.word = t.at("word").get<std::string>();
          x.gesture = t.at("gesture").get<std::string>();
          x.hand = t.value("hand", std::string("none"));
          x.start = t.at("start").get<double>();
          x.end = t.at("end").get<double>();
          if (!(x.start >= 0.0 && x.end >= x.start && std::isfinite(x.end)))
            fail(path, "clip " + prefix + ": trigger '" + x.word + "' has start " + std::to_string(x.start) +
                           " s and end " + std::to_string(x.end) + " s (need 0 <= start <= end)");
          trig.push_back(std::move(x));
        }
        if (data::parse_role(role, path) == data::Role::MainAgent) m.tracks_[prefix] = trig;
        m.tracks_[prefix + "_" + role] = std::move(trig);
      }
    }
  } catch (const nlohmann::json::exception& e) {
    fail(path, "malformed clip entry: " + json_error_text(e));
  }
  return m;
}

const std::vector<Trigger>* SemanticManifest::find(const std::string& stem) const {
  const auto it = tracks_.find(stem);
  return it == tracks_.end() ? nullptr : &it->second;
}

GestureDetector::GestureDetector(const torch::Tensor& world_in, const motion::Skeleton& skeleton, double fps,
                                 const SemanticSettings& settings)
    : s_(settings), fps_(fps) {
  if (world_in.dim() != 3 || world_in.size(1) != skeleton.num_joints() || world_in.size(2) != 3)
    throw Error("semantic detector: positions must be (F, " + std::to_string(skeleton.num_joints()) + ", 3)");
  const auto world = world_in.to(torch::kFloat64).contiguous();
  frames_ = world.size(0);
  const int64_t J = world.size(1);
  hold_ = std::max(1, static_cast<int>(std::lround(s_.min_hold * fps)));
  const double* p = world.data_ptr<double>();
  const auto idx = [&](const std::string& n) {
    return joint_indices(skeleton, {n}, "semantic-gesture detector")[0];
  };
  const auto at = [&](int64_t f, int64_t j) {
    const double* q = p + (f * J + j) * 3;
    return Vec{q[0], q[1], q[2]};
  };
  const int64_t head = idx(s_.head), mouth = idx(s_.mouth), chest = idx(s_.chest), neck = idx(s_.neck),
                hips = idx(s_.hips);
  int64_t eyes[2], sh[2], el[2], wr[2], hd[2];
  for (int s = 0; s < 2; ++s) {
    eyes[s] = idx(s_.eyes[s]);
    sh[s] = idx(s_.shoulders[s]);
    el[s] = idx(s_.elbows[s]);
    wr[s] = idx(s_.wrists[s]);
    hd[s] = idx(s_.hands[s]);
  }
  const auto F = static_cast<size_t>(frames_);
  std::vector<double> pitch(F), yaw(F);
  lean_.resize(F);
  double arm_len[2];
  for (int s = 0; s < 2; ++s) {
    std::vector<double> len(F);
    for (int64_t f = 0; f < frames_; ++f)
      len[static_cast<size_t>(f)] = norm(sub(at(f, el[s]), at(f, sh[s]))) + norm(sub(at(f, wr[s]), at(f, el[s])));
    arm_len[s] = std::max(median(len), 1e-9);
    lateral_[s].resize(F);
    forward_[s].resize(F);
    mouth_[s].resize(F);
    chest_[s].resize(F);
  }
  const Vec up{0, 1, 0};
  for (int64_t f = 0; f < frames_; ++f) {
    const auto i = static_cast<size_t>(f);
    Vec lat = sub(at(f, sh[0]), at(f, sh[1]));
    lat.y = 0;
    const double ln = norm(lat);
    lat = ln > 0 ? Vec{lat.x / ln, 0, lat.z / ln} : Vec{1, 0, 0};
    const Vec fwd{-lat.z, 0, lat.x};  // lateral x up
    const Vec e = sub(mid(at(f, eyes[0]), at(f, eyes[1])), at(f, head));
    pitch[i] = kDeg * std::atan2(-dot(e, up), dot(e, fwd));
    yaw[i] = kDeg * std::atan2(dot(e, lat), dot(e, fwd));
    const Vec torso = sub(at(f, neck), at(f, hips));
    lean_[i] = kDeg * std::atan2(-dot(torso, fwd), dot(torso, up));
    for (int s = 0; s < 2; ++s) {
      const Vec w = sub(at(f, wr[s]), at(f, sh[s]));
      const double outward = s == 0 ? 1.0 : -1.0;  // left hand outward = +lateral
      lateral_[s][i] = outward * dot(w, lat) / arm_len[s];
      forward_[s][i] = dot(w, fwd) / arm_len[s];
      const double dm = norm(sub(at(f, hd[s]), at(f, mouth))) / arm_len[s];
      const double dc = norm(sub(at(f, hd[s]), at(f, chest))) / arm_len[s];
      mouth_[s][i] = dm < dc ? dm : kInf;
      chest_[s][i] = dc < dm ? dc : kInf;
    }
  }
  const int w = std::max(1, static_cast<int>(std::lround(s_.oscillation_window * fps)));
  pitch_osc_ = oscillation(pitch, w);
  yaw_osc_ = oscillation(yaw, w);
}

namespace {

// The level a signal holds for h consecutive frames somewhere in [a, b): the largest of its
// running h-frame minima. With sign -1 it is the smallest of the running maxima, computed on the
// negated signal (negation is exact, so both give the same numbers as a loop of their own).
double held_level(const std::vector<double>& x, int64_t a, int64_t b, int64_t h, double sign) {
  double best = -kInf;
  for (int64_t t = a; t + h <= b; ++t) {
    double lo = kInf;
    for (int64_t u = t; u < t + h; ++u) lo = std::min(lo, sign * x[static_cast<size_t>(u)]);
    best = std::max(best, lo);
  }
  return sign * best;
}

// A detection over the window [a, b) whose statistic `level()` gives: detected at or above thr
// (`above`) or at or below it; an empty window has no statistic.
template <typename Level>
Detection held_detection(int64_t a, int64_t b, double thr, bool above, const Level& level) {
  Detection d;
  d.threshold = thr;
  if (b <= a) {
    d.statistic = kNaN;
    return d;
  }
  d.statistic = level();
  d.detected = above ? d.statistic >= thr : d.statistic <= thr;
  return d;
}

}  // namespace

Detection GestureDetector::held_max(const std::vector<double>& x, int64_t a, int64_t b, double thr) const {
  return held_detection(a, b, thr, /*above=*/true,
                        [&] { return held_level(x, a, b, std::min<int64_t>(hold_, b - a), 1.0); });
}

Detection GestureDetector::held_min(const std::vector<std::vector<double>>& xs, int64_t a, int64_t b,
                                    double thr) const {
  return held_detection(a, b, thr, /*above=*/false, [&] {
    double best = kInf;
    for (const auto& x : xs) best = std::min(best, held_level(x, a, b, std::min<int64_t>(hold_, b - a), -1.0));
    return best;
  });
}

Detection GestureDetector::detect(const std::string& gesture, double start, double end) const {
  const auto kind = data::synth::parse_gesture(gesture);
  if (!kind || *kind == data::synth::GestureKind::Beat)
    throw Error("semantic-gesture detector: unknown gesture '" + gesture + "'");
  return detect(*kind, start, end);
}

Detection GestureDetector::detect(data::synth::GestureKind gesture, double start, double end) const {
  using data::synth::GestureKind;
  // The search window [a, b) in frames, clipped to the clip: a trigger past the clip's end (a
  // manifest for a longer take) gives an empty window, never an index past the features.
  if (!std::isfinite(start) || !std::isfinite(end))
    throw Error("semantic-gesture detector: trigger time is not finite");
  const auto frame_at = [&](double seconds, bool up) {
    const double f = up ? std::ceil(seconds * fps_ - 1e-9) : std::floor(seconds * fps_ + 1e-9);
    return static_cast<int64_t>(std::clamp(f, 0.0, static_cast<double>(frames_)));
  };
  const int64_t a = frame_at(start - s_.before, true);
  const int64_t b = std::max(a, std::min(frames_, frame_at(end + s_.after, false) + 1));
  const auto peak = [&](const std::vector<double>& x, double thr) {
    Detection d;
    d.threshold = thr;
    if (b <= a) {
      d.statistic = kNaN;
      return d;
    }
    d.statistic = *std::max_element(x.begin() + a, x.begin() + b);
    d.detected = d.statistic >= thr;
    return d;
  };
  switch (gesture) {
    case GestureKind::Nod: return peak(pitch_osc_, s_.nod_degrees);
    case GestureKind::Shake: return peak(yaw_osc_, s_.shake_degrees);
    case GestureKind::Wide: {
      std::vector<double> both(lateral_[0].size());
      for (size_t i = 0; i < both.size(); ++i) both[i] = std::min(lateral_[0][i], lateral_[1][i]);
      return held_max(both, a, b, s_.arms_wide_reach);
    }
    case GestureKind::Point: {
      const Detection l = held_max(forward_[0], a, b, s_.point_reach), r = held_max(forward_[1], a, b, s_.point_reach);
      return std::isnan(l.statistic) || r.statistic > l.statistic ? r : l;
    }
    case GestureKind::HandToMouth: return held_min({mouth_[0], mouth_[1]}, a, b, s_.mouth_distance);
    case GestureKind::HandToChest: return held_min({chest_[0], chest_[1]}, a, b, s_.chest_distance);
    case GestureKind::Laugh: {
      const int64_t c = static_cast<int64_t>(std::lround(s_.context * fps_));
      std::vector<double> ctx;
      for (int64_t t = std::max<int64_t>(0, a - c); t < a; ++t) ctx.push_back(lean_[static_cast<size_t>(t)]);
      for (int64_t t = b; t < std::min(frames_, b + c); ++t) ctx.push_back(lean_[static_cast<size_t>(t)]);
      const double base = ctx.empty() ? median(lean_) : median(ctx);
      std::vector<double> rel(lean_.size());
      for (size_t i = 0; i < rel.size(); ++i) rel[i] = lean_[i] - base;
      return held_max(rel, a, b, s_.laugh_degrees);
    }
    case GestureKind::Beat: break;
  }
  throw Error(std::string("semantic-gesture detector: no detector for '") + data::synth::gesture_name(gesture) + "'");
}

ClipSemantic score_clip(const GestureDetector& detector, const std::vector<Trigger>& triggers,
                        const SemanticSettings& settings) {
  ClipSemantic out;
  for (const Trigger& t : triggers) {
    const auto kind = data::synth::parse_gesture(t.gesture);
    if (!kind || *kind == data::synth::GestureKind::Beat)
      continue;  // not a gesture this evaluation knows (a newer manifest): not scored
    out.triggers.push_back({t, detector.detect(*kind, t.start, t.end)});
  }
  for (const std::string& g : semantic_gestures())
    for (const Trigger& t : triggers) {
      if (t.gesture == g) continue;
      const bool near = std::any_of(triggers.begin(), triggers.end(), [&](const Trigger& u) {
        return u.gesture == g && std::abs(u.start - t.start) < settings.control_gap;
      });
      if (!near) out.controls.push_back({g, t.start, t.end, detector.detect(g, t.start, t.end)});
    }
  return out;
}

}  // namespace llanim::eval
