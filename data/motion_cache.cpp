// The motion cache of `llanim prepare` (see motion_cache.h): check every source first, then
// (re)compute what is stale, then write the normaliser and the index last.
#include "data/motion_cache.h"
#include "data/cache_index.h"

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
#include "core/util/json_file.h"
#include "core/util/npy.h"

namespace llanim::data {

namespace {

using json = nlohmann::json;
constexpr const char* kFormat = "llanim-motion-cache";
constexpr int kVersion = 1;
constexpr const char* kNormalizerStem = "normalizer";
constexpr const char* kSkeletonFile = "skeleton.bvh";

// One speaker side of one clip, as prepare sees it.
struct PrepTrack {
  std::string split, prefix;
  Role role;
  data::Track src;
  std::string bvh_hash, tsv_hash;
  std::vector<Word> words;
  int64_t frames = 0;
  bool motion_stale = false, words_stale = false;
  std::string key() const { return track_key(split, prefix, role_name(role)); }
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
  o.normalizer = motion::Normalizer::parse_kind(cfg.get_string("motion.normalizer"), "motion.normalizer");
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

namespace {

// ---- The phases of prepare_cache, in the order it takes them ----

// Both roles of every clip of the splits that exist (trn must), with their words and hashes.
std::vector<PrepTrack> list_tracks(const fs::path& root, const std::vector<std::string>& splits) {
  std::vector<PrepTrack> tracks;
  for (const auto& split : splits) {
    if (split != kTrainSplit && !fs::is_directory(root / split)) {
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
  return tracks;
}

// The skeleton every BVH of the corpus must share: the first one's.
struct CorpusSkeleton {
  motion::Skeleton skeleton;
  std::string text, hash;   // the header as the cache writes it, and its hash
  fs::path source;          // the BVH it was read from
  // Error naming `bvh` when `other` differs (how is said).
  void require_same(const motion::Skeleton& other, const fs::path& bvh, const char* why = "") const {
    if (!other.same_as(skeleton))
      fail(bvh, "skeleton differs from " + source.string() + ": " + skeleton_difference(skeleton, other) + why);
  }
};

CorpusSkeleton corpus_skeleton(const std::vector<PrepTrack>& tracks, const fs::path& root) {
  for (const auto& t : tracks)
    if (t.src.has_bvh()) {
      CorpusSkeleton c;
      c.skeleton = motion::read_bvh_skeleton(t.src.bvh);
      c.text = motion::format_bvh_header(c.skeleton);
      c.hash = fs_util::hash_bytes(c.text);
      c.source = t.src.bvh;
      return c;
    }
  fail(root / kTrainSplit, "no BVH files: nothing to cache");
}

// What the previous index says: its tracks (a BVH hash only while the skeleton is unchanged) and
// its normaliser record.
struct PreviousIndex {
  std::optional<json> index;
  std::map<std::string, OldTrack> tracks;
  json normalizer = json::object();
};

PreviousIndex read_previous(const fs::path& cache, const std::string& skeleton_hash) {
  PreviousIndex p;
  p.index = read_previous_index(cache / "index.json", kFormat, kVersion, "the cache");
  if (!p.index) return p;
  const bool same_skeleton = p.index->value(json::json_pointer("/skeleton/hash"), std::string()) == skeleton_hash;
  for (const auto& e : p.index->value("tracks", json::array())) {
    if (!e.is_object()) continue;
    OldTrack o;
    o.bvh_hash = same_skeleton && e.contains("bvh_hash") && e["bvh_hash"].is_string() ? e["bvh_hash"].get<std::string>() : "";
    o.tsv_hash = e.value("tsv_hash", "");
    o.frames = e.value("frames", int64_t{0});
    p.tracks[track_key(e.value("split", ""), e.value("prefix", ""), e.value("role", ""))] = o;
  }
  p.normalizer = p.index->value("normalizer", json::object());
  if (!p.normalizer.is_object()) p.normalizer = json::object();
  return p;
}

// A track is up to date when its sources hash the same, its outputs exist and the corpus skeleton
// is unchanged. The headers of stale BVHs are checked against the corpus skeleton here (their
// frames are parsed later). Returns the number of stale tracks.
int64_t mark_stale(std::vector<PrepTrack>& tracks, const PreviousIndex& prev, const CorpusSkeleton& sk,
                   const fs::path& cache) {
  int64_t stale = 0;
  for (auto& t : tracks) {
    const auto it = prev.tracks.find(t.key());
    const fs::path stem = cache / stem_of(t);
    t.words_stale = it == prev.tracks.end() || it->second.tsv_hash != t.tsv_hash ||
                    !fs::exists(with_suffix(stem, ".words.json"));
    if (t.src.has_bvh()) {
      t.motion_stale = it == prev.tracks.end() || it->second.bvh_hash != t.bvh_hash || it->second.frames <= 0 ||
                       !fs::exists(with_suffix(stem, ".pose.npy")) ||
                       !fs::exists(with_suffix(stem, ".positions.npy"));
      if (!t.motion_stale) t.frames = it->second.frames;
    }
    if (t.motion_stale)
      sk.require_same(motion::read_bvh_skeleton(t.src.bvh), t.src.bvh, " (a corpus must share one skeleton)");
    if (t.motion_stale || t.words_stale) ++stale;
  }
  return stale;
}

// The normaliser depends on its kind, the skeleton and the training BVHs: it is refitted when
// that key changed or its files are missing.
struct NormaliserPlan {
  std::string fit_key;
  int64_t train_tracks = 0;
  bool refit = false;
};

NormaliserPlan plan_normaliser(const std::vector<PrepTrack>& tracks, motion::Normalizer::Kind kind,
                               const std::string& skeleton_hash, const json& old_normalizer, const fs::path& root,
                               const fs::path& norm_stem) {
  NormaliserPlan plan;
  // Min-max fits from before 2026-12-18 mapped constant dimensions to 0, not to -1 as
  // scikit-learn does (core/motion/normalizer.h): the tag makes such caches refit.
  std::string fit_key_src = motion::Normalizer::kind_name(kind) +
                            (kind == motion::Normalizer::Kind::MinMax ? "|constant -1" : "") + "|" + skeleton_hash;
  for (const auto& t : tracks)
    if (t.split == kTrainSplit && t.src.has_bvh()) {
      fit_key_src += "|" + t.key() + "=" + t.bvh_hash;
      ++plan.train_tracks;
    }
  if (plan.train_tracks == 0) fail(root / kTrainSplit, "no training BVH files to fit the normaliser on");
  plan.fit_key = fs_util::hash_bytes(fit_key_src);
  plan.refit = old_normalizer.value("fit_key", "") != plan.fit_key || !fs::exists(with_suffix(norm_stem, ".json")) ||
               !fs::exists(with_suffix(norm_stem, ".center.npy")) || !fs::exists(with_suffix(norm_stem, ".scale.npy"));
  return plan;
}

// Parses the stale tracks into pose vectors, world positions and word tables, written by a
// background writer; trn poses (cached ones too) go into the normaliser's accumulator when it is
// refitted.
void compute_stale(std::vector<PrepTrack>& tracks, const CorpusSkeleton& sk, double fps, const fs::path& cache,
                   std::optional<motion::Normalizer::Accumulator>& acc, BackgroundWriter& writer, PrepareReport& report) {
  for (auto& t : tracks) {
    const fs::path stem = cache / stem_of(t);
    const bool trn_motion = acc && t.split == kTrainSplit && t.src.has_bvh();
    if (!t.motion_stale && !t.words_stale) {
      ++report.skipped;
      if (trn_motion) acc->add(npy::load(with_suffix(stem, ".pose.npy")));
      continue;
    }
    BackgroundWriter::Job job{&t, {}};
    if (t.words_stale) job.files.emplace_back(with_suffix(stem, ".words.json"), words_json(t).dump() + "\n");
    if (t.motion_stale) {
      const motion::BvhMotion m = motion::read_bvh(t.src.bvh);
      sk.require_same(m.skeleton, t.src.bvh);
      if (std::abs(m.frame_time * fps - 1.0) > 1e-4)
        fail(t.src.bvh, "Frame Time " + std::to_string(m.frame_time) + " s does not match data.fps " + std::to_string(fps));
      if (m.num_frames == 0) fail(t.src.bvh, "no frames");
      const torch::Tensor pose = motion::bvh_to_pose(m);                                // (F, D) float32
      const torch::Tensor world = motion::world_positions(m);                          // (F, J, 3) float64
      motion::check_world_positions(world, t.src.bvh);  // before the statistics see them
      const torch::Tensor positions = world.to(torch::kFloat32);
      if (acc && t.split == kTrainSplit) acc->add(pose);
      job.files.emplace_back(with_suffix(stem, ".pose.npy"), npy::serialize(pose));
      job.files.emplace_back(with_suffix(stem, ".positions.npy"), npy::serialize(positions));
      t.frames = m.num_frames;
      report.frames_processed += m.num_frames;
    } else if (trn_motion) {
      acc->add(npy::load(with_suffix(stem, ".pose.npy")));
    }
    writer.push(std::move(job));
    ++report.processed;
  }
  writer.drain();
}

}  // namespace

PrepareReport prepare_cache(const PrepareOptions& options, const config::Config* cfg) {
  const auto t0 = std::chrono::steady_clock::now();
  if (options.data_root.empty()) throw Error("prepare: no corpus given (--data or data.root)");
  if (options.cache_dir.empty()) throw Error("prepare: no cache directory given (--out or prepare.out)");
  if (!(options.fps > 0)) fail_config("data.fps", "must be positive");
  const fs::path root = fs::absolute(options.data_root).lexically_normal();
  const fs::path cache = fs::absolute(options.cache_dir).lexically_normal();
  // A new cache that fails on a bad input is removed whole (nothing half-made is left). A cache
  // whose output could not be written (WriteError: disk full, a file-size limit), and an existing
  // cache that fails, keep an index of what is consistent, marked incomplete, so the next
  // prepare resumes (readers refuse an incomplete index).
  std::error_code ec;
  const bool fresh = !fs::exists(cache, ec) || fs::is_empty(cache, ec);

  // 1. Check every source before writing anything; what is up to date.
  std::vector<PrepTrack> tracks = list_tracks(root, options.splits);
  const CorpusSkeleton sk = corpus_skeleton(tracks, root);
  const PreviousIndex prev = read_previous(cache, sk.hash);
  const int64_t stale = mark_stale(tracks, prev, sk, cache);
  const fs::path norm_stem = cache / kNormalizerStem;
  const NormaliserPlan norm = plan_normaliser(tracks, options.normalizer, sk.hash, prev.normalizer, root, norm_stem);

  // 2. Compute what is stale.
  IndexHeader header{root.string(), options.fps, sk.hash, &sk.skeleton, prev.normalizer};
  std::vector<const PrepTrack*> consistent;  // tracks whose cache files match their sources
  for (const auto& t : tracks)
    if (!t.motion_stale && !t.words_stale) consistent.push_back(&t);
  // A run interrupted from here on leaves an index that lists only what is consistent.
  if (stale > 0 && prev.index) write_index(cache, header, consistent, false);

  PrepareReport report;
  std::optional<motion::Normalizer::Accumulator> acc;
  if (norm.refit) acc.emplace(options.normalizer, motion::PoseLayout::from(sk.skeleton).dim());
  BackgroundWriter writer(2);
  try {
    compute_stale(tracks, sk, options.fps, cache, acc, writer, report);
  } catch (const std::exception& e) {
    writer.drain_quietly();
    const bool write_failed = dynamic_cast<const WriteError*>(&e) != nullptr;
    if (fresh && !write_failed) {
      std::error_code rm;
      fs::remove_all(cache, rm);
      throw;
    }
    // Keep what was done: the next run resumes from an index that matches the files.
    const size_t before = consistent.size();
    try {
      if (stale > 0) {
        for (const PrepTrack* t : writer.done()) consistent.push_back(t);
        write_index(cache, header, consistent, false);
      }
    } catch (const std::exception& ie) {
      spdlog::warn("could not write the partial index: {}", ie.what());
    }
    if (!write_failed) throw;
    throw WriteError(std::string(e.what()) + "; " + std::to_string(consistent.size() - before) +
                     " track(s) finished now are kept in " + cache.string() + ": run `llanim prepare` again to resume");
  }

  // 3. Normaliser, skeleton, config, and the index last.
  if (acc) {
    const motion::Normalizer n = acc->finish();
    n.save(norm_stem);
    report.normalizer_fitted = true;
    header.normalizer = {{"kind", motion::Normalizer::kind_name(options.normalizer)},
                         {"stem", kNormalizerStem},
                         {"fit_key", norm.fit_key},
                         {"fitted_on", "trn, both roles"},
                         {"tracks", norm.train_tracks}};
  }
  const fs::path sk_path = cache / kSkeletonFile;
  if (!fs::exists(sk_path) || fs_util::hash_file(sk_path) != sk.hash) fs_util::write_file_atomic(sk_path, sk.text);
  if (cfg) cfg->save(cache / "config.yaml");
  std::vector<const PrepTrack*> all;
  for (const auto& t : tracks) all.push_back(&t);
  write_index(cache, header, all, true);

  // 4. Outputs of tracks no longer in the corpus.
  std::set<std::string> live;
  for (const auto& t : tracks) live.insert(t.key());
  if (prev.index) remove_dropped_tracks(cache, index_track_keys(*prev.index), live, {".pose.npy", ".positions.npy", ".words.json"});

  report.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return report;
}

// ---- Read side ----

MotionCache MotionCache::open(const fs::path& dir) {
  const fs::path ipath = dir / "index.json";
  const json j = read_complete_index(dir, {"index.json", "motion cache", "prepare", kFormat, kVersion});
  MotionCache c;
  c.dir_ = dir;
  try {
    c.fps_ = j.at("fps").get<double>();
    for (const auto& e : j.at("tracks")) {
      Entry x;
      TrackId id = read_track_id(e, ipath);
      x.split = std::move(id.split);
      x.prefix = std::move(id.prefix);
      x.role = id.role;
      x.speaker_id = e.at("speaker_id").get<int64_t>();
      x.has_fingers = e.at("has_fingers").get<bool>();
      if (e.at("bvh").is_string()) x.bvh = e.at("bvh").get<std::string>();
      x.wav = e.at("wav").get<std::string>();
      x.tsv = e.at("tsv").get<std::string>();
      x.frames = e.at("frames").get<int64_t>();
      c.entries_.push_back(std::move(x));
    }
  } catch (const json::exception& e) {
    fail(ipath, "malformed index: " + json_error_text(e));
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

motion::Normalizer MotionCache::normalizer_of_kind(motion::Normalizer::Kind kind) const {
  if (normalizer_.kind() == kind) return normalizer_;
  std::optional<motion::Normalizer::Accumulator> acc;
  for (const Entry& e : entries_) {
    if (e.split != kTrainSplit || !e.has_motion()) continue;
    const torch::Tensor p = pose(e);
    if (!acc) acc.emplace(kind, p.size(1));
    acc->add(p.to(torch::kFloat64));
  }
  if (!acc) fail(dir_, "no trn motion to fit a " + motion::Normalizer::kind_name(kind) + " normaliser on");
  return acc->finish();
}

torch::Tensor MotionCache::pose(const Entry& e) const {
  if (!e.has_motion()) fail(dir_, track_stem(e.split, e.prefix, e.role) + " has no motion (no BVH)");
  return npy::load(dir_ / (track_stem(e.split, e.prefix, e.role) + ".pose.npy"));
}

RowSource MotionCache::pose_rows(const Entry& e) const {
  if (!e.has_motion()) fail(dir_, track_stem(e.split, e.prefix, e.role) + " has no motion (no BVH)");
  const fs::path p = dir_ / (track_stem(e.split, e.prefix, e.role) + ".pose.npy");
  RowSource r = RowSource::npy_file(p);
  if (r.rows() != e.frames || r.cols() != normalizer_.dim())
    fail(p, "holds (" + std::to_string(r.rows()) + ", " + std::to_string(r.cols()) + ") poses, the index says (" +
                std::to_string(e.frames) + ", " + std::to_string(normalizer_.dim()) + ") (run `llanim prepare` again)");
  return r;
}

torch::Tensor MotionCache::positions(const Entry& e) const {
  if (!e.has_motion()) fail(dir_, track_stem(e.split, e.prefix, e.role) + " has no motion (no BVH)");
  return npy::load(dir_ / (track_stem(e.split, e.prefix, e.role) + ".positions.npy"));
}

std::vector<Word> MotionCache::words(const Entry& e) const {
  const fs::path p = dir_ / (track_stem(e.split, e.prefix, e.role) + ".words.json");
  const json j = read_json_file(p);
  std::vector<Word> out;
  try {
    for (const auto& w : j.at("words")) out.push_back({w.at(0).get<double>(), w.at(1).get<double>(), w.at(2).get<std::string>()});
  } catch (const json::exception& ex) {
    fail(p, "malformed word table: " + json_error_text(ex));
  }
  return out;
}

}  // namespace llanim::data
