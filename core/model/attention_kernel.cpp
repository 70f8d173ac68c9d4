// Fused relative attention (attention_kernel.h). Notation per (sequence b, head h), row-major:
//   qa = scale (q + r_w_bias), qb = scale (q + r_r_bias)          (Q x D)
//   S  = qa k^T + shift(qb r^T)                                  (Q x K), raw positional (Q x K+1)
//   P  = masked row softmax(S);  O = P v                         (Q x D)
// shift: row i of the positional scores needs distance d = K - Q + i - j at column j, which sits at
// raw column Q - 1 - i + j; in the flat raw buffer that is element Q - 1 + i K + j, so the shifted
// matrix is the raw buffer read from offset Q - 1 with row length K (relative_attention.h, rel_shift).
// Backward (dS = P * (dP - rowsum(P * dP)), the gradient of the softmax):
//   dP = dO v^T, dv = P^T dO, dqa = dS k, dk = dS^T qa,
//   draw = dS written back at offset Q - 1 (zero elsewhere), dqb = draw r, dr += draw^T qb,
//   dq = scale (dqa + dqb), dr_w_bias += scale sum_i dqa_i, dr_r_bias += scale sum_i dqb_i.
// Forward runs one task per (b, h); backward one task per head (looping over b) so that the
// head's dr, dr_w_bias and dr_r_bias accumulate without sharing between threads.
#include "core/model/attention_kernel.h"

#include <ATen/Parallel.h>
#include <ATen/record_function.h>
#include <dlfcn.h>
#include <immintrin.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <string>
#include <limits>
#include <vector>

#include "core/model/bf16_gemm.h"
#include "core/model/dropout.h"
#include "core/model/precision.h"
#include "core/util/error.h"

// Floating-point exceptions are never enabled here; without this GCC keeps the selects and
// roundings of the softmax loops scalar.
#pragma GCC optimize("no-trapping-math")

namespace llanim::model {

namespace {

// ---- BLAS ---------------------------------------------------------------------------------
// The products run inside the parallel loop, one per task, on the calling thread (a nested
// BLAS call runs single-threaded). float32 goes to oneDNN's dnnl_sgemm (libdnnl.so.2, which
// libtorch_cpu already loaded), which is faster than OpenBLAS on these small shapes: one paper
// layer's inference attention took 52-54 ms against 59-72 ms (docs/performance.md "The attention
// kernel"). float64, and float32 where oneDNN is missing or LLANIM_ATTENTION_GEMM=openblas, take
// the Fortran gemm of the libblas.so.3 that libtorch_cpu loaded (OpenBLAS on this machine). Both
// are found at run time, so nothing extra is linked.
template <typename T>
using gemm_fn = void (*)(const char*, const char*, const int*, const int*, const int*, const T*, const T*, const int*,
                         const T*, const int*, const T*, T*, const int*);
// Row-major: C (M x N) = alpha op(A) op(B) + beta C.
using dnnl_sgemm_fn = int (*)(char, char, int64_t, int64_t, int64_t, float, const float*, int64_t, const float*,
                              int64_t, float, float*, int64_t);

template <typename T>
gemm_fn<T> blas_gemm() {
  static const gemm_fn<T> fn =
      reinterpret_cast<gemm_fn<T>>(dlsym(RTLD_DEFAULT, std::is_same_v<T, float> ? "sgemm_" : "dgemm_"));
  return fn;
}

dnnl_sgemm_fn onednn_sgemm() {
  static const dnnl_sgemm_fn fn = [] {
    const char* choice = std::getenv("LLANIM_ATTENTION_GEMM");
    if (choice && std::string(choice) == "openblas") return static_cast<dnnl_sgemm_fn>(nullptr);
    return reinterpret_cast<dnnl_sgemm_fn>(dlsym(RTLD_DEFAULT, "dnnl_sgemm"));
  }();
  return fn;
}

// The operands of one product, C (m x n) = op(A) op(B) + beta C with op(A) m x k and op(B) k x n,
// all row-major: `Dims` are the product's sizes, `Operand` is A or B (its data, leading dimension
// and whether the product uses its transpose), `Result` is C.
struct Dims {
  int64_t m, n, k;
};
template <typename E>
struct Operand {
  const E* data;
  int64_t ld;
  bool transposed;
};
template <typename E>
Operand<E> as_is(const E* data, int64_t ld) { return {data, ld, false}; }
template <typename E>
Operand<E> transposed(const E* data, int64_t ld) { return {data, ld, true}; }
template <typename T>
struct Result {
  T* data;
  int64_t ld;
};

// C = op(A) op(B) + beta C in T. Column-major BLAS computes C^T = op(B)^T op(A)^T on the same memory.
template <typename T>
void gemm(Dims d, Operand<T> A, Operand<T> B, Result<T> C, T beta) {
  if (d.m == 0 || d.n == 0) return;
  const T alpha = 1;
  const char ta = A.transposed ? 'T' : 'N', tb = B.transposed ? 'T' : 'N';
  if constexpr (std::is_same_v<T, float>) {
    if (const auto fn = onednn_sgemm()) {
      if (fn(ta, tb, d.m, d.n, d.k, alpha, A.data, A.ld, B.data, B.ld, beta, C.data, C.ld) == 0) return;
    }
  }
  if (const auto fn = blas_gemm<T>()) {
    const int M = static_cast<int>(d.n), N = static_cast<int>(d.m), K = static_cast<int>(d.k);
    const int LA = static_cast<int>(B.ld), LB = static_cast<int>(A.ld), LC = static_cast<int>(C.ld);
    const char opa[2] = {tb, 0}, opb[2] = {ta, 0};
    fn(opa, opb, &M, &N, &K, &alpha, B.data, &LA, A.data, &LB, &beta, C.data, &LC);
    return;
  }
  const auto dt = c10::CppTypeToScalarType<T>::value;
  auto Am = torch::from_blob(const_cast<T*>(A.data), {A.transposed ? d.k : d.m, A.transposed ? d.m : d.k}, {A.ld, 1}, dt);
  auto Bm = torch::from_blob(const_cast<T*>(B.data), {B.transposed ? d.n : d.k, B.transposed ? d.k : d.n}, {B.ld, 1}, dt);
  auto Cm = torch::from_blob(C.data, {d.m, d.n}, {C.ld, 1}, dt);
  at::addmm_out(Cm, Cm, A.transposed ? Am.t() : Am, B.transposed ? Bm.t() : Bm, beta, alpha);
}

// ---- softmax rows -------------------------------------------------------------------------
// The row loops are written to vectorise (AVX2 clones via target_clones; trapping math off for
// this file, see the pragma above, so that selects and roundings need no scalar fallback), with
// eight partial maxima and sums for the reductions.
//
// exp for arguments <= 0 (a softmax after subtracting the row maximum): Cody-Waite reduction
// x = n ln2 + r, |r| <= ln2 / 2, with n rounded by the 1.5 * 2^23 trick, a degree-6 Taylor
// polynomial for e^r and 2^n from the exponent bits; relative error below 3e-7 on [-87, 0].
// Arguments are clamped to [-87, 0] and a NaN becomes -87, so that the exponent bits are always
// in range (a NaN score, from NaN features, once reached an undefined shift here; found by the
// sanitizer build). The callers turn arguments at or below -87, and NaNs, into exact zeros.
inline float exp_nonpositive(float x) {
  x = x >= -87.0f ? (x <= 0.0f ? x : 0.0f) : -87.0f;
  const float t = x * 1.44269504088896341f;
  const float n = (t + 12582912.0f) - 12582912.0f;
  float r = x - n * 0.693145751953125f;
  r = r - n * 1.428606765330187045e-06f;
  float p = 1.0f / 720.0f;
  p = p * r + 1.0f / 120.0f;
  p = p * r + 1.0f / 24.0f;
  p = p * r + 1.0f / 6.0f;
  p = p * r + 0.5f;
  p = p * r + 1.0f;
  p = p * r + 1.0f;
  const int32_t bits = (static_cast<int32_t>(n) + 127) << 23;
  float scale;
  std::memcpy(&scale, &bits, sizeof scale);
  return p * scale;
}
inline double exp_nonpositive(double x) { return std::exp(x); }
template <typename T>
constexpr T exp_floor() { return std::is_same_v<T, float> ? T(-87) : T(-700); }

// bf16 bits of a float, rounded to nearest even (as model::to_bf16 rounds, bf16_gemm.h), and back.
inline uint16_t bf16_round(float f) {
  uint32_t u;
  std::memcpy(&u, &f, sizeof u);
  const uint32_t rounded = (u + 0x7FFFu + ((u >> 16) & 1u)) >> 16;
  return static_cast<uint16_t>((u & 0x7FFFFFFFu) > 0x7F800000u ? (u >> 16) | 0x40u : rounded);
}
inline float bf16_value(uint16_t h) {
  const uint32_t u = static_cast<uint32_t>(h) << 16;
  float f;
  std::memcpy(&f, &u, sizeof f);
  return f;
}

// s: one score row (content part), pos: its shifted positional scores, bias: 0 where the key is
// allowed and -inf where it is masked. s <- softmax(s + pos + bias) (zeros if nothing is allowed);
// with `out` (float32 rows of the bf16 path) the probabilities are also written there as bf16.
// Three passes: sum of the terms with the running maxima, exponentials with their sums, scaling.
template <typename T>
__attribute__((target_clones("avx512f", "avx2", "default"))) void softmax_row(T* __restrict__ s, const T* __restrict__ pos,
                                                                             const T* __restrict__ bias, int64_t n,
                                                                             uint16_t* __restrict__ out = nullptr) {
  constexpr int L = 16;
  const T neg_inf = -std::numeric_limits<T>::infinity();
  T lanes[L];
  for (int l = 0; l < L; ++l) lanes[l] = neg_inf;
  int64_t j = 0;
  for (; j + L <= n; j += L)
    for (int l = 0; l < L; ++l) {
      const T x = s[j + l] + pos[j + l] + bias[j + l];
      s[j + l] = x;
      lanes[l] = x > lanes[l] ? x : lanes[l];
    }
  T mx = neg_inf;
  for (; j < n; ++j) {
    const T x = s[j] + pos[j] + bias[j];
    s[j] = x;
    mx = x > mx ? x : mx;
  }
  for (int l = 0; l < L; ++l) mx = lanes[l] > mx ? lanes[l] : mx;
  if (mx == neg_inf) {
    for (j = 0; j < n; ++j) s[j] = T(0);
    if (out)
      for (j = 0; j < n; ++j) out[j] = 0;
    return;
  }
  for (int l = 0; l < L; ++l) lanes[l] = T(0);
  for (j = 0; j + L <= n; j += L)
    for (int l = 0; l < L; ++l) {
      const T x = s[j + l] - mx;
      const T e = exp_nonpositive(x);
      const T v = x > exp_floor<T>() ? e : T(0);
      s[j + l] = v;
      lanes[l] += v;
    }
  T sum = 0;
  for (; j < n; ++j) {
    const T x = s[j] - mx;
    const T e = exp_nonpositive(x);
    s[j] = x > exp_floor<T>() ? e : T(0);
    sum += s[j];
  }
  for (int l = 0; l < L; ++l) sum += lanes[l];
  const T inv = T(1) / sum;
  if constexpr (std::is_same_v<T, float>) {
    if (out) {
      for (j = 0; j < n; ++j) {
        s[j] *= inv;
        out[j] = bf16_round(s[j]);
      }
      return;
    }
  }
  for (j = 0; j < n; ++j) s[j] *= inv;
}

// The float32 row with AVX-512 intrinsics (every processor with bf16 products has AVX-512; GCC
// does not vectorise the maximum of the generic loop): the same arithmetic as softmax_row and
// exp_nonpositive, 16 lanes at a time, masked tails.
__attribute__((target("avx512f,avx512bw,avx512vl"))) void softmax_row_avx512(float* __restrict__ s, const float* __restrict__ pos,
                                                          const float* __restrict__ bias, int64_t n,
                                                          uint16_t* __restrict__ out) {
  const __m512 neg_inf = _mm512_set1_ps(-std::numeric_limits<float>::infinity());
  __m512 vmax = neg_inf;
  for (int64_t j = 0; j < n; j += 16) {
    const __mmask16 m = n - j >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << (n - j)) - 1);
    const __m512 x = _mm512_add_ps(_mm512_add_ps(_mm512_maskz_loadu_ps(m, s + j), _mm512_maskz_loadu_ps(m, pos + j)),
                                   _mm512_maskz_loadu_ps(m, bias + j));
    _mm512_mask_storeu_ps(s + j, m, x);
    vmax = _mm512_mask_max_ps(vmax, m, vmax, x);
  }
  const float mx = _mm512_reduce_max_ps(vmax);
  if (mx == -std::numeric_limits<float>::infinity()) {
    for (int64_t j = 0; j < n; ++j) s[j] = 0.0f;
    if (out)
      for (int64_t j = 0; j < n; ++j) out[j] = 0;
    return;
  }
  const __m512 vmx = _mm512_set1_ps(mx), floor = _mm512_set1_ps(-87.0f), zero = _mm512_setzero_ps();
  const __m512 log2e = _mm512_set1_ps(1.44269504088896341f), magic = _mm512_set1_ps(12582912.0f);
  const __m512 ln2hi = _mm512_set1_ps(0.693145751953125f), ln2lo = _mm512_set1_ps(1.428606765330187045e-06f);
  __m512 vsum = zero;
  for (int64_t j = 0; j < n; j += 16) {
    const __mmask16 m = n - j >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << (n - j)) - 1);
    const __m512 d = _mm512_sub_ps(_mm512_maskz_loadu_ps(m, s + j), vmx);
    // exp_nonpositive: clamp to [-87, 0] (a NaN becomes -87), Cody-Waite, degree-6 Taylor.
    const __m512 x = _mm512_min_ps(_mm512_max_ps(d, floor), zero);
    const __m512 nn = _mm512_sub_ps(_mm512_add_ps(_mm512_mul_ps(x, log2e), magic), magic);
    __m512 r = _mm512_fnmadd_ps(nn, ln2hi, x);
    r = _mm512_fnmadd_ps(nn, ln2lo, r);
    __m512 p = _mm512_set1_ps(1.0f / 720.0f);
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 120.0f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 24.0f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f / 6.0f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(0.5f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f));
    p = _mm512_fmadd_ps(p, r, _mm512_set1_ps(1.0f));
    const __m512i bits = _mm512_slli_epi32(_mm512_add_epi32(_mm512_cvttps_epi32(nn), _mm512_set1_epi32(127)), 23);
    const __m512 e = _mm512_mul_ps(p, _mm512_castsi512_ps(bits));
    // Arguments at or below the floor, and NaNs (the compare is false), give exact zeros.
    const __m512 v = _mm512_maskz_mov_ps(_mm512_cmp_ps_mask(d, floor, _CMP_GT_OQ) & m, e);
    _mm512_mask_storeu_ps(s + j, m, v);
    vsum = _mm512_add_ps(vsum, v);
  }
  const __m512 inv = _mm512_set1_ps(1.0f / _mm512_reduce_add_ps(vsum));
  for (int64_t j = 0; j < n; j += 16) {
    const __mmask16 m = n - j >= 16 ? __mmask16(0xFFFF) : __mmask16((1u << (n - j)) - 1);
    const __m512 v = _mm512_mul_ps(_mm512_maskz_loadu_ps(m, s + j), inv);
    _mm512_mask_storeu_ps(s + j, m, v);
    if (out) {
      // Round to nearest even on the bits (no NaN can occur here).
      const __m512i u = _mm512_castps_si512(v);
      const __m512i odd = _mm512_and_si512(_mm512_srli_epi32(u, 16), _mm512_set1_epi32(1));
      const __m512i rounded = _mm512_srli_epi32(_mm512_add_epi32(_mm512_add_epi32(u, _mm512_set1_epi32(0x7FFF)), odd), 16);
      _mm256_mask_storeu_epi16(out + j, m, _mm512_cvtepi32_epi16(rounded));
    }
  }
}

bool have_avx512() {
  static const bool yes = __builtin_cpu_supports("avx512f") && __builtin_cpu_supports("avx512bw");
  return yes;
}

// softmax_row for float32 rows, on AVX-512 where the processor has it.
inline void softmax_row_f32(float* s, const float* pos, const float* bias, int64_t n, uint16_t* out = nullptr) {
  if (have_avx512()) softmax_row_avx512(s, pos, bias, n, out);
  else softmax_row<float>(s, pos, bias, n, out);
}

// dP[j] <- p[j] (dP[j] - sum_j p[j] dP[j]): the softmax backward, in place.
template <typename T>
__attribute__((target_clones("avx512f", "avx2", "default"))) void softmax_backward_row(const T* __restrict__ p, T* __restrict__ dp,
                                                                                      int64_t n) {
  constexpr int L = 16;
  T lanes[L] = {};
  int64_t j = 0;
  for (; j + L <= n; j += L)
    for (int l = 0; l < L; ++l) lanes[l] += p[j + l] * dp[j + l];
  T dot = 0;
  for (; j < n; ++j) dot += p[j] * dp[j];
  for (int l = 0; l < L; ++l) dot += lanes[l];
  for (j = 0; j < n; ++j) dp[j] = p[j] * (dp[j] - dot);
}

// The same with bf16 probabilities, writing dS = p (dP - p . dP) as bf16 to `ds`.
__attribute__((target_clones("avx512f", "avx2", "default"))) void softmax_backward_row_bf16(const uint16_t* __restrict__ p,
                                                                                          const float* __restrict__ dp,
                                                                                          int64_t n, uint16_t* __restrict__ ds) {
  constexpr int L = 16;
  float lanes[L] = {};
  int64_t j = 0;
  for (; j + L <= n; j += L)
    for (int l = 0; l < L; ++l) lanes[l] += bf16_value(p[j + l]) * dp[j + l];
  float dot = 0;
  for (; j < n; ++j) dot += bf16_value(p[j]) * dp[j];
  for (int l = 0; l < L; ++l) dot += lanes[l];
  for (j = 0; j < n; ++j) ds[j] = bf16_round(bf16_value(p[j]) * (dp[j] - dot));
}

// ---- scratch ------------------------------------------------------------------------------
// Per-thread buffers that persist across calls: fresh pages cost far more than the work on them
// on this machine (cpu_runtime.h), and the kernels run every layer of every step.
template <typename T>
T* scratch(int slot, size_t n) {
  thread_local std::vector<T> buffers[12];
  auto& b = buffers[slot];
  if (b.size() < n) b.resize(n);
  return b.data();
}

// ---- operands ------------------------------------------------------------------------------
// The products' operand type: T itself, or bf16 bits (uint16_t) for float32 inputs under
// bf16-mixed. `to_op` rounds a value to it, `from_op` reads one back.
template <typename T, bool Bf16>
using Op = std::conditional_t<Bf16, uint16_t, T>;

template <typename T, bool Bf16>
inline Op<T, Bf16> to_op(T x) {
  if constexpr (Bf16) return bf16_round(x);
  else return x;
}
template <typename T, bool Bf16>
inline T from_op(Op<T, Bf16> x) {
  if constexpr (Bf16) return bf16_value(x);
  else return x;
}

// C = op(A) op(B) + beta C in T, with operands of the product type (bf16 bits or T).
template <typename T, bool Bf16>
void product(Dims d, Operand<Op<T, Bf16>> A, Operand<Op<T, Bf16>> B, Result<T> C, T beta = 0) {
  if constexpr (Bf16)
    gemm_bf16(A.transposed, B.transposed, d.m, d.n, d.k, 1, reinterpret_cast<const at::BFloat16*>(A.data), A.ld,
              reinterpret_cast<const at::BFloat16*>(B.data), B.ld, beta, C.data, C.ld);
  else
    gemm<T>(d, A, B, C, beta);
}

// n values of T into the product type.
template <typename T, bool Bf16>
void store_ops(const T* src, Op<T, Bf16>* dst, int64_t n) {
  if constexpr (Bf16) to_bf16(src, reinterpret_cast<at::BFloat16*>(dst), n);
  else std::memcpy(dst, src, sizeof(T) * n);
}

// ---- inputs -------------------------------------------------------------------------------
// The projections as the layers make them (attention_kernel.h): q from columns [q_off, q_off + HD)
// of q_src (B, Q, *); the current frames' keys and values from columns [kv_off, kv_off + 2 HD) of
// kv_src (B, Q, *); the memory's from kv_mem (B, M, 2 HD) (undefined: M = 0). Key frame j < M is
// memory frame j, j >= M current frame j - M.
struct Inputs {
  torch::Tensor q_src, kv_src, kv_mem, r, rw, rr, mask;
  int64_t q_off = 0, kv_off = 0;
};

struct Shapes {
  int64_t B, Q, M, K, H, D, R;
};

Shapes check_inputs(const Inputs& in) {
  const auto fail = [&](const std::string& what) {
    throw Error("relative attention: " + what + " (q " + c10::str(in.q_src.sizes()) + ", kv " + c10::str(in.kv_src.sizes()) +
                ", memory kv " + (in.kv_mem.defined() ? c10::str(in.kv_mem.sizes()) : std::string("none")) + ", r " +
                c10::str(in.r.sizes()) + ", mask " + c10::str(in.mask.sizes()) + ")");
  };
  if (in.q_src.dim() != 3 || in.kv_src.dim() != 3 || in.r.dim() != 3 || in.rw.dim() != 2)
    fail("expected q and kv (B, L, C), r (K+1, H, D) and biases (H, D)");
  const int64_t H = in.rw.size(0), D = in.rw.size(1), HD = H * D;
  const int64_t B = in.q_src.size(0), Q = in.q_src.size(1);
  const int64_t M = in.kv_mem.defined() ? in.kv_mem.size(1) : 0, K = M + Q;
  Shapes s{B, Q, M, K, H, D, K + 1};
  if (in.kv_src.size(0) != B || in.kv_src.size(1) != Q) fail("q and the current keys disagree in batch or frames");
  if (in.q_off < 0 || in.q_off + HD > in.q_src.size(2) || in.kv_off < 0 || in.kv_off + 2 * HD > in.kv_src.size(2))
    fail("the q or kv columns lie outside their tensors");
  if (in.kv_mem.defined() && (in.kv_mem.dim() != 3 || in.kv_mem.size(0) != B || in.kv_mem.size(2) != 2 * HD))
    fail("the memory's keys/values must be (B, M, 2 H D)");
  if (Q == 0) fail("need Q > 0");
  if (in.r.size(0) != s.R || in.r.size(1) != H || in.r.size(2) != D) fail("r must be (K+1, H, D)");
  if (in.rr.sizes() != in.rw.sizes()) fail("r_w_bias and r_r_bias must be (H, D)");
  if (in.mask.scalar_type() != torch::kBool || in.mask.sizes() != torch::IntArrayRef({B, Q, K}))
    fail("mask must be bool (B, Q, K)");
  const auto dt = in.q_src.scalar_type();
  if (dt != torch::kFloat32 && dt != torch::kFloat64) fail("expected float32 or float64");
  for (const auto* t : {&in.kv_src, &in.kv_mem, &in.r, &in.rw, &in.rr})
    if (t->defined() && t->scalar_type() != dt) fail("all inputs must have one dtype");
  for (const auto* t : {&in.q_src, &in.kv_src, &in.kv_mem, &in.r, &in.rw, &in.rr, &in.mask})
    if (t->defined() && !t->device().is_cpu()) fail("expected CPU tensors");
  for (const auto* t : {&in.q_src, &in.kv_src, &in.kv_mem})
    if (t->defined() && t->size(1) > 0 && t->stride(2) != 1) fail("the channel axis must be packed");
  return s;
}

// Everything a call works on: the inputs with packed heads, the mask as 0 / -inf biases, and the
// keys and values gathered from their two blocks into packed (B, K, H D) operands (for bf16
// products rounded here, once per call).
template <typename T, bool Bf16>
struct Prepared {
  Inputs in;
  torch::Tensor bias;      // (B, Q, K) T
  torch::Tensor k, v, r;   // (B, K, HD), (B, K, HD), (R, HD) of the operand type (kBFloat16 or T)
  double scale = 1.0, dropatt = 0.0;
  uint64_t seed = 0;
};

template <typename T, bool Bf16>
torch::Tensor gather_keys(const Inputs& in, const Shapes& s, int64_t col) {
  const int64_t B = s.B, Q = s.Q, M = s.M, K = s.K, HD = s.H * s.D;
  const auto op_type = Bf16 ? torch::kBFloat16 : in.q_src.scalar_type();
  auto out = torch::empty({B, K, HD}, in.q_src.options().dtype(op_type));
  auto* dst = reinterpret_cast<Op<T, Bf16>*>(out.data_ptr());
  const T* cur = in.kv_src.data_ptr<T>() + in.kv_off + col;
  const T* mem = M > 0 ? in.kv_mem.data_ptr<T>() + col : nullptr;
  const int64_t scb = in.kv_src.stride(0), sc = in.kv_src.stride(1);
  const int64_t smb = M > 0 ? in.kv_mem.stride(0) : 0, sm = M > 0 ? in.kv_mem.stride(1) : 0;
  at::parallel_for(0, B * K, 16, [&](int64_t lo, int64_t hi) {
    for (int64_t row = lo; row < hi; ++row) {
      const int64_t b = row / K, j = row % K;
      const T* src = j < M ? mem + b * smb + j * sm : cur + b * scb + (j - M) * sc;
      store_ops<T, Bf16>(src, dst + row * HD, HD);
    }
  });
  return out;
}

template <typename T, bool Bf16>
Prepared<T, Bf16> prepare(const Inputs& in_raw, const Shapes& s, double scale, double dropatt, uint64_t seed) {
  Prepared<T, Bf16> p;
  p.in = in_raw;
  p.in.rw = in_raw.rw.contiguous();
  p.in.rr = in_raw.rr.contiguous();
  p.in.mask = in_raw.mask.contiguous();
  p.bias = torch::zeros(p.in.mask.sizes(), in_raw.q_src.options())
               .masked_fill_(p.in.mask.logical_not(), -std::numeric_limits<double>::infinity());
  p.k = gather_keys<T, Bf16>(p.in, s, 0);
  p.v = gather_keys<T, Bf16>(p.in, s, s.H * s.D);
  // r (R, H, D) with packed heads and a free row stride -> packed operands.
  const auto r = in_raw.r.stride(2) == 1 && in_raw.r.stride(1) == s.D ? in_raw.r : in_raw.r.contiguous();
  p.r = torch::empty({s.R, s.H * s.D}, in_raw.q_src.options().dtype(Bf16 ? torch::kBFloat16 : in_raw.q_src.scalar_type()));
  auto* rd = reinterpret_cast<Op<T, Bf16>*>(p.r.data_ptr());
  const T* rs = r.data_ptr<T>();
  for (int64_t j = 0; j < s.R; ++j) store_ops<T, Bf16>(rs + j * r.stride(0), rd + j * s.H * s.D, s.H * s.D);
  p.scale = scale;
  p.dropatt = dropatt;
  p.seed = seed;
  return p;
}

// qa = scale (q + u), qb = scale (q + w) for one (b, h), in the operand type: q rows of length D at
// stride sq.
template <typename T, bool Bf16>
__attribute__((target_clones("avx512f", "avx2", "default"))) void biased_queries(const T* __restrict__ q, int64_t sq, const T* __restrict__ u, const T* __restrict__ w, T scale,
                    int64_t Q, int64_t D, Op<T, Bf16>* __restrict__ qa, Op<T, Bf16>* __restrict__ qb) {
  for (int64_t i = 0; i < Q; ++i)
    for (int64_t d = 0; d < D; ++d) {
      const T x = q[i * sq + d];
      qa[i * D + d] = to_op<T, Bf16>(scale * (x + u[d]));
      qb[i * D + d] = to_op<T, Bf16>(scale * (x + w[d]));
    }
}

// One softmax row: the float32 AVX-512 version where it applies (with the probabilities also
// written as bf16 for bf16 products), else the generic one.
template <typename T, bool Bf16>
inline void softmax_scores(T* s, const T* pos, const T* bias, int64_t n, Op<T, Bf16>* out) {
  if constexpr (std::is_same_v<T, float>) {
    softmax_row_f32(s, pos, bias, n, Bf16 ? reinterpret_cast<uint16_t*>(out) : nullptr);
    if constexpr (!Bf16) {
      if (out != s) std::memcpy(out, s, sizeof(T) * n);
    }
  } else {
    softmax_row<T>(s, pos, bias, n);
    if (out != s) std::memcpy(out, s, sizeof(T) * n);
  }
}

// dS = p (dP - p . dP) into `ds` (operand type) from probabilities of the operand type.
template <typename T, bool Bf16>
inline void softmax_gradient(const Op<T, Bf16>* p, T* dp, int64_t n, Op<T, Bf16>* ds) {
  if constexpr (Bf16) {
    softmax_backward_row_bf16(p, dp, n, ds);
  } else {
    softmax_backward_row<T>(p, dp, n);
    std::memcpy(ds, dp, sizeof(T) * n);
  }
}

// Probabilities with attention dropout applied: out[j] = p[j] keep(j) / (1 - rate).
template <typename T, bool Bf16>
void drop_probabilities(const Op<T, Bf16>* p, Op<T, Bf16>* out, int64_t n, uint64_t seed, uint64_t base, double rate) {
  const T scale = static_cast<T>(1.0 / (1.0 - rate));
  for (int64_t j = 0; j < n; ++j)
    out[j] = dropout_keeps(seed, base + static_cast<uint64_t>(j), rate) ? to_op<T, Bf16>(from_op<T, Bf16>(p[j]) * scale)
                                                                       : Op<T, Bf16>(0);
}

// Returns the output (B, Q, H, D); fills P (B, H, Q, K) of the operand type when `P` is defined
// (training: saved for backward).
template <typename T, bool Bf16>
torch::Tensor forward_impl(const Prepared<T, Bf16>& a, const Shapes& s, torch::Tensor& P) {
  using O = Op<T, Bf16>;
  const auto [B, Q, M, K, H, D, R] = s;
  const int64_t HD = H * D;
  auto out = torch::empty({B, Q, H, D}, a.in.q_src.options());
  const T* q = a.in.q_src.template data_ptr<T>() + a.in.q_off;
  const auto* k = reinterpret_cast<const O*>(a.k.data_ptr());
  const auto* v = reinterpret_cast<const O*>(a.v.data_ptr());
  const auto* r = reinterpret_cast<const O*>(a.r.data_ptr());
  const T* rw = a.in.rw.template data_ptr<T>();
  const T* rr = a.in.rr.template data_ptr<T>();
  const T* bias = a.bias.template data_ptr<T>();
  T* o = out.template data_ptr<T>();
  auto* p_all = P.defined() ? reinterpret_cast<O*>(P.data_ptr()) : nullptr;
  const int64_t sqb = a.in.q_src.stride(0), sq = a.in.q_src.stride(1);
  const T scale = static_cast<T>(a.scale);
  const bool drop = a.dropatt > 0.0;
  at::parallel_for(0, B * H, 1, [&](int64_t begin, int64_t end) {
    O* qa = scratch<O>(0, Q * D);
    O* qb = scratch<O>(1, Q * D);
    O* local = p_all ? nullptr : scratch<O>(2, Q * K);
    O* dropped = drop ? scratch<O>(3, Q * K) : nullptr;
    T* scores = scratch<T>(8, Q * K);   // float32 scores of the bf16 path (float paths: in P)
    T* raw = scratch<T>(9, Q * R);
    for (int64_t t = begin; t < end; ++t) {
      const int64_t b = t / H, h = t % H;
      biased_queries<T, Bf16>(q + b * sqb + h * D, sq, rw + h * D, rr + h * D, scale, Q, D, qa, qb);
      O* p = p_all ? p_all + t * Q * K : local;
      T* sc;
      if constexpr (Bf16) sc = scores;
      else sc = p;
      product<T, Bf16>({Q, K, D}, as_is(qa, D), transposed(k + b * K * HD + h * D, HD), {sc, K});
      product<T, Bf16>({Q, R, D}, as_is(qb, D), transposed(r + h * D, HD), {raw, R});
      const T* shifted = raw + (Q - 1);
      for (int64_t i = 0; i < Q; ++i)
        softmax_scores<T, Bf16>(sc + i * K, shifted + i * K, bias + (b * Q + i) * K, K, p + i * K);
      const O* pv = p;
      if (drop) {
        drop_probabilities<T, Bf16>(p, dropped, Q * K, a.seed, static_cast<uint64_t>(t * Q * K), a.dropatt);
        pv = dropped;
      }
      product<T, Bf16>({Q, D, K}, as_is(pv, K), as_is(v + b * K * HD + h * D, HD), {o + b * Q * HD + h * D, HD});
    }
  });
  return out;
}

// Gradients in the layout of the inputs: d_q_src and d_kv_src (the same tensor when q and the
// current keys come from one projection), d_kv_mem, dr, dr_w_bias, dr_r_bias.
struct Grads {
  torch::Tensor dq_src, dkv_src, dkv_mem, dr, drw, drr;
};

template <typename T, bool Bf16>
Grads backward_impl(const Prepared<T, Bf16>& a, const Shapes& s, const torch::Tensor& P, const torch::Tensor& dout_in,
                    bool shared) {
  using O = Op<T, Bf16>;
  const auto [B, Q, M, K, H, D, R] = s;
  const int64_t HD = H * D, off = Q - 1;
  const auto dout = dout_in.contiguous();
  const auto opts = a.in.q_src.options();
  // Every column a gradient owns is written below; other columns (none in the layers' layouts)
  // are zero.
  const auto grad_like = [&](const torch::Tensor& x, int64_t owned) {
    return owned == x.size(2) ? torch::empty(x.sizes(), opts) : torch::zeros(x.sizes(), opts);
  };
  Grads g;
  g.dkv_src = grad_like(a.in.kv_src, shared ? 3 * HD : 2 * HD);
  g.dq_src = shared ? g.dkv_src : grad_like(a.in.q_src, HD);
  if (M > 0) g.dkv_mem = torch::empty({B, M, 2 * HD}, opts);
  g.dr = torch::empty({R, H, D}, opts);
  g.drw = torch::empty({H, D}, opts);
  g.drr = torch::empty({H, D}, opts);
  const T* q = a.in.q_src.template data_ptr<T>() + a.in.q_off;
  const auto* k = reinterpret_cast<const O*>(a.k.data_ptr());
  const auto* v = reinterpret_cast<const O*>(a.v.data_ptr());
  const auto* r = reinterpret_cast<const O*>(a.r.data_ptr());
  const T* rw = a.in.rw.template data_ptr<T>();
  const T* rr = a.in.rr.template data_ptr<T>();
  const auto* p_all = reinterpret_cast<const O*>(P.data_ptr());
  const T* dO = dout.template data_ptr<T>();
  // Where each gradient goes: dq at q_off of d_q_src, dk / dv of current frames at kv_off (+ HD)
  // of d_kv_src, of memory frames at 0 (+ HD) of d_kv_mem.
  const int64_t Wq = g.dq_src.size(2), Wkv = g.dkv_src.size(2);
  T* dq = g.dq_src.template data_ptr<T>() + a.in.q_off;
  T* dcur = g.dkv_src.template data_ptr<T>() + a.in.kv_off;
  T* dmem = M > 0 ? g.dkv_mem.template data_ptr<T>() : nullptr;
  T* dr = g.dr.template data_ptr<T>();
  T* drw = g.drw.template data_ptr<T>();
  T* drr = g.drr.template data_ptr<T>();
  const int64_t sqb = a.in.q_src.stride(0), sq = a.in.q_src.stride(1);
  const T scale = static_cast<T>(a.scale);
  const bool drop = a.dropatt > 0.0;
  const T keep_scale = static_cast<T>(drop ? 1.0 / (1.0 - a.dropatt) : 1.0);
  at::parallel_for(0, H, 1, [&](int64_t begin, int64_t end) {
    O* qa = scratch<O>(0, Q * D);
    O* qb = scratch<O>(1, Q * D);
    O* dob = scratch<O>(2, Q * D);
    O* draw = scratch<O>(3, Q * R);
    O* dropped = drop ? scratch<O>(4, Q * K) : nullptr;
    T* dP = scratch<T>(8, Q * K);
    T* dqa = scratch<T>(9, Q * D);
    T* dqb = scratch<T>(10, Q * D);
    T* su = scratch<T>(11, 2 * D);
    T* sw = su + D;
    for (int64_t h = begin; h < end; ++h) {
      std::fill(su, su + 2 * D, T(0));
      for (int64_t b = 0; b < B; ++b) {
        const int64_t t = b * H + h;
        const O* p = p_all + t * Q * K;
        const T* dO_bh = dO + b * Q * HD + h * D;
        const O* k_bh = k + b * K * HD + h * D;
        const O* v_bh = v + b * K * HD + h * D;
        T* dk_mem = dmem ? dmem + b * M * 2 * HD + h * D : nullptr;
        T* dk_cur = dcur + b * Q * Wkv + h * D;
        const O* pv = p;
        if (drop) {
          drop_probabilities<T, Bf16>(p, dropped, Q * K, a.seed, static_cast<uint64_t>(t * Q * K), a.dropatt);
          pv = dropped;
        }
        for (int64_t i = 0; i < Q; ++i) store_ops<T, Bf16>(dO_bh + i * HD, dob + i * D, D);
        product<T, Bf16>({Q, K, D}, as_is(dob, D), transposed(v_bh, HD), {dP, K});
        // dv = P^T dO, its memory rows and its current rows to their own tensors.
        if (M > 0) product<T, Bf16>({M, D, Q}, transposed(pv, K), as_is(dob, D), {dk_mem + HD, 2 * HD});
        product<T, Bf16>({Q, D, Q}, transposed(pv + M, K), as_is(dob, D), {dk_cur + HD, Wkv});
        if (drop) {
          // The gradient reaching P passes the same mask: dP_ij <- dPdrop_ij * keep_ij / (1 - rate).
          for (int64_t i = 0; i < Q * K; ++i)
            dP[i] = dropout_keeps(a.seed, static_cast<uint64_t>(t * Q * K + i), a.dropatt) ? dP[i] * keep_scale : T(0);
        }
        // dS in the operand type, written straight into the shifted positional layout (offset
        // Q - 1, zeros around it), whose (Q x K) block at that offset is dS itself.
        std::fill(draw, draw + off, O(0));
        for (int64_t i = 0; i < Q; ++i) softmax_gradient<T, Bf16>(p + i * K, dP + i * K, K, draw + off + i * K);
        std::fill(draw + off + Q * K, draw + Q * R, O(0));
        const O* ds = draw + off;
        biased_queries<T, Bf16>(q + b * sqb + h * D, sq, rw + h * D, rr + h * D, scale, Q, D, qa, qb);
        product<T, Bf16>({Q, D, K}, as_is(ds, K), as_is(k_bh, HD), {dqa, D});
        // dk = dS^T qa, split as dv.
        if (M > 0) product<T, Bf16>({M, D, Q}, transposed(ds, K), as_is(qa, D), {dk_mem, 2 * HD});
        product<T, Bf16>({Q, D, Q}, transposed(ds + M, K), as_is(qa, D), {dk_cur, Wkv});
        product<T, Bf16>({Q, D, R}, as_is(draw, R), as_is(r + h * D, HD), {dqb, D});
        product<T, Bf16>({R, D, Q}, transposed(draw, R), as_is(qb, D), {dr + h * D, HD}, b == 0 ? T(0) : T(1));
        T* dq_bh = dq + b * Q * Wq + h * D;
        for (int64_t i = 0; i < Q; ++i)
          for (int64_t d = 0; d < D; ++d) {
            const T x = dqa[i * D + d], y = dqb[i * D + d];
            dq_bh[i * Wq + d] = scale * (x + y);
            su[d] += x;
            sw[d] += y;
          }
      }
      for (int64_t d = 0; d < D; ++d) {
        drw[h * D + d] = scale * su[d];
        drr[h * D + d] = scale * sw[d];
      }
    }
  });
  return g;
}

// The three kinds a call runs in: float64, float32, float32 inputs with bf16 products.
enum class Kind { F64, F32, F32Bf16 };

Kind kind_of(const torch::Tensor& q, bool bf16) {
  if (q.scalar_type() == torch::kFloat64) return Kind::F64;
  return bf16 ? Kind::F32Bf16 : Kind::F32;
}

// What training keeps for backward besides the inputs: the probabilities and the gathered
// operands (keys, values, positional keys) and mask biases, so that backward gathers nothing again.
struct Saved {
  torch::Tensor P, k, v, r, bias;
};

// forward, filling `saved` when given (training).
template <typename T, bool Bf16>
torch::Tensor run_forward(const Inputs& in, const Shapes& s, double scale, double dropatt, uint64_t seed, Saved* saved) {
  const auto a = prepare<T, Bf16>(in, s, scale, dropatt, seed);
  torch::Tensor P;
  if (saved) P = torch::empty({s.B, s.H, s.Q, s.K}, in.q_src.options().dtype(Bf16 ? torch::kBFloat16 : in.q_src.scalar_type()));
  auto out = forward_impl<T, Bf16>(a, s, P);
  if (saved) *saved = {P, a.k, a.v, a.r, a.bias};
  return out;
}

torch::Tensor dispatch_forward(Kind kind, const Inputs& in, const Shapes& s, double scale, double dropatt,
                               uint64_t seed, Saved* saved) {
  switch (kind) {
    case Kind::F64: return run_forward<double, false>(in, s, scale, dropatt, seed, saved);
    case Kind::F32: return run_forward<float, false>(in, s, scale, dropatt, seed, saved);
    case Kind::F32Bf16: return run_forward<float, true>(in, s, scale, dropatt, seed, saved);
  }
  return {};
}

template <typename T, bool Bf16>
Grads run_backward(const Inputs& in, const Shapes& s, double scale, double dropatt, uint64_t seed, const Saved& saved,
                   const torch::Tensor& dout, bool shared) {
  Prepared<T, Bf16> a;
  a.in = in;
  a.in.rw = in.rw.contiguous();
  a.in.rr = in.rr.contiguous();
  a.k = saved.k;
  a.v = saved.v;
  a.r = saved.r;
  a.bias = saved.bias;
  a.scale = scale;
  a.dropatt = dropatt;
  a.seed = seed;
  return backward_impl<T, Bf16>(a, s, saved.P, dout, shared);
}

Grads dispatch_backward(Kind kind, const Inputs& in, const Shapes& s, double scale, double dropatt, uint64_t seed,
                        const Saved& saved, const torch::Tensor& dout, bool shared) {
  switch (kind) {
    case Kind::F64: return run_backward<double, false>(in, s, scale, dropatt, seed, saved, dout, shared);
    case Kind::F32: return run_backward<float, false>(in, s, scale, dropatt, seed, saved, dout, shared);
    case Kind::F32Bf16: return run_backward<float, true>(in, s, scale, dropatt, seed, saved, dout, shared);
  }
  return {};
}

// bf16 products for float32 inputs under runtime.precision bf16-mixed (precision.h).
bool use_bf16(const torch::Tensor& q) { return q.scalar_type() == torch::kFloat32 && bf16_products(); }

using torch::autograd::AutogradContext;
using torch::autograd::tensor_list;

// Inputs: q_src, kv_src (the same tensor for a fused q/k/v projection: its whole gradient is then
// returned for the first), kv_mem (empty: none), r, r_w_bias, r_r_bias.
struct RelativeAttentionFn : public torch::autograd::Function<RelativeAttentionFn> {
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& q_src, const torch::Tensor& kv_src,
                               const torch::Tensor& kv_mem, const torch::Tensor& r, const torch::Tensor& rw,
                               const torch::Tensor& rr, const torch::Tensor& mask, int64_t q_off, int64_t kv_off,
                               double scale, double dropatt, int64_t seed) {
    Inputs in{q_src, kv_src, kv_mem.numel() > 0 ? kv_mem : torch::Tensor(), r, rw, rr, mask, q_off, kv_off};
    const Shapes s = check_inputs(in);
    const Kind kind = kind_of(q_src, use_bf16(q_src));
    Saved saved;
    auto out = dispatch_forward(kind, in, s, scale, dropatt, static_cast<uint64_t>(seed), &saved);
    ctx->save_for_backward({q_src, kv_src, kv_mem, r, rw, rr});
    ctx->saved_data["mask"] = mask;
    ctx->saved_data["P"] = saved.P;
    ctx->saved_data["k"] = saved.k;
    ctx->saved_data["v"] = saved.v;
    ctx->saved_data["r"] = saved.r;
    ctx->saved_data["bias"] = saved.bias;
    ctx->saved_data["kind"] = static_cast<int64_t>(kind);
    ctx->saved_data["shared"] = q_src.is_same(kv_src);
    ctx->saved_data["q_off"] = q_off;
    ctx->saved_data["kv_off"] = kv_off;
    ctx->saved_data["scale"] = scale;
    ctx->saved_data["dropatt"] = dropatt;
    ctx->saved_data["seed"] = seed;
    return out;
  }
  static tensor_list backward(AutogradContext* ctx, tensor_list grads) {
    const auto sv = ctx->get_saved_variables();
    const bool shared = ctx->saved_data["shared"].toBool();
    Inputs in{sv[0], shared ? sv[0] : sv[1], sv[2].numel() > 0 ? sv[2] : torch::Tensor(), sv[3], sv[4], sv[5],
              ctx->saved_data["mask"].toTensor(), ctx->saved_data["q_off"].toInt(), ctx->saved_data["kv_off"].toInt()};
    const Shapes s = check_inputs(in);
    const Grads g = dispatch_backward(static_cast<Kind>(ctx->saved_data["kind"].toInt()), in, s,
                                      ctx->saved_data["scale"].toDouble(), ctx->saved_data["dropatt"].toDouble(),
                                      static_cast<uint64_t>(ctx->saved_data["seed"].toInt()),
                                      Saved{ctx->saved_data["P"].toTensor(), ctx->saved_data["k"].toTensor(),
                                            ctx->saved_data["v"].toTensor(), ctx->saved_data["r"].toTensor(),
                                            ctx->saved_data["bias"].toTensor()},
                                      grads[0], shared);
    const torch::Tensor none;
    return {g.dq_src, shared ? none : g.dkv_src, g.dkv_mem, g.dr, g.drw, g.drr, none, none, none, none, none, none};
  }
};

}  // namespace

bool attention_blas_available() { return blas_gemm<float>() != nullptr && blas_gemm<double>() != nullptr; }

const char* attention_gemm_library() {
  if (bf16_products()) return "oneDNN (dnnl_gemm_bf16bf16f32)";
  return onednn_sgemm() ? "oneDNN (dnnl_sgemm)" : blas_gemm<float>() ? "OpenBLAS" : "LibTorch";
}

torch::Tensor fused_relative_attention(const torch::Tensor& q_src, int64_t q_off, const torch::Tensor& kv_src,
                                       int64_t kv_off, const torch::Tensor& kv_mem, const torch::Tensor& r,
                                       const torch::Tensor& r_w_bias, const torch::Tensor& r_r_bias,
                                       const torch::Tensor& mask, double scale, double dropatt, bool training) {
  // Named in the operator profiles of `bench train/generate --profile`.
  RECORD_FUNCTION("llanim::relative_attention", std::vector<c10::IValue>());
  if (!(dropatt >= 0.0 && dropatt < 1.0))
    throw Error("relative attention: dropatt must be in [0, 1), got " + std::to_string(dropatt));
  const double rate = training ? dropatt : 0.0;
  const uint64_t seed = rate > 0.0 ? draw_seed() : 0;
  const bool has_mem = kv_mem.defined() && kv_mem.size(1) > 0;
  const bool needs_grad = torch::GradMode::is_enabled() &&
                          (q_src.requires_grad() || kv_src.requires_grad() || (has_mem && kv_mem.requires_grad()) ||
                           r.requires_grad() || r_w_bias.requires_grad() || r_r_bias.requires_grad());
  if (needs_grad)
    return RelativeAttentionFn::apply(q_src, kv_src, has_mem ? kv_mem : torch::empty({0}, q_src.options()), r, r_w_bias,
                                      r_r_bias, mask, q_off, kv_off, scale, rate, static_cast<int64_t>(seed));
  // Inference: no autograd node and no saved probabilities.
  torch::NoGradGuard no_grad;
  const Inputs in{q_src, kv_src, has_mem ? kv_mem : torch::Tensor(), r, r_w_bias, r_r_bias, mask, q_off, kv_off};
  const Shapes s = check_inputs(in);
  return dispatch_forward(kind_of(q_src, use_bf16(q_src)), in, s, scale, rate, seed, nullptr);
}

torch::Tensor fused_relative_attention(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                                       const torch::Tensor& r, const torch::Tensor& r_w_bias,
                                       const torch::Tensor& r_r_bias, const torch::Tensor& mask, double scale,
                                       double dropatt, bool training) {
  if (q.dim() != 4 || k.dim() != 4 || v.dim() != 4 || k.sizes() != v.sizes() || q.size(0) != k.size(0) ||
      q.size(1) > k.size(1) || q.size(2) != k.size(2) || q.size(3) != k.size(3))
    throw Error("relative attention: expected q (B, Q, H, D) and k, v (B, K >= Q, H, D), got q " + c10::str(q.sizes()) +
                ", k " + c10::str(k.sizes()) + ", v " + c10::str(v.sizes()));
  const int64_t B = q.size(0), Q = q.size(1), K = k.size(1), M = K - Q, HD = q.size(2) * q.size(3);
  const auto flat = [&](const torch::Tensor& x, int64_t from, int64_t n) {
    return x.narrow(1, from, n).reshape({B, n, HD});
  };
  const auto kv_cur = torch::cat({flat(k, M, Q), flat(v, M, Q)}, 2);
  const auto kv_mem = M > 0 ? torch::cat({flat(k, 0, M), flat(v, 0, M)}, 2) : torch::Tensor();
  return fused_relative_attention(q.reshape({B, Q, HD}), 0, kv_cur, 0, kv_mem, r, r_w_bias, r_r_bias, mask, scale,
                                  dropatt, training)
      .view({B, Q, q.size(2), q.size(3)});
}

}  // namespace llanim::model
