// Tests of the Llama forward pass on real checkpoints from the shared assets: stories260K in
// llama2.c and Hugging Face layouts (same hidden states, documented values, the documented
// greedy story), tiny-random-llama-2 against Hugging Face transformers' recorded logits and
// greedy continuations, and the GGUF tiny model.
#include <cmath>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/config/config.h"
#include "core/llm/llama.h"
#include "core/llm/text_embedder.h"
#include "core/llm/tokenizer.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "tests/test_util.h"

namespace llanim::llm {
namespace {

using ::llanim::testing::max_abs_diff;

const std::vector<int64_t> kLilyIds = {1, 403, 407, 261, 378, 432, 383, 286, 261, 376, 298, 315, 421, 395, 317, 426};

TEST(LlmModel, Stories260KBinAndSafetensorsAgree) {
  LLANIM_ASSET_OR_SKIP(bin, "stories260K/stories260K.bin");
  LLANIM_ASSET_OR_SKIP(hf, "stories260K/hf");
  const auto a = LlamaModel::open(bin), b = LlamaModel::open(hf);
  EXPECT_EQ(a->checkpoint().format(), Format::Llama2c);
  EXPECT_EQ(b->checkpoint().format(), Format::Safetensors);
  const LlamaConfig& c = a->config();
  EXPECT_EQ(c.dim, 64);
  EXPECT_EQ(c.n_layers, 5);
  EXPECT_EQ(c.n_heads, 8);
  EXPECT_EQ(c.n_kv_heads, 4);
  EXPECT_EQ(c.vocab_size, 512);
  EXPECT_TRUE(c.tied_embeddings);
  EXPECT_EQ(b->config().hidden_dim, c.hidden_dim);
  const auto ha = a->hidden_states({kLilyIds}).front(), hb = b->hidden_states({kLilyIds}).front();
  ASSERT_EQ(ha.sizes(), (std::vector<int64_t>{16, 64}));
  EXPECT_LE(max_abs_diff(ha, hb), 1e-4);
  // Every intermediate layer agrees too (the RoPE layouts really are equivalent).
  for (int64_t l = 0; l <= c.n_layers; ++l)
    EXPECT_LE(max_abs_diff(a->hidden_states({kLilyIds}, l).front(), b->hidden_states({kLilyIds}, l).front()), 1e-4)
        << "layer " << l;
}

TEST(LlmModel, Stories260KDocumentedValuesAtPositionZero) {
  LLANIM_ASSET_OR_SKIP(bin, "stories260K/stories260K.bin");
  LLANIM_ASSET_OR_SKIP(tok_file, "stories260K/tok512.model");
  const auto tok = Tokenizer::load(tok_file);
  std::vector<int64_t> ids{tok.bos_id()};
  for (int64_t id : tok.encode("Once upon a time, there was a little girl named Lily.")) ids.push_back(id);
  EXPECT_EQ(ids, kLilyIds);
  const auto h = LlamaModel::open(bin)->hidden_states({ids}).front();
  const double expected[4] = {1.029001, -1.327353, 0.180110, -1.720738};
  for (int i = 0; i < 4; ++i) EXPECT_NEAR(h[0][i].item<double>(), expected[i], 2e-6) << "component " << i;
}

TEST(LlmModel, Stories260KGreedyStoryFromBos) {
  LLANIM_ASSET_OR_SKIP(bin, "stories260K/stories260K.bin");
  LLANIM_ASSET_OR_SKIP(tok_file, "stories260K/tok512.model");
  const auto tok = Tokenizer::load(tok_file);
  const auto model = LlamaModel::open(bin);
  const auto out = model->generate_greedy({tok.bos_id()}, 48);
  const std::string story = tok.decode(out);
  const std::string expected =
      "Once upon a time, there was a little girl named Lily. She loved to play outside in the park.";
  EXPECT_EQ(story.substr(0, expected.size()), expected) << story;
}

TEST(LlmModel, TinyRandomLlama2MatchesTransformers) {
  LLANIM_ASSET_OR_SKIP(dir, "tiny-random-llama-2");
  const auto corpus = nlohmann::json::parse(fs_util::read_file(dir / "corpus.json"));
  const auto model = LlamaModel::open(dir);
  EXPECT_FALSE(model->config().tied_embeddings);
  EXPECT_EQ(model->config().vocab_size, 3000);
  const double atol = corpus["logit_tolerance"]["absolute"], rtol = corpus["logit_tolerance"]["relative"];
  for (const auto& mc : corpus["model_cases"]) {
    const auto ids = mc["input_ids"].get<std::vector<int64_t>>();
    const auto logits = model->logits(ids);
    const auto last = logits[logits.size(0) - 1];
    for (auto it = mc["sampled_logits"].begin(); it != mc["sampled_logits"].end(); ++it) {
      const double ref = it.value();
      const double got = last[std::stoll(it.key())].item<double>();
      EXPECT_NEAR(got, ref, atol + rtol * std::fabs(ref)) << "token " << it.key() << " after " << mc["input_ids"].dump();
    }
    EXPECT_EQ(last.argmax().item<int64_t>(), mc["greedy_token"].get<int64_t>());
    EXPECT_EQ(model->generate_greedy(ids, 4), mc["greedy_continuation"].get<std::vector<int64_t>>());
  }
}

TEST(LlmModel, GgufTinyLoadsDeterministicAndFinite) {
  LLANIM_ASSET_OR_SKIP(file, "gguf-tiny-random/llama-2-tiny-random.gguf");
  LLANIM_ASSET_OR_SKIP(tok_file, "llama2-tokenizer/tokenizer.model");
  const auto model = LlamaModel::open(file);
  EXPECT_EQ(model->checkpoint().format(), Format::Gguf);
  const LlamaConfig& c = model->config();
  EXPECT_EQ(c.dim, 8);
  EXPECT_EQ(c.n_layers, 1);
  EXPECT_EQ(c.vocab_size, 32000);
  EXPECT_FALSE(c.tied_embeddings);
  EXPECT_NEAR(c.rms_eps, 1e-5, 1e-9);
  // Its stored vocabulary is the Llama-2 tokenizer's, piece for piece.
  const auto tok = Tokenizer::load(tok_file);
  EXPECT_NO_THROW(check_tokenizer_matches(tok, model->checkpoint()));
  std::vector<int64_t> ids{1};
  for (int64_t id : tok.encode("Hello world, this is a test.")) ids.push_back(id);
  const auto h1 = model->hidden_states({ids}).front(), h2 = LlamaModel::open(file)->hidden_states({ids}).front();
  ASSERT_EQ(h1.sizes(), (std::vector<int64_t>{9, 8}));
  EXPECT_TRUE(torch::isfinite(h1).all().item<bool>());
  EXPECT_TRUE(torch::equal(h1, h2));
  EXPECT_GT(h1.abs().sum().item<double>(), 0.0);
}

TEST(LlmModel, LayerChoiceAndLayerByLayerEvaluation) {
  LLANIM_ASSET_OR_SKIP(bin, "stories260K/stories260K.bin");
  const auto resident = LlamaModel::open(bin);
  LlamaOptions streaming_opts;
  streaming_opts.resident_mb = 0;  // force layer-by-layer reading
  streaming_opts.chunk_rows = 5;   // and tiny matrix-product chunks
  streaming_opts.attention_block = 3;
  const auto streaming = LlamaModel::open(bin, streaming_opts);
  EXPECT_TRUE(resident->resident());
  EXPECT_FALSE(streaming->resident());
  const std::vector<std::vector<int64_t>> batch = {kLilyIds, {1, 403, 407}, {1}};
  const auto a = resident->hidden_states(batch), b = streaming->hidden_states(batch);
  for (size_t i = 0; i < batch.size(); ++i) EXPECT_LE(max_abs_diff(a[i], b[i]), 1e-5) << i;
  // A batch gives each sequence what it gets alone (no attention across sequences).
  EXPECT_LE(max_abs_diff(a[1], resident->hidden_states({batch[1]}).front()), 1e-5);
  // Layer 0 is the token embedding table.
  const auto emb = resident->hidden_states({kLilyIds}, 0).front();
  const auto table = resident->checkpoint().get("model.embed_tokens.weight");
  EXPECT_LE(max_abs_diff(emb, table.index_select(0, torch::tensor(kLilyIds))), 0.0);
  EXPECT_THROW(resident->hidden_states({kLilyIds}, 6), Error);
}

// llm.resident_mb: auto (the default) is two thirds of physical memory; a number of MB; anything
// else is an error naming the key. The log line says which way the model went and why.
TEST(LlmModel, ResidentLimitFromConfig) {
  using config::Config;
  EXPECT_EQ(LlamaOptions::from_config(Config::load(std::nullopt, {})).resident_mb, LlamaOptions::kAutoResident);
  EXPECT_EQ(LlamaOptions::from_config(Config::load(std::nullopt, {"llm.resident_mb=8192"})).resident_mb, 8192);
  EXPECT_EQ(LlamaOptions::from_config(Config::load(std::nullopt, {"llm.resident_mb=0"})).resident_mb, 0);
  for (const char* bad : {"llm.resident_mb=lots", "llm.resident_mb=-5", "llm.resident_mb=12x"}) {
    std::string msg = "no error";
    try {
      LlamaOptions::from_config(Config::load(std::nullopt, {bad}));
    } catch (const std::exception& e) {
      msg = e.what();
    }
    EXPECT_NE(msg.find("config key 'llm.resident_mb'"), std::string::npos) << bad << ": " << msg;
  }
  EXPECT_GT(auto_resident_mb(), 0);
  LLANIM_ASSET_OR_SKIP(bin, "stories260K/stories260K.bin");
  const auto automatic = LlamaModel::open(bin);
  EXPECT_TRUE(automatic->resident()) << automatic->residency();
  EXPECT_NE(automatic->residency().find("auto"), std::string::npos) << automatic->residency();
  LlamaOptions none;
  none.resident_mb = 0;
  EXPECT_NE(LlamaModel::open(bin, none)->residency().find("layer by layer"), std::string::npos);
}

}  // namespace
}  // namespace llanim::llm
