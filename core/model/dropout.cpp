// Counter-based dropout (dropout.h). The keep decision of element i is
// hash(i, seed) >= p * 2^32 with a 32-bit integer hash (two rounds of Wellons' lowbias32 mixer,
// the element index split into its 32-bit halves), so forward and backward agree without a
// stored mask, and chunks can be processed by any thread in any order. The element loops are
// compiled for AVX2 as well as the baseline (target_clones), chosen at load time.
#include "core/model/dropout.h"

#include <ATen/CPUGeneratorImpl.h>
#include <ATen/Parallel.h>

#include <cmath>
#include <mutex>

#include "core/util/error.h"

namespace llanim::model {

namespace {

constexpr int64_t kGrain = 1 << 15;

inline uint32_t mix32(uint32_t x) {
  x ^= x >> 16;
  x *= 0x7feb352dU;
  x ^= x >> 15;
  x *= 0x846ca68bU;
  x ^= x >> 16;
  return x;
}

struct MaskKey {
  uint32_t seed_lo, seed_hi, threshold;
};

MaskKey make_key(uint64_t seed, double p) {
  const double t = std::ldexp(p, 32);
  return {static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32),
          static_cast<uint32_t>(std::min(t, 4294967295.0))};
}

inline uint32_t hash_index(const MaskKey& key, uint32_t lo, uint32_t hi_mix) {
  return mix32(mix32(lo ^ key.seed_lo) ^ hi_mix);
}

inline uint32_t hi_mix(const MaskKey& key, uint64_t index) {
  return key.seed_hi + static_cast<uint32_t>(index >> 32) * 0x9e3779b9U;
}

inline bool keep(const MaskKey& key, uint64_t index) {
  return hash_index(key, static_cast<uint32_t>(index), hi_mix(key, index)) >= key.threshold;
}

// The loops below are written branch-free (a multiplier of scale or 0) so that they vectorise.
// Each covers indices base .. base + n - 1 with the same upper 32 bits (see for_chunks).

// y[i] = keep(base + i) ? x[i] * scale : 0.
template <typename T>
__attribute__((target_clones("avx2", "default"))) void masked_scale(const T* x, T* y, int64_t n, uint64_t base,
                                                                   MaskKey key, T scale) {
  const uint32_t lo = static_cast<uint32_t>(base), hm = hi_mix(key, base);
  for (int64_t i = 0; i < n; ++i) {
    const T m = hash_index(key, lo + static_cast<uint32_t>(i), hm) >= key.threshold ? scale : T(0);
    y[i] = x[i] * m;
  }
}

// y[i] = keep && x > 0 ? x * scale : 0.
template <typename T>
__attribute__((target_clones("avx2", "default"))) void relu_masked_scale(const T* x, T* y, int64_t n, uint64_t base,
                                                                        MaskKey key, T scale) {
  const uint32_t lo = static_cast<uint32_t>(base), hm = hi_mix(key, base);
  for (int64_t i = 0; i < n; ++i) {
    const T m = (hash_index(key, lo + static_cast<uint32_t>(i), hm) >= key.threshold && x[i] > T(0)) ? scale : T(0);
    y[i] = x[i] * m;
  }
}

// gx[i] = y[i] > 0 ? g[i] * scale : 0 (relu_dropout's backward from its output).
template <typename T>
__attribute__((target_clones("avx2", "default"))) void relu_grad(const T* g, const T* y, T* gx, int64_t n, T scale) {
  for (int64_t i = 0; i < n; ++i) {
    const T m = y[i] > T(0) ? scale : T(0);
    gx[i] = g[i] * m;
  }
}

// out[i] = r[i] + (keep ? x[i] * scale : 0).
template <typename T>
__attribute__((target_clones("avx2", "default"))) void add_masked_scale(const T* r, const T* x, T* out, int64_t n,
                                                                       uint64_t base, MaskKey key, T scale) {
  const uint32_t lo = static_cast<uint32_t>(base), hm = hi_mix(key, base);
  for (int64_t i = 0; i < n; ++i) {
    const T m = hash_index(key, lo + static_cast<uint32_t>(i), hm) >= key.threshold ? scale : T(0);
    out[i] = r[i] + x[i] * m;
  }
}

// Runs f(begin, end) over [0, n) in parallel, never letting a piece cross a multiple of 2^32.
template <typename F>
void for_chunks(int64_t n, const F& f) {
  at::parallel_for(0, n, kGrain, [&](int64_t b, int64_t e) {
    while (b < e) {
      const int64_t next = std::min<int64_t>(e, ((b >> 32) + 1) << 32);
      f(b, next);
      b = next;
    }
  });
}

void check_dtype(const torch::Tensor& x, const char* what) {
  if (x.scalar_type() != torch::kFloat32 && x.scalar_type() != torch::kFloat64)
    throw Error(std::string(what) + ": expected float32 or float64, got " + std::string(c10::toString(x.scalar_type())));
  if (!x.device().is_cpu()) throw Error(std::string(what) + ": expected a CPU tensor");
}

// out = mask(x) elementwise, in parallel chunks.
torch::Tensor apply_mask(const torch::Tensor& x_in, uint64_t seed, double p) {
  const auto x = x_in.contiguous();
  auto y = torch::empty_like(x);
  const MaskKey key = make_key(seed, p);
  const int64_t n = x.numel();
  AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "llanim_dropout", [&] {
    const scalar_t scale = static_cast<scalar_t>(1.0 / (1.0 - p));
    const scalar_t* px = x.data_ptr<scalar_t>();
    scalar_t* py = y.data_ptr<scalar_t>();
    for_chunks(n, [&](int64_t b, int64_t e) {
      masked_scale<scalar_t>(px + b, py + b, e - b, static_cast<uint64_t>(b), key, scale);
    });
  });
  return y;
}

using torch::autograd::AutogradContext;
using torch::autograd::tensor_list;

struct DropoutFn : public torch::autograd::Function<DropoutFn> {
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& x, double p, int64_t seed) {
    ctx->saved_data["p"] = p;
    ctx->saved_data["seed"] = seed;
    return apply_mask(x, static_cast<uint64_t>(seed), p);
  }
  static tensor_list backward(AutogradContext* ctx, tensor_list grads) {
    const double p = ctx->saved_data["p"].toDouble();
    const auto seed = static_cast<uint64_t>(ctx->saved_data["seed"].toInt());
    return {apply_mask(grads[0], seed, p), torch::Tensor(), torch::Tensor()};
  }
};

struct ReluDropoutFn : public torch::autograd::Function<ReluDropoutFn> {
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& x_in, double p, int64_t seed) {
    const auto x = x_in.contiguous();
    auto y = torch::empty_like(x);
    const MaskKey key = make_key(static_cast<uint64_t>(seed), p);
    AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "llanim_relu_dropout", [&] {
      const scalar_t scale = static_cast<scalar_t>(1.0 / (1.0 - p));
      const scalar_t* px = x.data_ptr<scalar_t>();
      scalar_t* py = y.data_ptr<scalar_t>();
      for_chunks(x.numel(), [&](int64_t b, int64_t e) {
        relu_masked_scale<scalar_t>(px + b, py + b, e - b, static_cast<uint64_t>(b), key, scale);
      });
    });
    ctx->saved_data["p"] = p;
    ctx->save_for_backward({y});
    return y;
  }
  static tensor_list backward(AutogradContext* ctx, tensor_list grads) {
    const double p = ctx->saved_data["p"].toDouble();
    const auto y = ctx->get_saved_variables()[0];
    const auto g = grads[0].contiguous();
    auto gx = torch::empty_like(y);
    AT_DISPATCH_FLOATING_TYPES(y.scalar_type(), "llanim_relu_dropout_backward", [&] {
      const scalar_t scale = static_cast<scalar_t>(1.0 / (1.0 - p));
      const scalar_t* pg = g.data_ptr<scalar_t>();
      const scalar_t* py = y.data_ptr<scalar_t>();
      scalar_t* px = gx.data_ptr<scalar_t>();
      at::parallel_for(0, y.numel(), kGrain, [&](int64_t b, int64_t e) {
        relu_grad<scalar_t>(pg + b, py + b, px + b, e - b, scale);
      });
    });
    return {gx, torch::Tensor(), torch::Tensor()};
  }
};

struct DropoutAddFn : public torch::autograd::Function<DropoutAddFn> {
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& r_in, const torch::Tensor& x_in, double p,
                               int64_t seed) {
    const auto r = r_in.contiguous(), x = x_in.contiguous();
    auto out = torch::empty_like(x);
    const MaskKey key = make_key(static_cast<uint64_t>(seed), p);
    AT_DISPATCH_FLOATING_TYPES(x.scalar_type(), "llanim_dropout_add", [&] {
      const scalar_t scale = static_cast<scalar_t>(1.0 / (1.0 - p));
      const scalar_t* pr = r.data_ptr<scalar_t>();
      const scalar_t* px = x.data_ptr<scalar_t>();
      scalar_t* po = out.data_ptr<scalar_t>();
      for_chunks(x.numel(), [&](int64_t b, int64_t e) {
        add_masked_scale<scalar_t>(pr + b, px + b, po + b, e - b, static_cast<uint64_t>(b), key, scale);
      });
    });
    ctx->saved_data["p"] = p;
    ctx->saved_data["seed"] = seed;
    return out;
  }
  static tensor_list backward(AutogradContext* ctx, tensor_list grads) {
    const double p = ctx->saved_data["p"].toDouble();
    const auto seed = static_cast<uint64_t>(ctx->saved_data["seed"].toInt());
    return {grads[0], apply_mask(grads[0], seed, p), torch::Tensor(), torch::Tensor()};
  }
};

bool active(double p, bool training) {
  if (!(p >= 0.0 && p < 1.0)) throw Error("dropout: probability must be in [0, 1), got " + std::to_string(p));
  return training && p > 0.0;
}

}  // namespace

uint64_t draw_seed() {
  auto gen = at::detail::getDefaultCPUGenerator();
  std::lock_guard<std::mutex> lock(gen.mutex());
  return gen.get<at::CPUGeneratorImpl>()->random64();
}

bool dropout_keeps(uint64_t seed, uint64_t index, double p) { return keep(make_key(seed, p), index); }

torch::Tensor dropout(const torch::Tensor& x, double p, bool training) {
  if (!active(p, training)) return x;
  if (!x.device().is_cpu()) return torch::dropout(x, p, /*train=*/true);   // GPU: LibTorch's own kernel
  check_dtype(x, "dropout");
  return DropoutFn::apply(x, p, static_cast<int64_t>(draw_seed()));
}

torch::Tensor relu_dropout(const torch::Tensor& x, double p, bool training) {
  if (!active(p, training)) return torch::relu(x);
  if (!x.device().is_cpu()) return torch::dropout(torch::relu(x), p, /*train=*/true);
  check_dtype(x, "relu_dropout");
  return ReluDropoutFn::apply(x, p, static_cast<int64_t>(draw_seed()));
}

torch::Tensor dropout_add(const torch::Tensor& residual, const torch::Tensor& x, double p, bool training) {
  if (!active(p, training)) return residual + x;
  if (!x.device().is_cpu()) return residual + torch::dropout(x, p, /*train=*/true);
  check_dtype(x, "dropout_add");
  if (residual.sizes() != x.sizes() || residual.scalar_type() != x.scalar_type())
    throw Error("dropout_add: residual " + c10::str(residual.sizes()) + " and branch " + c10::str(x.sizes()) +
                " differ in shape or type");
  return DropoutAddFn::apply(residual, x, p, static_cast<int64_t>(draw_seed()));
}

}  // namespace llanim::model
