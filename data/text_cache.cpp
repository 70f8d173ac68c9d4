// Text feature cache (see text_cache.h): embed-text's writer and the training-side reader.
#include "data/text_cache.h"
#include "data/feature_stats.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <map>
#include <set>

#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include "core/config/config.h"
#include "core/util/duration.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/json_file.h"
#include "core/util/npy.h"
#include "data/cache_index.h"
#include "data/tsv.h"

namespace llanim::data {

namespace {

using nlohmann::json;
// docs/formats.md "Cache indexes". Version 2: the motion and audio caches' contract (a "format",
// "complete", a list of track entries naming split, prefix and role); version 1 had neither.
constexpr const char* kIndexFormat = "llanim-text-cache";
constexpr int kIndexVersion = 2;
constexpr const char* kIndexFile = "text_index.json";

fs::path with_suffix(const fs::path& dir, const std::string& stem, const std::string& suffix) {
  return dir / (stem + suffix);
}

// First frame index t >= 0 with t / fps >= x.
int64_t first_frame_at_or_after(double x, double fps) {
  int64_t t = std::max<int64_t>(0, static_cast<int64_t>(std::floor(x * fps)));
  while (static_cast<double>(t) / fps < x) ++t;
  while (t > 0 && static_cast<double>(t - 1) / fps >= x) --t;
  return t;
}

}  // namespace

std::string text_track_stem(const std::string& split, const std::string& prefix, Role role) {
  return split + "/" + prefix + "_" + role_name(role);
}

torch::Tensor expand_words_to_frames(const std::vector<double>& starts, const std::vector<double>& ends,
                                     const torch::Tensor& emb, int64_t t0, int64_t t1, double fps) {
  if (t1 < t0) throw Error("expand_words_to_frames: t1 < t0");
  if (!(fps > 0)) throw Error("expand_words_to_frames: fps must be positive");
  if (emb.dim() != 2 || emb.size(0) != static_cast<int64_t>(starts.size()) || starts.size() != ends.size())
    throw Error("expand_words_to_frames: starts, ends and emb rows must agree");
  const int64_t D = emb.size(1);
  torch::Tensor out = torch::zeros({t1 - t0, D}, torch::kFloat32);
  if (t1 == t0 || starts.empty()) return out;
  const torch::Tensor e = emb.to(torch::kFloat32);
  for (size_t w = 0; w < starts.size(); ++w) {  // in time order: a later word overwrites an overlap
    const int64_t a = std::max(t0, first_frame_at_or_after(starts[w], fps));
    const int64_t b = std::min(t1, first_frame_at_or_after(ends[w], fps));  // frames with t/fps < end
    if (b > a) out.narrow(0, a - t0, b - a).copy_(e[static_cast<int64_t>(w)].expand({b - a, D}));
  }
  return out;
}

// ---- reader ---------------------------------------------------------------------------------

TextFeatureCache TextFeatureCache::open(const fs::path& dir) {
  const fs::path ipath = dir / kIndexFile;
  const json j = read_complete_index(dir, {kIndexFile, "text feature cache", "embed-text", kIndexFormat, kIndexVersion});
  try {
    TextFeatureCache c;
    c.dir_ = dir;
    c.index_path_ = ipath;
    c.dim_ = j.at("dim").get<int64_t>();
    for (const auto& entry : j.at("tracks")) {
      const TrackId id = read_track_id(entry, ipath);
      c.n_words_[text_track_stem(id.split, id.prefix, id.role)] = entry.at("n_words").get<int64_t>();
    }
    Provenance& p = c.provenance_;
    // Absent records leave the fields empty: `animate` then says what it cannot check.
    const json model = j.value("model", json::object()), tokenizer = j.value("tokenizer", json::object());
    p.model = model.value("path", "");
    p.model_fingerprint = model.value("fingerprint", "");
    p.tokenizer = tokenizer.value("path", "");
    p.tokenizer_hash = tokenizer.value("hash", "");
    const json settings = j.value("settings", json::object());
    if (!settings.is_object()) fail(ipath, "bad text index: \"settings\" is not an object");
    if (settings.contains("layer")) p.layer = settings["layer"].get<int64_t>();
    if (settings.contains("window")) p.window = settings["window"].get<int64_t>();
    if (settings.contains("window_overlap")) p.window_overlap = settings["window_overlap"].get<double>();
    if (settings.contains("strip_punctuation") && settings["strip_punctuation"].is_string())
      p.strip_punctuation = settings["strip_punctuation"].get<std::string>();
    if (j.contains("key")) p.key = j["key"].get<std::string>();
    return c;
  } catch (const json::exception& e) {
    fail(ipath, std::string("bad text index: ") + json_error_text(e));
  }
}

bool TextFeatureCache::has(const std::string& split, const std::string& prefix, Role role) const {
  return n_words_.count(text_track_stem(split, prefix, role)) > 0;
}

std::vector<std::string> TextFeatureCache::tracks() const {
  std::vector<std::string> t;
  for (const auto& [k, v] : n_words_) t.push_back(k);
  return t;
}

TextFeatureCache::WordRows TextFeatureCache::word_rows(const std::string& split, const std::string& prefix,
                                                      Role role) const {
  const std::string stem = text_track_stem(split, prefix, role);
  const auto it = n_words_.find(stem);
  if (it == n_words_.end()) fail(dir_ / "text_index.json", "no text features for " + stem);
  WordRows w;
  const fs::path table = with_suffix(dir_, stem, ".text.json");
  try {
    for (const auto& e : read_json_file(table)) {
      w.starts.push_back(e.at("start").get<double>());
      w.ends.push_back(e.at("end").get<double>());
    }
  } catch (const json::exception& e) {
    fail(table, "bad word table: " + json_error_text(e));
  }
  const fs::path npy_path = with_suffix(dir_, stem, ".text.npy");
  w.rows = RowSource::npy_file(npy_path);
  if (w.rows.rows() != it->second || w.rows.cols() != dim_ || static_cast<int64_t>(w.starts.size()) != it->second)
    fail(npy_path, "shape does not match the index (" + std::to_string(it->second) + " words, dim " +
                       std::to_string(dim_) + ")");
  return w;
}

WordEmbeddings TextFeatureCache::words(const std::string& split, const std::string& prefix, Role role) const {
  WordRows r = word_rows(split, prefix, role);
  WordEmbeddings w;
  w.starts = std::move(r.starts);
  w.ends = std::move(r.ends);
  w.emb = npy::load(with_suffix(dir_, text_track_stem(split, prefix, role), ".text.npy"));
  return w;
}

torch::Tensor TextFeatureCache::frames(const std::string& split, const std::string& prefix, Role role,
                                       int64_t num_frames, double fps) const {
  const WordEmbeddings w = words(split, prefix, role);
  return expand_words_to_frames(w.starts, w.ends, w.emb, 0, num_frames, fps);
}

// ---- writer ---------------------------------------------------------------------------------

EmbedTextOptions EmbedTextOptions::from_config(const config::Config& cfg) {
  EmbedTextOptions o;
  if (!cfg.is_null("data.root")) o.data_root = cfg.get_string("data.root");
  if (!cfg.is_null("text.out")) o.cache_dir = cfg.get_string("text.out");
  if (!cfg.is_null("llm.model")) o.model = cfg.get_string("llm.model");
  if (!cfg.is_null("llm.tokenizer")) o.tokenizer = cfg.get_string("llm.tokenizer");
  o.fps = cfg.get_double("data.fps");
  o.embed = llm::TextEmbedOptions::from_config(cfg);
  o.llama = llm::LlamaOptions::from_config(cfg);
  return o;
}

std::string EmbedTextReport::summary() const {
  char buf[384];
  const double rate = seconds > 0 ? static_cast<double>(tokens) / seconds : 0.0;
  const double ratio = word_bytes > 0 ? static_cast<double>(frame_bytes) / static_cast<double>(word_bytes) : 0.0;
  std::snprintf(buf, sizeof buf,
                "processed %lld, skipped %lld tracks; %lld words, %lld tokens in %.2f s (%.0f tokens/s); cache %.2f MB "
                "word-level float16 vs %.2f MB frame-level float32 over the spoken spans (%.1fx smaller)",
                static_cast<long long>(processed), static_cast<long long>(skipped), static_cast<long long>(words),
                static_cast<long long>(tokens), seconds, rate, static_cast<double>(word_bytes) / 1e6,
                static_cast<double>(frame_bytes) / 1e6, ratio);
  return buf;
}

namespace {

struct TextTrack {
  std::string split, prefix;
  Role role = Role::MainAgent;
  fs::path tsv;
  std::string tsv_hash;
  std::vector<Word> words;
  llm::WordAlignment alignment;
  std::string stem() const { return text_track_stem(split, prefix, role); }
};

void check_embed_options(const EmbedTextOptions& options) {
  if (options.data_root.empty()) throw Error("embed-text: no corpus given (--data or data.root)");
  if (options.cache_dir.empty()) throw Error("embed-text: no cache directory given (--out or text.out)");
  if (options.model.empty()) throw Error("embed-text: no model given (--model or llm.model)");
  if (options.tokenizer.empty()) throw Error("embed-text: no tokenizer given (--tokenizer or llm.tokenizer)");
}

// Every transcript of the splits that exist (the training split must), both roles, in corpus order.
std::vector<TextTrack> read_text_tracks(const fs::path& root, const EmbedTextOptions& options) {
  std::vector<TextTrack> tracks;
  for (const auto& split : options.splits) {
    if (split != kTrainSplit && !fs::is_directory(root / split)) continue;
    for (const Clip& c : read_split(root, split))
      for (const Role role : {Role::MainAgent, Role::Interlocutor}) {
        TextTrack t;
        t.split = split;
        t.prefix = c.prefix;
        t.role = role;
        t.tsv = c.track(role).tsv;
        t.tsv_hash = fs_util::hash_file(t.tsv);
        t.words = strip_word_characters(read_transcript(t.tsv), options.embed.strip_punctuation);
        tracks.push_back(std::move(t));
      }
  }
  return tracks;
}

// The previous index's track entries by stem, when they were made with this key (none otherwise).
std::map<std::string, json> reusable_entries(const std::optional<json>& old_index, const std::string& key,
                                             const fs::path& ipath) {
  std::map<std::string, json> entries;   // stem -> track entry
  if (old_index && old_index->value("key", "") == key && old_index->contains("tracks") && (*old_index)["tracks"].is_array()) {
    for (const auto& e : (*old_index)["tracks"]) {
      try {
        const TrackId id = read_track_id(e, ipath);
        entries[text_track_stem(id.split, id.prefix, id.role)] = e;
      } catch (const std::exception&) {   // a malformed entry is recomputed
      }
    }
  } else if (old_index) {
    spdlog::info("embed-text: model, tokenizer or settings changed: recomputing every track");
  }
  return entries;
}

// text_index.json without its tracks: what the features are made with (TextFeatureCache::Provenance).
json index_header(const EmbedTextOptions& options, const llm::LlamaModel& model, const llm::TextEmbedder& embedder,
                  const std::string& key, int64_t D) {
  json index = {{"format", kIndexFormat}, {"version", kIndexVersion}, {"complete", false}, {"key", key}, {"dim", D}};
  index["model"] = {{"path", fs::absolute(options.model).string()},
                    {"format", llm::format_name(model.checkpoint().format())},
                    {"fingerprint", model.checkpoint().fingerprint()},
                    {"config", model.config().describe()}};
  index["tokenizer"] = {{"path", fs::absolute(options.tokenizer).string()}, {"hash", embedder.tokenizer().hash()}};
  index["settings"] = {{"layer", options.embed.layer},
                       {"window", embedder.window()},
                       {"window_overlap", options.embed.window_overlap},
                       {"strip_punctuation", options.embed.strip_punctuation},
                       {"dtype", "float16"},
                       // the Llama's products (runtime.precision); not part of the key, so a cache
                       // serves machines of either precision (their features agree, docs/performance.md)
                       {"precision", model.bf16() ? "bf16-mixed" : "32"}};
  return index;
}

// The tracks to (re)compute, in corpus order; `entries` keeps only the tracks that are done and
// still in the corpus (the dropped ones' files are removed at the end).
std::vector<TextTrack*> tracks_to_embed(std::vector<TextTrack>& tracks, std::map<std::string, json>& entries,
                                        const fs::path& cache, EmbedTextReport& report) {
  std::set<std::string> live;
  for (const auto& t : tracks) live.insert(t.stem());
  for (auto it = entries.begin(); it != entries.end();) it = live.count(it->first) ? std::next(it) : entries.erase(it);
  std::vector<TextTrack*> todo;
  for (auto& t : tracks) {
    const std::string stem = t.stem();
    const auto it = entries.find(stem);
    const bool done = it != entries.end() && it->second.value("transcript_hash", "") == t.tsv_hash &&
                      fs::exists(with_suffix(cache, stem, ".text.npy")) && fs::exists(with_suffix(cache, stem, ".text.json"));
    if (done) {
      ++report.skipped;
    } else {
      if (it != entries.end()) entries.erase(it);
      todo.push_back(&t);
    }
  }
  return todo;
}

// Tokenizes the words of every track to embed; returns their tokens, each track's end token included.
int64_t align_todo_words(const std::vector<TextTrack*>& todo, const llm::Tokenizer& tokenizer) {
  std::vector<std::string> words_text;
  int64_t todo_tokens = 0;
  for (auto* t : todo) {
    words_text.clear();
    for (const auto& w : t->words) words_text.push_back(w.text);
    t->alignment = llm::align_words(tokenizer, words_text);
    todo_tokens += static_cast<int64_t>(t->alignment.ids.size()) + 1;
  }
  return todo_tokens;
}

// <stem>.text.json: [{"start", "end", "text", "tokens": [ids]}] per word.
json word_table(const TextTrack& t) {
  json table = json::array();
  for (size_t w = 0; w < t.words.size(); ++w) {
    std::vector<int64_t> ids;
    for (int64_t j : t.alignment.word_tokens[w]) ids.push_back(t.alignment.ids[static_cast<size_t>(j)]);
    table.push_back({{"start", t.words[w].start}, {"end", t.words[w].end}, {"text", t.words[w].text}, {"tokens", ids}});
  }
  return table;
}

json track_entry(const TextTrack& t) {
  return {{"split", t.split},
          {"prefix", t.prefix},
          {"role", role_name(t.role)},
          {"transcript", t.tsv.string()},
          {"transcript_hash", t.tsv_hash},
          {"n_words", static_cast<int64_t>(t.words.size())},
          {"n_tokens", static_cast<int64_t>(t.alignment.ids.size())}};
}

// The cache directory being written and its text_index.json: the header and one entry per track
// whose files are in place, by stem. The index is rewritten after every batch, so an interrupted
// run resumes from the last one.
struct TextCacheWriter {
  fs::path dir, index_path;
  json index;
  std::map<std::string, json> entries;

  void write_index() {
    index["tracks"] = json::array();
    for (const auto& [stem, e] : entries) index["tracks"].push_back(e);
    fs_util::write_file_atomic(index_path, index.dump(1) + "\n");
  }
  // states: (n_words, D), stored as float16. Both files are written before the entry goes in.
  void write_track(const TextTrack& t, const torch::Tensor& states) {
    const std::string stem = t.stem();
    const json table = word_table(t);
    npy::save(with_suffix(dir, stem, ".text.npy"), states.to(torch::kFloat16));
    fs_util::write_file_atomic(with_suffix(dir, stem, ".text.json"), table.dump() + "\n");
    entries[stem] = track_entry(t);
  }
};

// todo[begin, end): tracks up to batch_tokens in all (at least one), `tokens` with their end tokens.
struct TrackBatch {
  size_t begin, end;
  int64_t tokens;
};

TrackBatch next_batch(const std::vector<TextTrack*>& todo, size_t i0, int64_t batch_tokens) {
  TrackBatch b{i0, i0, 0};
  while (b.end < todo.size() &&
         (b.end == i0 || b.tokens + static_cast<int64_t>(todo[b.end]->alignment.ids.size()) + 1 <= batch_tokens))
    b.tokens += static_cast<int64_t>(todo[b.end++]->alignment.ids.size()) + 1;
  return b;
}

// What the progress lines count against: every track of the corpus, the tokens to embed.
struct EmbedProgress {
  int64_t total_tracks, todo_tokens;
  std::function<void(const std::string&)> print;
};

std::string progress_line(const EmbedTextReport& report, const EmbedProgress& progress, double rate,
                          int64_t done_tokens) {
  char line[256];
  std::snprintf(line, sizeof line, "embed-text: tracks %lld/%lld done (%lld skipped), %.0f tokens/s, ETA %s",
                static_cast<long long>(report.processed + report.skipped), static_cast<long long>(progress.total_tracks),
                static_cast<long long>(report.skipped), rate,
                format_duration(rate > 0 ? static_cast<double>(progress.todo_tokens - done_tokens) / rate : 0.0).c_str());
  return line;
}

// One forward pass (one read of each layer) per batch; the index is rewritten after each.
void embed_in_batches(const std::vector<TextTrack*>& todo, const llm::TextEmbedder& embedder, int64_t batch_tokens,
                      TextCacheWriter& cache, EmbedTextReport& report, const EmbedProgress& progress) {
  using clock = std::chrono::steady_clock;
  const auto t_model = clock::now();
  int64_t done_tokens = 0;
  for (size_t i0 = 0; i0 < todo.size();) {
    const TrackBatch b = next_batch(todo, i0, batch_tokens);
    std::vector<llm::WordAlignment> batch;
    for (size_t i = b.begin; i < b.end; ++i) batch.push_back(todo[i]->alignment);
    const auto states = embedder.word_states(batch);
    for (size_t i = b.begin; i < b.end; ++i) {
      const TextTrack& t = *todo[i];
      cache.write_track(t, states[i - b.begin]);
      ++report.processed;
      report.words += static_cast<int64_t>(t.words.size());
    }
    cache.write_index();
    done_tokens += b.tokens;
    const double el = std::chrono::duration<double>(clock::now() - t_model).count();
    const double rate = el > 0 ? static_cast<double>(done_tokens) / el : 0.0;
    progress.print(progress_line(report, progress, rate, done_tokens));
    i0 = b.end;
  }
}

// The cache's size against frame-level float32 features over the same spoken spans.
void add_cache_sizes(const std::vector<TextTrack>& tracks, int64_t D, double fps, EmbedTextReport& report) {
  for (const auto& t : tracks) {
    report.word_bytes += static_cast<int64_t>(t.words.size()) * D * 2;
    double end = 0;
    for (const auto& w : t.words) end = std::max(end, w.end);
    report.frame_bytes += static_cast<int64_t>(std::ceil(end * fps)) * D * 4;
  }
}

}  // namespace

EmbedTextReport embed_text_cache(const EmbedTextOptions& options, const config::Config* cfg,
                                 const std::function<void(const std::string&)>& progress_cb) {
  using clock = std::chrono::steady_clock;
  const auto t_start = clock::now();
  check_embed_options(options);
  const auto progress = progress_cb ? progress_cb : [](const std::string& line) {
    std::printf("%s\n", line.c_str());
    std::fflush(stdout);
  };
  const fs::path root = fs::absolute(options.data_root).lexically_normal();
  const fs::path cache = fs::absolute(options.cache_dir).lexically_normal();

  // 1. Read and check every transcript, and the model and tokenizer, before writing anything.
  std::vector<TextTrack> tracks = read_text_tracks(root, options);
  const auto model = llm::LlamaModel::open(options.model, options.llama);
  spdlog::info("embed-text: {}", model->residency());
  const llm::TextEmbedder embedder(model, llm::Tokenizer::load(options.tokenizer), options.embed);
  const std::string key = embedder.key();
  const int64_t D = embedder.dim();

  // 2. What is already done: same key, same transcript hash, both files present. The previous
  //    index counts only when it has this format and version (data/cache_index.h).
  TextCacheWriter writer;
  writer.dir = cache;
  writer.index_path = cache / kIndexFile;
  const auto old_index = read_previous_index(writer.index_path, kIndexFormat, kIndexVersion, "the text cache");
  writer.entries = reusable_entries(old_index, key, writer.index_path);
  writer.index = index_header(options, *model, embedder, key, D);
  EmbedTextReport report;
  const std::vector<TextTrack*> todo = tracks_to_embed(tracks, writer.entries, cache, report);
  const int64_t todo_tokens = align_todo_words(todo, embedder.tokenizer());
  fs::create_directories(cache);
  if (cfg) cfg->save(cache / "text_config.yaml");
  writer.write_index();

  // 3. Batches of tracks up to batch_tokens.
  embed_in_batches(todo, embedder, options.embed.batch_tokens, writer, report,
                   {static_cast<int64_t>(tracks.size()), todo_tokens, progress});
  writer.index["complete"] = true;
  writer.write_index();
  if (old_index) {
    std::set<std::string> live_keys;
    for (const auto& t : tracks) live_keys.insert(track_key(t.split, t.prefix, role_name(t.role)));
    remove_dropped_tracks(cache, index_track_keys(*old_index), live_keys, {".text.npy", ".text.json"});
  }
  write_text_stats(TextFeatureCache::open(cache));   // standardisation statistics (data/feature_stats.h)
  report.tokens = embedder.tokens_processed();
  add_cache_sizes(tracks, D, options.fps, report);
  report.seconds = std::chrono::duration<double>(clock::now() - t_start).count();
  return report;
}

}  // namespace llanim::data
