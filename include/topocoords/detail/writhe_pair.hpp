// topocoords/detail/writhe_pair.hpp — the fast two-triangle formula of the batched writhe kernel
// on W lanes: the corner pass of one column, the inputs of a vector of pairs, the formula with its
// risk test, and one column of T. Not part of the public API; docs/math.md §7 has the method.
// Per-pass header (detail/kernel_pass.hpp): compiled once per kernel target.
#include "topocoords/detail/kernel_pass.hpp"
#if defined(TOPOCOORDS_PASS_WRITHE_PAIR) == defined(TOPOCOORDS_KERNEL_TOGGLE)
#ifdef TOPOCOORDS_PASS_WRITHE_PAIR
#undef TOPOCOORDS_PASS_WRITHE_PAIR
#else
#define TOPOCOORDS_PASS_WRITHE_PAIR
#endif

#include <cmath>
#include <cstddef>
#include <cstdint>

#include "topocoords/detail/simd.hpp"
#include "topocoords/detail/simd_atan.hpp"
#include "topocoords/detail/writhe_scratch.hpp"

TOPOCOORDS_KERNEL_NAMESPACE_BEGIN

/// Corners e_k = p_k - q for k < cnt (rounded up to whole vectors) into side `d`: their norms,
/// the dot products e_k . e_{k+1}; with c (the side of the column's other point, else null)
/// also c_k . e_k into the shared array ver.
template <class T>
inline void corner_pass(std::ptrdiff_t cnt, const T* TOPOCOORDS_RESTRICT px,
                        const T* TOPOCOORDS_RESTRICT py, const T* TOPOCOORDS_RESTRICT pz, T qx_s,
                        T qy_s, T qz_s, T* TOPOCOORDS_RESTRICT d, const T* TOPOCOORDS_RESTRICT c,
                        T* TOPOCOORDS_RESTRICT sh) {
  using O = KernelOps<T>;
  using V = typename O::V;
  using L = ColumnLayout<T>;
  constexpr std::ptrdiff_t W = O::width, S = L::stride;
  const V qx = O::set1(qx_s), qy = O::set1(qy_s), qz = O::set1(qz_s);
  for (std::ptrdiff_t k = 0; k < cnt; k += W) {
    const V x = O::sub(O::load(px + k), qx);
    const V y = O::sub(O::load(py + k), qy);
    const V z = O::sub(O::load(pz + k), qz);
    const V x1 = O::sub(O::load(px + k + 1), qx);
    const V y1 = O::sub(O::load(py + k + 1), qy);
    const V z1 = O::sub(O::load(pz + k + 1), qz);
    O::store(d + L::ex * S + k, x);
    O::store(d + L::ey * S + k, y);
    O::store(d + L::ez * S + k, z);
    O::store(d + L::nrm * S + k, O::sqrt(O::fmadd(z, z, O::fmadd(y, y, O::mul(x, x)))));
    O::store(d + L::hor * S + k, O::fmadd(z, z1, O::fmadd(y, y1, O::mul(x, x1))));
    if (c != nullptr) {
      const V cx = O::load(c + L::ex * S + k), cy = O::load(c + L::ey * S + k);
      const V cz = O::load(c + L::ez * S + k);
      O::store(sh + L::ver * S + k, O::fmadd(cz, z, O::fmadd(cy, y, O::mul(cx, x))));
    }
  }
}

/// Segment d - c of chain 2 (the current column) and its length.
template <class T>
struct ColumnSegment {
  T vx, vy, vz, vn;
};

/// What the two-triangle formula reads for W lanes: the corners X00 = p_i - c, X10 = p_{i+1} - c,
/// X11 = p_{i+1} - d, X01 = p_i - d, their norms, the dot products of corners that share a point
/// (h0 = X00.X10, h1 = X11.X01, v0 = X00.X01, v1 = X10.X11) and the row segment u = p_{i+1} - p_i.
template <class O>
struct PairInputs {
  typename O::V x00, y00, z00, x10, y10, z10, x11, y11, z11, x01, y01, z01;
  typename O::V n00, n10, n11, n01, h0, h1, v0, v1, ux, uy, uz, un;
};

/// The inputs of lanes i .. i + W - 1 from a task's column arrays (side c: corners at c, side d:
/// at d; sh: the shared arrays).
template <class O, class T>
TOPOCOORDS_SIMD_INLINE PairInputs<O> load_pair_inputs(const T* TOPOCOORDS_RESTRICT c,
                                                     const T* TOPOCOORDS_RESTRICT d,
                                                     const T* TOPOCOORDS_RESTRICT sh,
                                                     std::ptrdiff_t i) {
  using L = ColumnLayout<T>;
  constexpr std::ptrdiff_t S = L::stride;
  const T* c0 = c + i;
  const T* d0 = d + i;
  const T* s0 = sh + i;
  PairInputs<O> in;
  in.x00 = O::load(c0 + L::ex * S);
  in.y00 = O::load(c0 + L::ey * S);
  in.z00 = O::load(c0 + L::ez * S);
  in.x10 = O::load(c0 + L::ex * S + 1);
  in.y10 = O::load(c0 + L::ey * S + 1);
  in.z10 = O::load(c0 + L::ez * S + 1);
  in.x11 = O::load(d0 + L::ex * S + 1);
  in.y11 = O::load(d0 + L::ey * S + 1);
  in.z11 = O::load(d0 + L::ez * S + 1);
  in.x01 = O::load(d0 + L::ex * S);
  in.y01 = O::load(d0 + L::ey * S);
  in.z01 = O::load(d0 + L::ez * S);
  in.n00 = O::load(c0 + L::nrm * S);
  in.n10 = O::load(c0 + L::nrm * S + 1);
  in.n11 = O::load(d0 + L::nrm * S + 1);
  in.n01 = O::load(d0 + L::nrm * S);
  in.h0 = O::load(c0 + L::hor * S);
  in.h1 = O::load(d0 + L::hor * S);
  in.v0 = O::load(s0 + L::ver * S);
  in.v1 = O::load(s0 + L::ver * S + 1);
  in.ux = O::load(s0 + L::ux * S);
  in.uy = O::load(s0 + L::uy * S);
  in.uz = O::load(s0 + L::uz * S);
  in.un = O::load(s0 + L::un * S);
  return in;
}

/// The two-triangle formula, split along X00-X11 (alt = false) or X10-X01 (alt = true): writes T
/// to *value and returns the risky-lane mask; *hard = the lanes that are risky because of a
/// vanishing corner or a crossing decided by rounding (for the routing of the tiers).
template <class O, class T>
TOPOCOORDS_SIMD_INLINE typename O::M pair_formula(const PairInputs<O>& in,
                                                 const ColumnSegment<T>& seg, bool alt,
                                                 typename O::V* value, typename O::M* hard) {
  using V = typename O::V;
  using M = typename O::M;
  using K = WritheKernelTraits<T>;
  const V &x00 = in.x00, &y00 = in.y00, &z00 = in.z00, &x10 = in.x10, &y10 = in.y10,
          &z10 = in.z10, &x11 = in.x11, &y11 = in.y11, &z11 = in.z11, &x01 = in.x01,
          &y01 = in.y01, &z01 = in.z01;
  const V &n00 = in.n00, &n10 = in.n10, &n11 = in.n11, &n01 = in.n01;
  const V &h0 = in.h0, &h1 = in.h1, &v0 = in.v0, &v1 = in.v1;
  V d1, d2, m1, m2;
  if (!alt) {
    // Triangles (X00, X10, X11) and (X00, X11, X01); g = X00 . X11.
    const V g = O::fmadd(z00, z11, O::fmadd(y00, y11, O::mul(x00, x11)));
    d1 = O::fmadd(n11, O::fmadd(n00, n10, h0), O::fmadd(g, n10, O::mul(v1, n00)));
    d2 = O::fmadd(n00, O::fmadd(n11, n01, h1), O::fmadd(g, n01, O::mul(v0, n11)));
    const V m = O::mul(n00, n11);
    m1 = O::mul(m, n10);
    m2 = O::mul(m, n01);
  } else {
    // Triangles (X10, X11, X01) and (X10, X01, X00); g = X10 . X01.
    const V g = O::fmadd(z10, z01, O::fmadd(y10, y01, O::mul(x10, x01)));
    d1 = O::fmadd(n01, O::fmadd(n10, n11, v1), O::fmadd(g, n11, O::mul(h1, n10)));
    d2 = O::fmadd(n00, O::fmadd(n10, n01, g), O::fmadd(h0, n01, O::mul(v0, n10)));
    const V m = O::mul(n10, n01);
    m1 = O::mul(m, n11);
    m2 = O::mul(m, n00);
  }
  // N = X_min . (u x v), X_min the corner of smallest norm.
  const M s1 = O::lt(n10, n00);
  const V xa = O::select(s1, x10, x00), ya = O::select(s1, y10, y00), za = O::select(s1, z10, z00);
  const V na = O::min(n10, n00);
  const M s2 = O::lt(n01, n11);
  const V xb = O::select(s2, x01, x11), yb = O::select(s2, y01, y11), zb = O::select(s2, z01, z11);
  const V nb = O::min(n01, n11);
  const M s3 = O::lt(nb, na);
  const V xm = O::select(s3, xb, xa), ym = O::select(s3, yb, ya), zm = O::select(s3, zb, za);
  const V nmin = O::min(na, nb);
  const V vx = O::set1(seg.vx), vy = O::set1(seg.vy), vz = O::set1(seg.vz);
  const V wx = O::fmsub(in.uy, vz, O::mul(in.uz, vy));
  const V wy = O::fmsub(in.uz, vx, O::mul(in.ux, vz));
  const V wz = O::fmsub(in.ux, vy, O::mul(in.uy, vx));
  const V nn = O::fmadd(zm, wz, O::fmadd(ym, wy, O::mul(xm, wx)));
  // Risky-lane test (WritheKernelTraits).
  const V en = O::mul(nmin, O::mul(in.un, O::set1(seg.vn)));
  const V s1e = O::add(m1, en), s2e = O::add(m2, en);
  const V nn2 = O::mul(nn, nn);
  const V k2 = O::set1(K::k2);
  const M bad1 = O::lt(O::mul(k2, O::fmadd(d1, d1, nn2)), O::mul(s1e, s1e));
  const M bad2 = O::lt(O::mul(k2, O::fmadd(d2, d2, nn2)), O::mul(s2e, s2e));
  const M tiny = O::lt(O::min(m1, m2), O::set1(K::tiny));
  const M side = O::m_and(O::lt(O::abs(nn), O::mul(O::set1(K::sign_eps), O::add(s1e, s2e))),
                          O::lt(O::min(d1, d2), O::set1(T(0))));
  const V y = O::mul(nn, O::add(d1, d2));
  const V x = O::fmsub(d1, d2, nn2);
  constexpr T inv_2pi = T(0.159154943091895335768883763372514362L);
  *value = O::mul(atan2_lanes<O, T>(y, x), O::set1(inv_2pi));
  *hard = O::m_or(tiny, side);
  return O::m_or(O::m_or(bad1, bad2), *hard);
}

/// pair_formula for lanes i .. i + W - 1 of a task's column arrays.
template <class O, class T>
TOPOCOORDS_SIMD_INLINE typename O::M pair_lanes(const T* TOPOCOORDS_RESTRICT c,
                                               const T* TOPOCOORDS_RESTRICT d,
                                               const T* TOPOCOORDS_RESTRICT sh,
                                               const ColumnSegment<T>& seg, std::ptrdiff_t i,
                                               bool alt, typename O::V* value,
                                               typename O::M* hard) {
  return pair_formula<O, T>(load_pair_inputs<O, T>(c, d, sh, i), seg, alt, value, hard);
}

/// One column of T: rows i < ni of the block against segment seg. Writes T to out[i] and
/// collects the vectors with risky lanes into cs.risky_chunk / risky_bits; returns their count.
template <class T>
inline std::ptrdiff_t column_kernel(std::ptrdiff_t ni, const T* TOPOCOORDS_RESTRICT c,
                                    const T* TOPOCOORDS_RESTRICT d,
                                    const T* TOPOCOORDS_RESTRICT sh, const ColumnSegment<T> seg,
                                    T* TOPOCOORDS_RESTRICT out, std::int32_t* TOPOCOORDS_RESTRICT chunks,
                                    std::uint32_t* TOPOCOORDS_RESTRICT chunk_bits) {
  using O = KernelOps<T>;
  using V = typename O::V;
  constexpr std::ptrdiff_t W = O::width;
  std::ptrdiff_t nr = 0;
  std::ptrdiff_t i = 0;
  typename O::M hard;
  for (; i + W <= ni; i += W) {
    V value;
    const unsigned bits = O::bits(pair_lanes<O, T>(c, d, sh, seg, i, false, &value, &hard));
    O::store(out + i, value);
    if (bits != 0u) {
      chunks[nr] = static_cast<std::int32_t>(i);
      chunk_bits[nr] = bits;
      ++nr;
    }
  }
  if (i < ni) {
    const int rem = static_cast<int>(ni - i);
    V value;
    const unsigned bits =
        O::bits(pair_lanes<O, T>(c, d, sh, seg, i, false, &value, &hard)) & ((1u << rem) - 1u);
    O::store_first(out + i, value, rem);
    if (bits != 0u) {
      chunks[nr] = static_cast<std::int32_t>(i);
      chunk_bits[nr] = bits;
      ++nr;
    }
  }
  return nr;
}

/// Segment j of chain 2.
template <class T>
inline ColumnSegment<T> column_segment(const PreparedChains<T>& pc, std::ptrdiff_t j) {
  return {pc.vx[j], pc.vy[j], pc.vz[j], pc.vn[j]};
}

TOPOCOORDS_KERNEL_NAMESPACE_END

#endif  // per-pass guard
