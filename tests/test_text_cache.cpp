// End-to-end tests of `llanim make-tiny-llm` and `llanim embed-text` (data/text_cache.h) on a
// small synthetic corpus: the cache files and index, agreement with in-process embeddings,
// resuming, recomputing changed transcripts, single-utterance mode and bad inputs.
#include <gtest/gtest.h>

#include <sstream>
#include <nlohmann/json.hpp>

#include "core/llm/text_embedder.h"
#include "core/model/precision.h"
#include "core/util/fs.h"
#include "core/util/npy.h"
#include "data/genea.h"
#include "data/text_cache.h"
#include "data/tsv.h"
#include "tests/test_util.h"

namespace llanim::data {
namespace {

using ::llanim::testing::max_abs_diff;
using ::llanim::testing::run_llanim;
using ::llanim::testing::ScratchDir;
using ::llanim::testing::error_of;
namespace fs = std::filesystem;

// One corpus and tiny model for the whole suite (synth + tokenizer training take a few seconds).
class TextCacheCli : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    root_ = new fs::path(fs::temp_directory_path() / ("llanim-test-textcache-" + std::to_string(::getpid())));
    fs::remove_all(*root_);
    fs::create_directories(*root_);
    const auto r = run_llanim("synth --out " + (*root_ / "corpus").string() + " --clips 4 --seconds 12");
    ASSERT_EQ(r.status, 0) << r.output;
    const auto m = run_llanim("make-tiny-llm --data " + (*root_ / "corpus").string() + " --out " + (*root_ / "tiny").string());
    ASSERT_EQ(m.status, 0) << m.output;
  }
  static void TearDownTestSuite() {
    std::error_code ec;
    fs::remove_all(*root_, ec);
    delete root_;
  }
  static fs::path corpus() { return *root_ / "corpus"; }
  static fs::path tiny() { return *root_ / "tiny"; }
  static std::string embed_args(const fs::path& out) {
    return "embed-text --model " + tiny().string() + " --tokenizer " + (tiny() / "tokenizer.model").string() +
           " --data " + corpus().string() + " --out " + out.string();
  }
  static fs::path* root_;
  ScratchDir dir_;
};
fs::path* TextCacheCli::root_ = nullptr;

TEST_F(TextCacheCli, MakeTinyLlmIsDeterministic) {
  EXPECT_TRUE(fs::exists(tiny() / "tokenizer.model"));
  EXPECT_TRUE(fs::exists(tiny() / "config.json"));
  const auto model = llm::LlamaModel::open(tiny());
  const auto tok = llm::Tokenizer::load(tiny() / "tokenizer.model");
  EXPECT_EQ(model->config().vocab_size, tok.vocab_size());
  EXPECT_EQ(model->config().dim, 64);
  EXPECT_EQ(model->config().n_kv_heads, 2);
  // The corpus's own words come out of the trained tokenizer and back.
  EXPECT_EQ(tok.decode(tok.encode("yes no big eat me you ###")), "yes no big eat me you ###");
  const auto again = run_llanim("make-tiny-llm --data " + corpus().string() + " --out " + (dir_ / "tiny2").string());
  ASSERT_EQ(again.status, 0) << again.output;
  EXPECT_EQ(fs_util::hash_file(dir_ / "tiny2" / "model.safetensors"), fs_util::hash_file(tiny() / "model.safetensors"));
  EXPECT_EQ(fs_util::hash_file(dir_ / "tiny2" / "config.json"), fs_util::hash_file(tiny() / "config.json"));
  const auto seeded = run_llanim("make-tiny-llm --data " + corpus().string() + " --out " + (dir_ / "tiny3").string() + " --seed 5");
  ASSERT_EQ(seeded.status, 0) << seeded.output;
  EXPECT_NE(fs_util::hash_file(dir_ / "tiny3" / "model.safetensors"), fs_util::hash_file(tiny() / "model.safetensors"));
}

TEST_F(TextCacheCli, EmbedTextCacheResumeAndReader) {
  const fs::path cache = dir_ / "cache";
  const auto r = run_llanim(embed_args(cache));
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NE(r.output.find("tokens/s"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("ETA"), std::string::npos) << r.output;
  const auto index = nlohmann::json::parse(fs_util::read_file(cache / "text_index.json"));
  EXPECT_EQ(index["dim"], 64);
  EXPECT_TRUE(index["complete"].get<bool>());
  const auto cache_r = TextFeatureCache::open(cache);
  EXPECT_EQ(cache_r.dim(), 64);

  // Every track of every split, with word tables matching the transcripts.
  const auto model = llm::LlamaModel::open(tiny());
  const llm::TextEmbedder embedder(model, llm::Tokenizer::load(tiny() / "tokenizer.model"));
  int64_t tracks = 0, nonempty = 0;
  for (const std::string split : {"trn", "val", "tst"})
    for (const Clip& c : read_split(corpus(), split))
      for (const Role role : {Role::MainAgent, Role::Interlocutor}) {
        ++tracks;
        ASSERT_TRUE(cache_r.has(split, c.prefix, role)) << c.prefix;
        const auto words = read_transcript(c.track(role).tsv);
        const WordEmbeddings we = cache_r.words(split, c.prefix, role);
        ASSERT_EQ(we.emb.scalar_type(), torch::kFloat16);
        ASSERT_EQ(we.emb.size(0), static_cast<int64_t>(words.size()));
        const auto table = nlohmann::json::parse(
            fs_util::read_file(cache / (text_track_stem(split, c.prefix, role) + ".text.json")));
        ASSERT_EQ(table.size(), words.size());
        std::vector<std::string> texts;
        for (size_t w = 0; w < words.size(); ++w) {
          EXPECT_EQ(table[w]["text"], words[w].text);
          EXPECT_DOUBLE_EQ(table[w]["start"].get<double>(), words[w].start);
          EXPECT_FALSE(table[w]["tokens"].empty());
          texts.push_back(words[w].text);
        }
        if (words.empty()) continue;
        ++nonempty;
        // Same as computing in-process (float16 storage).
        const auto expect = embedder.word_states({llm::align_words(embedder.tokenizer(), texts)}).front();
        EXPECT_LE(max_abs_diff(we.emb, expect), 2e-2 * (1 + expect.abs().max().item<double>()));
        // Frames: zero before the first word, the first word's vector on its frames.
        const auto frames = cache_r.frames(split, c.prefix, role, 30 * 12);
        ASSERT_EQ(frames.sizes(), (std::vector<int64_t>{360, 64}));
        const int64_t f0 = static_cast<int64_t>(std::ceil(words[0].start * 30.0 + 1e-9));
        if (f0 > 0) {
          EXPECT_EQ(frames[0].abs().sum().item<float>(), 0.0f);
        }
        if (words[0].end * 30.0 > static_cast<double>(f0) + 1e-9) {
          EXPECT_LE(max_abs_diff(frames[f0], we.emb[0].to(torch::kFloat32)), 0.0);
        }
      }
  EXPECT_EQ(static_cast<int64_t>(index["tracks"].size()), tracks);
  EXPECT_GT(nonempty, 0);

  // Reruns in-process (the library behind the command). Nothing to do:
  EmbedTextOptions opt;
  opt.data_root = corpus();
  opt.cache_dir = cache;
  opt.model = tiny();
  opt.tokenizer = tiny() / "tokenizer.model";
  std::vector<std::string> lines;
  const auto quiet = [&](const std::string& l) { lines.push_back(l); };
  auto again = embed_text_cache(opt, nullptr, quiet);
  EXPECT_EQ(again.processed, 0);
  EXPECT_EQ(again.skipped, tracks);
  EXPECT_TRUE(lines.empty());

  // A track missing from the index (an interrupted run) is recomputed, and only it.
  auto idx = nlohmann::json::parse(fs_util::read_file(cache / "text_index.json"));
  const auto& first = idx["tracks"][0];
  const std::string victim = first["split"].get<std::string>() + "/" + first["prefix"].get<std::string>() + "_" +
                             first["role"].get<std::string>();
  idx["tracks"].erase(0);
  fs_util::write_file_atomic(cache / "text_index.json", idx.dump());
  fs_util::write_file_atomic(cache / (victim + ".text.npy"), "half-written");
  again = embed_text_cache(opt, nullptr, quiet);
  EXPECT_EQ(again.processed, 1);
  EXPECT_EQ(again.skipped, tracks - 1);
  EXPECT_NO_THROW(npy::load(cache / (victim + ".text.npy")));
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_NE(lines[0].find(std::to_string(tracks) + "/" + std::to_string(tracks) + " done"), std::string::npos) << lines[0];

  // A changed transcript recomputes its track only.
  const Clip clip = read_split(corpus(), "val").front();
  const fs::path tsv = clip.track(Role::Interlocutor).tsv;
  const std::string original = fs_util::read_file(tsv);
  fs_util::write_file_atomic(tsv, original + "99.0\t99.5\tcrab\n");
  again = embed_text_cache(opt, nullptr, quiet);
  fs_util::write_file_atomic(tsv, original);
  EXPECT_EQ(again.processed, 1);
  const auto changed = TextFeatureCache::open(cache).words("val", clip.prefix, Role::Interlocutor);
  EXPECT_EQ(changed.emb.size(0), static_cast<int64_t>(read_transcript(tsv).size()) + 1);

  // A changed setting (the layer) recomputes everything.
  opt.embed.layer = 1;
  again = embed_text_cache(opt, nullptr, quiet);
  EXPECT_EQ(again.processed, tracks);
  EXPECT_EQ(again.skipped, 0);
}

// The contract the motion and audio caches keep (data/cache_index.h): a format and version, an
// index marked complete only at the end, and the files of tracks no longer in the corpus removed.
TEST_F(TextCacheCli, IndexContractLikeTheOtherCaches) {
  const fs::path cache = dir_ / "contract";
  const fs::path data = dir_ / "corpus-copy";
  fs::copy(corpus(), data, fs::copy_options::recursive);
  EmbedTextOptions opt;
  opt.data_root = data;
  opt.cache_dir = cache;
  opt.model = tiny();
  opt.tokenizer = tiny() / "tokenizer.model";
  const auto quiet = [](const std::string&) {};
  auto first = embed_text_cache(opt, nullptr, quiet);
  const auto index = nlohmann::json::parse(fs_util::read_file(cache / "text_index.json"));
  EXPECT_EQ(index["format"], "llanim-text-cache");
  EXPECT_EQ(index["version"], 2);
  EXPECT_TRUE(index["complete"].get<bool>());

  // A clip dropped from the corpus: its entries and both files of both roles go.
  const Clip gone = read_split(data, "tst").front();
  for (const Role role : {Role::MainAgent, Role::Interlocutor})
    for (const char* kind : {"bvh", "wav", "tsv"}) {
      const fs::path p = data / "tst" / role_name(role) / kind / (gone.prefix + "_" + role_name(role) + "." + kind);
      fs::remove(p);
    }
  {  // ... and from the split's metadata.csv
    std::istringstream in(fs_util::read_file(data / "tst" / "metadata.csv"));
    std::string kept;
    for (std::string line; std::getline(in, line);)
      if (line.find(gone.prefix) == std::string::npos) kept += line + "\n";
    fs_util::write_file_atomic(data / "tst" / "metadata.csv", kept);
  }
  const std::string stem = text_track_stem("tst", gone.prefix, Role::MainAgent);
  ASSERT_TRUE(fs::exists(cache / (stem + ".text.npy")));
  auto again = embed_text_cache(opt, nullptr, quiet);
  EXPECT_EQ(again.processed, 0);
  EXPECT_EQ(again.skipped, first.processed - 2);
  for (const Role role : {Role::MainAgent, Role::Interlocutor})
    for (const char* suffix : {".text.npy", ".text.json"})
      EXPECT_FALSE(fs::exists(cache / (text_track_stem("tst", gone.prefix, role) + suffix))) << suffix;
  EXPECT_FALSE(TextFeatureCache::open(cache).has("tst", gone.prefix, Role::MainAgent));

  // An index left incomplete (an interrupted embed-text) is refused by the reader, saying what to run.
  auto idx = nlohmann::json::parse(fs_util::read_file(cache / "text_index.json"));
  idx["complete"] = false;
  fs_util::write_file_atomic(cache / "text_index.json", idx.dump());
  std::string e = error_of([&] { TextFeatureCache::open(cache); });
  EXPECT_NE(e.find("text_index.json: the text feature cache is incomplete"), std::string::npos) << e;
  EXPECT_NE(e.find("run `llanim embed-text` again"), std::string::npos) << e;
  // An index of the old version (no format) is refused by the reader and rebuilt by the writer.
  idx.erase("format");
  idx["version"] = 1;
  fs_util::write_file_atomic(cache / "text_index.json", idx.dump());
  e = error_of([&] { TextFeatureCache::open(cache); });
  EXPECT_NE(e.find("not the index of a text feature cache of version 2"), std::string::npos) << e;
  again = embed_text_cache(opt, nullptr, quiet);
  EXPECT_EQ(again.processed, first.processed - 2);
  EXPECT_NO_THROW(TextFeatureCache::open(cache));
  // A track entry whose name would leave the cache is refused.
  idx = nlohmann::json::parse(fs_util::read_file(cache / "text_index.json"));
  idx["tracks"][0]["prefix"] = "../../escape";
  fs_util::write_file_atomic(cache / "text_index.json", idx.dump());
  e = error_of([&] { TextFeatureCache::open(cache); });
  EXPECT_NE(e.find("track name '../../escape'"), std::string::npos) << e;
}

TEST_F(TextCacheCli, SingleUtteranceMode) {
  const auto assets = ::llanim::testing::assets_dir();
  const fs::path bin = assets / "stories260K" / "stories260K.bin", tok = assets / "stories260K" / "tok512.model";
  if (assets.empty() || !fs::exists(bin)) GTEST_SKIP() << "stories260K assets not found";
  // The reference value is float32's; runtime.precision auto may pick bf16-mixed (checked below).
  const std::string base = "embed-text --set runtime.precision=32 --model " + bin.string() + " --tokenizer " + tok.string();
  const std::string sentence = " --text \"Once upon a time, there was a little girl named Lily.\" --per-token --out ";
  const auto r = run_llanim(base + sentence + (dir_ / "tok.npy").string());
  ASSERT_EQ(r.status, 0) << r.output;
  const auto t = npy::load(dir_ / "tok.npy");
  ASSERT_EQ(t.sizes(), (std::vector<int64_t>{16, 64}));  // BOS + 15 tokens
  EXPECT_EQ(t.scalar_type(), torch::kFloat32);
  EXPECT_NEAR(t[0][0].item<double>(), 1.029001, 2e-6);
  // The default precision: in bf16-mixed (where the processor has it) within the tolerance stated
  // for stories260K's hidden states in bf16 (tests/test_precision.cpp), and not float32's bits.
  const auto d = run_llanim("embed-text --model " + bin.string() + " --tokenizer " + tok.string() + sentence +
                            (dir_ / "tok_default.npy").string());
  ASSERT_EQ(d.status, 0) << d.output;
  const auto td = npy::load(dir_ / "tok_default.npy");
  ASSERT_EQ(td.sizes(), t.sizes());
  const double rel = (td - t).norm().item<double>() / t.norm().item<double>();
  if (model::choose_precision("auto", false, model::bf16_support()).precision == model::Precision::BF16Mixed) {
    EXPECT_LT(rel, 1e-2);
    EXPECT_GT(rel, 1e-5);
  } else {
    EXPECT_EQ(rel, 0.0);
  }
  const auto w = run_llanim(base + " --text \"Once upon a time, there\" --words --out " + (dir_ / "w.npy").string());
  ASSERT_EQ(w.status, 0) << w.output;
  const auto words = npy::load(dir_ / "w.npy");
  ASSERT_EQ(words.sizes(), (std::vector<int64_t>{5, 64}));
  // "time," ends with its comma: the 5th token of the sentence; "there" the 6th (BOS at row 0).
  EXPECT_LE(max_abs_diff(words[3], t[5]), 2e-5);
  EXPECT_LE(max_abs_diff(words[4], t[6]), 2e-5);
  // Bad input: a one-line error, nothing written.
  const auto mismatch = run_llanim("embed-text --model " + bin.string() + " --tokenizer " +
                                   (assets / "llama2-tokenizer" / "tokenizer.model").string() + " --text hi --per-token --out " +
                                   (dir_ / "x.npy").string());
  EXPECT_EQ(mismatch.status, 1);
  EXPECT_NE(mismatch.output.find("does not match"), std::string::npos) << mismatch.output;
  EXPECT_FALSE(fs::exists(dir_ / "x.npy"));
}

}  // namespace
}  // namespace llanim::data
