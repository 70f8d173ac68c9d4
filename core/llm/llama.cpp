// Llama forward pass (see llama.h). All sequences of a batch are concatenated along the token
// axis for the matrix products (one large GEMM per weight, in row chunks), and attention runs
// per sequence in query blocks with a causal mask.
#include "core/llm/llama.h"

#include <chrono>
#include <cmath>
#include <cstdio>

#include "core/config/config.h"
#include "core/model/bf16_gemm.h"
#include "core/model/precision.h"
#include "core/model/thread_governor.h"
#include "core/util/error.h"
#include "core/util/memory_usage.h"

namespace llanim::llm {

int64_t auto_resident_mb() {
  const int64_t bytes = sysinfo::physical_memory_bytes();
  if (bytes <= 0) return 4096;
  return static_cast<int64_t>(static_cast<double>(bytes) * 2.0 / 3.0 / (1024.0 * 1024.0));
}

LlamaOptions LlamaOptions::from_config(const config::Config& cfg) {
  LlamaOptions o;
  const std::string resident = cfg.get_string("llm.resident_mb");
  if (resident == "auto") {
    o.resident_mb = kAutoResident;
  } else {
    size_t used = 0;
    try {
      o.resident_mb = std::stoll(resident, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (used != resident.size() || o.resident_mb < 0)
      fail_config("llm.resident_mb", "expects auto or a number of MB >= 0, got '" + resident + "'");
  }
  o.chunk_rows = cfg.get_int("llm.chunk_tokens");
  if (o.chunk_rows <= 0) fail_config("llm.chunk_tokens", "must be positive, got " + std::to_string(o.chunk_rows));
  o.bf16 = model::choose_precision(cfg).precision == model::Precision::BF16Mixed;
  return o;
}

LlamaModel::LlamaModel(std::shared_ptr<LlamaWeights> checkpoint, LlamaOptions options)
    : ckpt_(std::move(checkpoint)), options_(options) {
  const double bytes = options_.bf16 ? 2.0 : 4.0;
  const double mb = static_cast<double>(config().parameters()) * bytes / (1024.0 * 1024.0);
  const int64_t limit = options_.resident_mb == LlamaOptions::kAutoResident ? auto_resident_mb() : options_.resident_mb;
  resident_ = mb <= static_cast<double>(limit);
  char line[200];
  std::snprintf(line, sizeof line, "%.*f MB of %s weights %s llm.resident_mb (%s%lld MB): %s", mb < 10 ? 2 : 0, mb,
                options_.bf16 ? "bf16" : "float32", resident_ ? "within" : "above",
                options_.resident_mb == LlamaOptions::kAutoResident ? "auto, two thirds of memory: " : "",
                static_cast<long long>(limit), resident_ ? "resident" : "read layer by layer");
  residency_ = line;
}

std::string LlamaModel::residency() const { return residency_; }

std::shared_ptr<LlamaModel> LlamaModel::open(const fs::path& path, LlamaOptions options) {
  return std::make_shared<LlamaModel>(LlamaWeights::open(path), options);
}

LlamaModel::LayerWeights LlamaModel::load_layer(int64_t l) const {
  const auto t0 = std::chrono::steady_clock::now();
  const LlamaWeights& c = *ckpt_;
  auto norm = [&](const char* s) {
    torch::Tensor t = c.get(layer_tensor(l, s));
    // Resident float32 weights must not stay views of the mapping (its pages would count twice).
    return resident_ && c.entry(layer_tensor(l, s)).type == StoredType::F32 ? t.clone() : t;
  };
  // In bf16 a bf16 checkpoint's projections stay views of the mapping: resident, its pages are the
  // weights (nothing is converted or copied).
  auto g = [&](const char* s) { return options_.bf16 ? c.get_bf16(layer_tensor(l, s)) : norm(s); };
  LayerWeights w;
  w.attn_norm = norm("input_layernorm.weight");
  w.ffn_norm = norm("post_attention_layernorm.weight");
  w.wq = g("self_attn.q_proj.weight");
  w.wk = g("self_attn.k_proj.weight");
  w.wv = g("self_attn.v_proj.weight");
  w.wo = g("self_attn.o_proj.weight");
  w.w_gate = g("mlp.gate_proj.weight");
  w.w_up = g("mlp.up_proj.weight");
  w.w_down = g("mlp.down_proj.weight");
  timing_.weights_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return w;
}

LlamaModel::Timing LlamaModel::timing() const { return timing_; }

namespace {
const char* const kLayerTensors[] = {"input_layernorm.weight", "post_attention_layernorm.weight",
                                     "self_attn.q_proj.weight", "self_attn.k_proj.weight",
                                     "self_attn.v_proj.weight", "self_attn.o_proj.weight",
                                     "mlp.gate_proj.weight", "mlp.up_proj.weight", "mlp.down_proj.weight"};
}

void LlamaModel::release_layer(int64_t l) const {
  for (const char* s : kLayerTensors) ckpt_->release(layer_tensor(l, s));
}

const LlamaModel::LayerWeights& LlamaModel::layer_weights(int64_t l, LayerWeights& scratch) const {
  if (!resident_) {
    scratch = load_layer(l);
    return scratch;
  }
  std::lock_guard<std::mutex> lock(mutex_);
  if (cache_.empty()) cache_.resize(static_cast<size_t>(config().n_layers));
  auto& slot = cache_[static_cast<size_t>(l)];
  if (!slot.wq.defined()) slot = load_layer(l);
  return slot;
}

torch::Tensor LlamaModel::final_norm_weight() const { return ckpt_->get("model.norm.weight"); }

namespace {

// out (n, rows of w) = beta out + x w^T: x (n, in) float32, w (out, in) float32 or bf16; with a bf16
// weight x is rounded to bf16 and the product accumulates in float32 (bf16_gemm.h). `out` is a
// contiguous row block.
void project(torch::Tensor& out, const torch::Tensor& x, const torch::Tensor& w, float beta = 0.0f) {
  if (w.scalar_type() != torch::kBFloat16) {
    if (beta == 0.0f) torch::mm_out(out, x, w.t());
    else out.addmm_(x, w.t(), beta);
    return;
  }
  const int64_t n = x.size(0), in = x.size(1), rows = w.size(0);
  const auto xb = model::to_bf16(x);
  model::gemm_bf16(false, true, n, rows, in, 1.0f, xb.data_ptr<at::BFloat16>(), in, w.data_ptr<at::BFloat16>(),
                   w.stride(0), beta, out.data_ptr<float>(), out.stride(0));
}

torch::Tensor project(const torch::Tensor& x, const torch::Tensor& w) {
  auto out = torch::empty({x.size(0), w.size(0)}, x.options().dtype(torch::kFloat32));
  project(out, x, w);
  return out;
}

// x: (N, D); w: (D,). Hugging Face LlamaRMSNorm in float32.
torch::Tensor rms_norm(const torch::Tensor& x, const torch::Tensor& w, double eps) {
  return x * torch::rsqrt(x.pow(2).mean(-1, true) + eps) * w;
}

// cos/sin tables (T, head_dim) for rotate-half RoPE, computed in float64 then rounded.
std::pair<torch::Tensor, torch::Tensor> rope_tables(int64_t T, int64_t head_dim, double theta) {
  auto opts = torch::TensorOptions().dtype(torch::kFloat64);
  const auto inv = torch::pow(theta, -torch::arange(0, head_dim, 2, opts) / static_cast<double>(head_dim));
  const auto ang = torch::outer(torch::arange(T, opts), inv);  // (T, hd/2)
  const auto emb = torch::cat({ang, ang}, 1);                   // (T, hd)
  return {emb.cos().to(torch::kFloat32), emb.sin().to(torch::kFloat32)};
}

// x: (T, H, hd); cos/sin: (T, hd). q*cos + rotate_half(q)*sin with rotate_half = [-x2, x1].
torch::Tensor apply_rope(const torch::Tensor& x, const torch::Tensor& cos, const torch::Tensor& sin) {
  const int64_t half = x.size(2) / 2;
  const auto x1 = x.narrow(2, 0, half), x2 = x.narrow(2, half, half);
  const auto rot = torch::cat({-x2, x1}, 2);
  return x * cos.unsqueeze(1) + rot * sin.unsqueeze(1);
}

}  // namespace

std::vector<torch::Tensor> LlamaModel::hidden_states(const std::vector<std::vector<int64_t>>& sequences,
                                                     int64_t layer) const {
  torch::NoGradGuard no_grad;
  const LlamaConfig& c = config();
  if (layer < 0) layer = c.n_layers;
  if (layer > c.n_layers)
    fail(ckpt_->path(), "layer " + std::to_string(layer) + " requested, the model has " + std::to_string(c.n_layers));
  std::vector<int64_t> offsets{0}, all;
  int64_t max_len = 0;
  for (const auto& s : sequences) {
    if (s.empty()) throw Error("LlamaModel: empty token sequence");
    if (static_cast<int64_t>(s.size()) > c.max_seq_len)
      fail(ckpt_->path(), "sequence of " + std::to_string(s.size()) + " tokens exceeds the context length " +
                              std::to_string(c.max_seq_len));
    all.insert(all.end(), s.begin(), s.end());
    offsets.push_back(static_cast<int64_t>(all.size()));
    max_len = std::max<int64_t>(max_len, static_cast<int64_t>(s.size()));
  }
  std::vector<torch::Tensor> out;
  if (all.empty()) return out;
  const int64_t N = static_cast<int64_t>(all.size());
  const auto ids = torch::from_blob(all.data(), {N}, torch::kInt64).clone();
  torch::Tensor x = ckpt_->rows("model.embed_tokens.weight", ids).clone();  // (N, D)

  const int64_t H = c.n_heads, KV = c.n_kv_heads, hd = c.head_dim, rep = H / KV;
  const int64_t Q = H * hd, KVD = KV * hd;
  const int64_t chunk = std::max<int64_t>(1, options_.chunk_rows);
  const auto [cos, sin] = rope_tables(max_len, hd, c.rope_theta);
  const double scale = 1.0 / std::sqrt(static_cast<double>(hd));
  const auto causal = torch::ones({max_len, max_len}, torch::kBool).triu(1);  // true above the diagonal

  for (int64_t l = 0; l < layer && l < c.n_layers; ++l) {
    model::adapt_threads();   // a long forward pass follows the free cores (thread_governor.h)
    LayerWeights scratch;
    const LayerWeights& w = layer_weights(l, scratch);
    if (!resident_ && l + 1 < layer)  // read the next layer from disk while this one computes
      for (const char* s : kLayerTensors) ckpt_->prefetch(layer_tensor(l + 1, s));
    const auto t0 = std::chrono::steady_clock::now();
    // Attention: q, k, v projections of every token (written in place, chunk by chunk), then
    // causal attention per sequence.
    torch::Tensor qa = torch::empty({N, Q}, torch::kFloat32), ka = torch::empty({N, KVD}, torch::kFloat32),
                  va = torch::empty({N, KVD}, torch::kFloat32);
    for (int64_t r = 0; r < N; r += chunk) {
      const int64_t n = std::min(chunk, N - r);
      const auto h = rms_norm(x.narrow(0, r, n), w.attn_norm, c.rms_eps);
      auto qr = qa.narrow(0, r, n), kr = ka.narrow(0, r, n), vr = va.narrow(0, r, n);
      project(qr, h, w.wq);
      project(kr, h, w.wk);
      project(vr, h, w.wv);
    }
    torch::Tensor attn = torch::empty({N, Q}, torch::kFloat32);
    for (size_t s = 0; s + 1 < offsets.size(); ++s) {
      const int64_t o = offsets[s], T = offsets[s + 1] - offsets[s];
      const auto cs = cos.narrow(0, 0, T), sn = sin.narrow(0, 0, T);
      const auto q = apply_rope(qa.narrow(0, o, T).view({T, H, hd}), cs, sn).permute({1, 0, 2});  // (H, T, hd)
      auto k = apply_rope(ka.narrow(0, o, T).view({T, KV, hd}), cs, sn).permute({1, 0, 2});       // (KV, T, hd)
      auto v = va.narrow(0, o, T).view({T, KV, hd}).permute({1, 0, 2});
      if (rep > 1) {  // grouped-query attention: query head h reads kv head h / rep
        k = k.unsqueeze(1).expand({KV, rep, T, hd}).reshape({H, T, hd});
        v = v.unsqueeze(1).expand({KV, rep, T, hd}).reshape({H, T, hd});
      } else {
        k = k.contiguous();
        v = v.contiguous();
      }
      const auto kt = k.transpose(1, 2);  // (H, hd, T)
      for (int64_t b0 = 0; b0 < T; b0 += options_.attention_block) {
        const int64_t B = std::min(options_.attention_block, T - b0), keys = b0 + B;
        auto scores = torch::bmm(q.narrow(1, b0, B), kt.narrow(2, 0, keys)).mul_(scale);  // (H, B, keys)
        scores.masked_fill_(causal.narrow(0, b0, B).narrow(1, 0, keys).unsqueeze(0), -INFINITY);
        const auto ctx = torch::bmm(torch::softmax(scores, -1), v.narrow(1, 0, keys));  // (H, B, hd)
        attn.narrow(0, o + b0, B).copy_(ctx.permute({1, 0, 2}).reshape({B, Q}));
      }
    }
    qa = ka = va = torch::Tensor();
    for (int64_t r = 0; r < N; r += chunk) {
      const int64_t n = std::min(chunk, N - r);
      auto xr = x.narrow(0, r, n);
      project(xr, attn.narrow(0, r, n), w.wo, 1.0f);
      // SwiGLU feed-forward: down(silu(gate(h)) * up(h)).
      const auto h = rms_norm(xr, w.ffn_norm, c.rms_eps);
      auto a = project(h, w.w_gate);
      torch::silu_(a).mul_(project(h, w.w_up));
      project(xr, a, w.w_down, 1.0f);
    }
    timing_.compute_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    if (!resident_) {
      scratch = LayerWeights();
      release_layer(l);
    }
  }
  if (layer == c.n_layers) x = rms_norm(x, final_norm_weight(), c.rms_eps);
  for (size_t s = 0; s + 1 < offsets.size(); ++s)
    out.push_back(x.narrow(0, offsets[s], offsets[s + 1] - offsets[s]).clone());
  return out;
}

torch::Tensor LlamaModel::logits(const std::vector<int64_t>& ids) const {
  torch::NoGradGuard no_grad;
  const auto h = hidden_states({ids}).front();
  return torch::linear(h, ckpt_->get("lm_head.weight"));
}

std::vector<int64_t> LlamaModel::generate_greedy(const std::vector<int64_t>& prompt, int64_t steps,
                                                 int64_t stop_id) const {
  std::vector<int64_t> seq = prompt, out;
  const auto head = ckpt_->get("lm_head.weight");
  for (int64_t i = 0; i < steps && static_cast<int64_t>(seq.size()) < config().max_seq_len; ++i) {
    // Recomputes the prefix each step (no KV cache): only used for short checks.
    const auto h = hidden_states({seq}).front();
    const auto last = torch::linear(h.narrow(0, h.size(0) - 1, 1), head);
    const int64_t next = last.argmax(-1).item<int64_t>();
    out.push_back(next);
    seq.push_back(next);
    if (next == stop_id) break;
  }
  return out;
}

}  // namespace llanim::llm
