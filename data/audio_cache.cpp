// `llanim embed-audio`: per-track audio features at the motion frame rate, cached by content
// hashes (see audio_cache.h). Check everything, then encode what is stale on worker threads,
// writing each track's .npy atomically and the index as tracks finish.
#include "data/audio_cache.h"
#include "data/cache_index.h"
#include "data/feature_stats.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <mutex>
#include <optional>
#include <set>
#include <unistd.h>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "core/audio/frames.h"
#include "core/audio/torchscript_encoder.h"
#include "core/config/config.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/json_file.h"
#include "core/util/npy.h"
#include "core/util/thread_pool.h"

namespace llanim::data {

namespace {

using json = nlohmann::json;
using Clock = std::chrono::steady_clock;
constexpr const char* kFormat = "llanim-audio-cache";
constexpr int kVersion = 1;
constexpr const char* kIndexFile = "audio_index.json";

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t\r\n");
  if (a == std::string::npos) return "";
  const auto b = s.find_last_not_of(" \t\r\n");
  return s.substr(a, b - a + 1);
}

std::string number_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

std::string seconds_text(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f s", s);
  return buf;
}

// One speaker side of one clip.
struct AudioTrack {
  std::string split, prefix;
  Role role = Role::MainAgent;
  Track src;
  audio::AudioInfo info;
  int64_t audio_frames = 0;  // from the WAV duration
  int64_t frames = 0;        // N: the motion's when there is a BVH, else audio_frames
  fs::path source;           // pase-npy: the .npy file
  std::string wav_hash, source_hash;
  bool stale = true;
  bool done = false;         // output consistent with the index entry
  std::string key() const { return track_key(split, prefix, role_name(role)); }
  std::string file() const { return AudioFeatureCache::track_file(split, prefix, role); }
  std::string reference() const {
    return src.has_bvh() ? "the motion (" + src.bvh.string() + ")"
                         : "the audio (" + src.wav.string() + ", " + seconds_text(info.seconds()) + ")";
  }
};

json track_json(const AudioTrack& t) {
  return {{"split", t.split},
          {"prefix", t.prefix},
          {"role", role_name(t.role)},
          {"wav", t.src.wav.string()},
          {"wav_hash", t.wav_hash},
          {"source", t.source.empty() ? json(nullptr) : json(t.source.string())},
          {"source_hash", t.source_hash.empty() ? json(nullptr) : json(t.source_hash)},
          {"frames", t.frames},
          {"frames_from", t.src.has_bvh() ? "bvh" : "wav"},
          {"audio_frames", t.audio_frames},
          {"file", t.file()}};
}

struct IndexHeader {
  std::string data_root, encoder_text, encoder_hash;
  json settings;
  double fps = 30.0;
  int64_t dim = 0;
};

void write_index(const fs::path& cache, const IndexHeader& h, const std::vector<AudioTrack>& tracks, bool complete) {
  json list = json::array();
  for (const auto& t : tracks)
    if (t.done) list.push_back(track_json(t));
  const json index = {{"format", kFormat},
                      {"version", kVersion},
                      {"complete", complete},
                      {"data_root", h.data_root},
                      {"fps", h.fps},
                      {"frame_rule", "frames = the BVH's frame count when the track has motion, else "
                                     "round(WAV seconds * fps); frame t starts at sample floor(t * 16000 / fps)"},
                      {"encoder", {{"id", h.encoder_text}, {"hash", h.encoder_hash}, {"dim", h.dim}, {"settings", h.settings}}},
                      {"tracks", std::move(list)}};
  fs_util::write_file_atomic(cache / kIndexFile, index.dump(1) + "\n");
}

// The previous index when readable, of this format and with an encoder record (else rebuilt).
std::optional<json> read_old_index(const fs::path& cache) {
  auto j = read_previous_index(cache / kIndexFile, kFormat, kVersion, "the audio cache");
  if (j && !(j->contains("encoder") && (*j)["encoder"].is_object())) {
    spdlog::warn("{}: no encoder record (rebuilding the audio cache)", (cache / kIndexFile).string());
    return std::nullopt;
  }
  return j;
}

// The PASE+ file of a track: DIR/<split>/<stem>.npy, else DIR/<stem>.npy.
fs::path find_pase_file(const fs::path& dir, const AudioTrack& t) {
  const std::string stem = t.prefix + "_" + role_name(t.role) + ".npy";
  const fs::path a = dir / t.split / stem, b = dir / stem;
  if (fs::is_regular_file(a)) return a;
  if (fs::is_regular_file(b)) return b;
  fail(a, "missing PASE+ features for " + t.src.wav.string() + " (also looked for " + b.string() +
              "; see scripts/extract_pase_plus.py)");
}

// Progress on stderr: one rewritten line on a terminal, a line every few seconds otherwise.
class Progress {
 public:
  Progress(bool enabled, int64_t total) : enabled_(enabled), total_(total), start_(Clock::now()), last_(start_) {
    tty_ = ::isatty(2) != 0;
  }
  void update(int64_t done, double audio_seconds, bool final) {
    if (!enabled_ || total_ == 0) return;
    const auto now = Clock::now();
    const double since = std::chrono::duration<double>(now - last_).count();
    if (!final && since < (tty_ ? 0.2 : 5.0)) return;
    last_ = now;
    const double wall = std::chrono::duration<double>(now - start_).count();
    const double speed = wall > 0 ? audio_seconds / wall : 0.0;
    const double eta = done > 0 && done < total_ ? wall * static_cast<double>(total_ - done) / done : 0.0;
    std::fprintf(stderr, "%sembed-audio: %lld/%lld tracks, %.1f s of audio, %.0fx real time, ETA %.0f s%s",
                 tty_ ? "\r" : "", static_cast<long long>(done), static_cast<long long>(total_), audio_seconds, speed,
                 eta, tty_ && !final ? "   " : "\n");
    std::fflush(stderr);
  }

 private:
  bool enabled_, tty_ = false;
  int64_t total_;
  Clock::time_point start_, last_;
};

}  // namespace

// ---- Encoder spec and options ----

AudioEncoderSpec AudioEncoderSpec::parse(const std::string& text) {
  AudioEncoderSpec s;
  const auto with_path = [&](const std::string& prefix, Kind kind) {
    s.kind = kind;
    s.path = text.substr(prefix.size());
    if (s.path.empty()) fail_config("audio.encoder", "'" + text + "' needs a path after '" + prefix + "'");
    return s;
  };
  if (text == "builtin") return s;
  if (text.rfind("pase-npy:", 0) == 0) return with_path("pase-npy:", Kind::PaseNpy);
  if (text.rfind("torchscript:", 0) == 0) return with_path("torchscript:", Kind::TorchScript);
  fail_config("audio.encoder", "unknown encoder '" + text + "' (builtin, pase-npy:DIR or torchscript:PATH)");
}

std::string AudioEncoderSpec::text() const {
  switch (kind) {
    case Kind::Builtin: return "builtin";
    case Kind::PaseNpy: return "pase-npy:" + path.string();
    case Kind::TorchScript: return "torchscript:" + path.string();
  }
  return "?";
}

EmbedAudioOptions EmbedAudioOptions::from_config(const config::Config& cfg) {
  EmbedAudioOptions o;
  if (!cfg.is_null("data.root")) o.data_root = cfg.get_string("data.root");
  if (!cfg.is_null("prepare.out")) o.cache_dir = cfg.get_string("prepare.out");
  o.encoder = AudioEncoderSpec::parse(cfg.get_string("audio.encoder"));
  o.builtin = audio::BuiltinOptions::from_config(cfg);
  o.resample_quality = audio::parse_resample_quality(cfg.get_string("audio.resample_quality"));
  o.frame_tolerance = cfg.get_int("audio.frame_tolerance");
  if (o.frame_tolerance < 0) fail_config("audio.frame_tolerance", "must be >= 0");
  o.torchscript_stack = cfg.get_int("audio.torchscript.stack");
  if (o.torchscript_stack < 1) fail_config("audio.torchscript.stack", "must be >= 1");
  o.fps = cfg.get_double("data.fps");
  return o;
}

std::string audio_encoder_hash(const EmbedAudioOptions& options) {
  const std::string common = "|fps=" + std::to_string(options.fps);
  const std::string resample = std::string("|resample=") + audio::resample_quality_name(options.resample_quality);
  switch (options.encoder.kind) {
    case AudioEncoderSpec::Kind::Builtin:
      return fs_util::hash_bytes(options.builtin.key() + common + resample);
    case AudioEncoderSpec::Kind::TorchScript:
      return fs_util::hash_bytes("torchscript-v1|" + fs_util::hash_file(options.encoder.path) + "|stack=" +
                                 std::to_string(options.torchscript_stack) + common + resample);
    case AudioEncoderSpec::Kind::PaseNpy:
      return fs_util::hash_bytes("pase-npy-v1" + common);
  }
  return "";
}

std::string EmbedAudioReport::summary() const {
  char buf[320];
  const double speed = seconds > 0 ? audio_seconds / seconds : 0.0;
  std::snprintf(buf, sizeof buf,
                "processed %lld, skipped %lld tracks; %.1f s of audio in %.2f s (%.0fx real time); encoder %s, dim %lld",
                static_cast<long long>(processed), static_cast<long long>(skipped), audio_seconds, seconds, speed,
                encoder.c_str(), static_cast<long long>(dim));
  return buf;
}

int64_t bvh_frame_count(const fs::path& path) {
  std::ifstream in(path);
  if (!in) fail(path, "cannot open BVH file");
  std::string line;
  bool motion = false;
  long lineno = 0;
  while (std::getline(in, line)) {
    ++lineno;
    const std::string s = trim(line);
    if (!motion) {
      motion = s == "MOTION";
      continue;
    }
    if (s.empty()) continue;
    if (s.rfind("Frames:", 0) != 0) fail_at(path, lineno, "expected 'Frames: N' after MOTION");
    const std::string v = trim(s.substr(7));
    char* end = nullptr;
    const long long n = std::strtoll(v.c_str(), &end, 10);
    if (v.empty() || *end != '\0' || n < 0) fail_at(path, lineno, "bad frame count '" + v + "'");
    return n;
  }
  fail(path, motion ? "no 'Frames:' line after MOTION" : "no MOTION section");
}

// ---- embed-audio ----

namespace {

// ---- The phases of embed_audio, in the order it takes them ----

// Both roles of every clip of the splits that exist.
std::vector<AudioTrack> list_tracks(const fs::path& root, const std::vector<std::string>& splits) {
  std::vector<AudioTrack> tracks;
  for (const auto& split : splits) {
    if (!fs::is_directory(root / split)) {
      spdlog::info("embed-audio: no {} split under {}", split, root.string());
      continue;
    }
    for (const Clip& c : read_split(root, split))
      for (const Role role : {Role::MainAgent, Role::Interlocutor}) {
        AudioTrack t;
        t.split = split;
        t.prefix = c.prefix;
        t.role = role;
        t.src = c.track(role);
        tracks.push_back(std::move(t));
      }
  }
  if (tracks.empty()) fail(root, "no trn, val or tst split with clips: nothing to embed");
  return tracks;
}

// The encoder of a run and what the index records about it (built first: a bad module or setting
// fails before any hashing).
struct Encoder {
  AudioEncoderSpec spec;   // paths absolute
  std::optional<audio::BuiltinEncoder> builtin;
  std::optional<audio::TorchScriptEncoder> script;
};

Encoder make_encoder(const EmbedAudioOptions& options, IndexHeader& header) {
  Encoder enc;
  enc.spec = options.encoder;
  AudioEncoderSpec& spec = enc.spec;
  if (spec.kind != AudioEncoderSpec::Kind::Builtin) spec.path = fs::absolute(spec.path).lexically_normal();
  if (spec.kind == AudioEncoderSpec::Kind::PaseNpy && !fs::is_directory(spec.path))
    fail(spec.path, "no such directory of PASE+ .npy files");
  header.encoder_text = spec.text();
  header.encoder_hash = audio_encoder_hash(options);
  switch (spec.kind) {
    case AudioEncoderSpec::Kind::Builtin:
      enc.builtin.emplace(options.builtin, options.fps);
      header.dim = enc.builtin->dim();
      header.settings = {{"key", options.builtin.key()}, {"resample_quality", audio::resample_quality_name(options.resample_quality)}};
      break;
    case AudioEncoderSpec::Kind::TorchScript:
      enc.script.emplace(spec.path, options.torchscript_stack, options.fps);
      header.dim = enc.script->dim();
      header.settings = {{"module", spec.path.string()},
                         {"stack", options.torchscript_stack},
                         {"module_dim", enc.script->module_dim()},
                         {"module_frames_per_second", enc.script->module_fps()},
                         {"resample_quality", audio::resample_quality_name(options.resample_quality)}};
      break;
    case AudioEncoderSpec::Kind::PaseNpy:
      header.dim = 0;  // from the files
      header.settings = {{"directory", spec.path.string()}, {"frame_tolerance", options.frame_tolerance}};
      break;
  }
  return enc;
}

// Every WAV header and duration against its motion, every PASE+ file; content hashes.
void check_inputs(std::vector<AudioTrack>& tracks, const AudioEncoderSpec& spec, const EmbedAudioOptions& options,
                  int threads) {
  run_indexed(tracks.size(), threads, [&](size_t i) {
    AudioTrack& t = tracks[i];
    t.info = audio::read_audio_info(t.src.wav);
    t.audio_frames = audio::frames_for_duration(t.info.frames, t.info.sample_rate, options.fps);
    if (t.src.has_bvh()) {
      t.frames = bvh_frame_count(t.src.bvh);
      if (std::llabs(t.audio_frames - t.frames) > options.frame_tolerance)
        fail(t.src.wav, "lasts " + seconds_text(t.info.seconds()) + " = " + std::to_string(t.audio_frames) +
                            " frames at " + number_text(options.fps) + " fps, but the motion " + t.src.bvh.string() +
                            " has " + std::to_string(t.frames) + " frames (they may differ by at most "
                            "audio.frame_tolerance = " + std::to_string(options.frame_tolerance) + ")");
    } else {
      t.frames = t.audio_frames;
    }
    if (t.frames < 1) fail(t.src.wav, "too short: no motion frame at " + number_text(options.fps) + " fps");
    if (spec.kind == AudioEncoderSpec::Kind::PaseNpy) {
      t.source = find_pase_file(spec.path, t);
      t.source_hash = fs_util::hash_file(t.source);
    }
    t.wav_hash = fs_util::hash_file(t.src.wav);
  });
}

// Marks each track stale unless the previous index (of the same encoder) lists it with the same
// sources and frame count and its file exists. Returns the number of stale tracks.
int64_t mark_stale(std::vector<AudioTrack>& tracks, const std::optional<json>& old_index, IndexHeader& header,
                   const AudioEncoderSpec& spec, const fs::path& cache) {
  std::map<std::string, json> old;
  if (old_index && old_index->at("encoder").value("hash", "") == header.encoder_hash)
    for (const auto& e : old_index->value("tracks", json::array()))
      if (e.is_object()) old[track_key(e.value("split", ""), e.value("prefix", ""), e.value("role", ""))] = e;
  const auto str = [](const json& e, const char* k) {
    return e.contains(k) && e[k].is_string() ? e[k].get<std::string>() : std::string();
  };
  int64_t stale = 0;
  for (auto& t : tracks) {
    const auto it = old.find(t.key());
    t.stale = it == old.end() || str(it->second, "wav_hash") != t.wav_hash ||
              str(it->second, "source_hash") != t.source_hash || it->second.value("frames", int64_t{-1}) != t.frames ||
              !fs::exists(cache / t.file());
    t.done = !t.stale;
    if (t.stale) ++stale;
  }
  if (spec.kind == AudioEncoderSpec::Kind::PaseNpy && stale < static_cast<int64_t>(tracks.size()))
    header.dim = old_index->at("encoder").value("dim", int64_t{0});
  return stale;
}

// Encodes the stale tracks (in parallel with the built-in encoder and imported files, one at a
// time through a TorchScript module), rewriting the incomplete index at most once a second.
struct EncodeTotals {
  int64_t finished = 0;
  double audio_seconds = 0.0;
};

EncodeTotals encode_stale(std::vector<AudioTrack>& tracks, const Encoder& enc, IndexHeader& header,
                          const EmbedAudioOptions& options, const fs::path& cache, int threads) {
  std::vector<size_t> todo;
  for (size_t i = 0; i < tracks.size(); ++i)
    if (tracks[i].stale) todo.push_back(i);
  std::mutex mu;
  Progress progress(options.progress, static_cast<int64_t>(todo.size()));
  auto last_index = Clock::now();
  EncodeTotals totals;
  const bool imported = enc.spec.kind == AudioEncoderSpec::Kind::PaseNpy;
  run_indexed(todo.size(), enc.script ? 1 : threads, [&](size_t k) {
    AudioTrack& t = tracks[todo[k]];
    torch::Tensor feats;  // (N, D) float32
    if (imported) {
      torch::Tensor raw = npy::load(t.source);
      if (!raw.is_floating_point()) fail(t.source, "expected floating-point features");
      if (raw.dim() != 2) fail(t.source, "expected a 2-D array (frames, 768), got " + std::to_string(raw.dim()) + "-D");
      if (raw.size(1) == 0) fail(t.source, "0 features per frame (expected (frames, D) with D > 0, 768 for PASE+)");
      feats = audio::fit_frame_count(raw.to(torch::kFloat32), t.frames, options.frame_tolerance, t.source, t.reference());
      std::lock_guard<std::mutex> lock(mu);
      if (header.dim == 0) header.dim = feats.size(1);
      if (feats.size(1) != header.dim)
        fail(t.source, std::to_string(feats.size(1)) + " features per frame, other clips have " + std::to_string(header.dim));
    } else {
      const audio::Audio a = audio::read_audio_16k(t.src.wav, options.resample_quality);
      feats = enc.builtin ? enc.builtin->encode_tensor(a.samples, t.frames)
                          : enc.script->encode(a.samples, t.frames, t.src.wav.string());
    }
    const torch::Tensor half = feats.contiguous().to(torch::kFloat16);
    if (!torch::isfinite(half).all().item<bool>())
      fail(imported ? t.source : t.src.wav, "features are NaN/Inf or beyond the float16 range (|x| > 65504)");
    npy::save(cache / t.file(), half);
    std::lock_guard<std::mutex> lock(mu);
    t.done = true;
    ++totals.finished;
    totals.audio_seconds += t.info.seconds();
    const bool last = totals.finished == static_cast<int64_t>(todo.size());
    if (!last && std::chrono::duration<double>(Clock::now() - last_index).count() >= 1.0) {
      write_index(cache, header, tracks, false);
      last_index = Clock::now();
    }
    progress.update(totals.finished, totals.audio_seconds, last);
  });
  return totals;
}

}  // namespace

EmbedAudioReport embed_audio(const EmbedAudioOptions& options) {
  const auto t0 = Clock::now();
  if (options.data_root.empty()) throw Error("embed-audio: no corpus given (--data or data.root)");
  if (options.cache_dir.empty()) throw Error("embed-audio: no cache directory given (--out or prepare.out)");
  if (!(options.fps > 0)) fail_config("data.fps", "must be positive");
  if (options.frame_tolerance < 0) fail_config("audio.frame_tolerance", "must be >= 0");
  const fs::path root = fs::absolute(options.data_root).lexically_normal();
  const fs::path cache = fs::absolute(options.cache_dir).lexically_normal();
  const int threads = std::max(1, options.threads);

  // 1. Check every input before writing anything.
  std::vector<AudioTrack> tracks = list_tracks(root, options.splits);
  IndexHeader header;
  header.data_root = root.string();
  header.fps = options.fps;
  const Encoder enc = make_encoder(options, header);
  check_inputs(tracks, enc.spec, options, threads);

  // 2. What is up to date.
  const auto old_index = read_old_index(cache);
  const int64_t stale = mark_stale(tracks, old_index, header, enc.spec, cache);
  EmbedAudioReport report;
  report.encoder = header.encoder_text;
  report.skipped = static_cast<int64_t>(tracks.size()) - stale;
  // A new audio cache that fails on a bad input is removed (its files, and the directory when
  // this run made it); one whose output could not be written (WriteError: disk full, a file-size
  // limit), and an existing one, keep an index of what is consistent, so the next run resumes.
  std::error_code ec;
  const bool fresh = !old_index, dir_existed = fs::exists(cache, ec);
  fs::create_directories(cache);
  // From here on an interrupted run leaves an index that lists only consistent tracks.
  if (stale > 0) write_index(cache, header, tracks, false);

  // 3. Encode what is stale.
  EncodeTotals totals;
  try {
    totals = encode_stale(tracks, enc, header, options, cache, threads);
  } catch (const std::exception& e) {
    const bool write_failed = dynamic_cast<const WriteError*>(&e) != nullptr;
    if (fresh && !write_failed) {
      std::error_code rm;
      for (const auto& t : tracks)
        if (t.done) fs::remove(cache / t.file(), rm);
      fs::remove(cache / kIndexFile, rm);
      if (!dir_existed) fs::remove_all(cache, rm);
      throw;
    }
    try {
      write_index(cache, header, tracks, false);  // what finished stays usable on the next run
    } catch (...) {
    }
    if (!write_failed) throw;
    int64_t done = 0;
    for (const auto& t : tracks) done += t.done ? 1 : 0;
    throw WriteError(std::string(e.what()) + "; " + std::to_string(done) + " of " + std::to_string(tracks.size()) +
                     " track(s) are done in " + cache.string() + ": run `llanim embed-audio` again to resume");
  }

  // 4. The complete index; outputs of tracks no longer in the corpus go.
  write_index(cache, header, tracks, true);
  std::set<std::string> live;
  for (const auto& t : tracks) live.insert(t.key());
  if (old_index) remove_dropped_tracks(cache, index_track_keys(*old_index), live, {".audio.npy"});

  // 5. Standardisation statistics of the trn split (data/feature_stats.h).
  write_audio_stats(AudioFeatureCache::open(cache));

  report.processed = totals.finished;
  report.audio_seconds = totals.audio_seconds;
  report.dim = header.dim;
  report.seconds = std::chrono::duration<double>(Clock::now() - t0).count();
  return report;
}

// ---- Read side ----

std::string AudioFeatureCache::track_file(const std::string& split, const std::string& prefix, Role role) {
  return split + "/" + prefix + "_" + role_name(role) + ".audio.npy";
}

AudioFeatureCache AudioFeatureCache::open(const fs::path& dir) {
  const fs::path ipath = dir / kIndexFile;
  const json j = read_complete_index(dir, {kIndexFile, "audio feature cache", "embed-audio", kFormat, kVersion});
  AudioFeatureCache c;
  c.dir_ = dir;
  try {
    c.fps_ = j.at("fps").get<double>();
    c.dim_ = j.at("encoder").at("dim").get<int64_t>();
    c.encoder_ = j.at("encoder").at("id").get<std::string>();
    c.encoder_hash_ = j.at("encoder").value("hash", "");
    c.encoder_settings_ = j.at("encoder").value("settings", json::object()).dump();
    for (const auto& e : j.at("tracks")) {
      Entry x;
      TrackId id = read_track_id(e, ipath);
      x.split = std::move(id.split);
      x.prefix = std::move(id.prefix);
      x.role = id.role;
      x.frames = e.at("frames").get<int64_t>();
      x.wav = e.at("wav").get<std::string>();
      x.file = track_file(x.split, x.prefix, x.role);
      c.by_key_[x.split + "/" + x.prefix + "/" + role_name(x.role)] = c.entries_.size();
      c.entries_.push_back(std::move(x));
    }
  } catch (const json::exception& e) {
    fail(ipath, "malformed audio index: " + json_error_text(e));
  }
  return c;
}

const AudioFeatureCache::Entry* AudioFeatureCache::find(const std::string& split, const std::string& prefix,
                                                        Role role) const {
  const auto it = by_key_.find(split + "/" + prefix + "/" + role_name(role));
  return it == by_key_.end() ? nullptr : &entries_[it->second];
}

bool AudioFeatureCache::has(const std::string& split, const std::string& prefix, Role role) const {
  return find(split, prefix, role) != nullptr;
}

torch::Tensor AudioFeatureCache::features(const std::string& split, const std::string& prefix, Role role) const {
  const Entry* e = find(split, prefix, role);
  if (!e) fail(dir_ / kIndexFile, "no audio features for " + split + "/" + prefix + "_" + role_name(role));
  const fs::path p = dir_ / e->file;
  const torch::Tensor t = npy::load(p);
  if (t.dim() != 2 || t.size(0) != e->frames || t.size(1) != dim_)
    fail(p, "expected (" + std::to_string(e->frames) + ", " + std::to_string(dim_) + ") features, got " +
                std::to_string(t.dim()) + "-D " + (t.dim() >= 1 ? std::to_string(t.size(0)) : std::string("")) +
                " rows");
  return t.to(torch::kFloat32);
}

RowSource AudioFeatureCache::feature_rows(const std::string& split, const std::string& prefix, Role role) const {
  const Entry* e = find(split, prefix, role);
  if (!e) fail(dir_ / kIndexFile, "no audio features for " + split + "/" + prefix + "_" + role_name(role));
  const fs::path p = dir_ / e->file;
  RowSource r = RowSource::npy_file(p);
  if (r.rows() != e->frames || r.cols() != dim_)
    fail(p, "expected (" + std::to_string(e->frames) + ", " + std::to_string(dim_) + ") features, got (" +
                std::to_string(r.rows()) + ", " + std::to_string(r.cols()) + ")");
  return r;
}

}  // namespace llanim::data
