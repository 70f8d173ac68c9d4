// Hugging Face safetensors checkpoints (docs/formats.md): a u64 little-endian header size, a JSON header
// {name: {dtype, shape, data_offsets: [begin, end]}, "__metadata__": {...}} and the raw data,
// offsets relative to the end of the header. Sharded models list their files in
// model.safetensors.index.json ({"weight_map": {name: file}}). The model's sizes come from the
// config.json beside the weights (Hugging Face LlamaConfig defaults where a key is absent:
// rms_norm_eps 1e-6, rope_theta 10000, num_key_value_heads = num_attention_heads, untied).
// q/k rows are already in Hugging Face's rotate-half order. Also the writer used by
// `make-tiny-llm` and `bench llm`.
#include <algorithm>
#include <cstdio>
#include <optional>
#include <cstring>
#include <set>

#include <ATen/CPUGeneratorImpl.h>
#include <nlohmann/json.hpp>

#include "core/llm/llama_weights.h"
#include "core/util/dtype.h"
#include "core/util/error.h"
#include "core/util/fs.h"
#include "core/util/json_file.h"

namespace llanim::llm {

namespace {

using nlohmann::json;

json read_json(const fs::path& p, const std::string& what) {
  std::error_code ec;
  if (!fs::is_regular_file(p, ec)) fail(p, what + " not found");
  return read_json_file(p);
}

// Reads one safetensors file's header into `entries` (only names accepted by `want`, when given).
void read_shard(const fs::path& file, std::map<std::string, TensorEntry>& entries,
                const std::set<std::string>* want) {
  auto map = MappedFile::open(file);
  const uint64_t size = map->size();
  if (size < 8) fail(file, "truncated safetensors file (" + std::to_string(size) + " bytes)");
  uint64_t n;
  std::memcpy(&n, map->data(), 8);
  if (n > size - 8)
    fail(file, "not a safetensors file or truncated: header of " + std::to_string(n) + " bytes, file has " +
                   std::to_string(size));
  json h;
  try {
    h = json::parse(reinterpret_cast<const char*>(map->data()) + 8, reinterpret_cast<const char*>(map->data()) + 8 + n);
  } catch (const json::exception& e) {
    fail(file, "safetensors header is not valid JSON (wrong format?): " + json_error_text(e));
  }
  if (!h.is_object()) fail(file, "safetensors header is not a JSON object");
  const uint64_t data_start = 8 + n, data_size = size - data_start;
  for (auto it = h.begin(); it != h.end(); ++it) {
    if (it.key() == "__metadata__") continue;
    if (want && !want->count(it.key())) continue;
    const json& t = it.value();
    try {
      const std::string dtype = t.at("dtype").get<std::string>();
      TensorEntry e;
      size_t elem = 4;
      if (dtype == "F32") {
        e.type = StoredType::F32;
      } else if (dtype == "F16") {
        e.type = StoredType::F16;
        elem = 2;
      } else if (dtype == "BF16") {
        e.type = StoredType::BF16;
        elem = 2;
      } else {
        fail(file, "tensor " + it.key() + ": dtype " + dtype + " not supported (F32, F16, BF16)");
      }
      e.shape = t.at("shape").get<std::vector<int64_t>>();
      const auto offs = t.at("data_offsets").get<std::vector<uint64_t>>();
      if (offs.size() != 2 || offs[1] < offs[0]) fail(file, "tensor " + it.key() + ": bad data_offsets");
      uint64_t count = 1;
      for (int64_t d : e.shape) {
        if (d < 0) fail(file, "tensor " + it.key() + ": negative dimension");
        count *= static_cast<uint64_t>(d);
      }
      if (offs[1] - offs[0] != count * elem)
        fail(file, "tensor " + it.key() + ": data_offsets span " + std::to_string(offs[1] - offs[0]) +
                       " bytes, shape and dtype need " + std::to_string(count * elem));
      if (offs[1] > data_size)
        fail(file, "tensor " + it.key() + ": data_offsets [" + std::to_string(offs[0]) + ", " + std::to_string(offs[1]) +
                       ") run past the end of the data (" + std::to_string(data_size) + " bytes; truncated file?)");
      e.file = map;
      e.offset = data_start + offs[0];
      e.nbytes = offs[1] - offs[0];
      entries[it.key()] = e;
    } catch (const json::exception& ex) {
      fail(file, "tensor " + it.key() + ": bad header entry: " + json_error_text(ex));
    }
  }
}

int64_t get_int(const json& j, const fs::path& p, const char* key, std::optional<int64_t> dflt = std::nullopt) {
  if (!j.contains(key) || j.at(key).is_null()) {
    if (dflt) return *dflt;
    fail(p, std::string("missing key ") + key);
  }
  if (!j.at(key).is_number_integer()) fail(p, std::string(key) + " must be an integer");
  return j.at(key).get<int64_t>();
}

double get_num(const json& j, const fs::path& p, const char* key, double dflt) {
  if (!j.contains(key) || j.at(key).is_null()) return dflt;
  if (!j.at(key).is_number()) fail(p, std::string(key) + " must be a number");
  return j.at(key).get<double>();
}

bool get_flag(const json& j, const fs::path& p, const char* key, bool dflt) {
  if (!j.contains(key) || j.at(key).is_null()) return dflt;
  if (!j.at(key).is_boolean()) fail(p, std::string(key) + " must be true or false, not " + j.at(key).dump());
  return j.at(key).get<bool>();
}

LlamaConfig parse_config(const fs::path& p) {
  const json j = read_json(p, "config.json (the model's Hugging Face config)");
  if (j.contains("model_type") && j["model_type"] != "llama")
    fail(p, "model_type " + j["model_type"].dump() + " is not supported (llama)");
  if (j.contains("hidden_act") && j["hidden_act"] != "silu")
    fail(p, "hidden_act " + j["hidden_act"].dump() + " is not supported (silu)");
  if (get_flag(j, p, "attention_bias", false) || get_flag(j, p, "mlp_bias", false))
    fail(p, "attention/mlp biases are not supported");
  if (j.contains("rope_scaling") && !j["rope_scaling"].is_null())
    fail(p, "rope_scaling " + j["rope_scaling"].dump() + " is not supported");
  LlamaConfig c;
  c.dim = get_int(j, p, "hidden_size");
  c.hidden_dim = get_int(j, p, "intermediate_size");
  c.n_layers = get_int(j, p, "num_hidden_layers");
  c.n_heads = get_int(j, p, "num_attention_heads");
  c.n_kv_heads = get_int(j, p, "num_key_value_heads", c.n_heads);
  c.head_dim = get_int(j, p, "head_dim", c.n_heads > 0 ? c.dim / c.n_heads : 0);
  c.vocab_size = get_int(j, p, "vocab_size");
  c.max_seq_len = get_int(j, p, "max_position_embeddings", 2048);
  c.rms_eps = get_num(j, p, "rms_norm_eps", 1e-6);
  c.rope_theta = get_num(j, p, "rope_theta", 10000.0);
  c.tied_embeddings = get_flag(j, p, "tie_word_embeddings", false);
  c.bos_id = j.contains("bos_token_id") && j["bos_token_id"].is_number_integer() ? j["bos_token_id"].get<int64_t>() : 1;
  c.eos_id = j.contains("eos_token_id") && j["eos_token_id"].is_number_integer() ? j["eos_token_id"].get<int64_t>() : 2;
  c.validate(p);
  return c;
}

}  // namespace

std::shared_ptr<LlamaWeights> LlamaWeights::open_safetensors(const fs::path& path) {
  std::error_code ec;
  fs::path dir, single, index;
  if (fs::is_directory(path, ec)) {
    dir = path;
    if (fs::exists(dir / "model.safetensors.index.json", ec)) index = dir / "model.safetensors.index.json";
    else if (fs::exists(dir / "model.safetensors", ec)) single = dir / "model.safetensors";
    else fail(path, "no model.safetensors or model.safetensors.index.json in this directory");
  } else if (path.extension() == ".json") {
    index = path;
    dir = path.parent_path();
  } else {
    single = path;
    dir = path.parent_path();
  }
  auto ckpt = std::make_shared<LlamaWeights>();
  ckpt->path_ = path;
  ckpt->format_ = Format::Safetensors;
  const fs::path config_file = dir / "config.json";
  ckpt->config_ = parse_config(config_file);
  if (!single.empty()) {
    read_shard(single, ckpt->entries_, nullptr);
    ckpt->files_ = {single};
  } else {
    const json j = read_json(index, "safetensors index");
    if (!j.contains("weight_map") || !j["weight_map"].is_object())
      fail(index, "safetensors index has no weight_map object");
    std::map<std::string, std::set<std::string>> by_file;
    for (auto it = j["weight_map"].begin(); it != j["weight_map"].end(); ++it) {
      if (!it.value().is_string()) fail(index, "weight_map entry " + it.key() + " is not a file name");
      by_file[it.value().get<std::string>()].insert(it.key());
    }
    for (const auto& [name, tensors] : by_file) {
      const fs::path shard = dir / name;
      if (!fs::is_regular_file(shard, ec))
        fail(index, "shard " + name + " (holding " + *tensors.begin() + ", ...) is missing: " + shard.string());
      read_shard(shard, ckpt->entries_, &tensors);
      for (const auto& t : tensors)
        if (!ckpt->entries_.count(t)) fail(shard, "tensor " + t + " listed in the index is not in this shard");
      ckpt->files_.push_back(shard);
    }
  }
  ckpt->files_.push_back(config_file);
  ckpt->validate_tensors();
  return ckpt;
}

void write_safetensors(const fs::path& path, const std::vector<SafetensorsEntry>& entries, torch::Dtype dtype,
                       const std::function<torch::Tensor(const SafetensorsEntry&)>& produce) {
  const char* tag = dtype == torch::kFloat32 ? "F32" : dtype == torch::kFloat16 ? "F16" : dtype == torch::kBFloat16 ? "BF16" : nullptr;
  if (!tag) throw Error("write_safetensors: dtype must be float32, float16 or bfloat16");
  const uint64_t elem = dtype == torch::kFloat32 ? 4 : 2;
  std::vector<SafetensorsEntry> sorted = entries;
  std::sort(sorted.begin(), sorted.end(), [](const auto& a, const auto& b) { return a.name < b.name; });
  json h = json::object();
  h["__metadata__"] = {{"format", "pt"}};
  uint64_t off = 0;
  for (const auto& e : sorted) {
    uint64_t n = elem;
    for (int64_t d : e.shape) n *= static_cast<uint64_t>(d);
    h[e.name] = {{"dtype", tag}, {"shape", e.shape}, {"data_offsets", {off, off + n}}};
    off += n;
  }
  std::string header = h.dump();
  while ((8 + header.size()) % 8 != 0) header += ' ';
  fs_util::produce_atomic(path, [&](const fs::path& tmp) {
    std::FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) fail(tmp, "cannot open for writing");
    bool ok = true;
    const uint64_t n = header.size();
    ok = ok && std::fwrite(&n, 8, 1, f) == 1;
    ok = ok && std::fwrite(header.data(), 1, header.size(), f) == header.size();
    for (const auto& e : sorted) {
      torch::Tensor t = produce(e).to(dtype).contiguous();
      if (std::vector<int64_t>(t.sizes().begin(), t.sizes().end()) != e.shape) {
        std::fclose(f);
        fail(path, "write_safetensors: produced tensor " + e.name + " has the wrong shape");
      }
      const size_t bytes = static_cast<size_t>(t.numel()) * elem;
      ok = ok && std::fwrite(t.data_ptr(), 1, bytes, f) == bytes;
    }
    ok = std::fflush(f) == 0 && ok;
    std::fclose(f);
    if (!ok) fail(path, "write failed (disk full?)");
  });
}

std::string hf_config_json(const LlamaConfig& c, const std::string& torch_dtype) {
  json j = {{"architectures", {"LlamaForCausalLM"}},
            {"model_type", "llama"},
            {"hidden_act", "silu"},
            {"hidden_size", c.dim},
            {"intermediate_size", c.hidden_dim},
            {"num_hidden_layers", c.n_layers},
            {"num_attention_heads", c.n_heads},
            {"num_key_value_heads", c.n_kv_heads},
            {"vocab_size", c.vocab_size},
            {"max_position_embeddings", c.max_seq_len},
            {"rms_norm_eps", c.rms_eps},
            {"rope_theta", c.rope_theta},
            {"tie_word_embeddings", c.tied_embeddings},
            {"bos_token_id", c.bos_id},
            {"eos_token_id", c.eos_id},
            {"torch_dtype", torch_dtype}};
  if (c.head_dim != c.dim / c.n_heads) j["head_dim"] = c.head_dim;
  return j.dump(2) + "\n";
}

void write_random_llama(const fs::path& dir, const LlamaConfig& c, torch::Dtype dtype, uint64_t seed,
                        double init_std) {
  c.validate(dir / "config.json");
  const int64_t q = c.n_heads * c.head_dim, kv = c.n_kv_heads * c.head_dim;
  std::vector<SafetensorsEntry> entries = {{"model.embed_tokens.weight", {c.vocab_size, c.dim}},
                                           {"model.norm.weight", {c.dim}}};
  if (!c.tied_embeddings) entries.push_back({"lm_head.weight", {c.vocab_size, c.dim}});
  for (int64_t l = 0; l < c.n_layers; ++l) {
    entries.push_back({layer_tensor(l, "input_layernorm.weight"), {c.dim}});
    entries.push_back({layer_tensor(l, "post_attention_layernorm.weight"), {c.dim}});
    entries.push_back({layer_tensor(l, "self_attn.q_proj.weight"), {q, c.dim}});
    entries.push_back({layer_tensor(l, "self_attn.k_proj.weight"), {kv, c.dim}});
    entries.push_back({layer_tensor(l, "self_attn.v_proj.weight"), {kv, c.dim}});
    entries.push_back({layer_tensor(l, "self_attn.o_proj.weight"), {c.dim, q}});
    entries.push_back({layer_tensor(l, "mlp.gate_proj.weight"), {c.hidden_dim, c.dim}});
    entries.push_back({layer_tensor(l, "mlp.up_proj.weight"), {c.hidden_dim, c.dim}});
    entries.push_back({layer_tensor(l, "mlp.down_proj.weight"), {c.dim, c.hidden_dim}});
  }
  auto gen = at::detail::createCPUGenerator(seed);
  fs::create_directories(dir);
  write_safetensors(dir / "model.safetensors", entries, dtype, [&](const SafetensorsEntry& e) {
    if (e.shape.size() == 1) return torch::ones(e.shape, torch::kFloat32);
    return torch::randn(e.shape, gen, torch::kFloat32).mul_(init_std);
  });
  fs_util::write_file_atomic(dir / "config.json", hf_config_json(c, float_dtype_name(dtype)));
}

}  // namespace llanim::llm
