// topocoords/detail/simd.hpp — the thin SIMD layer of the writhe kernels: one vector type
// Vec<T> (T = float or double) of the widest width the *user's* compiler flags enable, with the
// dozen operations the kernels need, so that they are vectorised at any optimisation level
// (-O2 included) without relying on the auto-vectoriser. Not part of the public API.
//
//   AVX-512F: 8 doubles / 16 floats (k-register masks);  AVX (+FMA if enabled): 4 / 8;
//   SSE2 (every x86-64): 2 / 4;  anything else, or TOPOCOORDS_SIMD_GENERIC defined: width 1, the
//   same code on plain scalars (correct everywhere, e.g. ARM; auto-vectorisable).
// Raw intrinsics rather than Eigen's packets (Eigen::internal): Eigen's AVX/AVX-512 psqrt is an
// approximation under its default EIGEN_FAST_MATH and its AVX-512 comparisons return vector
// masks; the kernels need a correctly rounded sqrt and cheap masks. Every operation is the
// IEEE one of its lane (sqrt and division correctly rounded); fmadd is fused where the target
// has FMA (Ops::fused) and a multiply-add otherwise, so results are bit-identical across lanes
// and runs of one build and kernel target (topocoords/kernel_target.hpp), not across builds or
// targets. The flags the operations are chosen by (TOPOCOORDS_SIMD_LEVEL, _FMA, ...) are those
// of the pass (detail/kernel_pass.hpp): the build's own, or AVX2 + FMA in detail::avx2_fma.
// Per-pass header (detail/kernel_pass.hpp): compiled once per kernel target.
#include "topocoords/detail/kernel_pass.hpp"
#if defined(TOPOCOORDS_PASS_SIMD) == defined(TOPOCOORDS_KERNEL_TOGGLE)
#ifdef TOPOCOORDS_PASS_SIMD
#undef TOPOCOORDS_PASS_SIMD
#else
#define TOPOCOORDS_PASS_SIMD
#endif

#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>

#if TOPOCOORDS_SIMD_LEVEL > 0 || TOPOCOORDS_KERNEL_PASS >= 1
#include <immintrin.h>
#endif

#ifndef TOPOCOORDS_SIMD_INLINE
#if defined(__GNUC__) || defined(__clang__)
#define TOPOCOORDS_SIMD_INLINE inline __attribute__((always_inline))
#define TOPOCOORDS_RESTRICT __restrict__
#elif defined(_MSC_VER)
#define TOPOCOORDS_SIMD_INLINE __forceinline
#define TOPOCOORDS_RESTRICT __restrict
#else
#define TOPOCOORDS_SIMD_INLINE inline
#define TOPOCOORDS_RESTRICT
#endif
#endif

TOPOCOORDS_KERNEL_NAMESPACE_BEGIN
namespace simd {

/// Index of the lowest set bit of a non-zero mask.
TOPOCOORDS_SIMD_INLINE int lowest_bit(unsigned m) {
#if defined(__GNUC__) || defined(__clang__)
  return __builtin_ctz(m);
#else
  int k = 0;
  while (!(m & 1u)) {
    m >>= 1;
    ++k;
  }
  return k;
#endif
}

// ----- the generic (width 1) implementation: also the scalar lane code of the kernels -------

template <class T>
struct Scalar {
  T v;
};
struct ScalarMask {
  bool m;
};

template <class T>
struct Ops1 {
  using V = Scalar<T>;
  using M = ScalarMask;
  static constexpr int width = 1;
#if TOPOCOORDS_SIMD_SCALAR_FMA
  static constexpr bool fused = true;
#else
  static constexpr bool fused = false;
#endif
  static TOPOCOORDS_SIMD_INLINE V load(const T* p) { return {*p}; }
  static TOPOCOORDS_SIMD_INLINE void store(T* p, V a) { *p = a.v; }
  static TOPOCOORDS_SIMD_INLINE void store_first(T* p, V a, int) { *p = a.v; }
  static TOPOCOORDS_SIMD_INLINE V set1(T a) { return {a}; }
  static TOPOCOORDS_SIMD_INLINE V add(V a, V b) { return {a.v + b.v}; }
  static TOPOCOORDS_SIMD_INLINE V sub(V a, V b) { return {a.v - b.v}; }
  static TOPOCOORDS_SIMD_INLINE V mul(V a, V b) { return {a.v * b.v}; }
  static TOPOCOORDS_SIMD_INLINE V div(V a, V b) { return {a.v / b.v}; }
#if TOPOCOORDS_SIMD_SCALAR_FMA
  static TOPOCOORDS_SIMD_INLINE V fmadd(V a, V b, V c) { return {std::fma(a.v, b.v, c.v)}; }
  static TOPOCOORDS_SIMD_INLINE V fmsub(V a, V b, V c) { return {std::fma(a.v, b.v, -c.v)}; }
#else
  static TOPOCOORDS_SIMD_INLINE V fmadd(V a, V b, V c) { return {a.v * b.v + c.v}; }
  static TOPOCOORDS_SIMD_INLINE V fmsub(V a, V b, V c) { return {a.v * b.v - c.v}; }
#endif
  static TOPOCOORDS_SIMD_INLINE V sqrt(V a) { return {std::sqrt(a.v)}; }
  static TOPOCOORDS_SIMD_INLINE V abs(V a) { return {a.v < T(0) ? -a.v : a.v}; }
  static TOPOCOORDS_SIMD_INLINE V neg(V a) { return {-a.v}; }
  static TOPOCOORDS_SIMD_INLINE V min(V a, V b) { return {b.v < a.v ? b.v : a.v}; }
  static TOPOCOORDS_SIMD_INLINE V max(V a, V b) { return {a.v < b.v ? b.v : a.v}; }
  /// a with the sign bit flipped where b's sign bit is set (copysign-like, exact).
  static TOPOCOORDS_SIMD_INLINE V xor_sign(V a, V b) { return {std::signbit(b.v) ? -a.v : a.v}; }
  static TOPOCOORDS_SIMD_INLINE M lt(V a, V b) { return {a.v < b.v}; }
  static TOPOCOORDS_SIMD_INLINE M gt(V a, V b) { return {b.v < a.v}; }
  static TOPOCOORDS_SIMD_INLINE M eq(V a, V b) { return {a.v == b.v}; }
  static TOPOCOORDS_SIMD_INLINE M m_or(M a, M b) { return {a.m || b.m}; }
  static TOPOCOORDS_SIMD_INLINE M m_and(M a, M b) { return {a.m && b.m}; }
  static TOPOCOORDS_SIMD_INLINE V select(M m, V a, V b) { return m.m ? a : b; }
  static TOPOCOORDS_SIMD_INLINE unsigned bits(M m) { return m.m ? 1u : 0u; }
  /// Lanes 1 .. W-1 of a followed by lane 0 of next.
  static TOPOCOORDS_SIMD_INLINE V shift1(V, V next) { return next; }
};

// ----- x86 -----------------------------------------------------------------------------------

#if TOPOCOORDS_SIMD_LEVEL >= 1
/// SSE2: 2 doubles, 4 floats. Selects are and/andnot/or (SSE4.1 blendv where enabled).
struct OpsSse2d {
  using V = __m128d;
  using M = __m128d;
  static constexpr int width = 2;
#if TOPOCOORDS_SIMD_FMA
  static constexpr bool fused = true;
#else
  static constexpr bool fused = false;
#endif
  static TOPOCOORDS_SIMD_INLINE V load(const double* p) { return _mm_loadu_pd(p); }
  static TOPOCOORDS_SIMD_INLINE void store(double* p, V a) { _mm_storeu_pd(p, a); }
  static TOPOCOORDS_SIMD_INLINE void store_first(double* p, V a, int n) {
    if (n >= 2) {
      _mm_storeu_pd(p, a);
    } else if (n == 1) {
      _mm_store_sd(p, a);
    }
  }
  static TOPOCOORDS_SIMD_INLINE V set1(double a) { return _mm_set1_pd(a); }
  static TOPOCOORDS_SIMD_INLINE V add(V a, V b) { return _mm_add_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V sub(V a, V b) { return _mm_sub_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V mul(V a, V b) { return _mm_mul_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V div(V a, V b) { return _mm_div_pd(a, b); }
#if TOPOCOORDS_SIMD_FMA
  static TOPOCOORDS_SIMD_INLINE V fmadd(V a, V b, V c) { return _mm_fmadd_pd(a, b, c); }
  static TOPOCOORDS_SIMD_INLINE V fmsub(V a, V b, V c) { return _mm_fmsub_pd(a, b, c); }
#else
  static TOPOCOORDS_SIMD_INLINE V fmadd(V a, V b, V c) { return _mm_add_pd(_mm_mul_pd(a, b), c); }
  static TOPOCOORDS_SIMD_INLINE V fmsub(V a, V b, V c) { return _mm_sub_pd(_mm_mul_pd(a, b), c); }
#endif
  static TOPOCOORDS_SIMD_INLINE V sqrt(V a) { return _mm_sqrt_pd(a); }
  static TOPOCOORDS_SIMD_INLINE V abs(V a) { return _mm_andnot_pd(_mm_set1_pd(-0.0), a); }
  static TOPOCOORDS_SIMD_INLINE V neg(V a) { return _mm_xor_pd(a, _mm_set1_pd(-0.0)); }
  // minpd / maxpd return the second operand when either is NaN; only used on non-NaN lanes.
  static TOPOCOORDS_SIMD_INLINE V min(V a, V b) { return _mm_min_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V max(V a, V b) { return _mm_max_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V xor_sign(V a, V b) {
    return _mm_xor_pd(a, _mm_and_pd(b, _mm_set1_pd(-0.0)));
  }
  static TOPOCOORDS_SIMD_INLINE M lt(V a, V b) { return _mm_cmplt_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE M gt(V a, V b) { return _mm_cmpgt_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE M eq(V a, V b) { return _mm_cmpeq_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE M m_or(M a, M b) { return _mm_or_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE M m_and(M a, M b) { return _mm_and_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V select(M m, V a, V b) {
#if TOPOCOORDS_SIMD_SSE41
    return _mm_blendv_pd(b, a, m);
#else
    return _mm_or_pd(_mm_and_pd(m, a), _mm_andnot_pd(m, b));
#endif
  }
  static TOPOCOORDS_SIMD_INLINE unsigned bits(M m) {
    return static_cast<unsigned>(_mm_movemask_pd(m));
  }
  static TOPOCOORDS_SIMD_INLINE V shift1(V a, V next) { return _mm_shuffle_pd(a, next, 1); }
};

struct OpsSse2f {
  using V = __m128;
  using M = __m128;
  static constexpr int width = 4;
#if TOPOCOORDS_SIMD_FMA
  static constexpr bool fused = true;
#else
  static constexpr bool fused = false;
#endif
  static TOPOCOORDS_SIMD_INLINE V load(const float* p) { return _mm_loadu_ps(p); }
  static TOPOCOORDS_SIMD_INLINE void store(float* p, V a) { _mm_storeu_ps(p, a); }
  static TOPOCOORDS_SIMD_INLINE void store_first(float* p, V a, int n) {
    alignas(16) float t[4];
    _mm_store_ps(t, a);
    for (int k = 0; k < n && k < 4; ++k) {
      p[k] = t[k];
    }
  }
  static TOPOCOORDS_SIMD_INLINE V set1(float a) { return _mm_set1_ps(a); }
  static TOPOCOORDS_SIMD_INLINE V add(V a, V b) { return _mm_add_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V sub(V a, V b) { return _mm_sub_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V mul(V a, V b) { return _mm_mul_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V div(V a, V b) { return _mm_div_ps(a, b); }
#if TOPOCOORDS_SIMD_FMA
  static TOPOCOORDS_SIMD_INLINE V fmadd(V a, V b, V c) { return _mm_fmadd_ps(a, b, c); }
  static TOPOCOORDS_SIMD_INLINE V fmsub(V a, V b, V c) { return _mm_fmsub_ps(a, b, c); }
#else
  static TOPOCOORDS_SIMD_INLINE V fmadd(V a, V b, V c) { return _mm_add_ps(_mm_mul_ps(a, b), c); }
  static TOPOCOORDS_SIMD_INLINE V fmsub(V a, V b, V c) { return _mm_sub_ps(_mm_mul_ps(a, b), c); }
#endif
  static TOPOCOORDS_SIMD_INLINE V sqrt(V a) { return _mm_sqrt_ps(a); }
  static TOPOCOORDS_SIMD_INLINE V abs(V a) { return _mm_andnot_ps(_mm_set1_ps(-0.0f), a); }
  static TOPOCOORDS_SIMD_INLINE V neg(V a) { return _mm_xor_ps(a, _mm_set1_ps(-0.0f)); }
  static TOPOCOORDS_SIMD_INLINE V min(V a, V b) { return _mm_min_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V max(V a, V b) { return _mm_max_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V xor_sign(V a, V b) {
    return _mm_xor_ps(a, _mm_and_ps(b, _mm_set1_ps(-0.0f)));
  }
  static TOPOCOORDS_SIMD_INLINE M lt(V a, V b) { return _mm_cmplt_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE M gt(V a, V b) { return _mm_cmpgt_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE M eq(V a, V b) { return _mm_cmpeq_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE M m_or(M a, M b) { return _mm_or_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE M m_and(M a, M b) { return _mm_and_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V select(M m, V a, V b) {
#if TOPOCOORDS_SIMD_SSE41
    return _mm_blendv_ps(b, a, m);
#else
    return _mm_or_ps(_mm_and_ps(m, a), _mm_andnot_ps(m, b));
#endif
  }
  static TOPOCOORDS_SIMD_INLINE unsigned bits(M m) {
    return static_cast<unsigned>(_mm_movemask_ps(m));
  }
  static TOPOCOORDS_SIMD_INLINE V shift1(V a, V next) {
    const V t = _mm_move_ss(a, next);  // next0 a1 a2 a3
    return _mm_shuffle_ps(t, t, _MM_SHUFFLE(0, 3, 2, 1));
  }
};
#endif

#if TOPOCOORDS_SIMD_LEVEL >= 2
/// AVX (FMA where enabled): 4 doubles, 8 floats.
struct OpsAvxd {
  using V = __m256d;
  using M = __m256d;
  static constexpr int width = 4;
#if TOPOCOORDS_SIMD_FMA
  static constexpr bool fused = true;
#else
  static constexpr bool fused = false;
#endif
  static TOPOCOORDS_SIMD_INLINE V load(const double* p) { return _mm256_loadu_pd(p); }
  static TOPOCOORDS_SIMD_INLINE void store(double* p, V a) { _mm256_storeu_pd(p, a); }
  static TOPOCOORDS_SIMD_INLINE void store_first(double* p, V a, int n) {
    const __m256i lane = _mm256_set_epi64x(3, 2, 1, 0);
    const __m256i keep = _mm256_cmpgt_epi64(_mm256_set1_epi64x(n), lane);
    _mm256_maskstore_pd(p, keep, a);
  }
  static TOPOCOORDS_SIMD_INLINE V set1(double a) { return _mm256_set1_pd(a); }
  static TOPOCOORDS_SIMD_INLINE V add(V a, V b) { return _mm256_add_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V sub(V a, V b) { return _mm256_sub_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V mul(V a, V b) { return _mm256_mul_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V div(V a, V b) { return _mm256_div_pd(a, b); }
#if TOPOCOORDS_SIMD_FMA
  static TOPOCOORDS_SIMD_INLINE V fmadd(V a, V b, V c) { return _mm256_fmadd_pd(a, b, c); }
  static TOPOCOORDS_SIMD_INLINE V fmsub(V a, V b, V c) { return _mm256_fmsub_pd(a, b, c); }
#else
  static TOPOCOORDS_SIMD_INLINE V fmadd(V a, V b, V c) {
    return _mm256_add_pd(_mm256_mul_pd(a, b), c);
  }
  static TOPOCOORDS_SIMD_INLINE V fmsub(V a, V b, V c) {
    return _mm256_sub_pd(_mm256_mul_pd(a, b), c);
  }
#endif
  static TOPOCOORDS_SIMD_INLINE V sqrt(V a) { return _mm256_sqrt_pd(a); }
  static TOPOCOORDS_SIMD_INLINE V abs(V a) { return _mm256_andnot_pd(_mm256_set1_pd(-0.0), a); }
  static TOPOCOORDS_SIMD_INLINE V neg(V a) { return _mm256_xor_pd(a, _mm256_set1_pd(-0.0)); }
  static TOPOCOORDS_SIMD_INLINE V min(V a, V b) { return _mm256_min_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V max(V a, V b) { return _mm256_max_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V xor_sign(V a, V b) {
    return _mm256_xor_pd(a, _mm256_and_pd(b, _mm256_set1_pd(-0.0)));
  }
  static TOPOCOORDS_SIMD_INLINE M lt(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_LT_OQ); }
  static TOPOCOORDS_SIMD_INLINE M gt(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_GT_OQ); }
  static TOPOCOORDS_SIMD_INLINE M eq(V a, V b) { return _mm256_cmp_pd(a, b, _CMP_EQ_OQ); }
  static TOPOCOORDS_SIMD_INLINE M m_or(M a, M b) { return _mm256_or_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE M m_and(M a, M b) { return _mm256_and_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V select(M m, V a, V b) { return _mm256_blendv_pd(b, a, m); }
  static TOPOCOORDS_SIMD_INLINE unsigned bits(M m) {
    return static_cast<unsigned>(_mm256_movemask_pd(m));
  }
  static TOPOCOORDS_SIMD_INLINE V shift1(V a, V next) {
    const V t = _mm256_permute2f128_pd(a, next, 0x21);  // a2 a3 next0 next1
    return _mm256_shuffle_pd(a, t, 0x5);
  }
};

struct OpsAvxf {
  using V = __m256;
  using M = __m256;
  static constexpr int width = 8;
#if TOPOCOORDS_SIMD_FMA
  static constexpr bool fused = true;
#else
  static constexpr bool fused = false;
#endif
  static TOPOCOORDS_SIMD_INLINE V load(const float* p) { return _mm256_loadu_ps(p); }
  static TOPOCOORDS_SIMD_INLINE void store(float* p, V a) { _mm256_storeu_ps(p, a); }
  static TOPOCOORDS_SIMD_INLINE void store_first(float* p, V a, int n) {
    const __m256i lane = _mm256_set_epi32(7, 6, 5, 4, 3, 2, 1, 0);
    const __m256i keep = _mm256_cmpgt_epi32(_mm256_set1_epi32(n), lane);
    _mm256_maskstore_ps(p, keep, a);
  }
  static TOPOCOORDS_SIMD_INLINE V set1(float a) { return _mm256_set1_ps(a); }
  static TOPOCOORDS_SIMD_INLINE V add(V a, V b) { return _mm256_add_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V sub(V a, V b) { return _mm256_sub_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V mul(V a, V b) { return _mm256_mul_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V div(V a, V b) { return _mm256_div_ps(a, b); }
#if TOPOCOORDS_SIMD_FMA
  static TOPOCOORDS_SIMD_INLINE V fmadd(V a, V b, V c) { return _mm256_fmadd_ps(a, b, c); }
  static TOPOCOORDS_SIMD_INLINE V fmsub(V a, V b, V c) { return _mm256_fmsub_ps(a, b, c); }
#else
  static TOPOCOORDS_SIMD_INLINE V fmadd(V a, V b, V c) {
    return _mm256_add_ps(_mm256_mul_ps(a, b), c);
  }
  static TOPOCOORDS_SIMD_INLINE V fmsub(V a, V b, V c) {
    return _mm256_sub_ps(_mm256_mul_ps(a, b), c);
  }
#endif
  static TOPOCOORDS_SIMD_INLINE V sqrt(V a) { return _mm256_sqrt_ps(a); }
  static TOPOCOORDS_SIMD_INLINE V abs(V a) { return _mm256_andnot_ps(_mm256_set1_ps(-0.0f), a); }
  static TOPOCOORDS_SIMD_INLINE V neg(V a) { return _mm256_xor_ps(a, _mm256_set1_ps(-0.0f)); }
  static TOPOCOORDS_SIMD_INLINE V min(V a, V b) { return _mm256_min_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V max(V a, V b) { return _mm256_max_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V xor_sign(V a, V b) {
    return _mm256_xor_ps(a, _mm256_and_ps(b, _mm256_set1_ps(-0.0f)));
  }
  static TOPOCOORDS_SIMD_INLINE M lt(V a, V b) { return _mm256_cmp_ps(a, b, _CMP_LT_OQ); }
  static TOPOCOORDS_SIMD_INLINE M gt(V a, V b) { return _mm256_cmp_ps(a, b, _CMP_GT_OQ); }
  static TOPOCOORDS_SIMD_INLINE M eq(V a, V b) { return _mm256_cmp_ps(a, b, _CMP_EQ_OQ); }
  static TOPOCOORDS_SIMD_INLINE M m_or(M a, M b) { return _mm256_or_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE M m_and(M a, M b) { return _mm256_and_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V select(M m, V a, V b) { return _mm256_blendv_ps(b, a, m); }
  static TOPOCOORDS_SIMD_INLINE unsigned bits(M m) {
    return static_cast<unsigned>(_mm256_movemask_ps(m));
  }
  static TOPOCOORDS_SIMD_INLINE V shift1(V a, V next) {
#if TOPOCOORDS_SIMD_AVX2
    const __m256i t = _mm256_castps_si256(_mm256_permute2f128_ps(a, next, 0x21));
    return _mm256_castsi256_ps(_mm256_alignr_epi8(t, _mm256_castps_si256(a), 4));
#else
    alignas(32) float buf[16];
    _mm256_store_ps(buf, a);
    _mm256_store_ps(buf + 8, next);
    return _mm256_loadu_ps(buf + 1);
#endif
  }
};
#endif

#if TOPOCOORDS_SIMD_LEVEL >= 3
/// AVX-512F: 8 doubles, 16 floats; masks are k registers. (Only AVX512F instructions: the
/// logical ops on vectors go through the integer forms, which AVX512DQ would not need.)
struct Ops512d {
  using V = __m512d;
  using M = __mmask8;
  static constexpr int width = 8;
  static constexpr bool fused = true;
  static TOPOCOORDS_SIMD_INLINE V load(const double* p) { return _mm512_loadu_pd(p); }
  static TOPOCOORDS_SIMD_INLINE void store(double* p, V a) { _mm512_storeu_pd(p, a); }
  static TOPOCOORDS_SIMD_INLINE void store_first(double* p, V a, int n) {
    _mm512_mask_storeu_pd(p, static_cast<__mmask8>((1u << (n < 8 ? n : 8)) - 1u), a);
  }
  static TOPOCOORDS_SIMD_INLINE V set1(double a) { return _mm512_set1_pd(a); }
  static TOPOCOORDS_SIMD_INLINE V add(V a, V b) { return _mm512_add_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V sub(V a, V b) { return _mm512_sub_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V mul(V a, V b) { return _mm512_mul_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V div(V a, V b) { return _mm512_div_pd(a, b); }
  static TOPOCOORDS_SIMD_INLINE V fmadd(V a, V b, V c) { return _mm512_fmadd_pd(a, b, c); }
  static TOPOCOORDS_SIMD_INLINE V fmsub(V a, V b, V c) { return _mm512_fmsub_pd(a, b, c); }
  // Masked forms of sqrt / min / max / alignr: gcc 12's plain ones trip -Wmaybe-uninitialized
  // (they pass _mm512_undefined_pd as the unused source).
  static TOPOCOORDS_SIMD_INLINE V sqrt(V a) {
    return _mm512_mask_sqrt_pd(a, static_cast<__mmask8>(0xFF), a);
  }
  static TOPOCOORDS_SIMD_INLINE V abs(V a) {
    return _mm512_castsi512_pd(
        _mm512_and_epi64(_mm512_castpd_si512(a), _mm512_set1_epi64(0x7FFFFFFFFFFFFFFFll)));
  }
  static TOPOCOORDS_SIMD_INLINE V neg(V a) {
    return _mm512_castsi512_pd(_mm512_xor_epi64(
        _mm512_castpd_si512(a), _mm512_set1_epi64(static_cast<long long>(0x8000000000000000ull))));
  }
  static TOPOCOORDS_SIMD_INLINE V min(V a, V b) {
    return _mm512_mask_min_pd(a, static_cast<__mmask8>(0xFF), a, b);
  }
  static TOPOCOORDS_SIMD_INLINE V max(V a, V b) {
    return _mm512_mask_max_pd(a, static_cast<__mmask8>(0xFF), a, b);
  }
  static TOPOCOORDS_SIMD_INLINE V xor_sign(V a, V b) {
    const __m512i sign = _mm512_set1_epi64(static_cast<long long>(0x8000000000000000ull));
    return _mm512_castsi512_pd(_mm512_xor_epi64(
        _mm512_castpd_si512(a), _mm512_and_epi64(_mm512_castpd_si512(b), sign)));
  }
  static TOPOCOORDS_SIMD_INLINE M lt(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_LT_OQ); }
  static TOPOCOORDS_SIMD_INLINE M gt(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_GT_OQ); }
  static TOPOCOORDS_SIMD_INLINE M eq(V a, V b) { return _mm512_cmp_pd_mask(a, b, _CMP_EQ_OQ); }
  static TOPOCOORDS_SIMD_INLINE M m_or(M a, M b) { return static_cast<M>(a | b); }
  static TOPOCOORDS_SIMD_INLINE M m_and(M a, M b) { return static_cast<M>(a & b); }
  static TOPOCOORDS_SIMD_INLINE V select(M m, V a, V b) { return _mm512_mask_blend_pd(m, b, a); }
  static TOPOCOORDS_SIMD_INLINE unsigned bits(M m) { return static_cast<unsigned>(m); }
  static TOPOCOORDS_SIMD_INLINE V shift1(V a, V next) {
    const __m512i lo = _mm512_castpd_si512(a);
    return _mm512_castsi512_pd(
        _mm512_mask_alignr_epi64(lo, static_cast<__mmask8>(0xFF), _mm512_castpd_si512(next), lo, 1));
  }
};

struct Ops512f {
  using V = __m512;
  using M = __mmask16;
  static constexpr int width = 16;
  static constexpr bool fused = true;
  static TOPOCOORDS_SIMD_INLINE V load(const float* p) { return _mm512_loadu_ps(p); }
  static TOPOCOORDS_SIMD_INLINE void store(float* p, V a) { _mm512_storeu_ps(p, a); }
  static TOPOCOORDS_SIMD_INLINE void store_first(float* p, V a, int n) {
    _mm512_mask_storeu_ps(p, static_cast<__mmask16>((1u << (n < 16 ? n : 16)) - 1u), a);
  }
  static TOPOCOORDS_SIMD_INLINE V set1(float a) { return _mm512_set1_ps(a); }
  static TOPOCOORDS_SIMD_INLINE V add(V a, V b) { return _mm512_add_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V sub(V a, V b) { return _mm512_sub_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V mul(V a, V b) { return _mm512_mul_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V div(V a, V b) { return _mm512_div_ps(a, b); }
  static TOPOCOORDS_SIMD_INLINE V fmadd(V a, V b, V c) { return _mm512_fmadd_ps(a, b, c); }
  static TOPOCOORDS_SIMD_INLINE V fmsub(V a, V b, V c) { return _mm512_fmsub_ps(a, b, c); }
  static TOPOCOORDS_SIMD_INLINE V sqrt(V a) {
    return _mm512_mask_sqrt_ps(a, static_cast<__mmask16>(0xFFFF), a);
  }
  static TOPOCOORDS_SIMD_INLINE V abs(V a) {
    return _mm512_castsi512_ps(
        _mm512_and_epi32(_mm512_castps_si512(a), _mm512_set1_epi32(0x7FFFFFFF)));
  }
  static TOPOCOORDS_SIMD_INLINE V neg(V a) {
    return _mm512_castsi512_ps(_mm512_xor_epi32(_mm512_castps_si512(a),
                                                _mm512_set1_epi32(static_cast<int>(0x80000000u))));
  }
  static TOPOCOORDS_SIMD_INLINE V min(V a, V b) {
    return _mm512_mask_min_ps(a, static_cast<__mmask16>(0xFFFF), a, b);
  }
  static TOPOCOORDS_SIMD_INLINE V max(V a, V b) {
    return _mm512_mask_max_ps(a, static_cast<__mmask16>(0xFFFF), a, b);
  }
  static TOPOCOORDS_SIMD_INLINE V xor_sign(V a, V b) {
    const __m512i sign = _mm512_set1_epi32(static_cast<int>(0x80000000u));
    return _mm512_castsi512_ps(_mm512_xor_epi32(
        _mm512_castps_si512(a), _mm512_and_epi32(_mm512_castps_si512(b), sign)));
  }
  static TOPOCOORDS_SIMD_INLINE M lt(V a, V b) { return _mm512_cmp_ps_mask(a, b, _CMP_LT_OQ); }
  static TOPOCOORDS_SIMD_INLINE M gt(V a, V b) { return _mm512_cmp_ps_mask(a, b, _CMP_GT_OQ); }
  static TOPOCOORDS_SIMD_INLINE M eq(V a, V b) { return _mm512_cmp_ps_mask(a, b, _CMP_EQ_OQ); }
  static TOPOCOORDS_SIMD_INLINE M m_or(M a, M b) { return static_cast<M>(a | b); }
  static TOPOCOORDS_SIMD_INLINE M m_and(M a, M b) { return static_cast<M>(a & b); }
  static TOPOCOORDS_SIMD_INLINE V select(M m, V a, V b) { return _mm512_mask_blend_ps(m, b, a); }
  static TOPOCOORDS_SIMD_INLINE unsigned bits(M m) { return static_cast<unsigned>(m); }
  static TOPOCOORDS_SIMD_INLINE V shift1(V a, V next) {
    const __m512i lo = _mm512_castps_si512(a);
    return _mm512_castsi512_ps(_mm512_mask_alignr_epi32(lo, static_cast<__mmask16>(0xFFFF),
                                                        _mm512_castps_si512(next), lo, 1));
  }
};
#endif

/// The widest operations for T under the current flags.
template <class T>
struct NativeOps {
  using type = Ops1<T>;
};
#if TOPOCOORDS_SIMD_LEVEL == 1
template <>
struct NativeOps<double> {
  using type = OpsSse2d;
};
template <>
struct NativeOps<float> {
  using type = OpsSse2f;
};
#elif TOPOCOORDS_SIMD_LEVEL == 2
template <>
struct NativeOps<double> {
  using type = OpsAvxd;
};
template <>
struct NativeOps<float> {
  using type = OpsAvxf;
};
#elif TOPOCOORDS_SIMD_LEVEL == 3
template <>
struct NativeOps<double> {
  using type = Ops512d;
};
template <>
struct NativeOps<float> {
  using type = Ops512f;
};
#endif

}  // namespace simd
TOPOCOORDS_KERNEL_NAMESPACE_END

#endif  // per-pass guard
