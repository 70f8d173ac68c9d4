// AdamW (Loshchilov & Hutter 2019) with LibTorch's exact update rule and state, in one pass per
// parameter. torch::optim::AdamW makes ~9 passes over every parameter and two temporaries the size
// of each (about 0.5 s per step for the paper's 114 M parameters on this machine, more than a
// tenth of a batch-8 training step); this computes, element by element and in the parameter's
// precision,
//   p <- p (1 - lr wd);  m <- b1 m + (1 - b1) g;  v <- b2 v + (1 - b2) g^2;
//   p <- p - lr / (1 - b1^t) * m / (sqrt(v) / sqrt(1 - b2^t) + eps)
// reading p, g, m, v once. It is a torch::optim::AdamW: same options, param groups and state
// (AdamWParamState: step, exp_avg, exp_avg_sq), so optimizer checkpoints (torch::save of the
// optimizer) are interchangeable with LibTorch's. Parameters that are not contiguous float32 or
// float64 CPU tensors, and amsgrad, take LibTorch's path. Under bf16-mixed precision the master
// weights and both moments stay float32; a weight with a bf16 copy in model::bf16_weights() (the
// linear layers' operands, core/model/mixed_linear.h) gets the copy written in the same pass, so
// no separate conversion pass over the weights is needed before the next step.
#pragma once

#include <torch/torch.h>

namespace llanim::train {

class FusedAdamW : public torch::optim::AdamW {
 public:
  using torch::optim::AdamW::AdamW;
  torch::Tensor step(LossClosure closure = nullptr) override;
};

}  // namespace llanim::train
