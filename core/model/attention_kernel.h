// The fused CPU kernel of Transformer-XL's relative multi-head attention, forward and backward.
// At the paper's sizes the attention is 256 small matrix products per layer and step (a batch of 8
// x 32 heads); LibTorch's bmm runs those badly on this build, and the unfused form makes ~10
// passes over the (B, H, Q, K) score tensor. Here each (sequence, head) pair is one task: its
// three products go straight to BLAS (single-threaded inside the parallel loop), and the relative
// shift, the bias terms, the mask, the softmax (and attention dropout) happen in cache on one
// score row at a time. Backward works from the saved probabilities and the gathered keys and values.
// relative_attention.h holds the same computation in plain tensor ops (the reference).
#pragma once

#include <torch/torch.h>

namespace llanim::model {

// q: (B, Q, H, D) queries, the last Q of the K key frames (query i sits at key position K - Q + i).
// k, v: (B, K, H, D). r: (K + 1, H, D) positional keys for the distances K - 1, ..., 0, -1 (see
// relative_distances). r_w_bias, r_r_bias: (H, D). mask: (B, Q, K) bool, true where query i may
// attend to key j (a row without any true key gives a zero output row).
// -> (B, Q, H, D) contiguous: sum_j p_ij v_j with
//    p_i = softmax_j(scale * ((q_i + r_w_bias) . k_j + (q_i + r_r_bias) . r_{d(i, j)})) over the
//    allowed keys, d(i, j) = K - Q + i - j; with dropatt > 0 in training the probabilities are
//    dropped (counter-based, see dropout.h) and rescaled. float32 or float64, CPU. Under
//    runtime.precision bf16-mixed (precision.h) the products of float32 inputs take bf16 operands
//    and accumulate in float32; scores, softmax, output and gradients stay float32.
// Differentiable in q, k, v, r, r_w_bias and r_r_bias. (This form copies its inputs into the layout
// of the one below; the layers call that one.)
torch::Tensor fused_relative_attention(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                                       const torch::Tensor& r, const torch::Tensor& r_w_bias,
                                       const torch::Tensor& r_r_bias, const torch::Tensor& mask, double scale,
                                       double dropatt, bool training);

// The same on the projections as the layers make them, without joining or slicing them: q is
// columns [q_off, q_off + H D) of q_src (B, Q, C1); the current frames' keys and values are columns
// [kv_off, kv_off + H D) and [kv_off + H D, kv_off + 2 H D) of kv_src (B, Q, C2); the memory's keys
// and values are kv_mem (B, M, 2 H D) (undefined or M = 0: no memory), key frame j < M being memory
// frame j. H and D come from r_w_bias (H, D); K = M + Q. Channel axes packed, other strides free.
// -> (B, Q, H, D). Differentiable in q_src, kv_src, kv_mem, r and the biases; when q_src and
// kv_src are the same tensor (a fused q/k/v projection) its whole gradient is one tensor, and no
// gradient is ever scattered into zeros or joined (the backward writes each block in place).
torch::Tensor fused_relative_attention(const torch::Tensor& q_src, int64_t q_off, const torch::Tensor& kv_src,
                                       int64_t kv_off, const torch::Tensor& kv_mem, const torch::Tensor& r,
                                       const torch::Tensor& r_w_bias, const torch::Tensor& r_r_bias,
                                       const torch::Tensor& mask, double scale, double dropatt, bool training);

// Whether the BLAS routines (sgemm_/dgemm_ of the libblas LibTorch loaded) were found; without
// them the kernel falls back to LibTorch matrix products (slower, same results).
bool attention_blas_available();
// Which library runs the float32 products: "oneDNN (dnnl_sgemm)", "OpenBLAS" or "LibTorch"; under
// bf16-mixed "oneDNN (dnnl_gemm_bf16bf16f32)".
const char* attention_gemm_library();

}  // namespace llanim::model
