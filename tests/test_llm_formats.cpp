// Tests of the checkpoint readers (core/llm/llama_weights.h) on files written here from the real
// stories260K weights: llama2.c v1, sharded and bfloat16 safetensors, GGUF with F32 and Q8_0
// tensors, and every bad input the readers must reject with a one-line error naming the file.
#include <cstring>
#include <fstream>

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "core/llm/llama.h"
#include "core/llm/text_embedder.h"
#include "core/llm/tokenizer.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "tests/test_util.h"

namespace llanim::llm {
namespace {

using ::llanim::testing::max_abs_diff;
using ::llanim::testing::ScratchDir;
namespace fs = std::filesystem;

const std::vector<int64_t> kIds = {1, 403, 407, 261, 378, 432, 383, 286, 261, 376, 298, 315, 421, 395, 317, 426};

// Expects `f` to throw llanim::Error whose message contains every one of `parts`.
template <typename F>
void expect_error(F&& f, const std::vector<std::string>& parts) {
  try {
    f();
    ADD_FAILURE() << "expected an error containing " << parts.front();
  } catch (const Error& e) {
    const std::string msg = e.what();
    EXPECT_EQ(msg.find('\n'), std::string::npos) << "one-line message: " << msg;
    for (const auto& p : parts) EXPECT_NE(msg.find(p), std::string::npos) << "'" << p << "' not in: " << msg;
  }
}

// Hugging Face rotate-half rows back to Meta's interleaved pairs (inverse of the reader's permutation).
torch::Tensor half_to_interleaved(const torch::Tensor& w, int64_t heads) {
  const int64_t rows = w.size(0), cols = w.size(1);
  return w.view({heads, 2, rows / heads / 2, cols}).transpose(1, 2).reshape({rows, cols}).contiguous();
}

void append(std::string& out, const torch::Tensor& t) {
  const auto c = t.to(torch::kFloat32).contiguous();
  out.append(reinterpret_cast<const char*>(c.data_ptr<float>()), static_cast<size_t>(c.numel()) * 4);
}

// A llama2.c v1 file of the checkpoint's weights.
std::string llama2c_v1(const LlamaWeights& ck) {
  const LlamaConfig& c = ck.config();
  std::string out(256, '\0');
  const uint32_t magic = 0x616b3432u;
  const int32_t version = 1;
  const int32_t h[7] = {static_cast<int32_t>(c.dim), static_cast<int32_t>(c.hidden_dim), static_cast<int32_t>(c.n_layers),
                        static_cast<int32_t>(c.n_heads), static_cast<int32_t>(c.n_kv_heads),
                        static_cast<int32_t>(c.vocab_size), static_cast<int32_t>(c.max_seq_len)};
  std::memcpy(out.data(), &magic, 4);
  std::memcpy(out.data() + 4, &version, 4);
  std::memcpy(out.data() + 8, h, 28);
  out[36] = c.tied_embeddings ? 1 : 0;
  auto each = [&](const std::string& suffix, int64_t rope_heads = 0) {
    for (int64_t l = 0; l < c.n_layers; ++l) {
      auto t = ck.get(layer_tensor(l, suffix));
      append(out, rope_heads ? half_to_interleaved(t, rope_heads) : t);
    }
  };
  each("input_layernorm.weight");
  each("post_attention_layernorm.weight");
  append(out, ck.get("model.norm.weight"));
  append(out, ck.get("model.embed_tokens.weight"));
  each("self_attn.q_proj.weight", c.n_heads);
  each("self_attn.k_proj.weight", c.n_kv_heads);
  each("self_attn.v_proj.weight");
  each("self_attn.o_proj.weight");
  each("mlp.gate_proj.weight");
  each("mlp.down_proj.weight");
  each("mlp.up_proj.weight");
  return out;
}

// A minimal GGUF v3 writer: F32 tensors, or Q8_0 for matrices whose rows are multiples of 32
// when `q8` is set (each block: the f16 scale max|x|/127, then 32 rounded int8 values).
struct GgufTensor {
  std::string name;
  torch::Tensor t;  // float32, torch order
  bool q8 = false;
};
void put_u32(std::string& s, uint32_t v) { s.append(reinterpret_cast<const char*>(&v), 4); }
void put_u64(std::string& s, uint64_t v) { s.append(reinterpret_cast<const char*>(&v), 8); }
void put_str(std::string& s, const std::string& v) { put_u64(s, v.size()); s += v; }
void put_kv_u32(std::string& s, const std::string& k, uint32_t v) { put_str(s, k); put_u32(s, 4); put_u32(s, v); }
void put_kv_f32(std::string& s, const std::string& k, float v) {
  put_str(s, k);
  put_u32(s, 6);
  s.append(reinterpret_cast<const char*>(&v), 4);
}
std::string q8_bytes(const torch::Tensor& t, torch::Tensor* dequant) {
  const auto flat = t.contiguous().view({-1, 32});
  const auto scale = (flat.abs().amax(1) / 127.0).to(torch::kFloat16).to(torch::kFloat32);
  const auto q = torch::round(flat / scale.unsqueeze(1).clamp_min(1e-30)).clamp(-127, 127).to(torch::kInt8);
  *dequant = (q.to(torch::kFloat32) * scale.unsqueeze(1)).view(t.sizes());
  std::string out;
  const auto s16 = scale.to(torch::kFloat16).contiguous();
  for (int64_t b = 0; b < flat.size(0); ++b) {
    out.append(reinterpret_cast<const char*>(s16.data_ptr<at::Half>() + b), 2);
    out.append(reinterpret_cast<const char*>(q.data_ptr<int8_t>() + b * 32), 32);
  }
  return out;
}
std::string gguf_file(const LlamaConfig& c, const std::vector<GgufTensor>& tensors,
                      std::map<std::string, torch::Tensor>* dequantized = nullptr) {
  std::string s = "GGUF";
  put_u32(s, 3);
  put_u64(s, tensors.size());
  put_u64(s, 8);
  put_str(s, "general.architecture");
  put_u32(s, 8);
  put_str(s, "llama");
  put_kv_u32(s, "llama.embedding_length", static_cast<uint32_t>(c.dim));
  put_kv_u32(s, "llama.feed_forward_length", static_cast<uint32_t>(c.hidden_dim));
  put_kv_u32(s, "llama.block_count", static_cast<uint32_t>(c.n_layers));
  put_kv_u32(s, "llama.attention.head_count", static_cast<uint32_t>(c.n_heads));
  put_kv_u32(s, "llama.attention.head_count_kv", static_cast<uint32_t>(c.n_kv_heads));
  put_kv_u32(s, "llama.context_length", static_cast<uint32_t>(c.max_seq_len));
  put_kv_f32(s, "llama.attention.layer_norm_rms_epsilon", 1e-5f);
  std::vector<std::string> blobs;
  uint64_t off = 0;
  for (const auto& t : tensors) {
    put_str(s, t.name);
    put_u32(s, static_cast<uint32_t>(t.t.dim()));
    for (int64_t d = t.t.dim() - 1; d >= 0; --d) put_u64(s, static_cast<uint64_t>(t.t.size(d)));
    std::string blob;
    if (t.q8) {
      torch::Tensor dq;
      blob = q8_bytes(t.t, &dq);
      if (dequantized) (*dequantized)[t.name] = dq;
    } else {
      append(blob, t.t);
    }
    put_u32(s, t.q8 ? 8 : 0);
    put_u64(s, off);
    off += (blob.size() + 31) / 32 * 32;
    blob.resize((blob.size() + 31) / 32 * 32, '\0');
    blobs.push_back(blob);
  }
  s.resize((s.size() + 31) / 32 * 32, '\0');
  for (const auto& b : blobs) s += b;
  return s;
}
std::vector<GgufTensor> gguf_tensors(const LlamaWeights& ck, bool q8) {
  const LlamaConfig& c = ck.config();
  std::vector<GgufTensor> v = {{"token_embd.weight", ck.get("model.embed_tokens.weight"), q8},
                               {"output_norm.weight", ck.get("model.norm.weight")}};
  const std::pair<const char*, const char*> names[] = {
      {"attn_norm", "input_layernorm"}, {"ffn_norm", "post_attention_layernorm"}, {"attn_q", "self_attn.q_proj"},
      {"attn_k", "self_attn.k_proj"},   {"attn_v", "self_attn.v_proj"},           {"attn_output", "self_attn.o_proj"},
      {"ffn_gate", "mlp.gate_proj"},    {"ffn_up", "mlp.up_proj"},                {"ffn_down", "mlp.down_proj"}};
  for (int64_t l = 0; l < c.n_layers; ++l)
    for (const auto& [g, h] : names) {
      torch::Tensor t = ck.get(layer_tensor(l, std::string(h) + ".weight"));
      if (std::string(g) == "attn_q") t = half_to_interleaved(t, c.n_heads);
      if (std::string(g) == "attn_k") t = half_to_interleaved(t, c.n_kv_heads);
      const bool quant = q8 && t.dim() == 2 && t.size(1) % 32 == 0;
      v.push_back({"blk." + std::to_string(l) + "." + g + ".weight", t, quant});
    }
  return v;
}

class LlmFormats : public ::testing::Test {
 protected:
  void SetUp() override {
    const auto assets = ::llanim::testing::assets_dir();
    bin_ = assets / "stories260K" / "stories260K.bin";
    if (assets.empty() || !fs::exists(bin_)) GTEST_SKIP() << "test asset stories260K/stories260K.bin not found";
    ref_ = LlamaWeights::open(bin_);
    ref_states_ = LlamaModel(ref_).hidden_states({kIds}).front();
  }
  torch::Tensor states(const fs::path& p) { return LlamaModel::open(p)->hidden_states({kIds}).front(); }
  fs::path bin_;
  std::shared_ptr<LlamaWeights> ref_;
  torch::Tensor ref_states_;
  ScratchDir dir_;
};

TEST_F(LlmFormats, Llama2cV1MatchesV0) {
  fs_util::write_file_atomic(dir_ / "v1.bin", llama2c_v1(*ref_));
  const auto ck = LlamaWeights::open(dir_ / "v1.bin");
  EXPECT_EQ(ck->format(), Format::Llama2c);
  EXPECT_LE(max_abs_diff(states(dir_ / "v1.bin"), ref_states_), 1e-6);
}

TEST_F(LlmFormats, ShardedAndBf16Safetensors) {
  const LlamaConfig& c = ref_->config();
  // Two shards and an index.
  fs::create_directories(dir_ / "sharded");
  std::vector<SafetensorsEntry> a, b;
  nlohmann::json map = nlohmann::json::object();
  for (const auto& name : ref_->names()) {
    const bool first = name.find("layers.0.") != std::string::npos || name.find("layers.1.") != std::string::npos ||
                       name == "model.embed_tokens.weight";
    const auto& e = ref_->entry(name);
    (first ? a : b).push_back({name, e.shape});
    map[name] = first ? "model-00001-of-00002.safetensors" : "model-00002-of-00002.safetensors";
  }
  auto produce = [&](const SafetensorsEntry& e) { return ref_->get(e.name); };
  write_safetensors(dir_ / "sharded" / "model-00001-of-00002.safetensors", a, torch::kFloat32, produce);
  write_safetensors(dir_ / "sharded" / "model-00002-of-00002.safetensors", b, torch::kFloat32, produce);
  fs_util::write_file_atomic(dir_ / "sharded" / "model.safetensors.index.json",
                             nlohmann::json({{"metadata", {{"total_size", 0}}}, {"weight_map", map}}).dump());
  fs_util::write_file_atomic(dir_ / "sharded" / "config.json", hf_config_json(c, "float32"));
  EXPECT_LE(max_abs_diff(states(dir_ / "sharded"), ref_states_), 1e-6);
  EXPECT_LE(max_abs_diff(states(dir_ / "sharded" / "model.safetensors.index.json"), ref_states_), 1e-6);

  // bfloat16 storage equals float32 storage of the same bf16-rounded weights.
  std::vector<SafetensorsEntry> all;
  for (const auto& name : ref_->names()) all.push_back({name, ref_->entry(name).shape});
  fs::create_directories(dir_ / "bf16");
  fs::create_directories(dir_ / "rounded");
  write_safetensors(dir_ / "bf16" / "model.safetensors", all, torch::kBFloat16, produce);
  write_safetensors(dir_ / "rounded" / "model.safetensors", all, torch::kFloat32,
                    [&](const SafetensorsEntry& e) { return ref_->get(e.name).to(torch::kBFloat16).to(torch::kFloat32); });
  fs_util::write_file_atomic(dir_ / "bf16" / "config.json", hf_config_json(c, "bfloat16"));
  fs_util::write_file_atomic(dir_ / "rounded" / "config.json", hf_config_json(c, "float32"));
  EXPECT_LE(max_abs_diff(states(dir_ / "bf16"), states(dir_ / "rounded")), 1e-6);
  EXPECT_GT(max_abs_diff(states(dir_ / "bf16"), ref_states_), 0.0);  // rounding did happen

  // Missing shard.
  fs::remove(dir_ / "sharded" / "model-00002-of-00002.safetensors");
  expect_error([&] { LlamaWeights::open(dir_ / "sharded"); }, {"model.safetensors.index.json", "model-00002-of-00002.safetensors", "missing"});
}

TEST_F(LlmFormats, GgufF32AndQ8_0) {
  const LlamaConfig& c = ref_->config();
  fs_util::write_file_atomic(dir_ / "f32.gguf", gguf_file(c, gguf_tensors(*ref_, false)));
  EXPECT_LE(max_abs_diff(states(dir_ / "f32.gguf"), ref_states_), 1e-5);

  std::map<std::string, torch::Tensor> dq;
  fs_util::write_file_atomic(dir_ / "q8.gguf", gguf_file(c, gguf_tensors(*ref_, true), &dq));
  const auto ck = LlamaWeights::open(dir_ / "q8.gguf");
  ASSERT_TRUE(dq.count("token_embd.weight"));
  EXPECT_EQ(ck->entry("model.embed_tokens.weight").type, StoredType::Q8_0);
  EXPECT_LE(max_abs_diff(ck->get("model.embed_tokens.weight"), dq["token_embd.weight"]), 1e-7);
  EXPECT_LE(max_abs_diff(ck->get("model.layers.0.self_attn.q_proj.weight"),
                         ref_->get("model.layers.0.self_attn.q_proj.weight")),
            0.01);  // int8 quantisation error only; rows in the rotate-half order
  const auto q8_states = states(dir_ / "q8.gguf");
  EXPECT_TRUE(torch::isfinite(q8_states).all().item<bool>());
  EXPECT_LE(max_abs_diff(q8_states, ref_states_), 0.5);
}

TEST_F(LlmFormats, BadInputsAreClearErrors) {
  const std::string bin = fs_util::read_file(bin_);
  // Truncated llama2.c.
  fs_util::write_file_atomic(dir_ / "cut.bin", bin.substr(0, bin.size() - 1000));
  expect_error([&] { LlamaWeights::open(dir_ / "cut.bin"); }, {"cut.bin", "truncated"});
  // Trailing garbage does not match the header either.
  fs_util::write_file_atomic(dir_ / "long.bin", bin + std::string(64, '\0'));
  expect_error([&] { LlamaWeights::open(dir_ / "long.bin"); }, {"long.bin", "after the last tensor"});
  // Garbage header.
  fs_util::write_file_atomic(dir_ / "noise.bin", std::string(4096, '\xff'));
  expect_error([&] { LlamaWeights::open(dir_ / "noise.bin"); }, {"noise.bin", "not a llama2.c checkpoint"});
  // Wrong magic on a GGUF file.
  std::string gguf = gguf_file(ref_->config(), gguf_tensors(*ref_, false));
  std::string bad = gguf;
  bad[3] = 'X';
  fs_util::write_file_atomic(dir_ / "bad.gguf", bad);
  expect_error([&] { LlamaWeights::open(dir_ / "bad.gguf"); }, {"bad.gguf", "magic"});
  // A layer "number" that is not one (std::stoll's raw "stoll" escaped before).
  std::string named = gguf;
  named.replace(named.find("blk.0.attn_norm"), 15, "blk.Q.attn_norm");
  fs_util::write_file_atomic(dir_ / "name.gguf", named);
  expect_error([&] { LlamaWeights::open(dir_ / "name.gguf"); }, {"name.gguf", "tensor 'blk.Q.attn_norm.weight' has no layer number"});
  fs_util::write_file_atomic(dir_ / "cut.gguf", gguf.substr(0, gguf.size() / 2));
  expect_error([&] { LlamaWeights::open(dir_ / "cut.gguf"); }, {"cut.gguf", "past the end"});
  fs_util::write_file_atomic(dir_ / "header.gguf", gguf.substr(0, 100));
  expect_error([&] { LlamaWeights::open(dir_ / "header.gguf"); }, {"header.gguf", "truncated"});
  // Unknown format.
  fs_util::write_file_atomic(dir_ / "x.weights", std::string(64, 'a'));
  expect_error([&] { LlamaWeights::open(dir_ / "x.weights"); }, {"x.weights", "unknown checkpoint format"});
  expect_error([&] { LlamaWeights::open(dir_ / "none.bin"); }, {"none.bin", "not found"});

  // safetensors whose offsets run past the file.
  fs::create_directories(dir_ / "st");
  fs_util::write_file_atomic(dir_ / "st" / "config.json", hf_config_json(ref_->config(), "float32"));
  const std::string header = R"({"model.norm.weight":{"dtype":"F32","shape":[64],"data_offsets":[0,256]},)"
                             R"("model.embed_tokens.weight":{"dtype":"F32","shape":[512,64],"data_offsets":[256,131328]}})";
  std::string st(8, '\0');
  const uint64_t n = header.size();
  std::memcpy(st.data(), &n, 8);
  st += header + std::string(1024, '\0');
  fs_util::write_file_atomic(dir_ / "st" / "model.safetensors", st);
  expect_error([&] { LlamaWeights::open(dir_ / "st"); }, {"model.safetensors", "model.embed_tokens.weight", "past the end"});
  // Header length beyond the file; header not JSON; offsets inconsistent with the shape.
  std::string huge(8, '\0');
  const uint64_t big = 1ull << 40;
  std::memcpy(huge.data(), &big, 8);
  fs_util::write_file_atomic(dir_ / "st" / "model.safetensors", huge + "{}");
  expect_error([&] { LlamaWeights::open(dir_ / "st"); }, {"model.safetensors", "header"});
  std::string junk(8, '\0');
  const uint64_t four = 4;
  std::memcpy(junk.data(), &four, 8);
  fs_util::write_file_atomic(dir_ / "st" / "model.safetensors", junk + "{abc" + std::string(16, '\0'));
  expect_error([&] { LlamaWeights::open(dir_ / "st"); }, {"model.safetensors", "JSON"});
  // Missing config.json.
  fs::remove(dir_ / "st" / "config.json");
  expect_error([&] { LlamaWeights::open(dir_ / "st"); }, {"config.json", "not found"});
}

TEST_F(LlmFormats, TokenizerVocabularyMismatch) {
  const auto assets = ::llanim::testing::assets_dir();
  const fs::path llama_tok = assets / "llama2-tokenizer" / "tokenizer.model";
  const fs::path tok512 = assets / "stories260K" / "tok512.model";
  const fs::path gguf = assets / "gguf-tiny-random" / "llama-2-tiny-random.gguf";
  if (!fs::exists(llama_tok) || !fs::exists(tok512) || !fs::exists(gguf)) GTEST_SKIP() << "tokenizer assets not found";
  expect_error([&] { TextEmbedder(std::make_shared<LlamaModel>(ref_), Tokenizer::load(llama_tok)); },
               {"tokenizer.model", "32000", "512", "does not match"});
  expect_error([&] { check_tokenizer_matches(Tokenizer::load(tok512), *LlamaWeights::open(gguf)); },
               {"tok512.model", "does not match"});
  EXPECT_NO_THROW(TextEmbedder(std::make_shared<LlamaModel>(ref_), Tokenizer::load(tok512)));
}

}  // namespace
}  // namespace llanim::llm
