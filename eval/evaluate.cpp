// The evaluation driver (see evaluate.h), in the order evaluate() runs its phases: the plan (clips
// matched by name, models and settings, every input checked); the per-clip pass (BVH parsing and
// the audio onsets on worker threads, then forward kinematics and every motion feature, positions
// dropped after); motion beats and per-clip reports; set metrics from pooled per-clip summaries;
// bootstrap intervals; figures; the record of what was computed. The report formats are in
// evaluation_report.cpp.
#include "eval/evaluate.h"

#include <ATen/Parallel.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <functional>
#include <map>
#include <random>

#include <spdlog/spdlog.h>

#include "core/motion/bvh.h"
#include "core/motion/forward_kinematics.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/thread_pool.h"
#include "eval/beat_alignment.h"
#include "eval/beat_figure.h"
#include "core/motion/body_parts.h"
#include "eval/fd_stats.h"
#include "eval/fgd.h"
#include "eval/fgd_model.h"
#include "eval/field_metrics.h"
#include "eval/frechet.h"
#include "eval/semantic.h"
#include "eval/text_format.h"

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
  std::vector<Trigger> scored_triggers;   // the manifest's triggers that lie in both motions
  std::vector<double> fig_speed_gen, fig_speed_real;
  std::vector<double> rot_std_gen, rot_std_real;   // temporal std per rotation channel (degrees)
  std::vector<double> bc_onsets;   // BC's audio onsets (eval/field_metrics.h)
  std::string note;                // what was done about this clip's input (cut to the shorter)
  double t_parse = 0, t_fk = 0, t_fgd = 0, t_fd = 0, t_audio = 0, t_sem = 0, t_field = 0, t_bc_audio = 0;
  // Per-clip metrics.
  double ba = NAN, ba_real = NAN;
  std::vector<double> fig_beats_gen, fig_beats_real;
};

// The body part (core/motion/body_parts.h) of every rotation channel, in rotation_channel_std's order.
std::vector<std::string> rotation_channel_parts(const motion::Skeleton& skeleton) {
  std::vector<std::string> out;
  for (const auto& j : skeleton.joints)
    for (const auto c : j.channels)
      if (motion::is_rotation(c)) out.push_back(motion::body_part(j.name));
  return out;
}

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
// The triggers of a clip that lie within both motions. One that starts at or after the real
// clip's end is an error: the manifest describes another corpus (or is corrupt), and recall over
// it would count misses that no motion could have avoided. One past the generated clip's end only
// (a generated clip cut shorter) is left out, with a note.
std::vector<Trigger> triggers_in_clip(const std::vector<Trigger>& all, double real_seconds, double generated_seconds,
                                      const fs::path& manifest, const std::string& stem, std::string& note) {
  std::vector<Trigger> in;
  int64_t past_generated = 0;
  for (const Trigger& t : all) {
    if (t.start >= real_seconds)
      fail(manifest, "clip " + stem + ": trigger '" + t.word + "' (" + t.gesture + ") starts at " +
                         text_format::fmt("%.3f", t.start) + " s, after the clip's end (" +
                         text_format::fmt("%.3f", real_seconds) + " s of motion): the manifest does not describe this corpus");
    if (t.start >= generated_seconds) {
      ++past_generated;
      continue;
    }
    in.push_back(t);
  }
  if (past_generated > 0)
    note += (note.empty() ? "" : "; ") + stem + ": " + std::to_string(past_generated) +
            " semantic trigger(s) after the generated clip's end left out of recall";
  return in;
}

double percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  if (v.empty()) return NAN;
  const double pos = q / 100.0 * double(v.size() - 1);
  const auto lo = static_cast<size_t>(std::floor(pos));
  const size_t hi = std::min(lo + 1, v.size() - 1);
  return v[lo] + (pos - double(lo)) * (v[hi] - v[lo]);
}

Metric null_metric(const std::string& reason) {
  Metric m;
  m.reason = reason;
  return m;
}

// Everything decided before any motion is read: the clip pairs, the FGD model, the manifest, the
// settings of each metric and the joint selections on the reference skeleton.
struct Plan {
  std::vector<ClipWork> clips;
  int64_t real_clips = 0;                // real BVH files found, used or not
  std::optional<FgdModel> fgd_model;
  int64_t chunk_frames = kFgdChunkFrames;
  std::optional<SemanticManifest> manifest;
  BeatSettings beat;
  SemanticSettings sem;
  std::string fd_set;
  std::vector<std::string> fd_joints;
  int64_t boot_samples = 0;
  uint64_t boot_seed = 0;
  double fig_start = 0, fig_seconds = 0;
  std::string fig_joint;
  double movement_min_std = 0;
  motion::Skeleton skeleton;             // of the first real clip; every clip must share it
  std::vector<int64_t> fd_index, beat_index, fig_index, fgd_index;
  std::optional<FieldJointSets> field_sets;  // none: the skeleton lacks a joint they need
  std::string field_reason;
  std::vector<FieldClip> fields;             // per clip, in clips' order
  std::vector<fs::path> train_real;          // fgd_trn's reference clips
  torch::Tensor lat_train;                   // (C, 32) latents of train_real
  int64_t n() const { return static_cast<int64_t>(clips.size()); }
};

struct Totals {
  int64_t chunks_gen = 0, chunks_real = 0, frames_gen = 0, frames_real = 0;
};

struct Timings {
  double pass = 0, aggregate = 0, bootstrap = 0;
};

std::string report_name(const EvaluateOptions& opt) {
  if (!opt.name.empty()) return opt.name;
  fs::path g = fs::absolute(opt.generated_dir).lexically_normal();
  if (g.filename().empty()) g = g.parent_path();  // "dir/" -> "dir"
  return g.filename().string();
}

// Inputs and settings: every error about them comes before any clip is read.
Plan plan_evaluation(const EvaluateOptions& opt) {
  const config::Config& cfg = opt.config;
  Plan p;
  auto& clips = p.clips;
  const auto real_files = bvh_files_in(opt.real_dir);
  p.real_clips = static_cast<int64_t>(real_files.size());
  const auto gen_files = bvh_files_in(opt.generated_dir);
  std::map<std::string, fs::path> real_by_stem;
  for (const auto& f : real_files) real_by_stem[f.stem().string()] = f;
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

  fs::path ckpt = opt.fgd_checkpoint;
  if (ckpt.empty() && !cfg.is_null("evaluate.fgd_checkpoint")) ckpt = cfg.get_string("evaluate.fgd_checkpoint");
  if (!ckpt.empty()) p.fgd_model = FgdModel::load(ckpt);
  if (p.fgd_model) p.chunk_frames = p.fgd_model->n_frames();

  fs::path manifest_path = opt.manifest;
  if (manifest_path.empty() && !cfg.is_null("evaluate.manifest")) manifest_path = cfg.get_string("evaluate.manifest");
  if (!manifest_path.empty()) p.manifest = SemanticManifest::load(manifest_path);
  auto& manifest = p.manifest;

  p.beat = BeatSettings::from_config(cfg);
  p.sem = SemanticSettings::from_config(cfg);
  p.fd_set = cfg.get_string("evaluate.fd.joint_set");
  const auto fd_listed = cfg.get_strings("evaluate.fd.joints");
  p.boot_samples = cfg.get_int("evaluate.bootstrap.samples");
  p.boot_seed = static_cast<uint64_t>(cfg.get_int("evaluate.bootstrap.seed"));
  if (p.boot_samples < 0) fail_config("evaluate.bootstrap.samples", "must be >= 0");
  p.fig_start = cfg.get_double("evaluate.figure.start");
  p.fig_seconds = cfg.get_double("evaluate.figure.seconds");
  p.fig_joint = cfg.get_string("evaluate.figure.joint");
  p.movement_min_std = cfg.get_double("evaluate.movement.min_std");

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
  p.skeleton = motion::read_bvh_skeleton(clips.front().real_bvh);
  const motion::Skeleton& skeleton = p.skeleton;
  p.fd_joints = resolve_joint_set(p.fd_set, fd_listed, skeleton, "evaluate.fd");
  for (const auto& j : p.fd_joints) p.fd_index.push_back(skeleton.find(j));
  p.beat_index = joint_indices(skeleton, p.beat.joints, "evaluate.beat.joints");
  if (!opt.figures.empty()) p.fig_index = joint_indices(skeleton, {p.fig_joint}, "evaluate.figure.joint");
  if (p.fgd_model) p.fgd_index = p.fgd_model->joint_index(skeleton);
  if (!cfg.get_bool("evaluate.field_metrics")) {
    p.field_reason = "evaluate.field_metrics is false";
  } else {
    try {
      p.field_sets = FieldJointSets::of(skeleton);
    } catch (const Error& e) {
      p.field_reason = e.what();
    }
  }
  p.fields.resize(clips.size());
  if (!opt.train_real_dir.empty()) {
    if (!p.fgd_model) throw Error("--train-real " + opt.train_real_dir.string() + ": fgd_trn needs an FGD checkpoint");
    p.train_real = bvh_files_in(opt.train_real_dir);
  }
  if (manifest) GestureDetector(torch::zeros({2, skeleton.num_joints(), 3}, torch::kFloat64), skeleton, 30.0, p.sem);
  return p;
}

// Both BVH files of a clip parsed and checked against the reference skeleton and the FGD chunk
// length (worker threads).
void parse_clip_pair(const Plan& p, ClipWork& w, motion::BvhMotion& gen, motion::BvhMotion& real) {
  for (const bool generated : {true, false}) {
    const fs::path& file = generated ? w.gen_bvh : w.real_bvh;
    const auto t = clock_type::now();
    motion::BvhMotion m = motion::read_bvh(file);
    w.t_parse += since(t);
    if (!m.skeleton.same_as(p.skeleton))
      fail(file, "has another skeleton than " + p.clips.front().real_bvh.string() + ": " +
                     skeleton_difference(m.skeleton, p.skeleton));
    if (m.num_frames <= p.chunk_frames)
      fail(file, std::to_string(m.num_frames) + " frames: too short for one " + std::to_string(p.chunk_frames) +
                     "-frame FGD chunk (clips need more than " + std::to_string(p.chunk_frames) + " frames)");
    (generated ? gen : real) = std::move(m);
  }
}

// Per-clip metrics (BA, CCA, GAC, semantic triggers, the report's side-by-side player) pair frame
// t of the generated clip with frame t of the real one and of the speech: a pair of different
// lengths is cut to the shorter, with a note. The triggers scored are those within both motions.
void pair_clip_frames(const Plan& p, ClipWork& w, motion::BvhMotion& g, motion::BvhMotion& r) {
  if (w.triggers)
    w.scored_triggers = triggers_in_clip(*w.triggers, static_cast<double>(r.num_frames) * r.frame_time,
                                         static_cast<double>(g.num_frames) * g.frame_time, p.manifest->path(),
                                         w.stem, w.note);
  if (g.num_frames != r.num_frames) {
    w.note += (w.note.empty() ? "" : "; ") + w.stem + ": generated " + std::to_string(g.num_frames) + " frames, real " +
             std::to_string(r.num_frames) + "; both cut to the first " +
             std::to_string(std::min(g.num_frames, r.num_frames));
    for (motion::BvhMotion* m : {&g, &r}) {
      m->num_frames = std::min(g.num_frames, r.num_frames);
      m->values.resize(static_cast<size_t>(m->num_frames * m->skeleton.num_channels));
    }
  }
}

// The speech of a clip: its onsets for BA (and the figure), and BC's onsets at the generated
// clip's frames (worker threads).
void analyse_clip_audio(const Plan& p, ClipWork& w, const motion::BvhMotion& g) {
  const auto t = clock_type::now();
  const AudioSignal decoded = read_audio(w.wav);
  w.audio = audio_beats(decoded, w.wav, p.beat, w.figure);
  w.audio_times = w.audio.onset_times();
  w.has_audio = true;
  if (p.field_sets) {  // BC analyses the speech at 16 kHz (docs/field_metrics.md)
    const auto tb = clock_type::now();
    const AudioSignal a16 =
        resample_polyphase(decoded, 16000, w.wav.string());
    w.bc_onsets = bc_audio_onsets(a16.samples, g.num_frames, 1.0 / g.frame_time);
    w.t_bc_audio += since(tb);
  }
  w.t_audio += since(t);
}

// Every motion feature of one side (generated or real) of a clip, from its world positions, on
// this thread (LibTorch work); the BVH channel values are dropped once their rotation statistics
// are taken. With the field metrics the positions are kept in `world_kept` for
// field_pass_of_batch.
void side_features(const Plan& p, ClipWork& w, motion::BvhMotion& m, bool generated, torch::Tensor* world_kept) {
  const auto& fgd_model = p.fgd_model;
  const auto& beat = p.beat;
  auto t = clock_type::now();
  const torch::Tensor world = motion::world_positions(m);
  w.t_fk += since(t);
  motion::check_world_positions(world, generated ? w.gen_bvh : w.real_bvh);
  const double clip_fps = 1.0 / m.frame_time;
  (generated ? w.frames : w.real_frames) = m.num_frames;
  (generated ? w.frame_time : w.real_frame_time) = m.frame_time;
  (generated ? w.rot_std_gen : w.rot_std_real) = rotation_channel_std(m);
  m.values = {};
  if (fgd_model) {
    t = clock_type::now();
    (generated ? w.lat_gen : w.lat_real) = fgd_model->latents(fgd_model->chunks(world, p.fgd_index));
    w.t_fgd += since(t);
  }
  t = clock_type::now();
  (generated ? w.vel_gen : w.vel_real) = Moments::of(velocity_vectors(world, p.fd_index));
  (generated ? w.pose_gen : w.pose_real) = Moments::of(pose_vectors(world, p.fd_index));
  w.t_fd += since(t);
  if (world_kept) *world_kept = world;
  t = clock_type::now();
  (generated ? w.speed_gen : w.speed_real) = joint_speeds(world, p.beat_index, clip_fps, beat.variant);
  if (w.figure)
    (generated ? w.fig_speed_gen : w.fig_speed_real) = joint_speeds(world, p.fig_index, clip_fps, beat.variant)[0];
  w.t_audio += since(t);
  if (w.triggers) {
    t = clock_type::now();
    const GestureDetector det(world, p.skeleton, clip_fps, p.sem);
    (generated ? w.sem_gen : w.sem_real) = score_clip(det, w.scored_triggers, p.sem);
    w.t_sem += since(t);
  }
}

// The field metrics' per-clip work for clips [b0, b1): the plain loops over the positions on the
// worker threads, both sides of every clip of the batch at once; the pairing (a QR per clip for
// CCA, whose LAPACK runs on LibTorch's OpenMP threads) on this thread after. `worlds` holds the
// positions, generated then real per clip, and is emptied.
void field_pass_of_batch(Plan& p, size_t b0, size_t b1, std::vector<torch::Tensor>& worlds, size_t workers) {
  auto& clips = p.clips;
  const auto t = clock_type::now();
  run_indexed(worlds.size(), static_cast<int>(workers), [&](size_t k) {
    const size_t i = b0 + k / 2;
    FieldClip& fc = p.fields[i];
    const double fps = 1.0 / (k % 2 == 0 ? clips[i].frame_time : clips[i].real_frame_time);
    (k % 2 == 0 ? fc.gen : fc.real) = field_side(worlds[k], *p.field_sets, fps);
    worlds[k] = torch::Tensor();
  });
  for (size_t i = b0; i < b1; ++i) {
    FieldClip& fc = p.fields[i];
    fc.has_audio = clips[i].has_audio;
    fc.bc_onsets = clips[i].bc_onsets;
    pair_field_clip(fc);
  }
  clips[b0].t_field += since(t);
}

// The per-clip pass; returns its wall time. Every motion feature of a clip is computed here and
// the clip's world positions are dropped after.
double run_clip_pass(Plan& p) {
  auto& clips = p.clips;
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
    // The first failing clip in name order is the error reported.
    run_indexed(b1 - b0, static_cast<int>(workers), [&](size_t j) {
      ClipWork& w = clips[b0 + j];
      parse_clip_pair(p, w, gen[j], rea[j]);
      pair_clip_frames(p, w, gen[j], rea[j]);
      if (!w.wav.empty()) analyse_clip_audio(p, w, gen[j]);
    });
    std::vector<torch::Tensor> worlds(2 * (b1 - b0));  // the field metrics' positions: gen, real per clip
    for (size_t i = b0; i < b1; ++i)
      for (const bool generated : {true, false}) {
        torch::Tensor* kept = p.field_sets ? &worlds[2 * (i - b0) + (generated ? 0 : 1)] : nullptr;
        side_features(p, clips[i], (generated ? gen : rea)[i - b0], generated, kept);
      }
    if (p.field_sets) field_pass_of_batch(p, b0, b1, worlds, workers);
  }
  return since(t_pass);
}

// FGD latents of the training set's clips (fgd_trn), parsed a batch at a time on worker threads.
void train_latents(Plan& p) {
  if (p.train_real.empty()) return;
  const auto workers = static_cast<size_t>(std::max(1, at::get_num_threads()));
  std::vector<torch::Tensor> lat;
  for (size_t b0 = 0; b0 < p.train_real.size(); b0 += 2 * workers) {
    const size_t b1 = std::min(p.train_real.size(), b0 + 2 * workers);
    std::vector<motion::BvhMotion> ms(b1 - b0);
    run_indexed(b1 - b0, static_cast<int>(workers), [&](size_t j) {
      const fs::path& file = p.train_real[b0 + j];
      motion::BvhMotion m = motion::read_bvh(file);
      if (!m.skeleton.same_as(p.skeleton))
        fail(file, "has another skeleton than " + p.clips.front().real_bvh.string() + ": " +
                       skeleton_difference(m.skeleton, p.skeleton));
      ms[j] = std::move(m);
    });
    for (auto& m : ms) {
      if (m.num_frames < p.chunk_frames) continue;  // too short for one chunk: contributes none
      lat.push_back(p.fgd_model->latents(p.fgd_model->chunks(motion::world_positions(m), p.fgd_index)));
    }
  }
  p.lat_train = lat.empty() ? torch::zeros({0, 32}, torch::kFloat64) : torch::cat(lat);
}

// The frame rate every clip must share (Frame Time of the first real clip).
double common_frame_rate(const Plan& p) {
  const auto& clips = p.clips;
  const double frame_time = clips.front().real_frame_time;
  for (const auto& w : clips) {
    if (std::abs(w.real_frame_time - frame_time) > 1e-6 * frame_time)
      fail(w.real_bvh, "Frame Time " + std::to_string(w.real_frame_time) + " differs from the first real clip's " +
                           std::to_string(frame_time));
    if (std::abs(w.frame_time - frame_time) > 1e-6 * frame_time)
      fail(w.gen_bvh, "Frame Time " + std::to_string(w.frame_time) + " differs from the real clips' " +
                          std::to_string(frame_time));
  }
  return 1.0 / frame_time;
}

// Motion beats and BA per clip, and the beat figures' speed curves.
void score_motion_beats(Plan& p, double fps) {
  auto& clips = p.clips;
  const auto& beat = p.beat;
  const auto& beat_index = p.beat_index;
  const auto& fig_index = p.fig_index;
  // Motion beats and BA per clip (emage2024 normalises by the real clips' mean joint speed).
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
}

// One ClipReport per clip, in name order.
Totals clip_reports(const Plan& p, EvaluationReport& rep) {
  const auto& fgd_model = p.fgd_model;
  Totals t;
  int64_t &chunks_gen = t.chunks_gen, &chunks_real = t.chunks_real, &frames_gen = t.frames_gen,
          &frames_real = t.frames_real;
  for (const auto& w : p.clips) {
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
    if (p.field_sets) {
      const FieldClip& f = p.fields[static_cast<size_t>(&w - p.clips.data())];
      const auto num = [](double v) { return std::isfinite(v) ? json(v) : json(nullptr); };
      c.field = {{"jerk", {{"generated", num(f.gen.jerk)}, {"real", num(f.real.jerk)}}},
                 {"acceleration", {{"generated", num(f.gen.acceleration)}, {"real", num(f.real.acceleration)}}},
                 {"l1div", {{"generated", num(f.gen.l1_sum / double(std::max<int64_t>(1, f.gen.frames)))},
                            {"real", num(f.real.l1_sum / double(std::max<int64_t>(1, f.real.frames)))}}},
                 {"cca", num(f.cca)},
                 {"gac_dice", num(f.gac_dice)},
                 {"bc", {{"generated", num(f.bc_gen)}, {"real", num(f.bc_real)}}},
                 {"bc_corrected", {{"generated", num(f.bc_gen_corrected)}, {"real", num(f.bc_real_corrected)}}},
                 {"bc_audio_onsets", f.has_audio ? json(f.bc_onsets.size()) : json(nullptr)}};
    }
    rep.clips.push_back(std::move(c));
  }
  return t;
}

// Set metrics as functions of a multiset of clip indices: the whole set, or one bootstrap resample.
class SetMetrics {
 public:
  SetMetrics(const Plan& p, const EvaluationReport& rep)
      : clips(p.clips), rep(rep), movement_min_std(p.movement_min_std), channel_part(rotation_channel_parts(p.skeleton)) {}

  std::optional<double> fgd(const std::vector<int64_t>& idx) const {
    std::vector<torch::Tensor> g, r;
    for (const int64_t i : idx) {
      g.push_back(clips[static_cast<size_t>(i)].lat_gen);
      r.push_back(clips[static_cast<size_t>(i)].lat_real);
    }
    const auto G = torch::cat(g), R = torch::cat(r);
    if (G.size(0) < 2 || R.size(0) < 2) return std::nullopt;
    return frechet_distance(G, R);
  }
  std::optional<double> fd(const std::vector<int64_t>& idx, bool velocity) const {
    std::vector<const Moments*> g, r;
    for (const int64_t i : idx) {
      const auto& w = clips[static_cast<size_t>(i)];
      g.push_back(velocity ? &w.vel_gen : &w.pose_gen);
      r.push_back(velocity ? &w.vel_real : &w.pose_real);
    }
    const Moments G = pool(g), R = pool(r);
    if (G.n < 2 || R.n < 2) return std::nullopt;
    return frechet_distance(G, R);
  }
  std::optional<double> ba(const std::vector<int64_t>& idx, bool real) const {
    double s = 0;
    int64_t k = 0;
    for (const int64_t i : idx) {
      const double v = real ? clips[static_cast<size_t>(i)].ba_real : clips[static_cast<size_t>(i)].ba;
      if (!std::isnan(v)) s += v, ++k;
    }
    if (k == 0) return std::nullopt;
    return s / double(k);
  }
  // part "": every channel; else the channels of that body part.
  std::optional<double> movement(const std::vector<int64_t>& idx, const std::string& part = "") const {
    const size_t C = clips.front().rot_std_real.size();
    std::vector<double> g(C, 0.0), r(C, 0.0);
    for (const int64_t i : idx)
      for (size_t c = 0; c < C; ++c) {
        g[c] += clips[static_cast<size_t>(i)].rot_std_gen[c] / double(idx.size());
        r[c] += clips[static_cast<size_t>(i)].rot_std_real[c] / double(idx.size());
      }
    double sg = 0, sr = 0;
    for (size_t c = 0; c < C; ++c)
      if (r[c] > movement_min_std && (part.empty() || (c < channel_part.size() && channel_part[c] == part)))
        sg += g[c], sr += r[c];
    if (sr <= 0) return std::nullopt;
    return sg / sr;
  }
  std::optional<double> recall(const std::vector<int64_t>& idx, bool real) const {
    int64_t t = 0, d = 0;
    for (const int64_t i : idx) {
      const auto& c = rep.clips[static_cast<size_t>(i)];
      if (c.triggers <= 0) continue;
      t += c.triggers;
      d += real ? c.detected_real : c.detected;
    }
    if (t == 0) return std::nullopt;
    return double(d) / double(t);
  }

 private:
  const std::vector<ClipWork>& clips;
  const EvaluationReport& rep;
  const double movement_min_std;
  const std::vector<std::string> channel_part;
};

// FGD against the real clips and, with a training split, against the training set (fgd_trn).
void fgd_metrics(const Plan& p, const SetMetrics& m, const Totals& totals, const std::vector<int64_t>& all,
                 EvaluationReport& rep) {
  const int64_t n = p.n();
  const auto& fgd_model = p.fgd_model;
  const int64_t chunks_gen = totals.chunks_gen, chunks_real = totals.chunks_real;
  if (fgd_model) {
    if (chunks_gen < 2 || chunks_real < 2)
      throw Error("FGD: " + std::to_string(chunks_gen) + " generated and " + std::to_string(chunks_real) +
                  " real chunks; at least 2 per side are needed");
    rep.fgd.value = m.fgd(all);
    rep.fgd.n = n;
  } else {
    rep.fgd = null_metric("no FGD checkpoint (give --fgd-checkpoint or set evaluate.fgd_checkpoint)");
  }
  if (fgd_model && !p.train_real.empty()) {
    if (p.lat_train.size(0) < 2)
      throw Error("--train-real: " + std::to_string(p.lat_train.size(0)) + " FGD chunks in the training clips; at least 2 are needed");
    std::vector<torch::Tensor> g;
    for (const auto& w : p.clips) g.push_back(w.lat_gen);
    rep.fgd_trn.value = frechet_distance(torch::cat(g), p.lat_train);
    rep.fgd_trn.n = static_cast<int64_t>(p.train_real.size());
  } else {
    rep.fgd_trn = null_metric(fgd_model ? "no training split (give --train-real DIR)"
                                        : "no FGD checkpoint (give --fgd-checkpoint or set evaluate.fgd_checkpoint)");
  }
}

// A GAC coverage map (kGacCells x kGacCells) at 2 cm, 4 x 4 cells summed: keeps metrics.json small.
std::vector<int32_t> coarse_gac_map(const std::vector<int32_t>& g) {
  constexpr int f = 4, N = kGacCells / f;
  std::vector<int32_t> out(static_cast<size_t>(N) * N, 0);
  for (int y = 0; y < kGacCells; ++y)
    for (int x = 0; x < kGacCells; ++x)
      out[static_cast<size_t>(y / f) * N + static_cast<size_t>(x / f)] +=
          g[static_cast<size_t>(y) * kGacCells + static_cast<size_t>(x)];
  return out;
}

// The field metrics (eval/field_metrics.h) and their pictures, or each with the reason they are missing.
void field_metrics(const Plan& p, const std::vector<int64_t>& all, EvaluationReport& rep) {
  if (!p.field_sets) {
    for (const auto& key : field_metric_keys()) rep.field[key] = null_metric(p.field_reason);
    return;
  }
  for (const auto& list : {field_clip_means(p.fields, all), field_set_metrics(p.fields)})
    for (const auto& [key, v] : list) {
      Metric& fm = rep.field[key];
      fm.value = v.value;
      fm.reason = v.reason;
      fm.n = v.n;
    }
  const FieldPictures pics = field_pictures(p.fields);
  rep.pictures = {{"speed_histogram", {{"bin_width", kSpeedBinWidth}, {"bins", kSpeedBins},
                                       {"generated", pics.speed_gen}, {"real", pics.speed_real}}},
                  {"gac_map", {{"cells", kGacCells / 4}, {"cell_cm", 2.0}, {"x_from_cm", -100.0}, {"y_from_cm", 0.0},
                               {"clips", p.n()}, {"generated", coarse_gac_map(pics.gac_gen)},
                               {"real", coarse_gac_map(pics.gac_real)},
                               {"cell_value", "clips whose bones cross the cell, summed over its 4 x 4 raster cells"}}}};
}

// FD_k, the movement ratio (over all channels and per body part) and FD_g.
void motion_metrics(const SetMetrics& m, const std::vector<int64_t>& all, EvaluationReport& rep) {
  const auto n = static_cast<int64_t>(all.size());
  rep.fd_k.value = m.fd(all, true);
  rep.fd_k.n = n;
  rep.movement.value = m.movement(all);
  rep.movement.n = n;
  if (!rep.movement.value)
    rep.movement.reason = "no rotation channel of the real motion moves more than evaluate.movement.min_std";
  for (const auto& part : motion::body_parts())
    if (const auto v = m.movement(all, part)) {
      Metric& pm = rep.movement_by_part[part];
      pm.value = v;
      pm.n = n;
    }
  rep.fd_g.value = m.fd(all, false);
  rep.fd_g.n = n;
}

// BA of the generated and of the real motion, over the clips with audio onsets.
void beat_alignment_metrics(const SetMetrics& m, const EvaluateOptions& opt, const std::vector<int64_t>& all,
                            EvaluationReport& rep) {
  if (opt.audio_dir.empty()) {
    rep.ba = null_metric("no audio (give --audio DIR with <clip>.wav files)");
    rep.ba_real = rep.ba;
    return;
  }
  int64_t ba_clips = 0;
  for (const auto& c : rep.clips) ba_clips += c.ba.has_value();
  rep.ba.value = m.ba(all, false);
  rep.ba_real.value = m.ba(all, true);
  rep.ba.n = rep.ba_real.n = ba_clips;
  if (!rep.ba.value) rep.ba.reason = rep.ba_real.reason = "no audio onsets were detected in any clip";
}

// Semantic recall per gesture, and false alarms at control windows, generated and real.
void semantic_by_gesture(const std::vector<ClipWork>& clips, EvaluationReport& rep) {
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

// Semantic recall of the generated and of the real motion over the manifest's triggers.
void semantic_metrics(const Plan& p, const SetMetrics& m, const std::vector<int64_t>& all, EvaluationReport& rep) {
  if (!p.manifest) {
    rep.semantic_recall = null_metric("no synthetic-corpus manifest (give --manifest or set evaluate.manifest)");
    rep.semantic_recall_real = rep.semantic_recall;
    return;
  }
  int64_t triggers = 0;
  for (const auto& c : rep.clips) triggers += std::max<int64_t>(0, c.triggers);
  rep.semantic_recall.value = m.recall(all, false);
  rep.semantic_recall_real.value = m.recall(all, true);
  rep.semantic_recall.n = rep.semantic_recall_real.n = triggers;
  if (!rep.semantic_recall.value)
    rep.semantic_recall.reason = rep.semantic_recall_real.reason = "the manifest lists no trigger word for these clips";
  semantic_by_gesture(p.clips, rep);
}

// The set metrics over all clips, with a reason for each that cannot be computed, and semantic
// recall per gesture with false alarms.
void aggregate_metrics(const Plan& p, const SetMetrics& m, const Totals& totals, const EvaluateOptions& opt,
                       EvaluationReport& rep) {
  const int64_t n = p.n();
  std::vector<int64_t> all(static_cast<size_t>(n));
  for (int64_t i = 0; i < n; ++i) all[static_cast<size_t>(i)] = i;
  fgd_metrics(p, m, totals, all, rep);
  field_metrics(p, all, rep);
  motion_metrics(m, all, rep);
  beat_alignment_metrics(m, opt, all, rep);
  semantic_metrics(p, m, all, rep);
}

void bootstrap_intervals(const Plan& p, const SetMetrics& m, EvaluationReport& rep) {
  const int64_t n = p.n(), boot_samples = p.boot_samples;
  const uint64_t boot_seed = p.boot_seed;
  const auto& clips = p.clips;
  const auto& fgd_model = p.fgd_model;
  // Bootstrap: resampled clip multisets drawn serially (deterministic), evaluated in parallel.
  // A resample is a count per clip, so pooled moments are count-weighted sums of per-clip raw
  // moments (n, sum x, sum x x^T): one matrix-vector product each, and the distance comes from
  // frechet_distance_fast (eval/fd_stats.h).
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
        r[kBa] = v(m.ba(d, false));
        r[kBaReal] = v(m.ba(d, true));
        r[kRec] = v(m.recall(d, false));
        r[kRecReal] = v(m.recall(d, true));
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
    // The field metrics that are means over clips.
    if (p.field_sets) {
      std::map<std::string, std::vector<double>> samples;
      for (const auto& d : draws)
        for (const auto& [key, v] : field_clip_means(p.fields, d))
          if (v.value) samples[key].push_back(*v.value);
      for (auto& [key, x] : samples) {
        Metric& fm = rep.field[key];
        if (!fm.value || x.size() < 2) continue;
        fm.ci_low = percentile(x, 2.5);
        fm.ci_high = percentile(x, 97.5);
      }
    }
  }
}

void beat_figures(const Plan& p, double fps, EvaluationReport& rep) {
  const auto& beat = p.beat;
  // Figures.
  for (const auto& w : p.clips) {
    if (!w.figure) continue;
    BeatFigureData f;
    f.clip = w.stem;
    f.joint = p.fig_joint;
    f.variant = beat_variant_name(beat.variant);
    f.audio = w.audio;
    f.fps = fps;
    f.speed_generated = w.fig_speed_gen;
    f.speed_real = w.fig_speed_real;
    f.beats_generated = w.fig_beats_gen;
    f.beats_real = w.fig_beats_real;
    f.speed_unit = beat.variant == BeatVariant::Beat2022 ? "cm/frame" : "x mean speed";
    f.start = p.fig_start;
    f.seconds = p.fig_seconds;
    rep.figures["beat_" + w.stem + ".svg"] = beat_figure_svg(f);
  }
}

void describe_evaluation(const Plan& p, const EvaluateOptions& opt, double fps, const Totals& totals,
                         const Timings& timings, EvaluationReport& rep) {
  const int64_t n = p.n();
  const auto& fgd_model = p.fgd_model;
  const auto& manifest = p.manifest;
  const auto& beat = p.beat;
  const auto& clips = p.clips;
  // What was computed, and how.
  json& info = rep.info;
  info["real_dir"] = fs::absolute(opt.real_dir).string();
  info["generated_dir"] = fs::absolute(opt.generated_dir).string();
  info["audio_dir"] = opt.audio_dir.empty() ? json(nullptr) : json(fs::absolute(opt.audio_dir).string());
  info["clips"] = n;
  info["real_clips_unused"] = p.real_clips - n;
  info["fps"] = fps;
  info["frames"] = {{"generated", totals.frames_gen}, {"real", totals.frames_real}};
  if (fgd_model)
    info["fgd"] = {{"checkpoint", fs::absolute(fgd_model->path()).string()},
                   {"kind", fgd_model->kind_name()},
                   {"joints", fgd_model->joints().size()},
                   {"n_frames", fgd_model->n_frames()},
                   {"stride", fgd_model->stride()},
                   {"chunks", {{"generated", totals.chunks_gen}, {"real", totals.chunks_real}}}};
  info["fd"] = {{"joint_set", p.fd_set}, {"joints", p.fd_joints},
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
  info["bootstrap"] = {{"samples", p.boot_samples}, {"seed", p.boot_seed}};
  json notes = json::array();
  for (const auto& w : clips)
    if (!w.note.empty()) notes.push_back(w.note);
  if (p.field_sets) {
    int64_t no_onsets = 0;
    for (const auto& f : p.fields) no_onsets += f.has_audio && f.bc_onsets.empty();
    if (no_onsets > 0)
      notes.push_back("bc: " + std::to_string(no_onsets) + " clip(s) have no audio onset between 2 s and 2 s before the end; left out of bc");
    info["field"] = {{"joint_sets", {{"genea58", p.field_sets->genea58.size()}, {"hist50", p.field_sets->hist50.size()},
                                     {"all83", p.field_sets->all83.size()}, {"emage13", p.field_sets->emage13.size()}}},
                     {"definitions", "docs/field_metrics.md"}};
  } else {
    info["field"] = {{"reason", p.field_reason}};
  }
  if (!p.train_real.empty())
    info["fgd_trn"] = {{"train_real_dir", fs::absolute(opt.train_real_dir).string()},
                       {"clips", p.train_real.size()}, {"chunks", p.lat_train.size(0)}};
  info["notes"] = notes;
  double tp = 0, tk = 0, tf = 0, td = 0, ta = 0, ts = 0, tm = 0, tb = 0;
  for (const auto& w : clips)
    tp += w.t_parse, tk += w.t_fk, tf += w.t_fgd, td += w.t_fd, ta += w.t_audio, ts += w.t_sem, tm += w.t_field,
        tb += w.t_bc_audio;
  info["timings"] = {{"threads", at::get_num_threads()},
                     {"clip_pass_wall_s", timings.pass},
                     {"aggregate_wall_s", timings.aggregate},
                     {"bootstrap_wall_s", timings.bootstrap},
                     {"cpu_s", {{"bvh_parse", tp}, {"kinematics", tk}, {"fgd", tf}, {"fd", td}, {"beat", ta},
                                {"semantic", ts}, {"field", tm},
                                {"field_bc_audio", tb}}},
                     {"field_wall_s", tm}};
}

}  // namespace

// The pipeline: plan, one pass over the clips, per-clip beats and reports, set metrics,
// bootstrap intervals, figures, and a record of what was computed and how.
EvaluationReport evaluate(const EvaluateOptions& opt) {
  const auto t_start = clock_type::now();
  EvaluationReport rep;
  rep.name = report_name(opt);
  Plan plan = plan_evaluation(opt);
  Timings timings;
  timings.pass = run_clip_pass(plan);
  train_latents(plan);
  const double fps = common_frame_rate(plan);

  auto t = clock_type::now();
  score_motion_beats(plan, fps);
  if (plan.field_sets) field_beat_consistency(plan.fields);
  const Totals totals = clip_reports(plan, rep);
  rep.frames_total = totals.frames_gen + totals.frames_real;
  const SetMetrics metrics(plan, rep);
  aggregate_metrics(plan, metrics, totals, opt, rep);
  timings.aggregate = since(t);

  t = clock_type::now();
  bootstrap_intervals(plan, metrics, rep);
  timings.bootstrap = since(t);

  beat_figures(plan, fps, rep);
  describe_evaluation(plan, opt, fps, totals, timings, rep);
  for (const auto& note : rep.info["notes"]) spdlog::warn("evaluate: {}", note.get<std::string>());
  rep.seconds = since(t_start);
  rep.info["timings"]["total_wall_s"] = rep.seconds;
  return rep;
}

}  // namespace llanim::eval
