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

// Row-major C (m x n, ldc) = alpha op(A) op(B) + beta C, op(A) m x k, op(B) k x n; A, B row-major
// with leading dims lda, ldb. Column-major BLAS computes C^T = op(B)^T op(A)^T on the same memory.
template <typename T>
void gemm(bool ta, bool tb, int64_t m, int64_t n, int64_t k, T alpha, const T* A, int64_t lda, const T* B,
          int64_t ldb, T beta, T* C, int64_t ldc) {
  if (m == 0 || n == 0) return;
  if constexpr (std::is_same_v<T, float>) {
    if (const auto fn = onednn_sgemm()) {
      if (fn(ta ? 'T' : 'N', tb ? 'T' : 'N', m, n, k, alpha, A, lda, B, ldb, beta, C, ldc) == 0) return;
    }
  }
  if (const auto fn = blas_gemm<T>()) {
    const int M = static_cast<int>(n), N = static_cast<int>(m), K = static_cast<int>(k);
    const int LA = static_cast<int>(ldb), LB = static_cast<int>(lda), LC = static_cast<int>(ldc);
    fn(tb ? "T" : "N", ta ? "T" : "N", &M, &N, &K, &alpha, B, &LA, A, &LB, &beta, C, &LC);
    return;
  }
  const auto dt = c10::CppTypeToScalarType<T>::value;
  auto Am = torch::from_blob(const_cast<T*>(A), {ta ? k : m, ta ? m : k}, {lda, 1}, dt);
  auto Bm = torch::from_blob(const_cast<T*>(B), {tb ? n : k, tb ? k : n}, {ldb, 1}, dt);
  auto Cm = torch::from_blob(C, {m, n}, {ldc, 1}, dt);
  at::addmm_out(Cm, Cm, ta ? Am.t() : Am, tb ? Bm.t() : Bm, beta, alpha);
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

// ---- attention dropout --------------------------------------------------------------------
// out[j] = p[j] * (keep(base + j) ? 1 / (1 - rate) : 0).
template <typename T>
void drop_row(const T* p, T* out, int64_t n, uint64_t seed, uint64_t base, double rate) {
  const T scale = static_cast<T>(1.0 / (1.0 - rate));
  for (int64_t j = 0; j < n; ++j) out[j] = dropout_keeps(seed, base + static_cast<uint64_t>(j), rate) ? p[j] * scale : T(0);
}

// ---- scratch ------------------------------------------------------------------------------
// Per-thread buffers that persist across calls: fresh pages cost far more than the work on them
// on this machine (cpu_runtime.h), and the kernels run every layer of every step.
template <typename T>
T* scratch(int slot, size_t n) {
  thread_local std::vector<T> buffers[8];
  auto& b = buffers[slot];
  if (b.size() < n) b.resize(n);
  return b.data();
}

// ---- tensors ------------------------------------------------------------------------------
// A (N, L, H, D) view whose (H, D) block is packed; row (time) and batch strides are free.
torch::Tensor packed_heads(const torch::Tensor& x) {
  return (x.stride(-1) == 1 && x.stride(-2) == x.size(-1)) ? x : x.contiguous();
}

struct Shapes {
  int64_t B, Q, K, H, D, R;
};

Shapes check_inputs(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v, const torch::Tensor& r,
                    const torch::Tensor& rw, const torch::Tensor& rr, const torch::Tensor& mask) {
  const auto fail = [&](const std::string& what) {
    throw Error("relative attention: " + what + " (q " + c10::str(q.sizes()) + ", k " + c10::str(k.sizes()) +
                ", v " + c10::str(v.sizes()) + ", r " + c10::str(r.sizes()) + ", mask " + c10::str(mask.sizes()) + ")");
  };
  if (q.dim() != 4 || k.dim() != 4 || v.dim() != 4 || r.dim() != 3) fail("expected q, k, v (B, L, H, D) and r (K+1, H, D)");
  Shapes s{q.size(0), q.size(1), k.size(1), q.size(2), q.size(3), k.size(1) + 1};
  if (k.size(0) != s.B || v.size(0) != s.B || k.size(2) != s.H || k.size(3) != s.D || v.sizes() != k.sizes())
    fail("q, k and v disagree in batch, heads or head size");
  if (s.Q > s.K || s.Q == 0) fail("need 0 < Q <= K");
  if (r.size(0) != s.R || r.size(1) != s.H || r.size(2) != s.D) fail("r must be (K+1, H, D)");
  if (rw.sizes() != torch::IntArrayRef({s.H, s.D}) || rr.sizes() != torch::IntArrayRef({s.H, s.D}))
    fail("r_w_bias and r_r_bias must be (H, D)");
  if (mask.scalar_type() != torch::kBool || mask.sizes() != torch::IntArrayRef({s.B, s.Q, s.K}))
    fail("mask must be bool (B, Q, K)");
  const auto dt = q.scalar_type();
  if (dt != torch::kFloat32 && dt != torch::kFloat64) fail("expected float32 or float64");
  for (const auto* t : {&k, &v, &r, &rw, &rr})
    if (t->scalar_type() != dt) fail("all inputs must have one dtype");
  for (const auto* t : {&q, &k, &v, &r, &rw, &rr, &mask})
    if (!t->device().is_cpu()) fail("expected CPU tensors");
  return s;
}

// qa = scale (q + u), qb = scale (q + w) for one (b, h): q rows of length D at stride sq.
template <typename T>
void biased_queries(const T* q, int64_t sq, const T* u, const T* w, T scale, int64_t Q, int64_t D, T* qa, T* qb) {
  for (int64_t i = 0; i < Q; ++i)
    for (int64_t d = 0; d < D; ++d) {
      const T x = q[i * sq + d];
      qa[i * D + d] = scale * (x + u[d]);
      qb[i * D + d] = scale * (x + w[d]);
    }
}

struct ForwardArgs {
  torch::Tensor q, k, v, r, rw, rr, mask;
  torch::Tensor bias;   // (B, Q, K) in the dtype: 0 where mask, -inf elsewhere (shared by the heads)
  double scale, dropatt;
  uint64_t seed;
};

// Returns the output; fills P (B, H, Q, K) when `P` is defined (training: saved for backward).
template <typename T>
torch::Tensor forward_impl(const ForwardArgs& a, const Shapes& s, torch::Tensor& P) {
  const auto [B, Q, K, H, D, R] = s;
  auto out = torch::empty({B, Q, H, D}, a.q.options());
  const T* q = a.q.data_ptr<T>();
  const T* k = a.k.data_ptr<T>();
  const T* v = a.v.data_ptr<T>();
  const T* r = a.r.data_ptr<T>();
  const T* rw = a.rw.data_ptr<T>();
  const T* rr = a.rr.data_ptr<T>();
  const T* bias = a.bias.data_ptr<T>();
  T* o = out.data_ptr<T>();
  T* p_all = P.defined() ? P.data_ptr<T>() : nullptr;
  const int64_t sqb = a.q.stride(0), sq = a.q.stride(1), skb = a.k.stride(0), sk = a.k.stride(1);
  const int64_t svb = a.v.stride(0), sv = a.v.stride(1), sr = a.r.stride(0);
  const T scale = static_cast<T>(a.scale);
  const bool drop = a.dropatt > 0.0;
  at::parallel_for(0, B * H, 1, [&](int64_t begin, int64_t end) {
    T* qa = scratch<T>(0, Q * D);
    T* qb = scratch<T>(1, Q * D);
    T* raw = scratch<T>(2, Q * R);
    T* local = p_all ? nullptr : scratch<T>(3, Q * K);
    T* dropped = drop ? scratch<T>(4, Q * K) : nullptr;
    for (int64_t t = begin; t < end; ++t) {
      const int64_t b = t / H, h = t % H;
      biased_queries(q + b * sqb + h * D, sq, rw + h * D, rr + h * D, scale, Q, D, qa, qb);
      T* p = p_all ? p_all + t * Q * K : local;
      gemm<T>(false, true, Q, K, D, 1, qa, D, k + b * skb + h * D, sk, 0, p, K);
      gemm<T>(false, true, Q, R, D, 1, qb, D, r + h * D, sr, 0, raw, R);
      const T* shifted = raw + (Q - 1);
      for (int64_t i = 0; i < Q; ++i) {
        if constexpr (std::is_same_v<T, float>) softmax_row_f32(p + i * K, shifted + i * K, bias + (b * Q + i) * K, K);
        else softmax_row<T>(p + i * K, shifted + i * K, bias + (b * Q + i) * K, K);
      }
      const T* pv = p;
      if (drop) {
        for (int64_t i = 0; i < Q; ++i)
          drop_row(p + i * K, dropped + i * K, K, a.seed, static_cast<uint64_t>((t * Q + i) * K), a.dropatt);
        pv = dropped;
      }
      gemm<T>(false, false, Q, D, K, 1, pv, K, v + b * svb + h * D, sv, 0, o + b * Q * H * D + h * D, H * D);
    }
  });
  return out;
}

struct Grads {
  torch::Tensor dq, dk, dv, dr, drw, drr;
};

template <typename T>
Grads backward_impl(const ForwardArgs& a, const Shapes& s, const torch::Tensor& P, const torch::Tensor& dout_in) {
  const auto [B, Q, K, H, D, R] = s;
  const auto dout = dout_in.contiguous();
  Grads g{torch::empty({B, Q, H, D}, a.q.options()), torch::empty({B, K, H, D}, a.q.options()),
          torch::empty({B, K, H, D}, a.q.options()), torch::empty({R, H, D}, a.q.options()),
          torch::empty({H, D}, a.q.options()), torch::empty({H, D}, a.q.options())};
  const T* q = a.q.data_ptr<T>();
  const T* k = a.k.data_ptr<T>();
  const T* v = a.v.data_ptr<T>();
  const T* r = a.r.data_ptr<T>();
  const T* rw = a.rw.data_ptr<T>();
  const T* rr = a.rr.data_ptr<T>();
  const T* p_all = P.data_ptr<T>();
  const T* dO = dout.data_ptr<T>();
  T* dq = g.dq.data_ptr<T>();
  T* dk = g.dk.data_ptr<T>();
  T* dv = g.dv.data_ptr<T>();
  T* dr = g.dr.data_ptr<T>();
  T* drw = g.drw.data_ptr<T>();
  T* drr = g.drr.data_ptr<T>();
  const int64_t sqb = a.q.stride(0), sq = a.q.stride(1), skb = a.k.stride(0), sk = a.k.stride(1);
  const int64_t svb = a.v.stride(0), sv = a.v.stride(1), sr = a.r.stride(0);
  const int64_t HD = H * D, off = Q - 1;
  const T scale = static_cast<T>(a.scale);
  const bool drop = a.dropatt > 0.0;
  const T keep_scale = static_cast<T>(drop ? 1.0 / (1.0 - a.dropatt) : 1.0);
  at::parallel_for(0, H, 1, [&](int64_t begin, int64_t end) {
    T* qa = scratch<T>(0, Q * D);
    T* qb = scratch<T>(1, Q * D);
    T* raw = scratch<T>(2, Q * R);
    T* dP = scratch<T>(3, Q * K);
    T* dropped = drop ? scratch<T>(4, Q * K) : nullptr;
    T* dqa = scratch<T>(5, Q * D);
    T* dqb = scratch<T>(6, Q * D);
    T* su = scratch<T>(7, 2 * D);
    T* sw = su + D;
    for (int64_t h = begin; h < end; ++h) {
      std::fill(su, su + 2 * D, T(0));
      for (int64_t b = 0; b < B; ++b) {
        const int64_t t = b * H + h;
        const T* p = p_all + t * Q * K;
        const T* dO_bh = dO + b * Q * HD + h * D;
        const T* k_bh = k + b * skb + h * D;
        const T* v_bh = v + b * svb + h * D;
        const T* pv = p;
        if (drop) {
          for (int64_t i = 0; i < Q; ++i)
            drop_row(p + i * K, dropped + i * K, K, a.seed, static_cast<uint64_t>((t * Q + i) * K), a.dropatt);
          pv = dropped;
        }
        gemm<T>(false, true, Q, K, D, 1, dO_bh, HD, v_bh, sv, 0, dP, K);
        gemm<T>(true, false, K, D, Q, 1, pv, K, dO_bh, HD, 0, dv + b * K * HD + h * D, HD);
        if (drop) {
          // The gradient reaching P passes the same mask: dP_ij <- dPdrop_ij * keep_ij / (1 - rate).
          for (int64_t i = 0; i < Q; ++i)
            for (int64_t j = 0; j < K; ++j)
              dP[i * K + j] = dropout_keeps(a.seed, static_cast<uint64_t>((t * Q + i) * K + j), a.dropatt)
                                  ? dP[i * K + j] * keep_scale
                                  : T(0);
        }
        for (int64_t i = 0; i < Q; ++i) softmax_backward_row<T>(p + i * K, dP + i * K, K);
        biased_queries(q + b * sqb + h * D, sq, rw + h * D, rr + h * D, scale, Q, D, qa, qb);
        gemm<T>(false, false, Q, D, K, 1, dP, K, k_bh, sk, 0, dqa, D);
        gemm<T>(true, false, K, D, Q, 1, dP, K, qa, D, 0, dk + b * K * HD + h * D, HD);
        std::fill(raw, raw + off, T(0));
        std::memcpy(raw + off, dP, sizeof(T) * Q * K);
        std::fill(raw + off + Q * K, raw + Q * R, T(0));
        gemm<T>(false, false, Q, D, R, 1, raw, R, r + h * D, sr, 0, dqb, D);
        gemm<T>(true, false, R, D, Q, 1, raw, R, qb, D, b == 0 ? T(0) : T(1), dr + h * D, HD);
        T* dq_bh = dq + b * Q * HD + h * D;
        for (int64_t i = 0; i < Q; ++i)
          for (int64_t d = 0; d < D; ++d) {
            const T x = dqa[i * D + d], y = dqb[i * D + d];
            dq_bh[i * HD + d] = scale * (x + y);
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

// ---- bf16 products (runtime.precision bf16-mixed, precision.h) -----------------------------
// The same computation on float32 inputs with every product taking bf16 operands and
// accumulating in float32 (bf16_gemm.h): keys, values and positional keys are rounded once per
// call into packed copies, the biased queries per task. The softmax runs on float32 scores and
// writes the probabilities as bf16 (kept as bf16 for backward), the softmax backward runs in
// float32 and writes dS as bf16; every output and gradient is float32.
using bf16 = at::BFloat16;

// x: (N, L, H, D) with packed (H, D) and free N, L strides -> packed bf16 (N, L, H * D).
torch::Tensor bf16_rows(const torch::Tensor& x) {
  const int64_t N = x.size(0), L = x.size(1), HD = x.size(2) * x.size(3);
  auto out = torch::empty({N, L, HD}, x.options().dtype(torch::kBFloat16));
  const float* src = x.data_ptr<float>();
  bf16* dst = out.data_ptr<bf16>();
  const int64_t sn = x.stride(0), sl = x.stride(1);
  at::parallel_for(0, N * L, 16, [&](int64_t lo, int64_t hi) {
    for (int64_t row = lo; row < hi; ++row)
      to_bf16(src + (row / L) * sn + (row % L) * sl, dst + row * HD, HD);
  });
  return out;
}

struct Bf16Keys {
  torch::Tensor k, v, r;   // (B, K, H * D), (B, K, H * D), (R, H * D) bf16
};
Bf16Keys bf16_keys(const ForwardArgs& a) {
  return {bf16_rows(a.k), bf16_rows(a.v), bf16_rows(a.r.unsqueeze(0)).squeeze(0)};
}

// qa = bf16(scale (q + u)), qb = bf16(scale (q + w)) for one (b, h).
__attribute__((target_clones("avx512f", "avx2", "default"))) void biased_queries_bf16(
    const float* __restrict__ q, int64_t sq, const float* __restrict__ u, const float* __restrict__ w, float scale,
    int64_t Q, int64_t D, uint16_t* __restrict__ qa, uint16_t* __restrict__ qb) {
  for (int64_t i = 0; i < Q; ++i)
    for (int64_t d = 0; d < D; ++d) {
      const float x = q[i * sq + d];
      qa[i * D + d] = bf16_round(scale * (x + u[d]));
      qb[i * D + d] = bf16_round(scale * (x + w[d]));
    }
}

// Returns the output; fills P (B, H, Q, K) bf16 when `P` is defined (training: saved for backward).
torch::Tensor forward_bf16(const ForwardArgs& a, const Shapes& s, torch::Tensor& P) {
  const auto [B, Q, K, H, D, R] = s;
  const int64_t HD = H * D;
  auto out = torch::empty({B, Q, H, D}, a.q.options());
  const Bf16Keys kb = bf16_keys(a);
  const float* q = a.q.data_ptr<float>();
  const bf16* k = kb.k.data_ptr<bf16>();
  const bf16* v = kb.v.data_ptr<bf16>();
  const bf16* r = kb.r.data_ptr<bf16>();
  const float* rw = a.rw.data_ptr<float>();
  const float* rr = a.rr.data_ptr<float>();
  const float* bias = a.bias.data_ptr<float>();
  float* o = out.data_ptr<float>();
  auto* p_all = P.defined() ? reinterpret_cast<uint16_t*>(P.data_ptr<bf16>()) : nullptr;
  const int64_t sqb = a.q.stride(0), sq = a.q.stride(1);
  const float scale = static_cast<float>(a.scale);
  const bool drop = a.dropatt > 0.0;
  const float keep_scale = static_cast<float>(drop ? 1.0 / (1.0 - a.dropatt) : 1.0);
  at::parallel_for(0, B * H, 1, [&](int64_t begin, int64_t end) {
    uint16_t* qa = scratch<uint16_t>(0, Q * D);
    uint16_t* qb = scratch<uint16_t>(1, Q * D);
    uint16_t* local = p_all ? nullptr : scratch<uint16_t>(2, Q * K);
    uint16_t* dropped = drop ? scratch<uint16_t>(3, Q * K) : nullptr;
    float* p = scratch<float>(3, Q * K);
    float* raw = scratch<float>(2, Q * R);
    for (int64_t t = begin; t < end; ++t) {
      const int64_t b = t / H, h = t % H;
      biased_queries_bf16(q + b * sqb + h * D, sq, rw + h * D, rr + h * D, scale, Q, D, qa, qb);
      uint16_t* pb = p_all ? p_all + t * Q * K : local;
      gemm_bf16(false, true, Q, K, D, 1.0f, reinterpret_cast<const bf16*>(qa), D, k + b * K * HD + h * D, HD, 0.0f, p, K);
      gemm_bf16(false, true, Q, R, D, 1.0f, reinterpret_cast<const bf16*>(qb), D, r + h * D, HD, 0.0f, raw, R);
      const float* shifted = raw + (Q - 1);
      for (int64_t i = 0; i < Q; ++i)
        softmax_row_f32(p + i * K, shifted + i * K, bias + (b * Q + i) * K, K, pb + i * K);
      const uint16_t* pv = pb;
      if (drop) {
        for (int64_t i = 0; i < Q * K; ++i)
          dropped[i] = dropout_keeps(a.seed, static_cast<uint64_t>(t * Q * K + i), a.dropatt) ? bf16_round(p[i] * keep_scale) : 0;
        pv = dropped;
      }
      gemm_bf16(false, false, Q, D, K, 1.0f, reinterpret_cast<const bf16*>(pv), K, v + b * K * HD + h * D, HD, 0.0f,
                o + b * Q * HD + h * D, HD);
    }
  });
  return out;
}

Grads backward_bf16(const ForwardArgs& a, const Shapes& s, const torch::Tensor& P, const torch::Tensor& dout_in) {
  const auto [B, Q, K, H, D, R] = s;
  const auto dout = dout_in.contiguous();
  const auto opts = a.q.options();
  Grads g{torch::empty({B, Q, H, D}, opts), torch::empty({B, K, H, D}, opts), torch::empty({B, K, H, D}, opts),
          torch::empty({R, H, D}, opts), torch::empty({H, D}, opts), torch::empty({H, D}, opts)};
  const Bf16Keys kb = bf16_keys(a);
  const float* q = a.q.data_ptr<float>();
  const bf16* k = kb.k.data_ptr<bf16>();
  const bf16* v = kb.v.data_ptr<bf16>();
  const bf16* r = kb.r.data_ptr<bf16>();
  const float* rw = a.rw.data_ptr<float>();
  const float* rr = a.rr.data_ptr<float>();
  const auto* p_all = reinterpret_cast<const uint16_t*>(P.data_ptr<bf16>());
  const float* dO = dout.data_ptr<float>();
  float* dq = g.dq.data_ptr<float>();
  float* dk = g.dk.data_ptr<float>();
  float* dv = g.dv.data_ptr<float>();
  float* dr = g.dr.data_ptr<float>();
  float* drw = g.drw.data_ptr<float>();
  float* drr = g.drr.data_ptr<float>();
  const int64_t sqb = a.q.stride(0), sq = a.q.stride(1);
  const int64_t HD = H * D, off = Q - 1;
  const float scale = static_cast<float>(a.scale);
  const bool drop = a.dropatt > 0.0;
  const float keep_scale = static_cast<float>(drop ? 1.0 / (1.0 - a.dropatt) : 1.0);
  at::parallel_for(0, H, 1, [&](int64_t begin, int64_t end) {
    uint16_t* qa = scratch<uint16_t>(0, Q * D);
    uint16_t* qb = scratch<uint16_t>(1, Q * D);
    uint16_t* dob = scratch<uint16_t>(2, Q * D);
    uint16_t* drawb = scratch<uint16_t>(3, Q * R);
    uint16_t* dropped = drop ? scratch<uint16_t>(4, Q * K) : nullptr;
    float* dP = scratch<float>(3, Q * K);
    float* dqa = scratch<float>(5, Q * D);
    float* dqb = scratch<float>(6, Q * D);
    float* su = scratch<float>(7, 2 * D);
    float* sw = su + D;
    for (int64_t h = begin; h < end; ++h) {
      std::fill(su, su + 2 * D, 0.0f);
      for (int64_t b = 0; b < B; ++b) {
        const int64_t t = b * H + h;
        const uint16_t* p = p_all + t * Q * K;
        const float* dO_bh = dO + b * Q * HD + h * D;
        const bf16* k_bh = k + b * K * HD + h * D;
        const bf16* v_bh = v + b * K * HD + h * D;
        const uint16_t* pv = p;
        if (drop) {
          for (int64_t i = 0; i < Q * K; ++i)
            dropped[i] = dropout_keeps(a.seed, static_cast<uint64_t>(t * Q * K + i), a.dropatt)
                             ? bf16_round(bf16_value(p[i]) * keep_scale)
                             : 0;
          pv = dropped;
        }
        to_bf16_rows(dO_bh, HD, Q, D, reinterpret_cast<bf16*>(dob));
        gemm_bf16(false, true, Q, K, D, 1.0f, reinterpret_cast<const bf16*>(dob), D, v_bh, HD, 0.0f, dP, K);
        gemm_bf16(true, false, K, D, Q, 1.0f, reinterpret_cast<const bf16*>(pv), K, reinterpret_cast<const bf16*>(dob),
                  D, 0.0f, dv + b * K * HD + h * D, HD);
        if (drop) {
          // The gradient reaching P passes the same mask: dP_ij <- dPdrop_ij * keep_ij / (1 - rate).
          for (int64_t i = 0; i < Q * K; ++i)
            dP[i] = dropout_keeps(a.seed, static_cast<uint64_t>(t * Q * K + i), a.dropatt) ? dP[i] * keep_scale : 0.0f;
        }
        // dS as bf16, written straight into the shifted positional layout (offset Q - 1, zeros
        // around it), whose (Q x K) block at that offset is dS itself.
        std::fill(drawb, drawb + off, uint16_t(0));
        for (int64_t i = 0; i < Q; ++i) softmax_backward_row_bf16(p + i * K, dP + i * K, K, drawb + off + i * K);
        std::fill(drawb + off + Q * K, drawb + Q * R, uint16_t(0));
        biased_queries_bf16(q + b * sqb + h * D, sq, rw + h * D, rr + h * D, scale, Q, D, qa, qb);
        const auto* dsb = reinterpret_cast<const bf16*>(drawb + off);
        const auto* raw = reinterpret_cast<const bf16*>(drawb);
        gemm_bf16(false, false, Q, D, K, 1.0f, dsb, K, k_bh, HD, 0.0f, dqa, D);
        gemm_bf16(true, false, K, D, Q, 1.0f, dsb, K, reinterpret_cast<const bf16*>(qa), D, 0.0f, dk + b * K * HD + h * D, HD);
        gemm_bf16(false, false, Q, D, R, 1.0f, raw, R, r + h * D, HD, 0.0f, dqb, D);
        gemm_bf16(true, false, R, D, Q, 1.0f, raw, R, reinterpret_cast<const bf16*>(qb), D, b == 0 ? 0.0f : 1.0f,
                  dr + h * D, HD);
        float* dq_bh = dq + b * Q * HD + h * D;
        for (int64_t i = 0; i < Q; ++i)
          for (int64_t d = 0; d < D; ++d) {
            const float x = dqa[i * D + d], y = dqb[i * D + d];
            dq_bh[i * HD + d] = scale * (x + y);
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

using torch::autograd::AutogradContext;
using torch::autograd::tensor_list;

ForwardArgs prepare(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v, const torch::Tensor& r,
                    const torch::Tensor& rw, const torch::Tensor& rr, const torch::Tensor& mask, double scale,
                    double dropatt, uint64_t seed) {
  const auto m = mask.contiguous();
  const auto bias = torch::zeros(m.sizes(), q.options()).masked_fill_(m.logical_not(), -std::numeric_limits<double>::infinity());
  return {packed_heads(q), packed_heads(k), packed_heads(v), packed_heads(r), rw.contiguous(), rr.contiguous(),
          m, bias, scale, dropatt, seed};
}

// bf16 products for float32 inputs under runtime.precision bf16-mixed (precision.h).
bool use_bf16(const torch::Tensor& q) { return q.scalar_type() == torch::kFloat32 && bf16_products(); }

torch::Tensor run_forward(const ForwardArgs& a, const Shapes& s, torch::Tensor& P, bool bf16_products) {
  if (bf16_products) return forward_bf16(a, s, P);
  return a.q.scalar_type() == torch::kFloat32 ? forward_impl<float>(a, s, P) : forward_impl<double>(a, s, P);
}

struct RelativeAttentionFn : public torch::autograd::Function<RelativeAttentionFn> {
  static torch::Tensor forward(AutogradContext* ctx, const torch::Tensor& q, const torch::Tensor& k,
                               const torch::Tensor& v, const torch::Tensor& r, const torch::Tensor& rw,
                               const torch::Tensor& rr, const torch::Tensor& mask, double scale, double dropatt,
                               int64_t seed) {
    const Shapes s = check_inputs(q, k, v, r, rw, rr, mask);
    ForwardArgs a = prepare(q, k, v, r, rw, rr, mask, scale, dropatt, static_cast<uint64_t>(seed));
    const bool bf16 = use_bf16(q);
    torch::Tensor P = torch::empty({s.B, s.H, s.Q, s.K}, q.options().dtype(bf16 ? torch::kBFloat16 : q.scalar_type()));
    auto out = run_forward(a, s, P, bf16);
    ctx->saved_data["bf16"] = bf16;
    ctx->save_for_backward({a.q, a.k, a.v, a.r, a.rw, a.rr});
    ctx->saved_data["mask"] = a.mask;
    ctx->saved_data["P"] = P;
    ctx->saved_data["scale"] = scale;
    ctx->saved_data["dropatt"] = dropatt;
    ctx->saved_data["seed"] = seed;
    return out;
  }
  static tensor_list backward(AutogradContext* ctx, tensor_list grads) {
    const auto saved = ctx->get_saved_variables();
    ForwardArgs a{saved[0], saved[1], saved[2], saved[3], saved[4], saved[5],
                  ctx->saved_data["mask"].toTensor(), torch::Tensor(), ctx->saved_data["scale"].toDouble(),
                  ctx->saved_data["dropatt"].toDouble(), static_cast<uint64_t>(ctx->saved_data["seed"].toInt())};
    const Shapes s = check_inputs(a.q, a.k, a.v, a.r, a.rw, a.rr, a.mask);
    const auto P = ctx->saved_data["P"].toTensor();
    const Grads g = ctx->saved_data["bf16"].toBool()      ? backward_bf16(a, s, P, grads[0])
                    : a.q.scalar_type() == torch::kFloat32 ? backward_impl<float>(a, s, P, grads[0])
                                                           : backward_impl<double>(a, s, P, grads[0]);
    return {g.dq, g.dk, g.dv, g.dr, g.drw, g.drr, torch::Tensor(), torch::Tensor(), torch::Tensor(), torch::Tensor()};
  }
};

}  // namespace

bool attention_blas_available() { return blas_gemm<float>() != nullptr && blas_gemm<double>() != nullptr; }

const char* attention_gemm_library() {
  if (bf16_products()) return "oneDNN (dnnl_gemm_bf16bf16f32)";
  return onednn_sgemm() ? "oneDNN (dnnl_sgemm)" : blas_gemm<float>() ? "OpenBLAS" : "LibTorch";
}

torch::Tensor fused_relative_attention(const torch::Tensor& q, const torch::Tensor& k, const torch::Tensor& v,
                                       const torch::Tensor& r, const torch::Tensor& r_w_bias,
                                       const torch::Tensor& r_r_bias, const torch::Tensor& mask, double scale,
                                       double dropatt, bool training) {
  // Named in the operator profiles of `bench train/generate --profile`.
  RECORD_FUNCTION("llanim::relative_attention", std::vector<c10::IValue>());
  if (!(dropatt >= 0.0 && dropatt < 1.0))
    throw Error("relative attention: dropatt must be in [0, 1), got " + std::to_string(dropatt));
  const double rate = training ? dropatt : 0.0;
  const uint64_t seed = rate > 0.0 ? draw_seed() : 0;
  const bool needs_grad = torch::GradMode::is_enabled() &&
                          (q.requires_grad() || k.requires_grad() || v.requires_grad() || r.requires_grad() ||
                           r_w_bias.requires_grad() || r_r_bias.requires_grad());
  if (needs_grad)
    return RelativeAttentionFn::apply(q, k, v, r, r_w_bias, r_r_bias, mask, scale, rate, static_cast<int64_t>(seed));
  // Inference: no autograd node and no saved probabilities.
  const Shapes s = check_inputs(q, k, v, r, r_w_bias, r_r_bias, mask);
  torch::NoGradGuard no_grad;
  const ForwardArgs a = prepare(q, k, v, r, r_w_bias, r_r_bias, mask, scale, rate, seed);
  torch::Tensor none;
  return run_forward(a, s, none, use_bf16(q));
}

}  // namespace llanim::model
