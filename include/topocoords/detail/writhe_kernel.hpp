// topocoords/detail/writhe_kernel.hpp — the batched writhe-matrix kernel for float and double,
// explicitly vectorised with detail/simd.hpp. Not part of the public API: use
// topocoords/writhe.hpp. docs/math.md §7 has the method and the accuracy argument,
// docs/performance.md the measurements.
//
// For segment a->b of chain 1 and c->d of chain 2 the corners of the parallelogram
// {g1(s) - g2(t)} are (loop order) X00 = a - c, X10 = b - c, X11 = b - d, X01 = a - d, and
// T = Omega / (4 pi). Split along the diagonal X00-X11 into two triangles with the shared
// Van Oosterom–Strackee numerator N and denominators D1, D2,
// Omega / 2 = atan2(N (D1 + D2), D1 D2 - N^2): one atan2 per pair (detail/writhe_pair.hpp).
// Corners, their norms and the dot products of corners that share a point are computed once per
// point and column. Ill-conditioned ("risky") lanes go through the tiers of
// detail/writhe_fallback.hpp: the other diagonal, double-double, segment_gli.
//
// This file drives the columns: row blocks of the array path, the register path for chains of
// at most one vector of points, and the split into tasks (ParallelSettings). Every entry is
// computed by the same vector arithmetic whatever its position (tails are padded lanes, not a
// scalar loop), so results do not depend on blocks, tasks or threads. Points with a non-finite
// coordinate are replaced by 0 and the entries of their segments set to NaN at the end, as
// segment_gli gives them.
// Per-pass header (detail/kernel_pass.hpp): compiled once per kernel target.
#include "topocoords/detail/kernel_pass.hpp"
#if defined(TOPOCOORDS_PASS_WRITHE_KERNEL) == defined(TOPOCOORDS_KERNEL_TOGGLE)
#ifdef TOPOCOORDS_PASS_WRITHE_KERNEL
#undef TOPOCOORDS_PASS_WRITHE_KERNEL
#else
#define TOPOCOORDS_PASS_WRITHE_KERNEL
#endif

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>

#include "topocoords/detail/parallel.hpp"
#include "topocoords/detail/simd.hpp"
#include "topocoords/detail/writhe_fallback.hpp"
#include "topocoords/detail/writhe_pair.hpp"
#include "topocoords/detail/writhe_scratch.hpp"

TOPOCOORDS_KERNEL_NAMESPACE_BEGIN

/// NaN for the entries of segments that touch a non-finite point (rows i < ni of the block).
template <class T>
inline void mark_non_finite(const PreparedChains<T>& pc, std::ptrdiff_t i0, std::ptrdiff_t j,
                            std::ptrdiff_t ni, T* col) {
  if (pc.col_bad(j)) {
    std::fill_n(col, ni, std::numeric_limits<T>::quiet_NaN());
  } else if (pc.any_bad1) {
    for (std::ptrdiff_t i = 0; i < ni; ++i) {
      if (pc.row_bad(i0 + i)) {
        col[i] = std::numeric_limits<T>::quiet_NaN();
      }
    }
  }
}

/// The corners of all rows (one vector: N1 <= W points) at point q, kept in registers: e = p - q,
/// e1 = p_{+1} - q, |e|, |e_{+1}| and e . e1 — the values corner_pass stores for one vector.
template <class O>
struct RegisterSide {
  typename O::V x, y, z, x1, y1, z1, n, n1, h;
};

template <class O, class T>
TOPOCOORDS_SIMD_INLINE RegisterSide<O> register_side(const typename O::V* p, const typename O::V* p1,
                                                     T qx, T qy, T qz) {
  RegisterSide<O> r;
  const typename O::V vx = O::set1(qx), vy = O::set1(qy), vz = O::set1(qz);
  r.x = O::sub(p[0], vx);
  r.y = O::sub(p[1], vy);
  r.z = O::sub(p[2], vz);
  r.x1 = O::sub(p1[0], vx);
  r.y1 = O::sub(p1[1], vy);
  r.z1 = O::sub(p1[2], vz);
  r.n = O::sqrt(O::fmadd(r.z, r.z, O::fmadd(r.y, r.y, O::mul(r.x, r.x))));
  r.n1 = O::shift1(r.n, r.n);  // lane W-1 (a padding row) is garbage
  r.h = O::fmadd(r.z, r.z1, O::fmadd(r.y, r.y1, O::mul(r.x, r.x1)));
  return r;
}

/// Writes a register side into side array block `dst` of a task's column arrays (for the tiers).
template <class O, class T>
TOPOCOORDS_SIMD_INLINE void spill_side(const RegisterSide<O>& r, T* dst) {
  using L = ColumnLayout<T>;
  constexpr std::ptrdiff_t S = L::stride;
  O::store(dst + L::ex * S, r.x);
  O::store(dst + L::ey * S, r.y);
  O::store(dst + L::ez * S, r.z);
  O::store(dst + L::nrm * S, r.n);
  O::store(dst + L::hor * S, r.h);
}

/// batched_writhe for chain 1 of at most W points (the per-frame sizes of characters): every
/// column in registers, no per-column arrays, passes or calls; the same arithmetic as the
/// array path, so the same bits. Risky lanes spill the column to the arrays for the tiers.
template <class T, class Accurate>
inline void small_writhe(const PreparedChains<T>& pc, std::ptrdiff_t n1, std::ptrdiff_t n2,
                         bool self, T* out, std::ptrdiff_t ld, WritheColumnScratch<T>& cs,
                         const Accurate& accurate) {
  using O = KernelOps<T>;
  using V = typename O::V;
  using L = ColumnLayout<T>;
  constexpr std::ptrdiff_t S = L::stride;
  const std::ptrdiff_t j0 = self ? 2 : 0;
  if (j0 >= n2) {
    return;
  }
  const V p[3] = {O::load(pc.px), O::load(pc.py), O::load(pc.pz)};
  const V p1[3] = {O::load(pc.px + 1), O::load(pc.py + 1), O::load(pc.pz + 1)};
  PairInputs<O> in;
  in.ux = O::load(pc.ux);
  in.uy = O::load(pc.uy);
  in.uz = O::load(pc.uz);
  in.un = O::load(pc.un);
  RegisterSide<O> cur = register_side<O, T>(p, p1, pc.qx[j0], pc.qy[j0], pc.qz[j0]);
  for (std::ptrdiff_t j = j0; j < n2; ++j) {
    const RegisterSide<O> nxt = register_side<O, T>(p, p1, pc.qx[j + 1], pc.qy[j + 1], pc.qz[j + 1]);
    const V v0 = O::fmadd(cur.z, nxt.z, O::fmadd(cur.y, nxt.y, O::mul(cur.x, nxt.x)));
    in.x00 = cur.x;
    in.y00 = cur.y;
    in.z00 = cur.z;
    in.x10 = cur.x1;
    in.y10 = cur.y1;
    in.z10 = cur.z1;
    in.x11 = nxt.x1;
    in.y11 = nxt.y1;
    in.z11 = nxt.z1;
    in.x01 = nxt.x;
    in.y01 = nxt.y;
    in.z01 = nxt.z;
    in.n00 = cur.n;
    in.n10 = cur.n1;
    in.n11 = nxt.n1;
    in.n01 = nxt.n;
    in.h0 = cur.h;
    in.h1 = nxt.h;
    in.v0 = v0;
    in.v1 = O::shift1(v0, v0);
    const ColumnSegment<T> seg = column_segment(pc, j);
    const std::ptrdiff_t ni = self ? std::min(n1, j - 1) : n1;
    T* col = out + j * ld;
    V value;
    typename O::M hard;
    const unsigned bits =
        O::bits(pair_formula<O, T>(in, seg, false, &value, &hard)) & ((1u << ni) - 1u);
    O::store_first(col, value, static_cast<int>(ni));
    if (bits != 0u && !pc.col_bad(j)) {
      T* c = cs.side(0);
      T* d = cs.side(1);
      T* sh = cs.shared();
      spill_side<O, T>(cur, c);
      spill_side<O, T>(nxt, d);
      O::store(sh + L::ver * S, v0);
      O::store(sh + L::ux * S, in.ux);
      O::store(sh + L::uy * S, in.uy);
      O::store(sh + L::uz * S, in.uz);
      O::store(sh + L::un * S, in.un);
      route_risky_lanes(cs, pc, c, d, sh, seg, 0, j, col, 0, bits, accurate);
    }
    mark_non_finite(pc, 0, j, ni, col);
    cur = nxt;
  }
  flush_precise(cs, accurate);
}

/// Copies chain 1's segment vectors of rows i0 .. i0 + cnt (whole vectors) into the shared
/// arrays of a task's column scratch.
template <class T>
inline void load_block_segments(const PreparedChains<T>& pc, std::ptrdiff_t i0,
                                std::ptrdiff_t cnt, T* sh) {
  using O = KernelOps<T>;
  using L = ColumnLayout<T>;
  constexpr std::ptrdiff_t W = O::width, S = L::stride;
  for (std::ptrdiff_t k = 0; k < cnt; k += W) {
    O::store(sh + L::ux * S + k, O::load(pc.ux + i0 + k));
    O::store(sh + L::uy * S + k, O::load(pc.uy + i0 + k));
    O::store(sh + L::uz * S + k, O::load(pc.uz + i0 + k));
    O::store(sh + L::un * S + k, O::load(pc.un + i0 + k));
  }
}

/// The columns of batched_writhe from the prepared chains (n1 x n2 entries; self as there): the
/// part that does not depend on the caller's matrix types, instantiated once per scalar type,
/// target and Accurate (detail/writhe_dispatch.hpp passes a type-erased AccurateEntry).
template <class T, class Accurate>
inline void writhe_columns(const PreparedChains<T>& pc, std::ptrdiff_t n1, std::ptrdiff_t n2,
                           bool self, T* out, std::ptrdiff_t ld, WritheScratch<T>& ws,
                           const Accurate& accurate, const ParallelSettings& par) {
  const std::ptrdiff_t N1 = n1 + 1;
  const std::ptrdiff_t pairs = self ? n1 * (n1 - 1) / 2 : n1 * n2;
  const std::ptrdiff_t tasks = task_count(par, pairs, n2);
  const std::ptrdiff_t slots = slot_count(par, tasks);
  ws.resize_slots(slots);
  for (std::ptrdiff_t k = 0; k < slots; ++k) {
    ws.slots[static_cast<std::size_t>(k)].reset_counts();
  }
  if (N1 <= KernelOps<T>::width && tasks == 1) {
    WritheColumnScratch<T>& cs = ws.slots[0];
    small_writhe(pc, n1, n2, self, out, ld, cs, accurate);
    ws.last_recomputed = cs.recomputed;
    ws.last_alternate = cs.alternate;
    ws.last_precise = cs.precise;
    return;
  }
  constexpr std::ptrdiff_t B = WritheKernelTraits<T>::block;
  auto run = [&](std::ptrdiff_t t, std::ptrdiff_t slot) {
    WritheColumnScratch<T>& cs = ws.slots[static_cast<std::size_t>(slot)];
    T* sh = cs.shared();
    const std::ptrdiff_t jb = task_column(t, tasks, n2, self);
    const std::ptrdiff_t je = task_column(t + 1, tasks, n2, self);
    for (std::ptrdiff_t i0 = 0; i0 < n1; i0 += B) {
      const std::ptrdiff_t i1 = std::min(n1, i0 + B);
      const std::ptrdiff_t cnt = i1 - i0 + 1;  // points i0 .. i1
      const std::ptrdiff_t j0 = std::max(jb, self ? i0 + 2 : std::ptrdiff_t(0));
      if (j0 >= je) {
        continue;
      }
      load_block_segments(pc, i0, cnt, sh);
      int cur = 0;  // side `cur` holds the corners at q_j
      corner_pass<T>(cnt, pc.px + i0, pc.py + i0, pc.pz + i0, pc.qx[j0], pc.qy[j0], pc.qz[j0],
                     cs.side(cur), nullptr, sh);
      for (std::ptrdiff_t j = j0; j < je; ++j) {
        const int nxt = 1 - cur;
        T* c = cs.side(cur);
        T* d = cs.side(nxt);
        corner_pass<T>(cnt, pc.px + i0, pc.py + i0, pc.pz + i0, pc.qx[j + 1], pc.qy[j + 1],
                       pc.qz[j + 1], d, c, sh);
        const std::ptrdiff_t ni = (self ? std::min(i1, j - 1) : i1) - i0;
        const ColumnSegment<T> seg = column_segment(pc, j);
        T* col = out + j * ld + i0;
        const std::ptrdiff_t nr = column_kernel<T>(ni, c, d, sh, seg, col, cs.risky_chunk.data(),
                                                   cs.risky_bits.data());
        if (nr > 0 && !pc.col_bad(j)) {
          for (std::ptrdiff_t r = 0; r < nr; ++r) {
            route_risky_lanes(cs, pc, c, d, sh, seg, i0, j, col,
                              cs.risky_chunk[static_cast<std::size_t>(r)],
                              cs.risky_bits[static_cast<std::size_t>(r)], accurate);
          }
        }
        mark_non_finite(pc, i0, j, ni, col);
        cur = nxt;
      }
    }
    flush_precise(cs, accurate);
  };
  run_tasks(par, tasks, run);
  for (std::ptrdiff_t k = 0; k < slots; ++k) {
    ws.last_recomputed += ws.slots[static_cast<std::size_t>(k)].recomputed;
    ws.last_alternate += ws.slots[static_cast<std::size_t>(k)].alternate;
    ws.last_precise += ws.slots[static_cast<std::size_t>(k)].precise;
  }
}

/// Fills the n1 x n2 matrix at `out` (column-major, leading dimension ld) with the writhe matrix
/// of P1 (3 x N1) and P2 (3 x N2); or, with self = true (P2 is P1), its strict upper triangle
/// without the first superdiagonal (pairs i < j - 1); the caller fills the rest.
/// accurate(i, j) recomputes one entry with the scalar kernel. par splits large matrices into
/// column blocks run as tasks (results identical to the serial ones).
template <class T, class D1, class D2, class Accurate>
inline void batched_writhe(KernelPass, const Eigen::MatrixBase<D1>& P1,
                           const Eigen::MatrixBase<D2>& P2, bool self, T* out, std::ptrdiff_t ld,
                           WritheScratch<T>& ws, const Accurate& accurate,
                           const ParallelSettings& par) {
  PreparedChains<T> pc{};
  if (start_call(P1, P2, self, ws, pc)) {
    writhe_columns<T>(pc, P1.cols() - 1, P2.cols() - 1, self, out, ld, ws, accurate, par);
  }
}

TOPOCOORDS_KERNEL_NAMESPACE_END

#endif  // per-pass guard
