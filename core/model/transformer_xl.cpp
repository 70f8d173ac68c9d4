// Cross-attentive Transformer-XL (transformer_xl.h).
#include "core/model/transformer_xl.h"

#include "core/model/dropout.h"
#include "core/model/mixed_linear.h"
#include "core/model/positional_embedding.h"
#include "core/model/relative_attention.h"
#include "core/util/error.h"

namespace llanim::model {

TransformerXLImpl::TransformerXLImpl(const ModelConfig& cfg) : cfg_(cfg) {
  cfg.validate();
  if (cfg.d_model % 2 != 0) fail_config("model.d_model", "must be even (sinusoid positions), got " +
                                        std::to_string(cfg.d_model));
  r_w_bias = register_parameter("r_w_bias", torch::empty({cfg.n_head, cfg.d_head}));
  r_r_bias = register_parameter("r_r_bias", torch::empty({cfg.n_head, cfg.d_head}));
  {
    torch::NoGradGuard no_grad;
    r_w_bias.normal_(0.0, cfg.init_std);
    r_r_bias.normal_(0.0, cfg.init_std);
  }
  self_layers = register_module("self_layers", torch::nn::ModuleList());
  for (int64_t l = 0; l < cfg.n_self_layers; ++l)
    self_layers->push_back(
        SelfAttentionLayer(cfg.d_model, cfg.n_head, cfg.d_head, cfg.d_inner, cfg.dropout, cfg.dropatt));
  cross_layers = register_module("cross_layers", torch::nn::ModuleList());
  for (int64_t l = 0; l < cfg.n_cross_layers; ++l)
    cross_layers->push_back(
        CrossAttentionLayer(cfg.d_model, cfg.n_head, cfg.d_head, cfg.d_inner, cfg.dropout, cfg.dropatt));
}

torch::Tensor TransformerXLImpl::position_table(int64_t klen, const torch::TensorOptions& options) {
  const auto key = std::make_pair(klen, static_cast<int>(c10::typeMetaToScalarType(options.dtype())));
  auto it = positions_.find(key);
  if (it == positions_.end())
    it = positions_.emplace(key, sinusoid_embedding(relative_distances(klen, options), cfg_.d_model)).first;
  return it->second;
}

void TransformerXLImpl::check_memory(const Memory& memory, int64_t B) const {
  if (memory.empty()) return;
  const int64_t L = cfg_.n_layers(), M = memory.length();
  if (static_cast<int64_t>(memory.hidden.size()) != L)
    throw Error("model memory: expected " + std::to_string(L) + " layers, got " + std::to_string(memory.hidden.size()));
  for (const auto& h : memory.hidden)
    if (!h.defined() || h.dim() != 3 || h.size(0) != B || h.size(1) != M || h.size(2) != cfg_.d_model)
      throw Error("model memory: every layer must be (" + std::to_string(B) + ", " + std::to_string(M) + ", " +
                  std::to_string(cfg_.d_model) + ")");
  if (!memory.clip_ids.defined() || memory.clip_ids.sizes() != torch::IntArrayRef({B, M}) ||
      memory.clip_ids.scalar_type() != torch::kInt64)
    throw Error("model memory: clip_ids must be int64 (" + std::to_string(B) + ", " + std::to_string(M) + ")");
}

BackboneOutput TransformerXLImpl::forward(const torch::Tensor& main, const torch::Tensor& interlocutor,
                                          const torch::Tensor& clip_ids, const Memory& memory) {
  const int64_t B = main.size(0), W = main.size(1);
  check_memory(memory, B);
  const int64_t M = memory.length(), K = M + W, n_self = cfg_.n_self_layers, n_cross = cfg_.n_cross_layers;
  const bool train = is_training();
  // Keys/values are cached only where they cannot change before the next call.
  const bool inference = !train && !torch::GradMode::is_enabled();
  const bool use_cache = inference && static_cast<int64_t>(memory.kv.size()) == n_self + n_cross;

  const auto key_clip = M > 0 ? torch::cat({memory.clip_ids, clip_ids}, 1) : clip_ids;
  const AttentionContext ctx{
      /*r_emb=*/model::dropout(position_table(K, main.options()), cfg_.dropout, train),  // (K + 1, d)
      r_w_bias, r_r_bias,
      /*mask=*/attention_mask(clip_ids, key_clip, cfg_.attention_window())};           // (B, W, K)

  const auto mem_of = [&](int64_t l) { return M > 0 ? memory.hidden[l] : torch::Tensor(); };
  const auto cache_of = [&](int64_t l) {
    return use_cache && memory.kv[l].defined() && memory.kv[l].size(1) == M ? memory.kv[l] : torch::Tensor();
  };
  std::vector<torch::Tensor> inputs;   // what each layer keeps as memory
  std::vector<torch::Tensor> kvs(n_self + n_cross);
  inputs.reserve(n_self + n_cross);

  auto core = model::dropout(main, cfg_.dropout, train);
  for (int64_t l = 0; l < n_self; ++l) {
    inputs.push_back(core);
    core = self_layers[l]->as<SelfAttentionLayer>()->forward(core, ctx,
                                                             {mem_of(l), cache_of(l), inference ? &kvs[l] : nullptr});
  }
  torch::Tensor out = core;
  if (n_cross > 0) {
    if (!interlocutor.defined() || interlocutor.sizes() != main.sizes())
      throw Error("model: the interlocutor's inputs must have the main agent's shape " + c10::str(main.sizes()));
    const auto enc_out = core;
    auto stream = model::dropout(interlocutor, cfg_.dropout, train);
    const bool main_memory = cfg_.cross_memory == ModelConfig::CrossMemory::Main;
    for (int64_t c = 0; c < n_cross; ++c) {
      const int64_t l = n_self + c;
      // The first cross layer's memory is the encoder output (UEA) or the interlocutor's input.
      // In the UEA form the current frames' keys/values come from the interlocutor, while as
      // memory the same frames contribute kv_net(enc_out): that is what is cached (one product on
      // the current frames instead of one on the whole memory in the next call).
      const bool mixed = c == 0 && main_memory;
      inputs.push_back(mixed ? enc_out : stream);
      auto& layer = *cross_layers[c]->as<CrossAttentionLayer>();
      if (mixed && inference) {
        const auto kv_enc = mixed_linear(enc_out, layer.attention->kv_net);
        const auto cached = cache_of(l);
        kvs[l] = cached.defined() ? torch::cat({cached, kv_enc}, 1) : (M > 0 ? torch::Tensor() : kv_enc);
      }
      stream = layer.forward(enc_out, stream, ctx, {mem_of(l), cache_of(l), inference && !mixed ? &kvs[l] : nullptr});
    }
    out = stream;
  }

  BackboneOutput result;
  result.hidden = model::dropout(out, cfg_.dropout, train);
  // The next memory: the last mem_len frames of [memory, inputs], detached.
  const int64_t keep = std::min<int64_t>(cfg_.mem_len, K), from = K - keep;
  if (keep > 0) {
    torch::NoGradGuard no_grad;
    for (int64_t l = 0; l < n_self + n_cross; ++l) {
      const auto all = M > 0 ? torch::cat({memory.hidden[l], inputs[l].detach()}, 1) : inputs[l].detach();
      result.memory.hidden.push_back(all.narrow(1, from, keep).contiguous());
    }
    result.memory.clip_ids = key_clip.narrow(1, from, keep).contiguous();
    if (inference) {
      result.memory.kv.resize(n_self + n_cross);
      for (int64_t l = 0; l < n_self + n_cross; ++l)
        if (kvs[l].defined()) result.memory.kv[l] = kvs[l].narrow(1, from, keep).contiguous();
    }
  }
  return result;
}

}  // namespace llanim::model
