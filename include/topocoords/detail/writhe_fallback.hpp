// topocoords/detail/writhe_fallback.hpp — the fallback tiers of the batched writhe kernel for the
// lanes its fast split cannot take: the other diagonal's split (scalar), the two-triangle
// formula in double-double (vectorised over staged lanes), and segment_gli. Not part of the
// public API; docs/math.md §7 has why each is accurate where it is used.
// Per-pass header (detail/kernel_pass.hpp): compiled once per kernel target.
#include "topocoords/detail/kernel_pass.hpp"
#if defined(TOPOCOORDS_PASS_WRITHE_FALLBACK) == defined(TOPOCOORDS_KERNEL_TOGGLE)
#ifdef TOPOCOORDS_PASS_WRITHE_FALLBACK
#undef TOPOCOORDS_PASS_WRITHE_FALLBACK
#else
#define TOPOCOORDS_PASS_WRITHE_FALLBACK
#endif

#include <cstddef>
#include <cstdint>

#include "topocoords/detail/double_double.hpp"
#include "topocoords/detail/simd.hpp"
#include "topocoords/detail/simd_atan.hpp"
#include "topocoords/detail/writhe_pair.hpp"
#include "topocoords/detail/writhe_scratch.hpp"

TOPOCOORDS_KERNEL_NAMESPACE_BEGIN

/// Where a risky lane goes (tiers 2 to 4).
enum class LaneRoute { alternate, precise, accurate };

/// Tier 2 for one lane: the other diagonal's split. Writes its value and returns
/// LaneRoute::alternate when that split is well-conditioned; else precise (only the
/// triangles' conditioning failed: an endpoint near the other segment) or accurate (a vanishing
/// corner or a crossing decided by rounding, in either split: segment_gli's conventions decide).
template <class T>
inline LaneRoute alternate_lane(const T* c, const T* d, const T* sh, const ColumnSegment<T>& seg,
                                std::ptrdiff_t i, T* value) {
  using O1 = simd::Ops1<T>;
  typename O1::V v;
  typename O1::M hard_b, hard_a;
  const bool risky = O1::bits(pair_lanes<O1, T>(c, d, sh, seg, i, true, &v, &hard_b)) != 0u;
  if (!risky) {
    *value = v.v;
    return LaneRoute::alternate;
  }
  static_cast<void>(pair_lanes<O1, T>(c, d, sh, seg, i, false, &v, &hard_a));
  return (O1::bits(hard_a) | O1::bits(hard_b)) != 0u ? LaneRoute::accurate : LaneRoute::precise;
}

#if defined(__FAST_MATH__)
inline constexpr bool precise_tier_enabled = false;  // the error-free transformations need IEEE
#else
inline constexpr bool precise_tier_enabled = true;
#endif

/// Tier 3: the two-triangle formula (split X00-X11) in double-double for the staged lanes:
/// corners and segment vectors are exact differences of the (scaled) points, norms, dot
/// products, D1, D2, N, y and x are pairs; atan2 of the rounded y, x. Its error is ~2^-45 of the
/// double formula's, so it is accepted down to |D_t + iN| >= (M_t + E_N) / 2^45
/// (WritheKernelTraits::precise_k2). Writes T to *value; returns the lanes it cannot take.
template <class O, class T>
TOPOCOORDS_SIMD_INLINE typename O::M precise_lanes(const T (*stage)[KernelOps<T>::width],
                                                  typename O::V* value) {
  using V = typename O::V;
  using M = typename O::M;
  using P = dd::Pair<O>;
  using K = WritheKernelTraits<T>;
  V a[3], b[3], c[3], d[3];
  for (int k = 0; k < 3; ++k) {
    a[k] = O::load(stage[k]);
    b[k] = O::load(stage[3 + k]);
    c[k] = O::load(stage[6 + k]);
    d[k] = O::load(stage[9 + k]);
  }
  P x00[3], x10[3], x11[3], x01[3], u[3], v[3];
  for (int k = 0; k < 3; ++k) {
    x00[k] = dd::two_sum<O>(a[k], O::neg(c[k]));
    x10[k] = dd::two_sum<O>(b[k], O::neg(c[k]));
    x11[k] = dd::two_sum<O>(b[k], O::neg(d[k]));
    x01[k] = dd::two_sum<O>(a[k], O::neg(d[k]));
    u[k] = dd::two_sum<O>(b[k], O::neg(a[k]));
    v[k] = dd::two_sum<O>(d[k], O::neg(c[k]));
  }
  const P n00 = dd::sqrt<O, T>(dd::dot<O, T>(x00, x00));
  const P n10 = dd::sqrt<O, T>(dd::dot<O, T>(x10, x10));
  const P n11 = dd::sqrt<O, T>(dd::dot<O, T>(x11, x11));
  const P n01 = dd::sqrt<O, T>(dd::dot<O, T>(x01, x01));
  const P h0 = dd::dot<O, T>(x00, x10), h1 = dd::dot<O, T>(x11, x01);
  const P v0 = dd::dot<O, T>(x00, x01), v1 = dd::dot<O, T>(x10, x11);
  const P g = dd::dot<O, T>(x00, x11);
  const P d1 = dd::add<O>(dd::mul<O, T>(n11, dd::add<O>(dd::mul<O, T>(n00, n10), h0)),
                          dd::add<O>(dd::mul<O, T>(g, n10), dd::mul<O, T>(v1, n00)));
  const P d2 = dd::add<O>(dd::mul<O, T>(n00, dd::add<O>(dd::mul<O, T>(n11, n01), h1)),
                          dd::add<O>(dd::mul<O, T>(g, n01), dd::mul<O, T>(v0, n11)));
  P w[3];
  w[0] = dd::sub<O>(dd::mul<O, T>(u[1], v[2]), dd::mul<O, T>(u[2], v[1]));
  w[1] = dd::sub<O>(dd::mul<O, T>(u[2], v[0]), dd::mul<O, T>(u[0], v[2]));
  w[2] = dd::sub<O>(dd::mul<O, T>(u[0], v[1]), dd::mul<O, T>(u[1], v[0]));
  const P nn = dd::dot<O, T>(x00, w);
  // The test of WritheKernelTraits with K = 2^45 on the leading parts (E_N from X00).
  const V m = O::mul(n00.hi, n11.hi);
  const V m1 = O::mul(m, n10.hi), m2 = O::mul(m, n01.hi);
  const V un = O::sqrt(O::fmadd(u[2].hi, u[2].hi, O::fmadd(u[1].hi, u[1].hi, O::mul(u[0].hi, u[0].hi))));
  const V vn = O::sqrt(O::fmadd(v[2].hi, v[2].hi, O::fmadd(v[1].hi, v[1].hi, O::mul(v[0].hi, v[0].hi))));
  const V en = O::mul(n00.hi, O::mul(un, vn));
  const V s1e = O::add(m1, en), s2e = O::add(m2, en);
  const V nn2 = O::mul(nn.hi, nn.hi);
  const V k2 = O::set1(K::precise_k2);
  const M bad1 = O::lt(O::mul(k2, O::fmadd(d1.hi, d1.hi, nn2)), O::mul(s1e, s1e));
  const M bad2 = O::lt(O::mul(k2, O::fmadd(d2.hi, d2.hi, nn2)), O::mul(s2e, s2e));
  const M tiny = O::lt(O::min(m1, m2), O::set1(K::tiny));
  const M side =
      O::m_and(O::lt(O::abs(nn.hi), O::mul(O::set1(K::precise_sign_eps), O::add(s1e, s2e))),
               O::lt(O::min(d1.hi, d2.hi), O::set1(T(0))));
  const P y = dd::mul<O, T>(nn, dd::add<O>(d1, d2));
  const P x = dd::sub<O>(dd::mul<O, T>(d1, d2), dd::mul<O, T>(nn, nn));
  constexpr T inv_2pi = T(0.159154943091895335768883763372514362L);
  *value = O::mul(atan2_lanes<O, T>(y.hi, x.hi), O::set1(inv_2pi));
  return O::m_or(O::m_or(bad1, bad2), O::m_or(tiny, side));
}

/// Evaluates the staged lanes of a task (tier 3) and hands those it cannot take to
/// accurate(row, column) (tier 4). Padding lanes repeat lane 0.
template <class T, class Accurate>
inline void flush_precise(WritheColumnScratch<T>& cs, const Accurate& accurate) {
  using O = KernelOps<T>;
  constexpr int W = static_cast<int>(O::width);
  const int n = cs.staged;
  if (n == 0) {
    return;
  }
  if constexpr (W > 1) {
    for (int q = 0; q < 12; ++q) {
      for (int k = n; k < W; ++k) {
        cs.stage[q][k] = cs.stage[q][0];
      }
    }
  }
  typename O::V value;
  const unsigned bad = O::bits(precise_lanes<O, T>(cs.stage, &value));
  alignas(64) T vals[W];
  O::store(vals, value);
  for (int k = 0; k < n; ++k) {
    if ((bad >> k) & 1u) {
      *cs.stage_out[k] = accurate(cs.stage_row[k], cs.stage_col[k]);
      ++cs.recomputed;
    } else {
      *cs.stage_out[k] = vals[k];
      ++cs.precise;
    }
  }
  cs.staged = 0;
}

/// Stages lane (row, col) of the prepared chains for the precise tier; flushes a full batch.
template <class T, class Accurate>
inline void stage_precise(WritheColumnScratch<T>& cs, const PreparedChains<T>& pc,
                          std::ptrdiff_t row, std::ptrdiff_t col, T* out,
                          const Accurate& accurate) {
  const int k = cs.staged;
  const T pts[12] = {pc.px[row],     pc.py[row],     pc.pz[row],     pc.px[row + 1],
                     pc.py[row + 1], pc.pz[row + 1], pc.qx[col],     pc.qy[col],
                     pc.qz[col],     pc.qx[col + 1], pc.qy[col + 1], pc.qz[col + 1]};
  for (int q = 0; q < 12; ++q) {
    cs.stage[q][k] = pts[q];
  }
  cs.stage_out[k] = out;
  cs.stage_row[k] = row;
  cs.stage_col[k] = col;
  cs.staged = k + 1;
  if (cs.staged == WritheColumnScratch<T>::width) {
    flush_precise(cs, accurate);
  }
}

/// Tiers 2-4 for the risky lanes `bits` of the vector starting at row i of a column (column
/// arrays c, d, sh; rows of the block start at i0; the column's entries at col).
template <class T, class Accurate>
inline void route_risky_lanes(WritheColumnScratch<T>& cs, const PreparedChains<T>& pc,
                              const T* c, const T* d, const T* sh, const ColumnSegment<T>& seg,
                              std::ptrdiff_t i0, std::ptrdiff_t j, T* col, std::ptrdiff_t i,
                              unsigned bits, const Accurate& accurate) {
  while (bits != 0u) {
    const std::ptrdiff_t r = i + simd::lowest_bit(bits);
    bits &= bits - 1u;
    if (pc.row_bad(i0 + r)) {
      continue;
    }
    const LaneRoute route = alternate_lane<T>(c, d, sh, seg, r, &col[r]);
    if (route == LaneRoute::alternate) {
      ++cs.alternate;
    } else if (route == LaneRoute::precise && precise_tier_enabled) {
      stage_precise(cs, pc, i0 + r, j, &col[r], accurate);
    } else {
      col[r] = accurate(i0 + r, j);
      ++cs.recomputed;
    }
  }
}

TOPOCOORDS_KERNEL_NAMESPACE_END

#endif  // per-pass guard
