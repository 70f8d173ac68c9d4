// The motion cache of `llanim prepare` (see motion_cache.h): check every source first, then
// (re)compute what is stale, then write the normaliser and the index last.
#include "data/motion_cache.h"

#include <chrono>
#include <cmath>
#include <condition_variable>
#include <cstdio>
#include <deque>
#include <exception>
#include <map>
#include <mutex>
#include <set>
#include <thread>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "core/config/config.h"
#include "core/motion/bvh.h"
#include "core/motion/forward_kinematics.h"
#include "core/motion/pose.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/npy.h"

namespace llanim::data {

namespace {

using json = nlohmann::json;
constexpr const char* kFormat = "llanim-motion-cache";
constexpr int kVersion = 1;
constexpr const char* kNormalizerStem = "normalizer";
constexpr const char* kSkeletonFile = "skeleton.bvh";

Role parse_role(const std::string& s, const fs::path& index) {
  if (s == role_name(Role::MainAgent)) return Role::MainAgent;
  if (s == role_name(Role::Interlocutor)) return Role::Interlocutor;
  fail(index, "unknown role '" + s + "'");
}

// One speaker side of one clip, as prepare sees it.
struct PrepTrack {
  std::string split, prefix;
  Role role;
  data::Track src;
  std::string bvh_hash, tsv_hash;
  std::vector<Word> words;
  int64_t frames = 0;
  bool motion_stale = false, words_stale = false;
  std::string key() const { return split + "/" + prefix + "/" + role_name(role); }
};

// What the previous index says about a track.
struct OldTrack {
  std::string bvh_hash, tsv_hash;
  int64_t frames = 0;
};

std::string skeleton_difference(const motion::Skeleton& a, const motion::Skeleton& b) {
  if (a.num_joints() != b.num_joints())
    return std::to_string(b.num_joints()) + " joints instead of " + std::to_string(a.num_joints());
  for (int j = 0; j < a.num_joints(); ++j) {
    const auto &x = a.joints[j], &y = b.joints[j];
    const std::string at = "joint " + std::to_string(j) + " ";
    if (x.name != y.name) return at + "is '" + y.name + "' instead of '" + x.name + "'";
    if (x.parent != y.parent) return at + "'" + x.name + "' has another parent";
    if (x.end_site != y.end_site || x.channels != y.channels)
      return at + "'" + x.name + "' has other channels (" + std::to_string(y.channels.size()) + " vs " +
             std::to_string(x.channels.size()) + ")";
    for (int k = 0; k < 3; ++k)
      if (!(std::abs(x.offset[k] - y.offset[k]) <= 1e-6)) return at + "'" + x.name + "' has another OFFSET";
  }
  return "other channel layout";
}

std::string stem_of(const PrepTrack& t) { return MotionCache::track_stem(t.split, t.prefix, t.role); }

fs::path with_suffix(const fs::path& stem, const char* suffix) { return fs::path(stem.string() + suffix); }

json words_json(const PrepTrack& t) {
  json words = json::array();
  for (const auto& w : t.words) words.push_back(json::array({w.start, w.end, w.text}));
  return json{{"source", t.src.tsv.string()}, {"words", std::move(words)}};
}

json track_json(const PrepTrack& t) {
  json j = {{"split", t.split},
            {"prefix", t.prefix},
            {"role", role_name(t.role)},
            {"speaker_id", t.src.speaker_id},
            {"has_fingers", t.src.has_fingers},
            {"bvh", t.src.has_bvh() ? json(t.src.bvh.string()) : json(nullptr)},
            {"bvh_hash", t.src.has_bvh() ? json(t.bvh_hash) : json(nullptr)},
            {"wav", t.src.wav.string()},
            {"tsv", t.src.tsv.string()},
            {"tsv_hash", t.tsv_hash},
            {"frames", t.frames},
            {"words", t.words.size()}};
  return j;
}

struct IndexHeader {
  std::string data_root;
  double fps;
  std::string skeleton_hash;
  const motion::Skeleton* skeleton;
  json normalizer;
};

void write_index(const fs::path& cache, const IndexHeader& h, const std::vector<const PrepTrack*>& tracks,
                 bool complete) {
  json list = json::array();
  for (const PrepTrack* t : tracks) list.push_back(track_json(*t));
  const auto& sk = *h.skeleton;
  const json index = {
      {"format", kFormat},
      {"version", kVersion},
      {"complete", complete},
      {"data_root", h.data_root},
      {"fps", h.fps},
      {"skeleton",
       {{"file", kSkeletonFile},
        {"hash", h.skeleton_hash},
        {"joints", sk.num_joints()},
        {"rotation_joints", sk.rotation_joints().size()},
        {"channels", sk.num_channels},
        {"pose_dim", motion::PoseLayout::from(sk).dim()}}},
      {"normalizer", h.normalizer},
      {"tracks", std::move(list)}};
  fs_util::write_file_atomic(cache / "index.json", index.dump(1) + "\n");
}

json read_json(const fs::path& path) {
  try {
    return json::parse(fs_util::read_file(path));
  } catch (const json::exception& e) {
    fail(path, std::string("not valid JSON: ") + e.what());
  }
}

// The previous index, when there is a readable one of this format (anything else is rebuilt).
std::optional<json> read_old_index(const fs::path& cache) {
  const fs::path p = cache / "index.json";
  if (!fs::exists(p)) return std::nullopt;
  try {
    json j = read_json(p);
    if (j.value("format", "") == kFormat && j.value("version", 0) == kVersion) return j;
  } catch (const Error& e) {
    spdlog::warn("{} (rebuilding the cache)", e.what());
    return std::nullopt;
  }
  spdlog::warn("{}: not an index of this version (rebuilding the cache)", p.string());
  return std::nullopt;
}

// Writes the files of processed tracks on a background thread, so that the flush-to-disk waits
// of atomic writes overlap the parsing of the next track. A track counts as done once all its
// files are in place.
class BackgroundWriter {
 public:
  struct Job {
    const PrepTrack* track;
    std::vector<std::pair<fs::path, std::string>> files;  // path, bytes
  };
  explicit BackgroundWriter(size_t max_queued) : max_queued_(max_queued), thread_([this] { run(); }) {}
  ~BackgroundWriter() {
    {
      std::lock_guard<std::mutex> lock(mu_);
      closing_ = true;
    }
    cv_.notify_all();
    if (thread_.joinable()) thread_.join();
  }
  // Blocks while the queue is full; rethrows an error of an earlier write.
  void push(Job job) {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [&] { return queue_.size() < max_queued_ || error_; });
    if (error_) std::rethrow_exception(error_);
    queue_.push_back(std::move(job));
    cv_.notify_all();
  }
  // Waits until every queued job is written (or one failed); rethrows the first error.
  void drain() {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [&] { return (queue_.empty() && !busy_) || error_; });
    if (error_) std::rethrow_exception(error_);
  }
  // Like drain, but swallows errors and drops what is queued after one (the error path).
  void drain_quietly() {
    std::unique_lock<std::mutex> lock(mu_);
    cv_.wait(lock, [&] { return (queue_.empty() && !busy_) || error_; });
  }
  std::vector<const PrepTrack*> done() {
    std::lock_guard<std::mutex> lock(mu_);
    return done_;
  }

 private:
  void run() {
    std::unique_lock<std::mutex> lock(mu_);
    while (true) {
      cv_.wait(lock, [&] { return !queue_.empty() || closing_; });
      if (queue_.empty() || error_) return;
      Job job = std::move(queue_.front());
      queue_.pop_front();
      busy_ = true;
      lock.unlock();
      std::exception_ptr err;
      try {
        for (const auto& [path, bytes] : job.files) fs_util::write_file_atomic(path, bytes);
      } catch (...) {
        err = std::current_exception();
      }
      lock.lock();
      busy_ = false;
      if (err) error_ = err;
      else done_.push_back(job.track);
      cv_.notify_all();
      if (error_) return;
    }
  }

  const size_t max_queued_;
  std::mutex mu_;
  std::condition_variable cv_;
  std::deque<Job> queue_;
  std::vector<const PrepTrack*> done_;
  std::exception_ptr error_;
  bool busy_ = false, closing_ = false;
  std::thread thread_;  // last: starts after the members it uses
};

}  // namespace

std::string MotionCache::track_stem(const std::string& split, const std::string& prefix, Role role) {
  return split + "/" + prefix + "_" + role_name(role);
}

PrepareOptions PrepareOptions::from_config(const config::Config& cfg) {
  PrepareOptions o;
  if (!cfg.is_null("data.root")) o.data_root = cfg.get_string("data.root");
  if (!cfg.is_null("prepare.out")) o.cache_dir = cfg.get_string("prepare.out");
  o.normalizer = motion::Normalizer::parse_kind(cfg.get_string("motion.normalizer"));
  o.fps = cfg.get_double("data.fps");
  return o;
}

std::string PrepareReport::summary() const {
  char buf[256];
  const double rate = seconds > 0 ? static_cast<double>(frames_processed) / seconds : 0.0;
  std::snprintf(buf, sizeof buf, "processed %lld, skipped %lld tracks; %lld frames in %.2f s (%.0f frames/s); normaliser %s",
                static_cast<long long>(processed), static_cast<long long>(skipped),
                static_cast<long long>(frames_processed), seconds, rate, normalizer_fitted ? "fitted" : "kept");
  return buf;
}

PrepareReport prepare_cache(const PrepareOptions& options, const config::Config* cfg) {
  const auto t0 = std::chrono::steady_clock::now();
  if (options.data_root.empty()) throw Error("prepare: no corpus given (--data or data.root)");
  if (options.cache_dir.empty()) throw Error("prepare: no cache directory given (--out or prepare.out)");
  if (!(options.fps > 0)) throw Error("data.fps: must be positive");
  const fs::path root = fs::absolute(options.data_root).lexically_normal();
  const fs::path cache = fs::absolute(options.cache_dir).lexically_normal();
  // A new cache that fails is removed whole (nothing half-made is left); an existing one keeps an
  // index of what is consistent, marked incomplete, so the next prepare resumes.
  std::error_code ec;
  const bool fresh = !fs::exists(cache, ec) || fs::is_empty(cache, ec);

  // ---- 1. Check every source before writing anything. ----
  std::vector<PrepTrack> tracks;
  for (const auto& split : options.splits) {
    if (split != "trn" && !fs::is_directory(root / split)) {
      spdlog::info("prepare: no {} split under {}", split, root.string());
      continue;
    }
    for (const Clip& c : read_split(root, split)) {
      for (const Role role : {Role::MainAgent, Role::Interlocutor}) {
        PrepTrack t;
        t.split = split;
        t.prefix = c.prefix;
        t.role = role;
        t.src = c.track(role);
        t.words = read_transcript(t.src.tsv);
        t.tsv_hash = fs_util::hash_file(t.src.tsv);
        if (t.src.has_bvh()) t.bvh_hash = fs_util::hash_file(t.src.bvh);
        tracks.push_back(std::move(t));
      }
    }
  }
  const PrepTrack* first_bvh = nullptr;
  for (const auto& t : tracks)
    if (t.src.has_bvh()) {
      first_bvh = &t;
      break;
    }
  if (!first_bvh) fail(root / "trn", "no BVH files: nothing to cache");
  const motion::Skeleton skeleton = motion::read_bvh_skeleton(first_bvh->src.bvh);
  const std::string skeleton_text = motion::format_bvh_header(skeleton);
  const std::string skeleton_hash = fs_util::hash_bytes(skeleton_text);

  // Previous state: a track is up to date when its sources hash the same, its outputs exist and
  // the corpus skeleton is unchanged.
  const auto old_index = read_old_index(cache);
  std::map<std::string, OldTrack> old;
  json old_normalizer = json::object();
  if (old_index) {
    const bool same_skeleton = old_index->value(json::json_pointer("/skeleton/hash"), std::string()) == skeleton_hash;
    for (const auto& e : old_index->value("tracks", json::array())) {
      if (!e.is_object()) continue;
      const std::string key = e.value("split", "") + "/" + e.value("prefix", "") + "/" + e.value("role", "");
      OldTrack o;
      o.bvh_hash = same_skeleton && e.contains("bvh_hash") && e["bvh_hash"].is_string() ? e["bvh_hash"].get<std::string>() : "";
      o.tsv_hash = e.value("tsv_hash", "");
      o.frames = e.value("frames", int64_t{0});
      old[key] = o;
    }
    old_normalizer = old_index->value("normalizer", json::object());
    if (!old_normalizer.is_object()) old_normalizer = json::object();
  }
  int64_t stale = 0;
  for (auto& t : tracks) {
    const auto it = old.find(t.key());
    const fs::path stem = cache / stem_of(t);
    t.words_stale = it == old.end() || it->second.tsv_hash != t.tsv_hash || !fs::exists(with_suffix(stem, ".words.json"));
    if (t.src.has_bvh()) {
      t.motion_stale = it == old.end() || it->second.bvh_hash != t.bvh_hash || it->second.frames <= 0 ||
                       !fs::exists(with_suffix(stem, ".pose.npy")) ||
                       !fs::exists(with_suffix(stem, ".positions.npy"));
      if (!t.motion_stale) t.frames = it->second.frames;
    }
    if (t.motion_stale) {
      // Headers only here; the frames are parsed below.
      const auto sk = motion::read_bvh_skeleton(t.src.bvh);
      if (!sk.same_as(skeleton))
        fail(t.src.bvh, "skeleton differs from " + first_bvh->src.bvh.string() + ": " +
                            skeleton_difference(skeleton, sk) + " (a corpus must share one skeleton)");
    }
    if (t.motion_stale || t.words_stale) ++stale;
  }

  // The normaliser depends on the kind, the skeleton and the training BVHs.
  std::string fit_key_src = motion::Normalizer::kind_name(options.normalizer) + "|" + skeleton_hash;
  int64_t train_tracks = 0;
  for (const auto& t : tracks)
    if (t.split == "trn" && t.src.has_bvh()) {
      fit_key_src += "|" + t.key() + "=" + t.bvh_hash;
      ++train_tracks;
    }
  if (train_tracks == 0) fail(root / "trn", "no training BVH files to fit the normaliser on");
  const std::string fit_key = fs_util::hash_bytes(fit_key_src);
  const fs::path norm_stem = cache / kNormalizerStem;
  const bool refit = old_normalizer.value("fit_key", "") != fit_key ||
                     !fs::exists(with_suffix(norm_stem, ".json")) ||
                     !fs::exists(with_suffix(norm_stem, ".center.npy")) ||
                     !fs::exists(with_suffix(norm_stem, ".scale.npy"));

  // ---- 2. Compute what is stale. ----
  IndexHeader header{root.string(), options.fps, skeleton_hash, &skeleton, old_normalizer};
  std::vector<const PrepTrack*> consistent;  // tracks whose cache files match their sources
  for (const auto& t : tracks)
    if (!t.motion_stale && !t.words_stale) consistent.push_back(&t);
  // A run interrupted from here on leaves an index that lists only what is consistent.
  if (stale > 0 && old_index) write_index(cache, header, consistent, false);

  PrepareReport report;
  std::optional<motion::Normalizer::Accumulator> acc;
  if (refit) acc.emplace(options.normalizer, motion::PoseLayout::from(skeleton).dim());
  BackgroundWriter writer(2);
  try {
    for (auto& t : tracks) {
      if (!t.motion_stale && !t.words_stale) {
        ++report.skipped;
        if (acc && t.split == "trn" && t.src.has_bvh()) acc->add(npy::load(cache / (stem_of(t) + ".pose.npy")));
        continue;
      }
      const fs::path stem = cache / stem_of(t);
      BackgroundWriter::Job job{&t, {}};
      if (t.words_stale) job.files.emplace_back(with_suffix(stem, ".words.json"), words_json(t).dump() + "\n");
      if (t.motion_stale) {
        const motion::BvhMotion m = motion::read_bvh(t.src.bvh);
        if (!m.skeleton.same_as(skeleton))
          fail(t.src.bvh, "skeleton differs from " + first_bvh->src.bvh.string() + ": " +
                              skeleton_difference(skeleton, m.skeleton));
        if (std::abs(m.frame_time * options.fps - 1.0) > 1e-4)
          fail(t.src.bvh, "Frame Time " + std::to_string(m.frame_time) + " s does not match data.fps " +
                              std::to_string(options.fps));
        if (m.num_frames == 0) fail(t.src.bvh, "no frames");
        const torch::Tensor pose = motion::bvh_to_pose(m);                                    // (F, D) float32
        const torch::Tensor positions = motion::world_positions(m).to(torch::kFloat32);  // (F, J, 3)
        if (acc && t.split == "trn") acc->add(pose);
        job.files.emplace_back(with_suffix(stem, ".pose.npy"), npy::serialize(pose));
        job.files.emplace_back(with_suffix(stem, ".positions.npy"), npy::serialize(positions));
        t.frames = m.num_frames;
        report.frames_processed += m.num_frames;
      } else if (acc && t.split == "trn" && t.src.has_bvh()) {
        acc->add(npy::load(with_suffix(stem, ".pose.npy")));
      }
      writer.push(std::move(job));
      ++report.processed;
    }
    writer.drain();
  } catch (...) {
    writer.drain_quietly();
    if (fresh) {
      std::error_code rm;
      fs::remove_all(cache, rm);
      throw;
    }
    // Keep what was done: the next run resumes from an index that matches the files.
    try {
      if (stale > 0) {
        for (const PrepTrack* t : writer.done()) consistent.push_back(t);
        write_index(cache, header, consistent, false);
      }
    } catch (const std::exception& e) {
      spdlog::warn("could not write the partial index: {}", e.what());
    }
    throw;
  }

  // ---- 3. Normaliser, skeleton, config, and the index last. ----
  if (acc) {
    const motion::Normalizer n = acc->finish();
    n.save(norm_stem);
    report.normalizer_fitted = true;
    header.normalizer = {{"kind", motion::Normalizer::kind_name(options.normalizer)},
                         {"stem", kNormalizerStem},
                         {"fit_key", fit_key},
                         {"fitted_on", "trn, both roles"},
                         {"tracks", train_tracks}};
  }
  const fs::path sk_path = cache / kSkeletonFile;
  if (!fs::exists(sk_path) || fs_util::hash_file(sk_path) != skeleton_hash)
    fs_util::write_file_atomic(sk_path, skeleton_text);
  if (cfg) cfg->save(cache / "config.yaml");
  std::vector<const PrepTrack*> all;
  for (const auto& t : tracks) all.push_back(&t);
  write_index(cache, header, all, true);

  // Outputs of tracks no longer in the corpus.
  std::set<std::string> live;
  for (const auto& t : tracks) live.insert(t.key());
  for (const auto& [key, o] : old) {
    if (live.count(key)) continue;
    const auto a = key.find('/'), b = key.rfind('/');
    const std::string role = key.substr(b + 1);
    if (role != role_name(Role::MainAgent) && role != role_name(Role::Interlocutor)) continue;
    const fs::path stem = cache / (key.substr(0, a) + "/" + key.substr(a + 1, b - a - 1) + "_" + role);
    std::error_code ec;
    for (const char* s : {".pose.npy", ".positions.npy", ".words.json"}) fs::remove(with_suffix(stem, s), ec);
  }

  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

// ---- Read side ----

MotionCache MotionCache::open(const fs::path& dir) {
  const fs::path ipath = dir / "index.json";
  if (!fs::exists(ipath)) fail(dir, "no motion cache here (index.json missing): run `llanim prepare`");
  const json j = read_json(ipath);
  if (j.value("format", "") != kFormat || j.value("version", 0) != kVersion)
    fail(ipath, std::string("not a motion cache index of version ") + std::to_string(kVersion));
  if (!j.value("complete", false))
    fail(ipath, "the cache is incomplete (an earlier prepare stopped): run `llanim prepare` again");
  MotionCache c;
  c.dir_ = dir;
  try {
    c.fps_ = j.at("fps").get<double>();
    for (const auto& e : j.at("tracks")) {
      Entry x;
      x.split = e.at("split").get<std::string>();
      x.prefix = e.at("prefix").get<std::string>();
      for (const std::string* name : {&x.split, &x.prefix})
        if (const std::string why = clip_name_problem(*name); !why.empty())
          fail(ipath, "track name '" + *name + "' " + why);
      x.role = parse_role(e.at("role").get<std::string>(), ipath);
      x.speaker_id = e.at("speaker_id").get<int64_t>();
      x.has_fingers = e.at("has_fingers").get<bool>();
      if (e.at("bvh").is_string()) x.bvh = e.at("bvh").get<std::string>();
      x.wav = e.at("wav").get<std::string>();
      x.tsv = e.at("tsv").get<std::string>();
      x.frames = e.at("frames").get<int64_t>();
      c.entries_.push_back(std::move(x));
    }
  } catch (const json::exception& e) {
    fail(ipath, std::string("malformed index: ") + e.what());
  }
  c.skeleton_ = motion::read_bvh_skeleton(dir / kSkeletonFile);
  c.normalizer_ = motion::Normalizer::load(dir / kNormalizerStem);
  return c;
}

const MotionCache::Entry* MotionCache::find(const std::string& split, const std::string& prefix, Role role) const {
  for (const auto& e : entries_)
    if (e.split == split && e.prefix == prefix && e.role == role) return &e;
  return nullptr;
}

const MotionCache::Entry& MotionCache::require(const std::string& split, const std::string& prefix, Role role) const {
  if (const Entry* e = find(split, prefix, role)) return *e;
  fail(dir_ / "index.json", "no track " + track_stem(split, prefix, role));
}

torch::Tensor MotionCache::pose(const Entry& e) const {
  if (!e.has_motion()) fail(dir_, track_stem(e.split, e.prefix, e.role) + " has no motion (no BVH)");
  return npy::load(dir_ / (track_stem(e.split, e.prefix, e.role) + ".pose.npy"));
}

torch::Tensor MotionCache::positions(const Entry& e) const {
  if (!e.has_motion()) fail(dir_, track_stem(e.split, e.prefix, e.role) + " has no motion (no BVH)");
  return npy::load(dir_ / (track_stem(e.split, e.prefix, e.role) + ".positions.npy"));
}

std::vector<Word> MotionCache::words(const Entry& e) const {
  const fs::path p = dir_ / (track_stem(e.split, e.prefix, e.role) + ".words.json");
  const json j = read_json(p);
  std::vector<Word> out;
  try {
    for (const auto& w : j.at("words")) out.push_back({w.at(0).get<double>(), w.at(1).get<double>(), w.at(2).get<std::string>()});
  } catch (const json::exception& ex) {
    fail(p, std::string("malformed word table: ") + ex.what());
  }
  return out;
}

}  // namespace llanim::data
