// Savitzky-Golay smoothing along time, with the edge handling of scipy.signal.savgol_filter's
// default mode='interp': interior samples use the least-squares convolution coefficients; the
// first and last window/2 samples take the value of a polynomial of order `order` fitted to the
// first / last `window` samples.
#pragma once

#include <torch/torch.h>

namespace llanim::motion {

class SavitzkyGolay {
 public:
  // window: odd, > order; order >= 0. Error otherwise.
  SavitzkyGolay(int window, int order);
  // x: (T, D) (any float dtype) -> (T, D). Sequences shorter than the window are fitted whole
  // with a polynomial of order min(order, T-1) (documented deviation: scipy raises instead).
  torch::Tensor operator()(const torch::Tensor& x) const;
  int window() const { return window_; }
  int order() const { return order_; }

 private:
  int window_, order_;
};

}  // namespace llanim::motion
