// Linear layers in the compute precision and the bf16 weight cache (mixed_linear.h).
#include "core/model/mixed_linear.h"

#include <ATen/Parallel.h>
#include <ATen/record_function.h>

#include <cstring>

#include "core/model/bf16_gemm.h"
#include "core/model/precision.h"
#include "core/util/error.h"

namespace llanim::model {

Bf16WeightCache::Key Bf16WeightCache::key_of(const torch::Tensor& w) {
  return {w.data_ptr(), w.numel(), w.dim() > 0 ? w.size(0) : 1};
}

bool Bf16WeightCache::valid(const Entry& e, const torch::Tensor& w) {
  if (e.version != static_cast<uint32_t>(w._version())) return false;
  const auto alive = e.storage.lock();
  return alive && alive.get() == w.storage().unsafeGetStorageImpl();
}

torch::Tensor Bf16WeightCache::get(const torch::Tensor& w) {
  const Key key = key_of(w);
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = entries_.find(key);
    if (it != entries_.end() && valid(it->second, w) && it->second.copy.sizes() == w.sizes()) return it->second.copy;
  }
  torch::NoGradGuard no_grad;
  Entry e{w.storage().getWeakStorageImpl(), static_cast<uint32_t>(w._version()), to_bf16(w.detach())};
  std::lock_guard<std::mutex> lock(mutex_);
  // Forget copies of weights that no longer exist (a model that was destroyed).
  for (auto it = entries_.begin(); it != entries_.end();) it = it->second.storage.expired() ? entries_.erase(it) : std::next(it);
  auto copy = e.copy;
  entries_.insert_or_assign(key, std::move(e));
  return copy;
}

torch::Tensor Bf16WeightCache::cached_copy(const torch::Tensor& p) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = entries_.find(key_of(p));
  if (it == entries_.end() || it->second.copy.sizes() != p.sizes()) return {};
  const auto alive = it->second.storage.lock();
  if (!alive || alive.get() != p.storage().unsafeGetStorageImpl()) return {};
  return it->second.copy;
}

void Bf16WeightCache::mark_current(const torch::Tensor& p) {
  std::lock_guard<std::mutex> lock(mutex_);
  auto it = entries_.find(key_of(p));
  if (it != entries_.end()) it->second.version = static_cast<uint32_t>(p._version());
}

void Bf16WeightCache::clear() {
  std::lock_guard<std::mutex> lock(mutex_);
  entries_.clear();
}

size_t Bf16WeightCache::size() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return entries_.size();
}

Bf16WeightCache& bf16_weights() {
  static Bf16WeightCache* cache = new Bf16WeightCache();   // never destroyed: tensors may outlive statics
  return *cache;
}

namespace {

using torch::autograd::AutogradContext;
using torch::autograd::tensor_list;

// (N, out) float32 = xb (N, in) wb^T (+ bias rows).
torch::Tensor product(const torch::Tensor& xb, const torch::Tensor& wb, const torch::Tensor& bias) {
  const int64_t N = xb.size(0), in = xb.size(1), out = wb.size(0);
  auto y = torch::empty({N, out}, xb.options().dtype(torch::kFloat32));
  float beta = 0.0f;
  if (bias.defined()) {
    const auto b = bias.detach().to(torch::kFloat32).contiguous();
    const float* pb = b.data_ptr<float>();
    float* py = y.data_ptr<float>();
    at::parallel_for(0, N, 64, [&](int64_t lo, int64_t hi) {
      for (int64_t i = lo; i < hi; ++i) std::memcpy(py + i * out, pb, sizeof(float) * out);
    });
    beta = 1.0f;
  }
  gemm_bf16(false, true, N, out, in, 1.0f, xb.data_ptr<at::BFloat16>(), in, wb.data_ptr<at::BFloat16>(), in, beta,
            y.data_ptr<float>(), out);
  return y;
}

struct MixedLinearFn : public torch::autograd::Function<MixedLinearFn> {
  // bias: (out), or empty for none.
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& x, const torch::Tensor& weight,
                               const torch::Tensor& bias) {
    const int64_t in = weight.size(1);
    const auto xb = to_bf16(x.reshape({-1, in}));
    const auto wb = bf16_weights().get(weight);
    const bool has_bias = bias.numel() > 0;
    auto y = product(xb, wb, has_bias ? bias : torch::Tensor());
    ctx->save_for_backward({xb, wb});
    ctx->saved_data["x_dtype"] = static_cast<int64_t>(x.scalar_type());
    ctx->saved_data["has_bias"] = has_bias;
    auto sizes = x.sizes().vec();
    sizes.back() = weight.size(0);
    ctx->saved_data["in_sizes"] = x.sizes().vec();
    return y.view(sizes);
  }

  static tensor_list backward(AutogradContext* ctx, tensor_list grads) {
    RECORD_FUNCTION("llanim::mixed_linear_backward", std::vector<c10::IValue>());
    const auto saved = ctx->get_saved_variables();
    const auto& xb = saved[0];
    const auto& wb = saved[1];
    const int64_t N = xb.size(0), in = xb.size(1), out = wb.size(0);
    const auto dy = grads[0].reshape({N, out});
    const auto dyb = to_bf16(dy.to(torch::kFloat32));
    torch::Tensor dx, dw, db;
    if (ctx->needs_input_grad(0)) {
      dx = torch::empty({N, in}, dy.options().dtype(torch::kFloat32));
      gemm_bf16(false, false, N, in, out, 1.0f, dyb.data_ptr<at::BFloat16>(), out, wb.data_ptr<at::BFloat16>(), in,
                0.0f, dx.data_ptr<float>(), in);
      dx = dx.view(ctx->saved_data["in_sizes"].toIntVector())
               .to(static_cast<c10::ScalarType>(ctx->saved_data["x_dtype"].toInt()));
    }
    if (ctx->needs_input_grad(1)) {
      dw = torch::empty({out, in}, dy.options().dtype(torch::kFloat32));
      gemm_bf16(true, false, out, in, N, 1.0f, dyb.data_ptr<at::BFloat16>(), out, xb.data_ptr<at::BFloat16>(), in,
                0.0f, dw.data_ptr<float>(), in);
    }
    if (ctx->saved_data["has_bias"].toBool() && ctx->needs_input_grad(2)) db = dy.sum(0);
    return {dx, dw, db};
  }
};

// C (m x n) = beta C + A (m x k) B^T, B rows [row0, row0 + n) of (rows x k): bf16 operands
// (bf16 tensors) or float32 ones, float32 C.
void product_t(torch::Tensor& C, const torch::Tensor& A, const torch::Tensor& B, int64_t row0, float beta) {
  const int64_t m = A.size(0), k = A.size(1), n = C.size(1);
  if (A.scalar_type() == torch::kBFloat16) {
    gemm_bf16(false, true, m, n, k, 1.0f, A.data_ptr<at::BFloat16>(), k, B.data_ptr<at::BFloat16>() + row0 * k, k, beta,
              C.data_ptr<float>(), C.stride(0));
  } else if (beta == 0.0f) {
    torch::mm_out(C, A, B.narrow(0, row0, n).t());
  } else {
    C.addmm_(A, B.narrow(0, row0, n).t());
  }
}

// C (m x n) = beta C + A^T B with A (k x m), B (k x n).
void product_tn(torch::Tensor C, const torch::Tensor& A, const torch::Tensor& B, float beta) {
  const int64_t k = A.size(0), m = A.size(1), n = B.size(1);
  if (A.scalar_type() == torch::kBFloat16) {
    gemm_bf16(true, false, m, n, k, 1.0f, A.data_ptr<at::BFloat16>(), m, B.data_ptr<at::BFloat16>(), n, beta,
              C.data_ptr<float>(), C.stride(0));
  } else if (beta == 0.0f) {
    torch::mm_out(C, A.t(), B);
  } else {
    C.addmm_(A.t(), B);
  }
}

// C = A B with A (m x k), B rows [row0, row0 + k) of (rows x n).
void product_nn(torch::Tensor& C, const torch::Tensor& A, const torch::Tensor& B, int64_t row0) {
  const int64_t m = A.size(0), k = A.size(1), n = B.size(1);
  if (A.scalar_type() == torch::kBFloat16)
    gemm_bf16(false, false, m, n, k, 1.0f, A.data_ptr<at::BFloat16>(), k, B.data_ptr<at::BFloat16>() + row0 * n, n, 0.0f,
              C.data_ptr<float>(), n);
  else
    torch::mm_out(C, A, B.narrow(0, row0, k));
}

// Inputs x (B, Q, in), mem (B, M, in), weight (out, in); outputs y, y_mem.
struct MemoryLinearFn : public torch::autograd::Function<MemoryLinearFn> {
  static torch::autograd::variable_list forward(AutogradContext* ctx, const torch::Tensor& x, const torch::Tensor& mem,
                                                const torch::Tensor& weight, int64_t row0) {
    const int64_t in = weight.size(1), out = weight.size(0);
    const bool bf16 = bf16_products() && weight.scalar_type() == torch::kFloat32;
    const auto op = [&](const torch::Tensor& t) { return bf16 ? to_bf16(t.reshape({-1, in})) : t.reshape({-1, in}).contiguous(); };
    const auto xo = op(x), mo = op(mem);
    const auto wo = bf16 ? bf16_weights().get(weight) : weight.detach().contiguous();
    auto y = torch::empty({xo.size(0), out}, x.options().dtype(torch::kFloat32));
    auto ym = torch::empty({mo.size(0), out - row0}, x.options().dtype(torch::kFloat32));
    product_t(y, xo, wo, 0, 0.0f);
    product_t(ym, mo, wo, row0, 0.0f);
    ctx->save_for_backward({xo, mo, wo});
    ctx->saved_data["row0"] = row0;
    ctx->saved_data["x_sizes"] = x.sizes().vec();
    ctx->saved_data["mem_sizes"] = mem.sizes().vec();
    auto ys = x.sizes().vec(), ms = mem.sizes().vec();
    ys.back() = out;
    ms.back() = out - row0;
    return {y.view(ys), ym.view(ms)};
  }

  static tensor_list backward(AutogradContext* ctx, tensor_list grads) {
    RECORD_FUNCTION("llanim::mixed_linear_with_memory_backward", std::vector<c10::IValue>());
    const auto saved = ctx->get_saved_variables();
    const auto &xo = saved[0], &mo = saved[1], &wo = saved[2];
    const int64_t row0 = ctx->saved_data["row0"].toInt();
    const int64_t in = wo.size(1), out = wo.size(0);
    const bool bf16 = wo.scalar_type() == torch::kBFloat16;
    const auto op = [&](const torch::Tensor& g, int64_t rows, int64_t cols) {
      if (!g.defined()) return torch::zeros({rows, cols}, xo.options().dtype(bf16 ? torch::kBFloat16 : torch::kFloat32));
      const auto g2 = g.reshape({rows, cols});
      return bf16 ? to_bf16(g2.to(torch::kFloat32)) : g2.contiguous();
    };
    const auto dy = op(grads[0], xo.size(0), out), dym = op(grads[1], mo.size(0), out - row0);
    const auto fopts = xo.options().dtype(torch::kFloat32);
    torch::Tensor dx, dmem, dw;
    if (ctx->needs_input_grad(2)) {
      dw = torch::empty({out, in}, fopts);
      product_tn(dw, dy, xo, 0.0f);
      product_tn(dw.narrow(0, row0, out - row0), dym, mo, 1.0f);
    }
    if (ctx->needs_input_grad(0)) {
      dx = torch::empty({xo.size(0), in}, fopts);
      product_nn(dx, dy, wo, 0);
      dx = dx.view(ctx->saved_data["x_sizes"].toIntVector());
    }
    if (ctx->needs_input_grad(1)) {
      dmem = torch::empty({mo.size(0), in}, fopts);
      product_nn(dmem, dym, wo, row0);
      dmem = dmem.view(ctx->saved_data["mem_sizes"].toIntVector());
    }
    return {dx, dmem, dw, torch::Tensor()};
  }
};

}  // namespace

std::pair<torch::Tensor, torch::Tensor> mixed_linear_with_memory(const torch::Tensor& x, const torch::Tensor& mem,
                                                                 const torch::Tensor& weight, int64_t mem_row0) {
  const int64_t out = weight.size(0);
  if (mem_row0 < 0 || mem_row0 >= out || x.size(-1) != weight.size(1) || mem.size(-1) != weight.size(1))
    throw Error("mixed_linear_with_memory: weight " + c10::str(weight.sizes()) + ", inputs " + c10::str(x.sizes()) +
                " and " + c10::str(mem.sizes()) + ", memory rows from " + std::to_string(mem_row0));
  const bool fused = x.device().is_cpu() && weight.scalar_type() == torch::kFloat32 &&
                     x.scalar_type() == torch::kFloat32 && mem.scalar_type() == torch::kFloat32;
  if (!fused) {   // float64, GPU, bf16 inputs: one product each, as before
    return {mixed_linear(x, weight), mixed_linear(mem, weight.narrow(0, mem_row0, out - mem_row0))};
  }
  RECORD_FUNCTION("llanim::mixed_linear_with_memory", std::vector<c10::IValue>());
  const auto ys = MemoryLinearFn::apply(x, mem, weight, mem_row0);
  return {ys[0], ys[1]};
}

torch::Tensor mixed_linear(const torch::Tensor& x, const torch::Tensor& weight, const torch::Tensor& bias) {
  const bool mixed = bf16_products() && x.device().is_cpu() && weight.scalar_type() == torch::kFloat32 &&
                     (x.scalar_type() == torch::kFloat32 || x.scalar_type() == torch::kBFloat16) && x.dim() >= 1 &&
                     weight.dim() == 2 && x.size(-1) == weight.size(1) &&
                     (!bias.defined() || bias.scalar_type() == torch::kFloat32);
  if (!mixed) return torch::nn::functional::linear(x, weight, bias);
  RECORD_FUNCTION("llanim::mixed_linear", std::vector<c10::IValue>());
  const bool grad = torch::GradMode::is_enabled() &&
                    (x.requires_grad() || weight.requires_grad() || (bias.defined() && bias.requires_grad()));
  // LibTorch 1.13's custom functions take defined tensors only: no bias is an empty one.
  if (grad) return MixedLinearFn::apply(x, weight, bias.defined() ? bias : torch::empty({0}, weight.options()));
  // Inference: no node, nothing saved.
  const int64_t in = weight.size(1);
  auto sizes = x.sizes().vec();
  sizes.back() = weight.size(0);
  return product(to_bf16(x.reshape({-1, in})), bf16_weights().get(weight), bias).view(sizes);
}

}  // namespace llanim::model
