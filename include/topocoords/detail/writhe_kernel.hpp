// topocoords/detail/writhe_kernel.hpp — the batched (SIMD-friendly) writhe-matrix kernel for
// float and double. Not part of the public API: use topocoords/writhe.hpp.
//
// Method (docs/performance-kernel.md has the measurements). For segment a->b of chain 1 and
// c->d of chain 2, the set {g1(s) - g2(t)} is the parallelogram with corners (loop order)
//   X00 = a - c,  X10 = b - c,  X11 = b - d,  X01 = a - d,
// and T = Omega / (4 pi), Omega its signed solid angle seen from the origin (eq. (1); the sign
// as in topocoords/gli.hpp). Split along the diagonal X00-X11 into the triangles
// (X00, X10, X11) and (X00, X11, X01), each has the Van Oosterom–Strackee half angle
// atan2(N, D_t) with the shared numerator N = X00 . ((b-a) x (d-c)) and
//   D_t = |p||q||r| + (p.q)|r| + (p.r)|q| + (q.r)|p|   (triangle p, q, r),
// so Omega / 2 = arg((D1 + iN)(D2 + iN)) = atan2(N (D1 + D2), D1 D2 - N^2): one atan2 per pair
// (|Omega/2| < pi, no wrap). Every corner is a difference p_k - q_l of one point of each chain,
// so the kernel works column by column of T (one segment c->d of chain 2, all segments of
// chain 1 in the inner loop): the corner vectors, their norms and the dot products of corners
// that share a point are computed once per point and reused by the two pairs that share them;
// the corners of column j's d are column j+1's c. Per pair: one diagonal dot product, one cross
// product, N, D1, D2, one atan2 (detail/simd_atan.hpp): branch-free, auto-vectorised.
//
// N is evaluated with the corner nearest to the origin (all four give N mathematically), so its
// rounding error is eps |X_min| |b-a| |d-c| (relative accuracy for far pairs). The formula loses
// accuracy when a triangle is ill-conditioned: |D_t + iN| small compared with its terms
// M_t = |p||q||r| (plus N's error scale): the origin near the split diagonal, near an edge, a
// corner that vanishes (shared endpoint), or a crossing whose N is below its rounding error.
// Such lanes are flagged ("risky") and recomputed afterwards, in a scalar pass, with the accurate
// scalar kernel (segment_gli); in chain matrices they are rare (docs/performance-kernel.md).
//
// Coordinates are prescaled by one power of two (exact) so that the largest finite coordinate
// of the two chains is in [1/2, 1): no product of lengths overflows or underflows for inputs
// anywhere in the exponent range; pairs whose corner products are still tiny are flagged.
// Points with a non-finite coordinate are replaced by 0 in the scaled copy and the entries of
// their segments are set to NaN at the end, exactly as segment_gli gives for them.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <type_traits>
#include <vector>

#if defined(__SSE2__) || defined(__AVX__) || defined(__AVX512F__)
#include <immintrin.h>
#endif

#include "topocoords/detail/simd_atan.hpp"
#include "topocoords/detail/gli_kernel.hpp"  // prescale_factor, the 3-vector helpers
#include "topocoords/detail/numeric.hpp"

#if defined(__clang__)
#define TOPOCOORDS_VECTORIZE_LOOP _Pragma("clang loop vectorize(enable) interleave(enable)")
#elif defined(__GNUC__)
#define TOPOCOORDS_VECTORIZE_LOOP _Pragma("GCC ivdep")
#else
#define TOPOCOORDS_VECTORIZE_LOOP
#endif

#if defined(__GNUC__) || defined(__clang__)
#define TOPOCOORDS_RESTRICT __restrict__
#else
#define TOPOCOORDS_RESTRICT
#endif

namespace topocoords {
namespace detail {

template <class T>
struct is_fast_writhe_scalar : std::integral_constant<bool, std::is_same<T, float>::value ||
                                                                std::is_same<T, double>::value> {};

/// Thresholds of the risky-lane test. A lane is recomputed with segment_gli when, for a triangle
/// t, K^2 (N^2 + D_t^2) < (M_t + E_N)^2 (E_N = |X_min||b-a||d-c|, the scale of N's rounding
/// error), when min(M1, M2) < tiny (a vanishing corner, or corner products near underflow), or
/// when |N| < sign_eps (M1 + M2 + E_N) while a triangle contains the origin's projection
/// (D_t < 0: a crossing whose side is decided by rounding). K = 16 keeps the fast path's error
/// below 1e-15 absolute in double (measured: docs/performance-kernel.md).
template <class T>
struct WritheKernelTraits;
template <>
struct WritheKernelTraits<double> {
  static constexpr double k2 = 256.0;       // K^2, K = 16
  static constexpr double tiny = 0x1p-300;  // scaled coordinates are < 1
  static constexpr double sign_eps = 64.0 * std::numeric_limits<double>::epsilon();
  static constexpr std::ptrdiff_t block = 256;  // rows per block: ~40 KB of per-column arrays
};
template <>
struct WritheKernelTraits<float> {
  static constexpr float k2 = 256.0f;
  static constexpr float tiny = 0x1p-40f;
  static constexpr float sign_eps = 64.0f * std::numeric_limits<float>::epsilon();
  static constexpr std::ptrdiff_t block = 512;
};

/// Scratch storage of the batched kernel (grown, never shrunk: no allocation once warm).
/// Instantiated for every scalar type (the workspace type is generic), used for float/double.
template <class T>
struct WritheScratch {
  static constexpr std::ptrdiff_t block_size() {
    if constexpr (is_fast_writhe_scalar<T>::value) {
      return WritheKernelTraits<T>::block;
    } else {
      return 1;
    }
  }
  std::vector<T> px, py, pz;           // chain 1 (inner) points, scaled, N1
  std::vector<T> qx, qy, qz;           // chain 2 (outer) points, scaled, N2
  std::vector<T> ux, uy, uz, un;       // chain 1 segment vectors and lengths, n1
  std::vector<T> ex[2], ey[2], ez[2];  // corners p_k - c and p_k - d, N1
  std::vector<T> nrm[2];               // their norms, N1
  std::vector<T> hor[2];               // (p_k - c).(p_{k+1} - c) and the same for d, n1
  std::vector<T> ver;                  // (p_k - c).(p_k - d), N1
  std::vector<T> flag;                 // risky lanes of the current column, n1
  // Gradient kernel only (detail/writhe_gradient_kernel.hpp), per row block:
  std::vector<T> chx[2], chy[2], chz[2];  // edge vectors of the horizontal edges (at c and d)
  std::vector<T> hok[2];                  // 1 where that edge is well-conditioned, else 0
  std::vector<T> cvx, cvy, cvz, vok;      // the same for the vertical edges (p_k - c, p_k - d)
  std::vector<T> wgt[2];                  // -scale / (4 pi |p_k - q|)
  std::vector<unsigned char> bad1, bad2;  // points with a non-finite coordinate
  std::ptrdiff_t last_recomputed = 0;  // entries recomputed by the scalar kernel in the last call

  void resize(std::ptrdiff_t N1, std::ptrdiff_t N2) {
    const auto n1 = static_cast<std::size_t>(N1);
    const auto n2 = static_cast<std::size_t>(N2);
    for (auto* v : {&px, &py, &pz, &ux, &uy, &uz, &un}) {
      if (v->size() < n1) {
        v->resize(n1);
      }
    }
    // Per-column arrays cover one row block (block + 1 points).
    const std::size_t nb = std::min(n1, static_cast<std::size_t>(block_size() + 1));
    for (auto* v : {&ex[0], &ey[0], &ez[0], &ex[1], &ey[1], &ez[1], &nrm[0], &nrm[1], &ver, &hor[0],
                    &hor[1], &flag}) {
      if (v->size() < nb) {
        v->resize(nb);
      }
    }
    for (auto* v : {&qx, &qy, &qz}) {
      if (v->size() < n2) {
        v->resize(n2);
      }
    }
    if (bad1.size() < n1) {
      bad1.resize(n1);
    }
    if (bad2.size() < n2) {
      bad2.resize(n2);
    }
  }

  void resize_gradient(std::ptrdiff_t N1) {
    const std::size_t nb =
        std::min(static_cast<std::size_t>(N1), static_cast<std::size_t>(block_size() + 1));
    for (auto* v : {&chx[0], &chy[0], &chz[0], &chx[1], &chy[1], &chz[1], &hok[0], &hok[1], &cvx,
                    &cvy, &cvz, &vok, &wgt[0], &wgt[1]}) {
      if (v->size() < nb) {
        v->resize(nb);
      }
    }
  }
};

/// x[k] = sqrt(x[k]) for k < n, correctly rounded, vectorised. (std::sqrt loops are not
/// vectorised unless -fno-math-errno; Eigen's AVX-512 packet sqrt is an approximation.)
inline void sqrt_in_place(double* x, std::ptrdiff_t n) {
  std::ptrdiff_t k = 0;
#if defined(__AVX512F__)
  for (; k + 8 <= n; k += 8) {
    // The masked form: gcc 12's _mm512_sqrt_pd trips -Wmaybe-uninitialized (_mm512_undefined_pd).
    const __m512d v = _mm512_loadu_pd(x + k);
    _mm512_storeu_pd(x + k, _mm512_mask_sqrt_pd(v, static_cast<__mmask8>(0xFF), v));
  }
#endif
#if defined(__AVX__)
  for (; k + 4 <= n; k += 4) _mm256_storeu_pd(x + k, _mm256_sqrt_pd(_mm256_loadu_pd(x + k)));
#endif
#if defined(__SSE2__)
  for (; k + 2 <= n; k += 2) {
    _mm_storeu_pd(x + k, _mm_sqrt_pd(_mm_loadu_pd(x + k)));
  }
#endif
  for (; k < n; ++k) {
    x[k] = std::sqrt(x[k]);
  }
}
inline void sqrt_in_place(float* x, std::ptrdiff_t n) {
  std::ptrdiff_t k = 0;
#if defined(__AVX512F__)
  for (; k + 16 <= n; k += 16) {
    const __m512 v = _mm512_loadu_ps(x + k);
    _mm512_storeu_ps(x + k, _mm512_mask_sqrt_ps(v, static_cast<__mmask16>(0xFFFF), v));
  }
#endif
#if defined(__AVX__)
  for (; k + 8 <= n; k += 8) _mm256_storeu_ps(x + k, _mm256_sqrt_ps(_mm256_loadu_ps(x + k)));
#endif
#if defined(__SSE2__)
  for (; k + 4 <= n; k += 4) {
    _mm_storeu_ps(x + k, _mm_sqrt_ps(_mm_loadu_ps(x + k)));
  }
#endif
  for (; k < n; ++k) {
    x[k] = std::sqrt(x[k]);
  }
}

/// Copies a 3 x N point matrix into x, y, z (unscaled), marks non-finite points in bad and
/// replaces them by 0; returns the largest finite |coordinate|.
template <class T, class D>
inline T load_points(const Eigen::MatrixBase<D>& P, T* x, T* y, T* z, unsigned char* bad) {
  T m = T(0);
  const Eigen::Index n = P.cols();
  for (Eigen::Index k = 0; k < n; ++k) {
    const T a = P.coeff(0, k), b = P.coeff(1, k), c = P.coeff(2, k);
    const bool ok = std::isfinite(a) && std::isfinite(b) && std::isfinite(c);
    const auto i = static_cast<std::size_t>(k);
    bad[i] = ok ? 0 : 1;
    x[i] = ok ? a : T(0);
    y[i] = ok ? b : T(0);
    z[i] = ok ? c : T(0);
    if (ok) {
      m = std::max(m, std::max(std::abs(a), std::max(std::abs(b), std::abs(c))));
    }
  }
  return m;
}

template <class T>
inline void scale_points(T* x, T* y, T* z, std::ptrdiff_t n, T s) {
  using Map = Eigen::Map<Eigen::Array<T, Eigen::Dynamic, 1>>;
  Map(x, n) *= s;
  Map(y, n) *= s;
  Map(z, n) *= s;
}

/// Corners e = p_k - q for k < cnt, their norms; and hor[k] = e_k . e_{k+1} for k < cnt - 1.
template <class T>
inline void corner_pass(std::ptrdiff_t cnt, const T* TOPOCOORDS_RESTRICT px,
                        const T* TOPOCOORDS_RESTRICT py, const T* TOPOCOORDS_RESTRICT pz, T qx,
                        T qy, T qz, T* TOPOCOORDS_RESTRICT ex, T* TOPOCOORDS_RESTRICT ey,
                        T* TOPOCOORDS_RESTRICT ez, T* TOPOCOORDS_RESTRICT nrm,
                        T* TOPOCOORDS_RESTRICT hor) {
  TOPOCOORDS_VECTORIZE_LOOP
  for (std::ptrdiff_t k = 0; k < cnt; ++k) {
    const T x = px[k] - qx, y = py[k] - qy, z = pz[k] - qz;
    ex[k] = x;
    ey[k] = y;
    ez[k] = z;
    nrm[k] = x * x + y * y + z * z;
  }
  sqrt_in_place(nrm, cnt);
  TOPOCOORDS_VECTORIZE_LOOP
  for (std::ptrdiff_t k = 0; k + 1 < cnt; ++k) {
    hor[k] = ex[k] * ex[k + 1] + ey[k] * ey[k + 1] + ez[k] * ez[k + 1];
  }
}

template <class T>
inline void vertical_pass(std::ptrdiff_t cnt, const T* TOPOCOORDS_RESTRICT ax,
                          const T* TOPOCOORDS_RESTRICT ay, const T* TOPOCOORDS_RESTRICT az,
                          const T* TOPOCOORDS_RESTRICT bx, const T* TOPOCOORDS_RESTRICT by,
                          const T* TOPOCOORDS_RESTRICT bz, T* TOPOCOORDS_RESTRICT ver) {
  TOPOCOORDS_VECTORIZE_LOOP
  for (std::ptrdiff_t k = 0; k < cnt; ++k) {
    ver[k] = ax[k] * bx[k] + ay[k] * by[k] + az[k] * bz[k];
  }
}

/// One column of T: segments i in [0, ni) of chain 1 against segment c->d of chain 2
/// (v = d - c, vn = |v|). Writes T(i) to out[i] and 1 / 0 to flag[i] (risky / not); returns the
/// number of risky lanes.
template <class T>
inline T column_kernel(std::ptrdiff_t ni, const T* TOPOCOORDS_RESTRICT e0x,
                       const T* TOPOCOORDS_RESTRICT e0y, const T* TOPOCOORDS_RESTRICT e0z,
                       const T* TOPOCOORDS_RESTRICT e1x, const T* TOPOCOORDS_RESTRICT e1y,
                       const T* TOPOCOORDS_RESTRICT e1z, const T* TOPOCOORDS_RESTRICT n0,
                       const T* TOPOCOORDS_RESTRICT n1, const T* TOPOCOORDS_RESTRICT h0,
                       const T* TOPOCOORDS_RESTRICT h1, const T* TOPOCOORDS_RESTRICT ver,
                       const T* TOPOCOORDS_RESTRICT ux, const T* TOPOCOORDS_RESTRICT uy,
                       const T* TOPOCOORDS_RESTRICT uz, const T* TOPOCOORDS_RESTRICT un, T vx, T vy,
                       T vz, T vn, T* TOPOCOORDS_RESTRICT out, T* TOPOCOORDS_RESTRICT flag) {
  using K = WritheKernelTraits<T>;
  constexpr T inv_2pi = T(0.159154943091895335768883763372514362L);
  T count = T(0);
  TOPOCOORDS_VECTORIZE_LOOP
  for (std::ptrdiff_t i = 0; i < ni; ++i) {
    // Corners: X00 = e0[i], X10 = e0[i+1], X11 = e1[i+1], X01 = e1[i].
    const T x00 = e0x[i], y00 = e0y[i], z00 = e0z[i];
    const T x10 = e0x[i + 1], y10 = e0y[i + 1], z10 = e0z[i + 1];
    const T x11 = e1x[i + 1], y11 = e1y[i + 1], z11 = e1z[i + 1];
    const T x01 = e1x[i], y01 = e1y[i], z01 = e1z[i];
    const T n00 = n0[i], n10 = n0[i + 1], n11 = n1[i + 1], n01 = n1[i];
    const T g = x00 * x11 + y00 * y11 + z00 * z11;  // X00 . X11, the split diagonal
    // D1: triangle (X00, X10, X11); D2: triangle (X00, X11, X01).
    const T d1 = n11 * (n00 * n10 + h0[i]) + g * n10 + ver[i + 1] * n00;
    const T d2 = n00 * (n11 * n01 + h1[i]) + g * n01 + ver[i] * n11;
    // N = X_min . (u x v), X_min the corner of smallest norm.
    const bool s1 = n10 < n00;
    const T xa = s1 ? x10 : x00, ya = s1 ? y10 : y00, za = s1 ? z10 : z00;
    const T na = s1 ? n10 : n00;
    const bool s2 = n01 < n11;
    const T xb = s2 ? x01 : x11, yb = s2 ? y01 : y11, zb = s2 ? z01 : z11;
    const T nb = s2 ? n01 : n11;
    const bool s3 = nb < na;
    const T xm = s3 ? xb : xa, ym = s3 ? yb : ya, zm = s3 ? zb : za;
    const T nmin = s3 ? nb : na;
    const T wx = uy[i] * vz - uz[i] * vy;
    const T wy = uz[i] * vx - ux[i] * vz;
    const T wz = ux[i] * vy - uy[i] * vx;
    const T nn = xm * wx + ym * wy + zm * wz;
    // Risky-lane test.
    const T m = n00 * n11;
    const T m1 = m * n10, m2 = m * n01;
    const T en = nmin * un[i] * vn;
    const T nn2 = nn * nn;
    const T s1e = m1 + en, s2e = m2 + en;
    const T an = nn < T(0) ? -nn : nn;
    const bool bad1 = K::k2 * (d1 * d1 + nn2) < s1e * s1e;
    const bool bad2 = K::k2 * (d2 * d2 + nn2) < s2e * s2e;
    const bool tiny = (m1 < K::tiny) | (m2 < K::tiny);
    const bool side = (an < K::sign_eps * (s1e + s2e)) & ((d1 < T(0)) | (d2 < T(0)));
    const bool risky = bad1 | bad2 | tiny | side;
    const T y = nn * (d1 + d2);
    const T x = d1 * d2 - nn2;
    out[i] = fast_atan2(y, x) * inv_2pi;
    flag[i] = risky ? T(1) : T(0);
    count += risky ? T(1) : T(0);
  }
  return count;
}

/// Loads both chains into the scratch (scaled by one power of two so that the largest finite
/// coordinate is in [1/2, 1), non-finite points replaced by 0 and marked) and the segment vectors
/// of chain 1. Returns the scale.
template <class T, class D1, class D2>
inline T prepare_points(const Eigen::MatrixBase<D1>& P1, const Eigen::MatrixBase<D2>& P2, bool self,
                        WritheScratch<T>& ws) {
  const std::ptrdiff_t N1 = P1.cols(), N2 = P2.cols();
  const std::ptrdiff_t n1 = N1 - 1;
  ws.resize(N1, N2);
  T m = load_points<T>(P1, ws.px.data(), ws.py.data(), ws.pz.data(), ws.bad1.data());
  if (self) {
    std::copy_n(ws.px.data(), N1, ws.qx.data());
    std::copy_n(ws.py.data(), N1, ws.qy.data());
    std::copy_n(ws.pz.data(), N1, ws.qz.data());
    std::copy_n(ws.bad1.data(), N1, ws.bad2.data());
  } else {
    m = std::max(m, load_points<T>(P2, ws.qx.data(), ws.qy.data(), ws.qz.data(), ws.bad2.data()));
  }
  const T scale = m > T(0) ? prescale_factor(m) : T(1);
  scale_points(ws.px.data(), ws.py.data(), ws.pz.data(), N1, scale);
  scale_points(ws.qx.data(), ws.qy.data(), ws.qz.data(), N2, scale);
  const T* px = ws.px.data();
  const T* py = ws.py.data();
  const T* pz = ws.pz.data();
  T* ux = ws.ux.data();
  T* uy = ws.uy.data();
  T* uz = ws.uz.data();
  T* un = ws.un.data();
  TOPOCOORDS_VECTORIZE_LOOP
  for (std::ptrdiff_t k = 0; k < n1; ++k) {
    ux[k] = px[k + 1] - px[k];
    uy[k] = py[k + 1] - py[k];
    uz[k] = pz[k + 1] - pz[k];
    un[k] = ux[k] * ux[k] + uy[k] * uy[k] + uz[k] * uz[k];
  }
  sqrt_in_place(un, n1);
  return scale;
}

/// Fills the n1 x n2 matrix at `out` (column-major, leading dimension ld) with the writhe matrix
/// of P1 (3 x N1) and P2 (3 x N2); or, with self = true (P2 is P1), its strict upper triangle
/// without the first superdiagonal (pairs i < j - 1); the caller fills the rest.
/// accurate(i, j) recomputes one entry with the scalar kernel.
template <class T, class D1, class D2, class Accurate>
inline void batched_writhe(const Eigen::MatrixBase<D1>& P1, const Eigen::MatrixBase<D2>& P2,
                           bool self, T* out, std::ptrdiff_t ld, WritheScratch<T>& ws,
                           const Accurate& accurate) {
  const std::ptrdiff_t N1 = P1.cols(), N2 = P2.cols();
  const std::ptrdiff_t n1 = N1 - 1, n2 = N2 - 1;
  ws.last_recomputed = 0;
  if (n1 <= 0 || n2 <= 0) {
    return;
  }
  prepare_points<T>(P1, P2, self, ws);
  const T* px = ws.px.data();
  const T* py = ws.py.data();
  const T* pz = ws.pz.data();
  const T* qx = ws.qx.data();
  const T* qy = ws.qy.data();
  const T* qz = ws.qz.data();
  const bool any_bad1 =
      std::any_of(ws.bad1.begin(), ws.bad1.begin() + N1, [](unsigned char b) { return b != 0; });
  auto row_bad = [&](std::ptrdiff_t i) {
    return any_bad1 && (ws.bad1[static_cast<std::size_t>(i)] != 0 ||
                        ws.bad1[static_cast<std::size_t>(i + 1)] != 0);
  };
  std::ptrdiff_t recomputed = 0;
  // Row blocks of chain 1's segments keep the per-column arrays in L1/L2 for long chains; each
  // block sweeps all columns j (for self: the columns j >= i0 + 2 that have pairs i < j - 1).
  constexpr std::ptrdiff_t B = WritheKernelTraits<T>::block;
  for (std::ptrdiff_t i0 = 0; i0 < n1; i0 += B) {
    const std::ptrdiff_t i1 = std::min(n1, i0 + B);
    const std::ptrdiff_t cnt = i1 - i0 + 1;  // points i0 .. i1
    const std::ptrdiff_t j0 = self ? i0 + 2 : 0;
    if (j0 >= n2) {
      break;
    }
    int cur = 0;  // ex[cur] etc. hold p_k - q_j
    corner_pass(cnt, px + i0, py + i0, pz + i0, qx[j0], qy[j0], qz[j0], ws.ex[cur].data(),
                ws.ey[cur].data(), ws.ez[cur].data(), ws.nrm[cur].data(), ws.hor[cur].data());
    for (std::ptrdiff_t j = j0; j < n2; ++j) {
      const int nxt = 1 - cur;
      corner_pass(cnt, px + i0, py + i0, pz + i0, qx[j + 1], qy[j + 1], qz[j + 1],
                  ws.ex[nxt].data(), ws.ey[nxt].data(), ws.ez[nxt].data(), ws.nrm[nxt].data(),
                  ws.hor[nxt].data());
      vertical_pass(cnt, ws.ex[cur].data(), ws.ey[cur].data(), ws.ez[cur].data(), ws.ex[nxt].data(),
                    ws.ey[nxt].data(), ws.ez[nxt].data(), ws.ver.data());
      const std::ptrdiff_t ni = (self ? std::min(i1, j - 1) : i1) - i0;
      const T vx = qx[j + 1] - qx[j], vy = qy[j + 1] - qy[j], vz = qz[j + 1] - qz[j];
      const T vn = std::sqrt(vx * vx + vy * vy + vz * vz);
      T* col = out + j * ld + i0;
      const T risky =
          column_kernel(ni, ws.ex[cur].data(), ws.ey[cur].data(), ws.ez[cur].data(),
                        ws.ex[nxt].data(), ws.ey[nxt].data(), ws.ez[nxt].data(), ws.nrm[cur].data(),
                        ws.nrm[nxt].data(), ws.hor[cur].data(), ws.hor[nxt].data(), ws.ver.data(),
                        ws.ux.data() + i0, ws.uy.data() + i0, ws.uz.data() + i0, ws.un.data() + i0,
                        vx, vy, vz, vn, col, ws.flag.data());
      const bool col_bad = ws.bad2[static_cast<std::size_t>(j)] != 0 ||
                           ws.bad2[static_cast<std::size_t>(j + 1)] != 0;
      if (risky > T(0) && !col_bad) {
        for (std::ptrdiff_t i = 0; i < ni; ++i) {
          if (ws.flag[static_cast<std::size_t>(i)] != T(0) && !row_bad(i0 + i)) {
            col[i] = accurate(i0 + i, j);
            ++recomputed;
          }
        }
      }
      if (col_bad) {
        std::fill_n(col, ni, std::numeric_limits<T>::quiet_NaN());
      } else if (any_bad1) {
        for (std::ptrdiff_t i = 0; i < ni; ++i) {
          if (row_bad(i0 + i)) {
            col[i] = std::numeric_limits<T>::quiet_NaN();
          }
        }
      }
      cur = nxt;
    }
  }
  ws.last_recomputed = recomputed;
}

}  // namespace detail
}  // namespace topocoords
