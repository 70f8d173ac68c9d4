// One-pass AdamW (fused_adamw.h).
#include "train/fused_adamw.h"

#include <ATen/Parallel.h>

#include <cmath>
#include <cstring>

#include "core/model/mixed_linear.h"
#include "core/util/error.h"

namespace llanim::train {

namespace {

struct Coefficients {
  double decay, beta1, beta2, sqrt_bc2, eps, neg_step;
};

template <typename T>
__attribute__((target_clones("avx2", "default"))) void adamw_update(T* p, const T* g, T* m, T* v, int64_t n,
                                                                   Coefficients c) {
  const T decay = static_cast<T>(c.decay), b1 = static_cast<T>(c.beta1), ob1 = static_cast<T>(1.0 - c.beta1);
  const T b2 = static_cast<T>(c.beta2), ob2 = static_cast<T>(1.0 - c.beta2);
  const T sqrt_bc2 = static_cast<T>(c.sqrt_bc2), eps = static_cast<T>(c.eps), neg_step = static_cast<T>(c.neg_step);
  for (int64_t i = 0; i < n; ++i) {
    const T gi = g[i];
    const T mi = m[i] * b1 + gi * ob1;
    const T vi = v[i] * b2 + gi * gi * ob2;
    const T denom = std::sqrt(vi) / sqrt_bc2 + eps;
    p[i] = p[i] * decay + neg_step * mi / denom;
    m[i] = mi;
    v[i] = vi;
  }
}

// The same for float32 with the new weight's bf16 copy written in the same pass (the copy the
// bf16-mixed linear layers use, core/model/mixed_linear.h), rounded to nearest even as
// model::to_bf16 rounds.
__attribute__((target_clones("avx2", "default"))) void adamw_update_bf16_copy(float* p, const float* g, float* m,
                                                                             float* v, uint16_t* copy, int64_t n,
                                                                             Coefficients c) {
  const float decay = static_cast<float>(c.decay), b1 = static_cast<float>(c.beta1), ob1 = static_cast<float>(1.0 - c.beta1);
  const float b2 = static_cast<float>(c.beta2), ob2 = static_cast<float>(1.0 - c.beta2);
  const float sqrt_bc2 = static_cast<float>(c.sqrt_bc2), eps = static_cast<float>(c.eps), neg_step = static_cast<float>(c.neg_step);
  for (int64_t i = 0; i < n; ++i) {
    const float gi = g[i];
    const float mi = m[i] * b1 + gi * ob1;
    const float vi = v[i] * b2 + gi * gi * ob2;
    const float denom = std::sqrt(vi) / sqrt_bc2 + eps;
    const float pi = p[i] * decay + neg_step * mi / denom;
    p[i] = pi;
    m[i] = mi;
    v[i] = vi;
    uint32_t u;
    std::memcpy(&u, &pi, sizeof u);
    const uint32_t rounded = (u + 0x7FFFu + ((u >> 16) & 1u)) >> 16;
    copy[i] = static_cast<uint16_t>((u & 0x7FFFFFFFu) > 0x7F800000u ? (u >> 16) | 0x40u : rounded);
  }
}

bool fusable(const torch::Tensor& p, const torch::Tensor& g) {
  const auto dt = p.scalar_type();
  return p.device().is_cpu() && (dt == torch::kFloat32 || dt == torch::kFloat64) && g.scalar_type() == dt &&
         p.is_contiguous() && g.is_contiguous() && !g.is_sparse() && p.sizes() == g.sizes();
}

}  // namespace

torch::Tensor FusedAdamW::step(LossClosure closure) {
  torch::NoGradGuard no_grad;
  torch::Tensor loss;
  if (closure != nullptr) {
    at::AutoGradMode enable_grad(true);
    loss = closure();
  }
  for (auto& group : param_groups_) {
    auto& options = static_cast<torch::optim::AdamWOptions&>(group.options());
    for (auto& p : group.params()) {
      if (!p.grad().defined()) continue;
      const auto& grad = p.grad();
      if (grad.is_sparse()) throw Error("AdamW: sparse gradients are not supported");
      const auto key = c10::guts::to_string(p.unsafeGetTensorImpl());
      if (state_.find(key) == state_.end()) {
        auto s = std::make_unique<torch::optim::AdamWParamState>();
        s->step(0);
        s->exp_avg(torch::zeros_like(p, torch::MemoryFormat::Preserve));
        s->exp_avg_sq(torch::zeros_like(p, torch::MemoryFormat::Preserve));
        if (options.amsgrad()) s->max_exp_avg_sq(torch::zeros_like(p, torch::MemoryFormat::Preserve));
        state_[key] = std::move(s);
      }
      auto& state = static_cast<torch::optim::AdamWParamState&>(*state_[key]);
      auto& exp_avg = state.exp_avg();
      auto& exp_avg_sq = state.exp_avg_sq();
      state.step(state.step() + 1);
      const double beta1 = std::get<0>(options.betas()), beta2 = std::get<1>(options.betas());
      const double bc1 = 1 - std::pow(beta1, state.step()), bc2 = 1 - std::pow(beta2, state.step());
      const double step_size = options.lr() / bc1;
      if (!options.amsgrad() && fusable(p, grad) && exp_avg.is_contiguous() && exp_avg_sq.is_contiguous()) {
        const Coefficients c{1 - options.lr() * options.weight_decay(), beta1, beta2, std::sqrt(bc2), options.eps(),
                             -step_size};
        // The update bypasses autograd's version counter; bump it, so that caches keyed by it (the
        // bf16 copies of mixed_linear.h, the positional keys of inference) see the new weights.
        p.unsafeGetTensorImpl()->bump_version();
        const auto copy = p.scalar_type() == torch::kFloat32 ? model::bf16_weights().cached_copy(p) : torch::Tensor();
        if (copy.defined()) {
          float* pp = p.data_ptr<float>();
          const float* pg = grad.data_ptr<float>();
          float* pm = exp_avg.data_ptr<float>();
          float* pv = exp_avg_sq.data_ptr<float>();
          auto* pc = reinterpret_cast<uint16_t*>(copy.data_ptr<at::BFloat16>());
          at::parallel_for(0, p.numel(), 1 << 15, [&](int64_t b, int64_t e) {
            adamw_update_bf16_copy(pp + b, pg + b, pm + b, pv + b, pc + b, e - b, c);
          });
          model::bf16_weights().mark_current(p);
          continue;
        }
        AT_DISPATCH_FLOATING_TYPES(p.scalar_type(), "llanim_fused_adamw", [&] {
          scalar_t* pp = p.data_ptr<scalar_t>();
          const scalar_t* pg = grad.data_ptr<scalar_t>();
          scalar_t* pm = exp_avg.data_ptr<scalar_t>();
          scalar_t* pv = exp_avg_sq.data_ptr<scalar_t>();
          at::parallel_for(0, p.numel(), 1 << 15, [&](int64_t b, int64_t e) {
            adamw_update<scalar_t>(pp + b, pg + b, pm + b, pv + b, e - b, c);
          });
        });
        continue;
      }
      // LibTorch's sequence of operations.
      if (options.weight_decay() != 0) p.mul_(1 - options.lr() * options.weight_decay());
      exp_avg.mul_(beta1).add_(grad, 1 - beta1);
      exp_avg_sq.mul_(beta2).addcmul_(grad, grad, 1 - beta2);
      torch::Tensor denom;
      if (options.amsgrad()) {
        auto& max_sq = state.max_exp_avg_sq();
        torch::max_out(max_sq, exp_avg_sq, max_sq);
        denom = (max_sq.sqrt() / std::sqrt(bc2)).add_(options.eps());
      } else {
        denom = (exp_avg_sq.sqrt() / std::sqrt(bc2)).add_(options.eps());
      }
      p.addcdiv_(exp_avg, denom, -step_size);
    }
  }
  return loss;
}

}  // namespace llanim::train
