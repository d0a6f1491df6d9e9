// topocoords/detail/writhe_gradient_kernel.hpp — batched gradients of writhe matrices for float
// and double (the 12 non-zeros of each row of d vec(T)/d(points)). Not part of the public API:
// use topocoords/jacobian.hpp.
//
// The closed form is the one of segment_gli_gradient (topocoords/gli.hpp): with the corners of
// the parallelogram in loop order (detail/writhe_kernel.hpp) X00, X10, X11, X01 (= -r0 .. -r3 of
// gli.hpp), each edge k -> k+1 contributes the vector
//   e_k = (X_k x X_{k+1}) / (|X_k||X_{k+1}| + X_k . X_{k+1}),
// and dT/dr_k = -(e_{k-1} + e_k) / (4 pi |r_k|). Every edge joins two corners that share a point
// of one chain: the horizontal edges (p_i - q, p_{i+1} - q) belong to one point q of chain 2 and
// one segment of chain 1, the vertical edges (p_k - c, p_k - d) to one point of chain 1 and one
// segment of chain 2. So the edge vectors are computed once per point and column and shared by
// the two pairs that use them; per pair only the four sums, four scalings and the assembly
// remain (no division, no square root), branch-free and explicitly vectorised (detail/simd.hpp).
//
// An edge whose corners are nearly antiparallel (|X_k||X_{k+1}| + X_k . X_{k+1} below 1/64 of
// |X_k||X_{k+1}|, i.e. the origin close to that edge: an endpoint of one segment close to the
// other segment) or that has a vanishing corner (shared point) makes its pairs "risky": they are
// recomputed with segment_gli_gradient, whose denominators avoid the cancellation. Elsewhere
// the relative rounding error of each denominator is below 128 eps.
// Per-pass header (detail/kernel_pass.hpp): compiled once per kernel target.
#include "topocoords/detail/kernel_pass.hpp"
#if defined(TOPOCOORDS_PASS_WRITHE_GRADIENT_KERNEL) == defined(TOPOCOORDS_KERNEL_TOGGLE)
#ifdef TOPOCOORDS_PASS_WRITHE_GRADIENT_KERNEL
#undef TOPOCOORDS_PASS_WRITHE_GRADIENT_KERNEL
#else
#define TOPOCOORDS_PASS_WRITHE_GRADIENT_KERNEL
#endif

#include <Eigen/Core>

#include <algorithm>
#include <cstddef>
#include <limits>

#include "topocoords/detail/writhe_kernel.hpp"

TOPOCOORDS_KERNEL_NAMESPACE_BEGIN

/// Edge terms of one side's corners e_k = p_k - q (k < cnt, whole vectors): for the edge
/// (e_k, e_{k+1}), (e_k x e_{k+1}) / (|e_k||e_{k+1}| + e_k . e_{k+1}) and its flag (1 when
/// well-conditioned, else 0); and w_k = wscale / |e_k|. Reads and writes the side's arrays.
template <class T>
inline void horizontal_edge_pass(std::ptrdiff_t cnt, T* TOPOCOORDS_RESTRICT side, T wscale) {
  using O = KernelOps<T>;
  using V = typename O::V;
  using L = ColumnLayout<T>;
  constexpr std::ptrdiff_t W = O::width, S = L::stride;
  const V k_edge = O::set1(T(1) / T(64));
  const V one = O::set1(T(1)), zero = O::set1(T(0)), ws = O::set1(wscale);
  for (std::ptrdiff_t k = 0; k < cnt; k += W) {
    const T* e = side + k;
    const V x0 = O::load(e + L::ex * S), y0 = O::load(e + L::ey * S), z0 = O::load(e + L::ez * S);
    const V x1 = O::load(e + L::ex * S + 1), y1 = O::load(e + L::ey * S + 1);
    const V z1 = O::load(e + L::ez * S + 1);
    const V n0 = O::load(e + L::nrm * S);
    const V nn = O::mul(n0, O::load(e + L::nrm * S + 1));
    const V den = O::add(nn, O::load(e + L::hor * S));
    const auto good = O::gt(den, O::mul(k_edge, nn));
    const V inv = O::div(one, O::select(good, den, one));
    T* out = side + k;
    O::store(out + L::chx * S, O::mul(O::fmsub(y0, z1, O::mul(z0, y1)), inv));
    O::store(out + L::chy * S, O::mul(O::fmsub(z0, x1, O::mul(x0, z1)), inv));
    O::store(out + L::chz * S, O::mul(O::fmsub(x0, y1, O::mul(y0, x1)), inv));
    O::store(out + L::hok * S, O::select(good, one, zero));
    O::store(out + L::wgt * S, O::div(ws, O::select(O::gt(n0, zero), n0, one)));
  }
}

/// Vertical edges (a_k, b_k) = (p_k - c, p_k - d) of sides c and d: (a x b) / (|a||b| + a . b)
/// and the flags, into the shared arrays.
template <class T>
inline void vertical_edge_pass(std::ptrdiff_t cnt, const T* TOPOCOORDS_RESTRICT c,
                               const T* TOPOCOORDS_RESTRICT d, T* TOPOCOORDS_RESTRICT sh) {
  using O = KernelOps<T>;
  using V = typename O::V;
  using L = ColumnLayout<T>;
  constexpr std::ptrdiff_t W = O::width, S = L::stride;
  const V k_edge = O::set1(T(1) / T(64));
  const V one = O::set1(T(1)), zero = O::set1(T(0));
  for (std::ptrdiff_t k = 0; k < cnt; k += W) {
    const V x0 = O::load(c + L::ex * S + k), y0 = O::load(c + L::ey * S + k);
    const V z0 = O::load(c + L::ez * S + k);
    const V x1 = O::load(d + L::ex * S + k), y1 = O::load(d + L::ey * S + k);
    const V z1 = O::load(d + L::ez * S + k);
    const V nn = O::mul(O::load(c + L::nrm * S + k), O::load(d + L::nrm * S + k));
    const V den = O::add(nn, O::load(sh + L::ver * S + k));
    const auto good = O::gt(den, O::mul(k_edge, nn));
    const V inv = O::div(one, O::select(good, den, one));
    O::store(sh + L::cvx * S + k, O::mul(O::fmsub(y0, z1, O::mul(z0, y1)), inv));
    O::store(sh + L::cvy * S + k, O::mul(O::fmsub(z0, x1, O::mul(x0, z1)), inv));
    O::store(sh + L::cvz * S + k, O::mul(O::fmsub(x0, y1, O::mul(y0, x1)), inv));
    O::store(sh + L::vok * S + k, O::select(good, one, zero));
  }
}

/// Gradients of lanes i .. i + W - 1 into g[0..11] (values), returns the risky mask.
template <class O, class T>
TOPOCOORDS_SIMD_INLINE typename O::M gradient_lanes(const T* TOPOCOORDS_RESTRICT c,
                                                   const T* TOPOCOORDS_RESTRICT d,
                                                   const T* TOPOCOORDS_RESTRICT sh,
                                                   std::ptrdiff_t i, typename O::V* g) {
  using V = typename O::V;
  using L = ColumnLayout<T>;
  constexpr std::ptrdiff_t S = L::stride;
  const T* c0 = c + i;
  const T* d0 = d + i;
  const T* s0 = sh + i;
  // Edge vectors in loop order: e0 = X00->X10 (horizontal at c), e1 = X10->X11 (vertical at
  // point i+1), e2 = X11->X01 (horizontal at d, reversed), e3 = X01->X00 (vertical at i,
  // reversed).
  const V e0x = O::load(c0 + L::chx * S), e0y = O::load(c0 + L::chy * S);
  const V e0z = O::load(c0 + L::chz * S);
  const V e1x = O::load(s0 + L::cvx * S + 1), e1y = O::load(s0 + L::cvy * S + 1);
  const V e1z = O::load(s0 + L::cvz * S + 1);
  const V f2x = O::load(d0 + L::chx * S), f2y = O::load(d0 + L::chy * S);  // -e2
  const V f2z = O::load(d0 + L::chz * S);
  const V f3x = O::load(s0 + L::cvx * S), f3y = O::load(s0 + L::cvy * S);  // -e3
  const V f3z = O::load(s0 + L::cvz * S);
  // dT/dr_k = w_k (e_{k-1} + e_k), w_k = -scale / (4 pi |X_k|) with the sign of r_k = -X_k.
  const V wa = O::load(c0 + L::wgt * S), wb = O::load(c0 + L::wgt * S + 1);
  const V wc = O::load(d0 + L::wgt * S + 1), wd = O::load(d0 + L::wgt * S);
  const V r0x = O::mul(wa, O::sub(e0x, f3x)), r0y = O::mul(wa, O::sub(e0y, f3y)),
          r0z = O::mul(wa, O::sub(e0z, f3z));
  const V r1x = O::mul(wb, O::add(e0x, e1x)), r1y = O::mul(wb, O::add(e0y, e1y)),
          r1z = O::mul(wb, O::add(e0z, e1z));
  const V r2x = O::mul(wc, O::sub(e1x, f2x)), r2y = O::mul(wc, O::sub(e1y, f2y)),
          r2z = O::mul(wc, O::sub(e1z, f2z));
  const V r3x = O::mul(wd, O::add(f2x, f3x)), r3y = O::mul(wd, O::add(f2y, f3y)),
          r3z = O::mul(wd, O::add(f2z, f3z));
  // r0 = c - a, r1 = c - b, r2 = d - b, r3 = d - a; r3 above is -wd (e2 + e3).
  g[0] = O::neg(O::sub(r0x, r3x));
  g[1] = O::neg(O::sub(r0y, r3y));
  g[2] = O::neg(O::sub(r0z, r3z));
  g[3] = O::neg(O::add(r1x, r2x));
  g[4] = O::neg(O::add(r1y, r2y));
  g[5] = O::neg(O::add(r1z, r2z));
  g[6] = O::add(r0x, r1x);
  g[7] = O::add(r0y, r1y);
  g[8] = O::add(r0z, r1z);
  g[9] = O::sub(r2x, r3x);
  g[10] = O::sub(r2y, r3y);
  g[11] = O::sub(r2z, r3z);
  const V good = O::min(O::min(O::load(c0 + L::hok * S), O::load(d0 + L::hok * S)),
                        O::min(O::load(s0 + L::vok * S), O::load(s0 + L::vok * S + 1)));
  return O::lt(good, O::set1(T(0.5)));
}

/// One column of gradients: rows i < ni. g[q] points at column q (0..11) of the gradient block
/// for this column's first row. Collects the risky vectors; returns their count.
template <class T>
inline std::ptrdiff_t gradient_column_kernel(std::ptrdiff_t ni, const T* TOPOCOORDS_RESTRICT c,
                                             const T* TOPOCOORDS_RESTRICT d,
                                             const T* TOPOCOORDS_RESTRICT sh, T* const* g,
                                             std::int32_t* TOPOCOORDS_RESTRICT chunks,
                                             std::uint32_t* TOPOCOORDS_RESTRICT chunk_bits) {
  using O = KernelOps<T>;
  using V = typename O::V;
  constexpr std::ptrdiff_t W = O::width;
  T* const g0 = g[0];
  const std::ptrdiff_t ldg = g[1] - g[0];  // the 12 columns are equally spaced
  std::ptrdiff_t nr = 0;
  for (std::ptrdiff_t i = 0; i < ni; i += W) {
    V v[12];
    unsigned bits = O::bits(gradient_lanes<O, T>(c, d, sh, i, v));
    if (i + W <= ni) {
      for (int q = 0; q < 12; ++q) {
        O::store(g0 + q * ldg + i, v[q]);
      }
    } else {
      const int rem = static_cast<int>(ni - i);
      for (int q = 0; q < 12; ++q) {
        O::store_first(g0 + q * ldg + i, v[q], rem);
      }
      bits &= (1u << rem) - 1u;
    }
    if (bits != 0u) {
      chunks[nr] = static_cast<std::int32_t>(i);
      chunk_bits[nr] = bits;
      ++nr;
    }
  }
  return nr;
}

/// The gradient columns of batched_writhe_gradients from the prepared chains (n1 x n2 pairs):
/// the part that does not depend on the caller's matrix types (as writhe_columns).
template <class T, class Accurate>
inline void gradient_columns(const PreparedChains<T>& pc, std::ptrdiff_t n1, std::ptrdiff_t n2,
                             bool self, T* G, std::ptrdiff_t ldg, WritheScratch<T>& ws,
                             const Accurate& accurate, const ParallelSettings& par) {
  const std::ptrdiff_t pairs = self ? n1 * (n1 - 1) / 2 : n1 * n2;
  const std::ptrdiff_t tasks = task_count(par, pairs, n2);
  const std::ptrdiff_t slots = slot_count(par, tasks);
  ws.resize_slots(slots);
  for (std::ptrdiff_t k = 0; k < slots; ++k) {
    ws.slots[static_cast<std::size_t>(k)].reset_counts();
  }
  // w = -(1 / (4 pi)) * scale / |X|: gradients in the caller's units.
  const T wscale = T(-0.0795774715459476678844418816862571810L) * pc.scale;
  constexpr std::ptrdiff_t B = WritheKernelTraits<T>::block;
  auto run = [&](std::ptrdiff_t t, std::ptrdiff_t slot) {
    WritheColumnScratch<T>& cs = ws.slots[static_cast<std::size_t>(slot)];
    T* sh = cs.shared();
    T buf[12];
    const std::ptrdiff_t jb = task_column(t, tasks, n2, self);
    const std::ptrdiff_t je = task_column(t + 1, tasks, n2, self);
    for (std::ptrdiff_t i0 = 0; i0 < n1; i0 += B) {
      const std::ptrdiff_t i1 = std::min(n1, i0 + B);
      const std::ptrdiff_t cnt = i1 - i0 + 1;
      const std::ptrdiff_t j0 = std::max(jb, self ? i0 + 2 : std::ptrdiff_t(0));
      if (j0 >= je) {
        continue;
      }
      int cur = 0;
      corner_pass<T>(cnt, pc.px + i0, pc.py + i0, pc.pz + i0, pc.qx[j0], pc.qy[j0], pc.qz[j0],
                     cs.side(cur), nullptr, sh);
      horizontal_edge_pass<T>(cnt, cs.side(cur), wscale);
      for (std::ptrdiff_t j = j0; j < je; ++j) {
        const int nxt = 1 - cur;
        T* c = cs.side(cur);
        T* d = cs.side(nxt);
        corner_pass<T>(cnt, pc.px + i0, pc.py + i0, pc.pz + i0, pc.qx[j + 1], pc.qy[j + 1],
                       pc.qz[j + 1], d, c, sh);
        horizontal_edge_pass<T>(cnt, d, wscale);
        vertical_edge_pass<T>(cnt, c, d, sh);
        const std::ptrdiff_t ni = (self ? std::min(i1, j - 1) : i1) - i0;
        const std::ptrdiff_t row0 = i0 + n1 * j;
        T* g[12];
        for (int q = 0; q < 12; ++q) {
          g[q] = G + q * ldg + row0;
        }
        const std::ptrdiff_t nr = gradient_column_kernel<T>(ni, c, d, sh, g, cs.risky_chunk.data(),
                                                            cs.risky_bits.data());
        const bool col_bad = pc.col_bad(j);
        if (col_bad || pc.any_bad1) {
          for (std::ptrdiff_t i = 0; i < ni; ++i) {
            if (col_bad || pc.row_bad(i0 + i)) {
              for (int q = 0; q < 12; ++q) {
                g[q][i] = std::numeric_limits<T>::quiet_NaN();
              }
            }
          }
        }
        if (!col_bad) {
          for (std::ptrdiff_t r = 0; r < nr; ++r) {
            const std::ptrdiff_t base = cs.risky_chunk[static_cast<std::size_t>(r)];
            unsigned bits = cs.risky_bits[static_cast<std::size_t>(r)];
            while (bits != 0u) {
              const std::ptrdiff_t i = base + simd::lowest_bit(bits);
              bits &= bits - 1u;
              if (pc.row_bad(i0 + i)) {
                continue;
              }
              accurate(i0 + i, j, buf);
              for (int q = 0; q < 12; ++q) {
                g[q][i] = buf[q];
              }
              ++cs.recomputed;
            }
          }
        }
        cur = nxt;
      }
    }
  };
  run_tasks(par, tasks, run);
  for (std::ptrdiff_t k = 0; k < slots; ++k) {
    ws.last_recomputed += ws.slots[static_cast<std::size_t>(k)].recomputed;
  }
}

/// Gradients of the writhe matrix of P1 (3 x N1) and P2 (3 x N2) into the column-major
/// (n1*n2) x 12 block `G` (leading dimension ldg = n1*n2): row i + n1*j. With self = true
/// (P2 is P1) only the rows of pairs i < j - 1 are written. accurate(i, j, out12) recomputes one
/// row with segment_gli_gradient. par as for batched_writhe.
template <class T, class D1, class D2, class Accurate>
inline void batched_writhe_gradients(KernelPass, const Eigen::MatrixBase<D1>& P1,
                                     const Eigen::MatrixBase<D2>& P2, bool self, T* G,
                                     std::ptrdiff_t ldg, WritheScratch<T>& ws,
                                     const Accurate& accurate, const ParallelSettings& par) {
  PreparedChains<T> pc{};
  if (start_call(P1, P2, self, ws, pc)) {
    gradient_columns<T>(pc, P1.cols() - 1, P2.cols() - 1, self, G, ldg, ws, accurate, par);
  }
}

TOPOCOORDS_KERNEL_NAMESPACE_END

#endif  // per-pass guard
