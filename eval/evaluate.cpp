// The evaluation driver (see evaluate.h): clips matched by name; per clip, BVH parsing and the
// audio onsets on worker threads, then forward kinematics and every motion feature (positions are
// dropped after); set metrics from pooled per-clip summaries; bootstrap intervals.
#include "eval/evaluate.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <functional>
#include <map>
#include <random>
#include <set>
#include <sstream>
#include <thread>

#include "core/motion/bvh.h"
#include "core/motion/forward_kinematics.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "eval/beat_alignment.h"
#include "eval/beat_figure.h"
#include "eval/fd_stats.h"
#include "eval/fgd.h"
#include "eval/fgd_model.h"
#include "eval/frechet.h"
#include "eval/semantic.h"

namespace llanim::eval {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

using clock_type = std::chrono::steady_clock;
double since(clock_type::time_point t) { return std::chrono::duration<double>(clock_type::now() - t).count(); }

struct ClipWork {
  std::string stem;
  fs::path real_bvh, gen_bvh, wav;
  const std::vector<Trigger>* triggers = nullptr;
  bool figure = false;
  // Results of the per-clip pass.
  int64_t frames = 0, real_frames = 0;
  double frame_time = 0, real_frame_time = 0;
  torch::Tensor lat_gen, lat_real;  // (C, 32)
  Moments vel_gen, vel_real, pose_gen, pose_real;
  std::vector<std::vector<double>> speed_gen, speed_real;
  bool has_audio = false;
  OnsetAnalysis audio;
  std::vector<double> audio_times;
  ClipSemantic sem_gen, sem_real;
  std::vector<double> fig_speed_gen, fig_speed_real;
  std::vector<double> rot_std_gen, rot_std_real;   // temporal std per rotation channel (degrees)
  double t_parse = 0, t_fk = 0, t_fgd = 0, t_fd = 0, t_audio = 0, t_sem = 0;
  // Per-clip metrics.
  double ba = NAN, ba_real = NAN;
  std::vector<double> fig_beats_gen, fig_beats_real;
};

// Temporal standard deviation of every rotation channel of a clip, in channel order (degrees).
std::vector<double> rotation_channel_std(const motion::BvhMotion& m) {
  std::vector<double> out;
  const int64_t C = m.skeleton.num_channels, F = m.num_frames;
  for (const auto& j : m.skeleton.joints)
    for (size_t k = 0; k < j.channels.size(); ++k) {
      if (!motion::is_rotation(j.channels[k])) continue;
      const int64_t c = j.first_channel + static_cast<int64_t>(k);
      double s = 0, ss = 0;
      for (int64_t f = 0; f < F; ++f) s += m.values[static_cast<size_t>(f * C + c)];
      const double mean = s / std::max<int64_t>(1, F);
      for (int64_t f = 0; f < F; ++f) {
        const double d = m.values[static_cast<size_t>(f * C + c)] - mean;
        ss += d * d;
      }
      out.push_back(std::sqrt(ss / std::max<int64_t>(1, F)));
    }
  return out;
}

std::string skeleton_difference(const motion::Skeleton& a, const motion::Skeleton& b) {
  if (a.num_joints() != b.num_joints())
    return std::to_string(a.num_joints()) + " joints, the first real clip's skeleton has " + std::to_string(b.num_joints());
  for (int j = 0; j < a.num_joints(); ++j) {
    const auto &x = a.joints[j], &y = b.joints[j];
    if (x.name != y.name) return "joint " + std::to_string(j) + " is '" + x.name + "', not '" + y.name + "'";
    if (x.parent != y.parent || x.channels != y.channels) return "joint '" + x.name + "' has another parent or channels";
    for (int k = 0; k < 3; ++k)
      if (std::abs(x.offset[k] - y.offset[k]) > 1e-6) return "joint '" + x.name + "' has another offset";
  }
  return "another hierarchy";
}

// numpy.percentile with linear interpolation.
double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  if (v.empty()) return NAN;
  const double pos = q / 100.0 * double(v.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - double(lo)) * (v[hi] - v[lo]);
}

std::string fmt(const std::optional<double>& v, int decimals) {
  if (!v) return "n/a";
  char b[64];
  std::snprintf(b, sizeof b, "%.*f", decimals, *v);
  return b;
}

std::string fmt_ci(const Metric& m, int decimals) {
  if (!m.ci_low || !m.ci_high) return "";
  return "[" + fmt(m.ci_low, decimals) + ", " + fmt(m.ci_high, decimals) + "]";
}

json opt_json(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }

Metric null_metric(const std::string& reason) {
  Metric m;
  m.reason = reason;
  return m;
}

std::string latex_escape(const std::string& s) {
  std::string o;
  for (const char c : s) {
    if (c == '_' || c == '%' || c == '&' || c == '#' || c == '$') o += '\\';
    o += c;
  }
  return o;
}

}  // namespace

json Metric::to_json() const { return opt_json(value); }

EvaluationReport evaluate(const EvaluateOptions& opt) {
  const auto t_start = clock_type::now();
  const config::Config& cfg = opt.config;
  EvaluationReport rep;
  if (!opt.name.empty()) {
    rep.name = opt.name;
  } else {
    fs::path g = fs::absolute(opt.generated_dir).lexically_normal();
    if (g.filename().empty()) g = g.parent_path();  // "dir/" -> "dir"
    rep.name = g.filename().string();
  }

  // Inputs and settings.
  const auto real_files = bvh_files_in(opt.real_dir);
  const auto gen_files = bvh_files_in(opt.generated_dir);
  std::map<std::string, fs::path> real_by_stem;
  for (const auto& f : real_files) real_by_stem[f.stem().string()] = f;
  std::vector<ClipWork> clips;
  for (const auto& g : gen_files) {
    const auto it = real_by_stem.find(g.stem().string());
    if (it == real_by_stem.end())
      fail(g, "generated clip has no real clip of the same name in " + opt.real_dir.string() +
                  " (clips are matched by file name)");
    ClipWork w;
    w.stem = g.stem().string();
    w.gen_bvh = g;
    w.real_bvh = it->second;
    clips.push_back(std::move(w));
  }
  const auto n = static_cast<int64_t>(clips.size());

  fs::path ckpt = opt.fgd_checkpoint;
  if (ckpt.empty() && !cfg.is_null("evaluate.fgd_checkpoint")) ckpt = cfg.get_string("evaluate.fgd_checkpoint");
  std::optional<FgdModel> fgd_model;
  if (!ckpt.empty()) fgd_model = FgdModel::load(ckpt);
  const int64_t chunk_frames = fgd_model ? fgd_model->n_frames() : kFgdChunkFrames;

  fs::path manifest_path = opt.manifest;
  if (manifest_path.empty() && !cfg.is_null("evaluate.manifest")) manifest_path = cfg.get_string("evaluate.manifest");
  std::optional<SemanticManifest> manifest;
  if (!manifest_path.empty()) manifest = SemanticManifest::load(manifest_path);

  const BeatSettings beat = BeatSettings::from_config(cfg);
  const SemanticSettings sem = SemanticSettings::from_config(cfg);
  const std::string fd_set = cfg.get_string("evaluate.fd.joint_set");
  const auto fd_listed = cfg.get_strings("evaluate.fd.joints");
  const int64_t boot_samples = cfg.get_int("evaluate.bootstrap.samples");
  const auto boot_seed = static_cast<uint64_t>(cfg.get_int("evaluate.bootstrap.seed"));
  if (boot_samples < 0) throw Error("evaluate.bootstrap.samples must be >= 0");
  const double fig_start = cfg.get_double("evaluate.figure.start");
  const double fig_seconds = cfg.get_double("evaluate.figure.seconds");
  const std::string fig_joint = cfg.get_string("evaluate.figure.joint");

  if (!opt.audio_dir.empty()) {
    std::error_code ec;
    if (!fs::is_directory(opt.audio_dir, ec)) fail(opt.audio_dir, "audio directory does not exist");
    for (auto& w : clips) {
      w.wav = opt.audio_dir / (w.stem + ".wav");
      if (!fs::is_regular_file(w.wav, ec)) fail(opt.audio_dir, "no audio " + w.stem + ".wav for generated clip " + w.stem);
    }
  }
  if (manifest)
    for (auto& w : clips) {
      w.triggers = manifest->find(w.stem);
      if (!w.triggers) fail(manifest->path(), "does not list clip " + w.stem);
    }
  for (const auto& f : opt.figures) {
    auto it = std::find_if(clips.begin(), clips.end(), [&](const ClipWork& w) { return w.stem == f; });
    if (it == clips.end()) throw Error("--figure " + f + ": no generated clip of that name in " + opt.generated_dir.string());
    if (opt.audio_dir.empty()) throw Error("--figure " + f + ": the beat-timing figure needs --audio");
    it->figure = true;
  }

  // Reference skeleton and joint selections.
  const motion::Skeleton skeleton = motion::read_bvh_skeleton(clips.front().real_bvh);
  const auto fd_joints = resolve_joint_set(fd_set, fd_listed, skeleton, "evaluate.fd");
  std::vector<int64_t> fd_index;
  for (const auto& j : fd_joints) fd_index.push_back(skeleton.find(j));
  const auto beat_index = joint_indices(skeleton, beat.joints, "evaluate.beat.joints");
  std::vector<int64_t> fig_index;
  if (!opt.figures.empty()) fig_index = joint_indices(skeleton, {fig_joint}, "evaluate.figure.joint");
  std::vector<int64_t> fgd_index;
  if (fgd_model) fgd_index = fgd_model->joint_index(skeleton);
  if (manifest) GestureDetector(torch::zeros({2, skeleton.num_joints(), 3}, torch::kFloat64), skeleton, 30.0, sem);

  // Per-clip pass. LibTorch work stays on this thread (its operations use the intra-op thread
  // pool); the torch-free work (BVH parsing, audio reading, resampling, onset detection) runs on
  // worker threads, a batch of clips at a time, so that no OpenMP region is ever nested in another
  // (nested, spinning OpenMP teams slow everything down by an order of magnitude).
  const auto t_pass = clock_type::now();
  const auto workers = static_cast<size_t>(std::max(1, at::get_num_threads()));
  const size_t batch = 2 * workers;
  for (size_t b0 = 0; b0 < clips.size(); b0 += batch) {
    const size_t b1 = std::min(clips.size(), b0 + batch);
    std::vector<motion::BvhMotion> gen(b1 - b0), rea(b1 - b0);
    std::vector<std::exception_ptr> errors(b1 - b0);
    std::atomic<size_t> next{b0};
    const auto work = [&] {
      for (size_t i = next++; i < b1; i = next++) {
        ClipWork& w = clips[i];
        try {
          for (const bool generated : {true, false}) {
            const fs::path& file = generated ? w.gen_bvh : w.real_bvh;
            const auto t = clock_type::now();
            motion::BvhMotion m = motion::read_bvh(file);
            w.t_parse += since(t);
            if (!m.skeleton.same_as(skeleton))
              fail(file, "has another skeleton than " + clips.front().real_bvh.string() + ": " +
                             skeleton_difference(m.skeleton, skeleton));
            if (m.num_frames <= chunk_frames)
              fail(file, std::to_string(m.num_frames) + " frames: too short for one " + std::to_string(chunk_frames) +
                             "-frame FGD chunk (clips need more than " + std::to_string(chunk_frames) + " frames)");
            (generated ? gen : rea)[i - b0] = std::move(m);
          }
          // Per-clip metrics (BA, semantic triggers, the report's side-by-side player) pair frame t
          // of the generated clip with frame t of the real one and of the speech.
          if (gen[i - b0].num_frames != rea[i - b0].num_frames)
            fail(w.gen_bvh, std::to_string(gen[i - b0].num_frames) + " frames, the real clip " + w.real_bvh.string() +
                                " has " + std::to_string(rea[i - b0].num_frames));
          if (!w.wav.empty()) {
            const auto t = clock_type::now();
            w.audio = audio_beats(w.wav, beat, w.figure);
            w.audio_times = w.audio.onset_times();
            w.has_audio = true;
            w.t_audio += since(t);
          }
        } catch (...) {
          errors[i - b0] = std::current_exception();
        }
      }
    };
    std::vector<std::thread> pool;
    for (size_t k = 0; k < std::min(workers, b1 - b0); ++k) pool.emplace_back(work);
    for (auto& t : pool) t.join();
    for (const auto& e : errors)
      if (e) std::rethrow_exception(e);  // the first failing clip in name order
    for (size_t i = b0; i < b1; ++i) {
      ClipWork& w = clips[i];
      for (const bool generated : {true, false}) {
        motion::BvhMotion& m = (generated ? gen : rea)[i - b0];
        auto t = clock_type::now();
        const torch::Tensor world = motion::world_positions(m);
        w.t_fk += since(t);
        const double clip_fps = 1.0 / m.frame_time;
        (generated ? w.frames : w.real_frames) = m.num_frames;
        (generated ? w.frame_time : w.real_frame_time) = m.frame_time;
        (generated ? w.rot_std_gen : w.rot_std_real) = rotation_channel_std(m);
        m.values = {};
        if (fgd_model) {
          t = clock_type::now();
          (generated ? w.lat_gen : w.lat_real) = fgd_model->latents(fgd_model->chunks(world, fgd_index));
          w.t_fgd += since(t);
        }
        t = clock_type::now();
        (generated ? w.vel_gen : w.vel_real) = Moments::of(velocity_vectors(world, fd_index));
        (generated ? w.pose_gen : w.pose_real) = Moments::of(pose_vectors(world, fd_index));
        w.t_fd += since(t);
        t = clock_type::now();
        (generated ? w.speed_gen : w.speed_real) = joint_speeds(world, beat_index, clip_fps, beat.variant);
        if (w.figure)
          (generated ? w.fig_speed_gen : w.fig_speed_real) = joint_speeds(world, fig_index, clip_fps, beat.variant)[0];
        w.t_audio += since(t);
        if (w.triggers) {
          t = clock_type::now();
          const GestureDetector det(world, skeleton, clip_fps, sem);
          (generated ? w.sem_gen : w.sem_real) = score_clip(det, *w.triggers, sem);
          w.t_sem += since(t);
        }
      }
    }
  }
  const double pass_seconds = since(t_pass);

  const double frame_time = clips.front().real_frame_time;
  for (const auto& w : clips) {
    if (std::abs(w.real_frame_time - frame_time) > 1e-6 * frame_time)
      fail(w.real_bvh, "Frame Time " + std::to_string(w.real_frame_time) + " differs from the first real clip's " +
                           std::to_string(frame_time));
    if (std::abs(w.frame_time - frame_time) > 1e-6 * frame_time)
      fail(w.gen_bvh, "Frame Time " + std::to_string(w.frame_time) + " differs from the real clips' " +
                          std::to_string(frame_time));
  }
  const double fps = 1.0 / frame_time;

  // Motion beats and BA per clip (emage2024 normalises by the real clips' mean joint speed).
  const auto t_agg = clock_type::now();
  std::vector<double> mean_speed(beat_index.size(), 0.0);
  if (beat.variant == BeatVariant::Emage2024) {
    std::vector<double> count(beat_index.size(), 0.0);
    for (const auto& w : clips)
      for (size_t j = 0; j < w.speed_real.size(); ++j)
        for (const double v : w.speed_real[j]) {
          mean_speed[j] += v;
          count[j] += 1;
        }
    for (size_t j = 0; j < mean_speed.size(); ++j) mean_speed[j] /= std::max(1.0, count[j]);
  }
  for (auto& w : clips) {
    if (!w.has_audio) continue;
    const auto bg = beats_from_speeds(w.speed_gen, fps, beat, &mean_speed);
    const auto br = beats_from_speeds(w.speed_real, fps, beat, &mean_speed);
    w.ba = beat_alignment(w.audio_times, bg, beat.sigma);
    w.ba_real = beat_alignment(w.audio_times, br, beat.sigma);
    if (w.figure) {
      std::vector<double> m1{beat.variant == BeatVariant::Emage2024 ? mean_speed[0] : 1.0};
      const auto fj = std::find(beat_index.begin(), beat_index.end(), fig_index[0]);
      if (fj != beat_index.end()) m1[0] = mean_speed[static_cast<size_t>(fj - beat_index.begin())];
      else if (beat.variant == BeatVariant::Emage2024) {
        double s = 0, c = 0;
        for (const auto& x : clips)
          for (const double v : x.fig_speed_real) s += v, c += 1;
        m1[0] = s / std::max(1.0, c);
      }
      const auto fg = beats_from_speeds({w.fig_speed_gen}, fps, beat, &m1);
      const auto fr = beats_from_speeds({w.fig_speed_real}, fps, beat, &m1);
      w.fig_speed_gen = fg.speed[0];
      w.fig_speed_real = fr.speed[0];
      w.fig_beats_gen = fg.times[0];
      w.fig_beats_real = fr.times[0];
    }
  }

  // Per-clip reports.
  int64_t chunks_gen = 0, chunks_real = 0, frames_gen = 0, frames_real = 0;
  for (auto& w : clips) {
    ClipReport c;
    c.name = w.stem;
    c.frames = w.frames;
    c.real_frames = w.real_frames;
    frames_gen += w.frames;
    frames_real += w.real_frames;
    if (fgd_model) {
      c.chunks = w.lat_gen.size(0);
      c.real_chunks = w.lat_real.size(0);
      chunks_gen += c.chunks;
      chunks_real += c.real_chunks;
      if (c.chunks >= 2 && c.real_chunks >= 2) c.fgd = frechet_distance(w.lat_gen, w.lat_real);
    }
    if (w.vel_gen.n >= 2 && w.vel_real.n >= 2) c.fd_k = frechet_distance(w.vel_gen, w.vel_real);
    c.fd_g = frechet_distance(w.pose_gen, w.pose_real);
    if (w.has_audio) {
      c.audio_beats = static_cast<int64_t>(w.audio_times.size());
      if (!std::isnan(w.ba)) c.ba = w.ba;
      if (!std::isnan(w.ba_real)) c.ba_real = w.ba_real;
    }
    if (w.triggers) {
      c.triggers = static_cast<int64_t>(w.sem_gen.triggers.size());
      json items = json::array();
      for (size_t k = 0; k < w.sem_gen.triggers.size(); ++k) {
        const auto& tg = w.sem_gen.triggers[k];
        const auto& tr = w.sem_real.triggers[k];
        c.detected += tg.detection.detected;
        c.detected_real += tr.detection.detected;
        const auto stat = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
        items.push_back({{"word", tg.trigger.word},
                         {"gesture", tg.trigger.gesture},
                         {"start", tg.trigger.start},
                         {"end", tg.trigger.end},
                         {"detected", tg.detection.detected},
                         {"statistic", stat(tg.detection.statistic)},
                         {"detected_real", tr.detection.detected},
                         {"statistic_real", stat(tr.detection.statistic)},
                         {"threshold", tg.detection.threshold}});
      }
      c.semantic = std::move(items);
    }
    rep.clips.push_back(std::move(c));
  }
  rep.frames_total = frames_gen + frames_real;

  // Set metrics, as functions of a multiset of clip indices (the bootstrap reuses them).
  const auto set_fgd = [&](const std::vector<int64_t>& idx) -> std::optional<double> {
    std::vector<torch::Tensor> g, r;
    for (const int64_t i : idx) {
      g.push_back(clips[static_cast<size_t>(i)].lat_gen);
      r.push_back(clips[static_cast<size_t>(i)].lat_real);
    }
    const auto G = torch::cat(g), R = torch::cat(r);
    if (G.size(0) < 2 || R.size(0) < 2) return std::nullopt;
    return frechet_distance(G, R);
  };
  const auto set_fd = [&](const std::vector<int64_t>& idx, bool velocity) -> std::optional<double> {
    std::vector<const Moments*> g, r;
    for (const int64_t i : idx) {
      const auto& w = clips[static_cast<size_t>(i)];
      g.push_back(velocity ? &w.vel_gen : &w.pose_gen);
      r.push_back(velocity ? &w.vel_real : &w.pose_real);
    }
    const Moments G = pool(g), R = pool(r);
    if (G.n < 2 || R.n < 2) return std::nullopt;
    return frechet_distance(G, R);
  };
  const auto set_ba = [&](const std::vector<int64_t>& idx, bool real) -> std::optional<double> {
    double s = 0;
    int64_t k = 0;
    for (const int64_t i : idx) {
      const double v = real ? clips[static_cast<size_t>(i)].ba_real : clips[static_cast<size_t>(i)].ba;
      if (!std::isnan(v)) s += v, ++k;
    }
    if (k == 0) return std::nullopt;
    return s / double(k);
  };
  const double movement_min_std = cfg.get_double("evaluate.movement.min_std");
  const auto set_movement = [&](const std::vector<int64_t>& idx) -> std::optional<double> {
    const size_t C = clips.front().rot_std_real.size();
    std::vector<double> g(C, 0.0), r(C, 0.0);
    for (const int64_t i : idx)
      for (size_t c = 0; c < C; ++c) {
        g[c] += clips[static_cast<size_t>(i)].rot_std_gen[c] / double(idx.size());
        r[c] += clips[static_cast<size_t>(i)].rot_std_real[c] / double(idx.size());
      }
    double sg = 0, sr = 0;
    for (size_t c = 0; c < C; ++c)
      if (r[c] > movement_min_std) sg += g[c], sr += r[c];
    if (sr <= 0) return std::nullopt;
    return sg / sr;
  };
  const auto set_recall = [&](const std::vector<int64_t>& idx, bool real) -> std::optional<double> {
    int64_t t = 0, d = 0;
    for (const int64_t i : idx) {
      const auto& c = rep.clips[static_cast<size_t>(i)];
      if (c.triggers <= 0) continue;
      t += c.triggers;
      d += real ? c.detected_real : c.detected;
    }
    if (t == 0) return std::nullopt;
    return double(d) / double(t);
  };

  std::vector<int64_t> all(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) all[static_cast<size_t>(i)] = i;
  int64_t ba_clips = 0, triggers = 0;
  for (const auto& c : rep.clips) {
    ba_clips += c.ba.has_value();
    triggers += std::max<int64_t>(0, c.triggers);
  }

  if (fgd_model) {
    if (chunks_gen < 2 || chunks_real < 2)
      throw Error("FGD: " + std::to_string(chunks_gen) + " generated and " + std::to_string(chunks_real) +
                  " real chunks; at least 2 per side are needed");
    rep.fgd.value = set_fgd(all);
    rep.fgd.n = n;
  } else {
    rep.fgd = null_metric("no FGD checkpoint (give --fgd-checkpoint or set evaluate.fgd_checkpoint)");
  }
  rep.fd_k.value = set_fd(all, true);
  rep.fd_k.n = n;
  rep.movement.value = set_movement(all);
  rep.movement.n = n;
  if (!rep.movement.value)
    rep.movement.reason = "no rotation channel of the real motion moves more than evaluate.movement.min_std";
  rep.fd_g.value = set_fd(all, false);
  rep.fd_g.n = n;
  if (opt.audio_dir.empty()) {
    rep.ba = null_metric("no audio (give --audio DIR with <clip>.wav files)");
    rep.ba_real = rep.ba;
  } else {
    rep.ba.value = set_ba(all, false);
    rep.ba_real.value = set_ba(all, true);
    rep.ba.n = rep.ba_real.n = ba_clips;
    if (!rep.ba.value) rep.ba.reason = rep.ba_real.reason = "no audio onsets were detected in any clip";
  }
  if (!manifest) {
    rep.semantic_recall = null_metric("no synthetic-corpus manifest (give --manifest or set evaluate.manifest)");
    rep.semantic_recall_real = rep.semantic_recall;
  } else {
    rep.semantic_recall.value = set_recall(all, false);
    rep.semantic_recall_real.value = set_recall(all, true);
    rep.semantic_recall.n = rep.semantic_recall_real.n = triggers;
    if (!rep.semantic_recall.value)
      rep.semantic_recall.reason = rep.semantic_recall_real.reason = "the manifest lists no trigger word for these clips";
    // Per gesture, and false alarms at control windows.
    std::map<std::string, std::array<int64_t, 3>> per;  // triggers, detected, detected_real
    std::map<std::string, std::array<int64_t, 3>> ctl;  // windows, fired (generated), fired (real)
    for (const auto& w : clips) {
      for (size_t k = 0; k < w.sem_gen.triggers.size(); ++k) {
        auto& p = per[w.sem_gen.triggers[k].trigger.gesture];
        p[0] += 1;
        p[1] += w.sem_gen.triggers[k].detection.detected;
        p[2] += w.sem_real.triggers[k].detection.detected;
      }
      for (size_t k = 0; k < w.sem_gen.controls.size(); ++k) {
        auto& p = ctl[w.sem_gen.controls[k].gesture];
        p[0] += 1;
        p[1] += w.sem_gen.controls[k].detection.detected;
        p[2] += w.sem_real.controls[k].detection.detected;
      }
    }
    json real_info = json::object();
    for (const auto& [g, p] : per) {
      Metric m;
      m.value = double(p[1]) / double(p[0]);
      m.n = p[0];
      rep.recall_by_gesture[g] = m;
      real_info["recall_real"][g] = double(p[2]) / double(p[0]);
    }
    for (const auto& [g, p] : ctl) {
      Metric m;
      m.value = double(p[1]) / double(p[0]);
      m.n = p[0];
      rep.false_alarm_by_gesture[g] = m;
      real_info["false_alarm_real"][g] = double(p[2]) / double(p[0]);
    }
    rep.info["semantic_real"] = real_info;
  }
  const double agg_seconds = since(t_agg);

  // Bootstrap: resampled clip multisets drawn serially (deterministic), evaluated in parallel.
  // A resample is a count per clip, so pooled moments are count-weighted sums of per-clip raw
  // moments (n, sum x, sum x x^T): one matrix-vector product each, and the distance comes from
  // frechet_distance_fast (eval/fd_stats.h).
  const auto t_boot = clock_type::now();
  if (boot_samples > 0 && n >= 2) {
    std::mt19937_64 rng(boot_seed);
    std::uniform_int_distribution<int64_t> pick(0, n - 1);
    std::vector<std::vector<int64_t>> draws(static_cast<size_t>(boot_samples), std::vector<int64_t>(static_cast<size_t>(n)));
    for (auto& d : draws)
      for (auto& i : d) i = pick(rng);
    // Raw moments per clip: counts (n), sums (n, D), second moments (n, D * D).
    struct Raw {
      torch::Tensor count, sum, second;
    };
    const auto raw_of = [&](const std::function<Moments(const ClipWork&)>& get) {
      std::vector<torch::Tensor> c, su, se;
      for (const auto& w : clips) {
        const Moments m = get(w);
        const auto s1 = m.mean * double(m.n);
        c.push_back(torch::full({1}, double(m.n), torch::kFloat64));
        su.push_back(s1);
        se.push_back((m.scatter + torch::outer(m.mean, s1)).flatten());
      }
      return Raw{torch::cat(c), torch::stack(su), torch::stack(se)};
    };
    const auto latent_moments = [](const torch::Tensor& l) {
      return l.size(0) > 0 ? Moments::of(l) : Moments::of(torch::zeros({0, 32}, torch::kFloat64));
    };
    std::vector<Raw> raw;  // vel gen, vel real, pose gen, pose real, [latents gen, latents real]
    raw.push_back(raw_of([](const ClipWork& w) { return w.vel_gen; }));
    raw.push_back(raw_of([](const ClipWork& w) { return w.vel_real; }));
    raw.push_back(raw_of([](const ClipWork& w) { return w.pose_gen; }));
    raw.push_back(raw_of([](const ClipWork& w) { return w.pose_real; }));
    if (fgd_model) {
      raw.push_back(raw_of([&](const ClipWork& w) { return latent_moments(w.lat_gen); }));
      raw.push_back(raw_of([&](const ClipWork& w) { return latent_moments(w.lat_real); }));
    }
    const auto boot_fd = [](const Raw& a, const Raw& b, const torch::Tensor& counts) {
      const auto gauss = [&](const Raw& r, double& nn) {
        nn = counts.dot(r.count).item<double>();
        const auto mean = counts.matmul(r.sum) / nn;
        const int64_t D = mean.size(0);
        const auto cov = (counts.matmul(r.second).view({D, D}) - nn * torch::outer(mean, mean)) / (nn - 1);
        return std::make_pair(mean, cov);
      };
      double na = 0, nb = 0;
      const auto [ma, ca] = gauss(a, na);
      const auto [mb, cb] = gauss(b, nb);
      if (na < 2 || nb < 2) return double(NAN);
      return frechet_distance_fast(ma, ca, mb, cb);
    };
    enum { kFgd, kFdk, kFdg, kBa, kBaReal, kRec, kRecReal, kCount };
    std::vector<std::array<double, kCount>> res(draws.size());
    {  // one resample after the other: the linear algebra inside uses the intra-op pool
      for (int64_t b = 0; b < boot_samples; ++b) {
        const auto& d = draws[static_cast<size_t>(b)];
        auto& r = res[static_cast<size_t>(b)];
        auto counts = torch::zeros({n}, torch::kFloat64);
        double* pc = counts.data_ptr<double>();
        for (const int64_t i : d) pc[i] += 1;
        const auto v = [](const std::optional<double>& x) { return x ? *x : NAN; };
        r[kFgd] = fgd_model ? boot_fd(raw[4], raw[5], counts) : NAN;
        r[kFdk] = boot_fd(raw[0], raw[1], counts);
        r[kFdg] = boot_fd(raw[2], raw[3], counts);
        r[kBa] = v(set_ba(d, false));
        r[kBaReal] = v(set_ba(d, true));
        r[kRec] = v(set_recall(d, false));
        r[kRecReal] = v(set_recall(d, true));
      }
    }
    const auto ci = [&](Metric& m, int k) {
      if (!m.value) return;
      std::vector<double> x;
      for (const auto& r : res)
        if (!std::isnan(r[static_cast<size_t>(k)])) x.push_back(r[static_cast<size_t>(k)]);
      if (x.size() < 2) return;
      m.ci_low = percentile(x, 2.5);
      m.ci_high = percentile(x, 97.5);
    };
    ci(rep.fgd, kFgd);
    ci(rep.fd_k, kFdk);
    ci(rep.fd_g, kFdg);
    ci(rep.ba, kBa);
    ci(rep.ba_real, kBaReal);
    ci(rep.semantic_recall, kRec);
    ci(rep.semantic_recall_real, kRecReal);
  }
  const double boot_seconds = since(t_boot);

  // Figures.
  for (const auto& w : clips) {
    if (!w.figure) continue;
    BeatFigureData f;
    f.clip = w.stem;
    f.joint = fig_joint;
    f.variant = beat_variant_name(beat.variant);
    f.audio = w.audio;
    f.fps = fps;
    f.speed_generated = w.fig_speed_gen;
    f.speed_real = w.fig_speed_real;
    f.beats_generated = w.fig_beats_gen;
    f.beats_real = w.fig_beats_real;
    f.speed_unit = beat.variant == BeatVariant::Beat2022 ? "cm/frame" : "x mean speed";
    f.start = fig_start;
    f.seconds = fig_seconds;
    rep.figures["beat_" + w.stem + ".svg"] = beat_figure_svg(f);
  }

  // What was computed, and how.
  json& info = rep.info;
  info["real_dir"] = fs::absolute(opt.real_dir).string();
  info["generated_dir"] = fs::absolute(opt.generated_dir).string();
  info["audio_dir"] = opt.audio_dir.empty() ? json(nullptr) : json(fs::absolute(opt.audio_dir).string());
  info["clips"] = n;
  info["real_clips_unused"] = static_cast<int64_t>(real_files.size()) - n;
  info["fps"] = fps;
  info["frames"] = {{"generated", frames_gen}, {"real", frames_real}};
  if (fgd_model)
    info["fgd"] = {{"checkpoint", fs::absolute(fgd_model->path()).string()},
                   {"kind", fgd_model->kind_name()},
                   {"joints", fgd_model->joints().size()},
                   {"n_frames", fgd_model->n_frames()},
                   {"stride", fgd_model->stride()},
                   {"chunks", {{"generated", chunks_gen}, {"real", chunks_real}}}};
  info["fd"] = {{"joint_set", fd_set}, {"joints", fd_joints},
                {"fd_k", "Frechet distance of per-frame joint velocities p[t+1]-p[t] (cm/frame), pooled over all frames"},
                {"fd_g", "Frechet distance of per-frame joint positions (cm), pooled over all frames"}};
  const PeakPickFrames pp = peak_pick_frames(beat.onset, beat.sample_rate > 0 ? beat.sample_rate : 22050,
                                             beat.spectral.hop_length);
  info["beat"] = {{"variant", beat_variant_name(beat.variant)},
                  {"sigma", beat.sigma},
                  {"joints", beat.joints},
                  {"audio_sample_rate", beat.sample_rate},
                  {"backtrack", backtrack_name(beat.onset.backtrack)},
                  {"order", beat.order},
                  {"threshold", beat.threshold},
                  {"n_fft", beat.spectral.n_fft},
                  {"hop_length", beat.spectral.hop_length},
                  {"n_mels", beat.spectral.n_mels},
                  {"peak_pick_frames",
                   {{"pre_max", pp.pre_max}, {"post_max", pp.post_max}, {"pre_avg", pp.pre_avg},
                    {"post_avg", pp.post_avg}, {"wait", pp.wait}, {"delta", beat.onset.delta}}}};
  if (manifest) info["manifest"] = fs::absolute(manifest->path()).string();
  info["bootstrap"] = {{"samples", boot_samples}, {"seed", boot_seed}};
  double tp = 0, tk = 0, tf = 0, td = 0, ta = 0, ts = 0;
  for (const auto& w : clips) tp += w.t_parse, tk += w.t_fk, tf += w.t_fgd, td += w.t_fd, ta += w.t_audio, ts += w.t_sem;
  info["timings"] = {{"threads", at::get_num_threads()},
                     {"clip_pass_wall_s", pass_seconds},
                     {"aggregate_wall_s", agg_seconds},
                     {"bootstrap_wall_s", boot_seconds},
                     {"cpu_s", {{"bvh_parse", tp}, {"kinematics", tk}, {"fgd", tf}, {"fd", td}, {"beat", ta},
                                {"semantic", ts}}}};
  rep.seconds = since(t_start);
  info["timings"]["total_wall_s"] = rep.seconds;
  return rep;
}

json EvaluationReport::to_json() const {
  json j;
  j["name"] = name;
  const std::vector<std::pair<const char*, const Metric*>> metrics = {
      {"fgd", &fgd}, {"fd_k", &fd_k}, {"fd_g", &fd_g}, {"ba", &ba}, {"ba_real", &ba_real},
      {"semantic_recall", &semantic_recall}, {"semantic_recall_real", &semantic_recall_real},
      {"movement", &movement}};
  json ci = json::object(), reasons = json::object(), counts = json::object();
  for (const auto& [k, m] : metrics) {
    j[k] = m->to_json();
    if (m->ci_low && m->ci_high) ci[k] = {*m->ci_low, *m->ci_high};
    if (!m->value) reasons[k] = m->reason;
    counts[k] = m->n;
  }
  j["ci95"] = ci;
  j["reasons"] = reasons;
  j["n"] = counts;
  if (!recall_by_gesture.empty()) {
    json s;
    for (const auto& [g, m] : recall_by_gesture) s["recall_by_gesture"][g] = {{"recall", m.to_json()}, {"n", m.n}};
    for (const auto& [g, m] : false_alarm_by_gesture) s["false_alarm_by_gesture"][g] = {{"rate", m.to_json()}, {"n", m.n}};
    j["semantic"] = s;
  }
  json cl = json::object();
  for (const auto& c : clips) {
    json x;
    x["frames"] = c.frames;
    x["real_frames"] = c.real_frames;
    x["chunks"] = c.chunks;
    x["real_chunks"] = c.real_chunks;
    x["fgd"] = opt_json(c.fgd);
    x["fd_k"] = opt_json(c.fd_k);
    x["fd_g"] = opt_json(c.fd_g);
    x["ba"] = opt_json(c.ba);
    x["ba_real"] = opt_json(c.ba_real);
    x["audio_beats"] = c.audio_beats >= 0 ? json(c.audio_beats) : json(nullptr);
    if (c.triggers >= 0)
      x["semantic"] = {{"triggers", c.triggers},
                       {"detected", c.detected},
                       {"detected_real", c.detected_real},
                       {"recall", c.triggers > 0 ? json(double(c.detected) / double(c.triggers)) : json(nullptr)},
                       {"items", c.semantic}};
    cl[c.name] = std::move(x);
  }
  j["clips"] = std::move(cl);
  j["frames_total"] = frames_total;
  j["seconds"] = seconds;
  j["info"] = info;
  return j;
}

std::string EvaluationReport::to_markdown() const {
  std::ostringstream o;
  o << "# Evaluation: " << name << "\n\n";
  o << "| metric | value | 95% CI | n |\n|---|---:|---|---:|\n";
  const auto row = [&](const char* label, const Metric& m, int dec, const char* unit) {
    o << "| " << label << " | " << fmt(m.value, dec) << " | " << fmt_ci(m, dec) << " | " << m.n << " " << unit << " |\n";
  };
  row("FGD", fgd, 2, "clips");
  row("FD_k", fd_k, 2, "clips");
  row("FD_g", fd_g, 2, "clips");
  row("BA (generated)", ba, 3, "clips");
  row("BA (real)", ba_real, 3, "clips");
  row("semantic recall (generated)", semantic_recall, 3, "triggers");
  row("semantic recall (real)", semantic_recall_real, 3, "triggers");
  row("movement (generated / real)", movement, 3, "clips");
  bool any_null = false;
  for (const Metric* m : {&fgd, &fd_k, &fd_g, &ba, &semantic_recall}) any_null |= !m->value;
  if (any_null) {
    o << "\nNot computed:\n";
    const std::vector<std::pair<const char*, const Metric*>> ms = {
        {"FGD", &fgd}, {"FD_k", &fd_k}, {"FD_g", &fd_g}, {"BA", &ba}, {"semantic recall", &semantic_recall}};
    for (const auto& [k, m] : ms)
      if (!m->value) o << "- " << k << ": " << m->reason << "\n";
  }
  if (!recall_by_gesture.empty()) {
    o << "\n| gesture | recall | triggers | false alarms | control windows |\n|---|---:|---:|---:|---:|\n";
    for (const auto& [g, m] : recall_by_gesture) {
      const auto fa = false_alarm_by_gesture.find(g);
      o << "| " << g << " | " << fmt(m.value, 3) << " | " << m.n << " | "
        << (fa != false_alarm_by_gesture.end() ? fmt(fa->second.value, 3) : "n/a") << " | "
        << (fa != false_alarm_by_gesture.end() ? fa->second.n : 0) << " |\n";
    }
  }
  o << "\n| clip | frames | FGD | FD_k | FD_g | BA | BA real | semantic |\n|---|---:|---:|---:|---:|---:|---:|---:|\n";
  for (const auto& c : clips)
    o << "| " << c.name << " | " << c.frames << " | " << fmt(c.fgd, 2) << " | " << fmt(c.fd_k, 2) << " | "
      << fmt(c.fd_g, 2) << " | " << fmt(c.ba, 3) << " | " << fmt(c.ba_real, 3) << " | "
      << (c.triggers >= 0 ? std::to_string(c.detected) + "/" + std::to_string(c.triggers) : std::string("n/a"))
      << " |\n";
  return o.str();
}

std::string EvaluationReport::to_latex() const { return metrics_table_latex({this}); }

std::string metrics_table_markdown(const std::vector<const EvaluationReport*>& reports) {
  std::ostringstream o;
  o << "| system | FGD | FD_k | FD_g | BA | semantic recall | movement |\n|---|---:|---:|---:|---:|---:|---:|\n";
  for (const auto* r : reports) {
    const auto cell = [&](const Metric& m, int d) {
      std::string s = fmt(m.value, d);
      if (m.ci_low) s += " " + fmt_ci(m, d);
      return s;
    };
    o << "| " << r->name << " | " << cell(r->fgd, 2) << " | " << cell(r->fd_k, 2) << " | " << cell(r->fd_g, 2)
      << " | " << cell(r->ba, 3) << " | " << cell(r->semantic_recall, 3) << " | " << cell(r->movement, 2) << " |\n";
  }
  return o.str();
}

std::string recall_table_markdown(const std::vector<const EvaluationReport*>& reports) {
  std::set<std::string> gestures;
  for (const auto* r : reports)
    for (const auto& [g, m] : r->recall_by_gesture) gestures.insert(g);
  if (gestures.empty()) return "";
  std::ostringstream o;
  o << "| system |";
  for (const auto& g : gestures) o << " " << g << " |";
  o << "\n|---|";
  for (size_t i = 0; i < gestures.size(); ++i) o << "---:|";
  o << "\n";
  const auto row = [&](const std::string& name, const std::function<std::string(const std::string&)>& value) {
    o << "| " << name << " |";
    for (const auto& g : gestures) o << " " << value(g) << " |";
    o << "\n";
  };
  for (const auto* r : reports)
    row(r->name, [&](const std::string& g) {
      const auto it = r->recall_by_gesture.find(g);
      return it == r->recall_by_gesture.end() ? std::string("n/a") : fmt(it->second.value, 2);
    });
  const auto& real = reports.front()->info;
  if (real.contains("semantic_real") && real["semantic_real"].contains("recall_real"))
    row("real motion", [&](const std::string& g) {
      const auto& rr = real["semantic_real"]["recall_real"];
      return rr.contains(g) ? fmt(std::optional<double>(rr[g].get<double>()), 2) : std::string("n/a");
    });
  o << "| triggers |";
  for (const auto& g : gestures) {
    const auto it = reports.front()->recall_by_gesture.find(g);
    o << " " << (it == reports.front()->recall_by_gesture.end() ? 0 : it->second.n) << " |";
  }
  o << "\n";
  return o.str();
}

std::string metrics_table_latex(const std::vector<const EvaluationReport*>& reports) {
  std::ostringstream o;
  o << "% llanim evaluate: FGD (lower is better), FD_k, FD_g, BA (beat alignment, higher is better),\n"
       "% semantic-gesture recall; [95% bootstrap interval over clips] where computed, -- where not.\n";
  o << "\\begin{tabular}{lccccc}\n\\hline\n";
  o << "System & FGD $\\downarrow$ & FD$_k$ $\\downarrow$ & FD$_g$ $\\downarrow$ & BA $\\uparrow$ & Recall $\\uparrow$ \\\\\n\\hline\n";
  for (const auto* r : reports) {
    const auto cell = [&](const Metric& m, int d) {
      if (!m.value) return std::string("--");
      std::string s = fmt(m.value, d);
      if (m.ci_low) s += " {\\scriptsize [" + fmt(m.ci_low, d) + ", " + fmt(m.ci_high, d) + "]}";
      return s;
    };
    o << latex_escape(r->name) << " & " << cell(r->fgd, 2) << " & " << cell(r->fd_k, 2) << " & " << cell(r->fd_g, 2)
      << " & " << cell(r->ba, 3) << " & " << cell(r->semantic_recall, 3) << " \\\\\n";
  }
  o << "\\hline\n\\end{tabular}\n";
  return o.str();
}

void write_reports(const EvaluationReport& report, const fs::path& out_dir) {
  fs::create_directories(out_dir);
  fs_util::write_file_atomic(out_dir / "metrics.json", report.to_json().dump(1) + "\n");
  fs_util::write_file_atomic(out_dir / "metrics.md", report.to_markdown());
  fs_util::write_file_atomic(out_dir / "metrics.tex", report.to_latex());
  for (const auto& [name, svg] : report.figures) fs_util::write_file_atomic(out_dir / name, svg);
}

}  // namespace llanim::eval
