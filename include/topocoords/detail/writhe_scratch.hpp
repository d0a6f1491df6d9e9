// topocoords/detail/writhe_scratch.hpp — the SIMD operations per scalar type of the batched
// writhe kernels (KernelOps), their storage types at that width (detail/writhe_storage.hpp) and
// the loading of two chains (finite test, scale by a power of two, padding, segment vectors).
// Not part of the public API; detail/writhe_kernel.hpp is the kernel, docs/math.md §7 the
// method.
// Per-pass header (detail/kernel_pass.hpp): compiled once per kernel target.
#include "topocoords/detail/kernel_pass.hpp"
#if defined(TOPOCOORDS_PASS_WRITHE_SCRATCH) == defined(TOPOCOORDS_KERNEL_TOGGLE)
#ifdef TOPOCOORDS_PASS_WRITHE_SCRATCH
#undef TOPOCOORDS_PASS_WRITHE_SCRATCH
#else
#define TOPOCOORDS_PASS_WRITHE_SCRATCH
#endif

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "topocoords/detail/writhe_storage.hpp"
#include "topocoords/detail/simd.hpp"

TOPOCOORDS_KERNEL_NAMESPACE_BEGIN

/// The SIMD operations of the kernels for T (width 1 for scalar types without a batched kernel).
template <class T>
using KernelOps = typename std::conditional<is_fast_writhe_scalar<T>::value,
                                            typename simd::NativeOps<T>::type, simd::Ops1<T>>::type;

/// The type of this pass (detail/kernel_pass.hpp): the first argument of its entry points, so that
/// detail/writhe_dispatch.hpp names the pass to run by a value and argument-dependent lookup finds
/// that pass's batched_writhe / batched_writhe_gradients.
struct KernelPass {};

/// The storage types (detail/writhe_storage.hpp) at this pass's width.
template <class T>
using ColumnLayout = ColumnLayoutOf<T, KernelOps<T>::width>;
template <class T>
using WritheColumnScratch = WritheColumnScratchOf<T, KernelOps<T>::width>;
template <class T>
using WritheScratch = WritheScratchOf<T, KernelOps<T>::width>;

/// Copies a 3 x N point matrix into x, y, z (unscaled), marks non-finite points in bad and
/// replaces them by 0; returns the largest finite |coordinate| and sets any_bad. (bad is only
/// written when a point is non-finite: PreparedChains reads it only then.)
template <class T, class D>
inline T load_points(const Eigen::MatrixBase<D>& P, T* TOPOCOORDS_RESTRICT x,
                     T* TOPOCOORDS_RESTRICT y, T* TOPOCOORDS_RESTRICT z,
                     unsigned char* TOPOCOORDS_RESTRICT bad, bool& any_bad) {
  T m = T(0);
  // x - x is 0 for finite x and NaN for inf / NaN; the sum stays NaN once it is.
  T probe = T(0);
  const Eigen::Index n = P.cols();
  bool done = false;
  if constexpr ((D::Flags & Eigen::DirectAccessBit) != 0) {
    if (dense_3xN(P)) {
      // The 3N coordinates as one array: the finite test and the largest |coordinate| by
      // vectors, then the copy into x, y, z.
      using O = KernelOps<T>;
      constexpr std::ptrdiff_t W = O::width;
      const T* d = P.derived().data();
      const std::ptrdiff_t len = 3 * n;
      typename O::V vp = O::set1(T(0)), vm = O::set1(T(0));
      std::ptrdiff_t k = 0;
      for (; k + W <= len; k += W) {
        const typename O::V v = O::load(d + k);
        vp = O::add(vp, O::sub(v, v));
        vm = O::max(vm, O::abs(v));
      }
      alignas(64) T lp[W], lm[W];
      O::store(lp, vp);
      O::store(lm, vm);
      for (std::ptrdiff_t l = 0; l < W; ++l) {
        probe += lp[l];
        m = m < lm[l] ? lm[l] : m;
      }
      for (; k < len; ++k) {
        probe += d[k] - d[k];
        const T a = std::abs(d[k]);
        m = m < a ? a : m;
      }
      for (Eigen::Index c = 0; c < n; ++c) {
        x[c] = d[3 * c];
        y[c] = d[3 * c + 1];
        z[c] = d[3 * c + 2];
      }
      done = true;
    }
  }
  if (!done) {
    for (Eigen::Index k = 0; k < n; ++k) {
      const T a = P.coeff(0, k), b = P.coeff(1, k), c = P.coeff(2, k);
      probe += (a - a) + (b - b) + (c - c);
      x[k] = a;
      y[k] = b;
      z[k] = c;
      const T aa = std::abs(a), ab = std::abs(b), ac = std::abs(c);
      const T mk = aa < ab ? ab : aa;
      const T ml = mk < ac ? ac : mk;
      m = m < ml ? ml : m;
    }
  }
  any_bad = !(probe == T(0));
  if (!any_bad) {
    return m;
  }
  m = T(0);
  for (Eigen::Index k = 0; k < n; ++k) {
    const T a = x[k], b = y[k], c = z[k];
    const bool ok = (a - a) + (b - b) + (c - c) == T(0);
    bad[k] = static_cast<unsigned char>(ok ? 0 : 1);
    x[k] = ok ? a : T(0);
    y[k] = ok ? b : T(0);
    z[k] = ok ? c : T(0);
    const T mk = std::max(std::abs(x[k]), std::max(std::abs(y[k]), std::abs(z[k])));
    m = m < mk ? mk : m;
  }
  return m;
}

/// Loads both chains into the scratch (scaled by one power of two so that the largest finite
/// coordinate is in [1/2, 1), non-finite points replaced by 0 and marked), pads chain 1 with
/// copies of its last point and computes its segment vectors.
template <class T, class D1, class D2>
inline PreparedChains<T> prepare_points(const Eigen::MatrixBase<D1>& P1,
                                        const Eigen::MatrixBase<D2>& P2, bool self,
                                        WritheScratch<T>& ws) {
  using O = KernelOps<T>;
  constexpr std::ptrdiff_t W = O::width;
  const std::ptrdiff_t N1 = P1.cols(), N2 = P2.cols();
  const std::ptrdiff_t n1 = N1 - 1;
  ws.resize(N1, N2);
  PreparedChains<T> pc;
  T* px = ws.px.data();
  T* py = ws.py.data();
  T* pz = ws.pz.data();
  T* qx = ws.qx.data();
  T* qy = ws.qy.data();
  T* qz = ws.qz.data();
  T m = load_points<T>(P1, px, py, pz, ws.bad1.data(), pc.any_bad1);
  if (self) {
    std::copy_n(px, N1, qx);
    std::copy_n(py, N1, qy);
    std::copy_n(pz, N1, qz);
    std::copy_n(ws.bad1.data(), N1, ws.bad2.data());
    pc.any_bad2 = pc.any_bad1;
  } else {
    m = std::max(m, load_points<T>(P2, qx, qy, qz, ws.bad2.data(), pc.any_bad2));
  }
  const T scale = m > T(0) ? power_of_two_scale(m) : T(1);
  pc.scale = scale;
  // Pad both chains (2 W points) with their last point, then scale whole vectors: padding lanes
  // compute finite (non-denormal) garbage.
  for (T* a : {px, py, pz}) {
    const typename O::V last = O::set1(a[N1 - 1]);
    O::store(a + N1, last);
    O::store(a + N1 + W, last);
  }
  for (T* a : {qx, qy, qz}) {
    const typename O::V last = O::set1(a[N2 - 1]);
    O::store(a + N2, last);
    O::store(a + N2 + W, last);
  }
  const typename O::V s = O::set1(scale);
  for (std::ptrdiff_t k = 0; k < N1 + W; k += W) {
    O::store(px + k, O::mul(O::load(px + k), s));
    O::store(py + k, O::mul(O::load(py + k), s));
    O::store(pz + k, O::mul(O::load(pz + k), s));
  }
  for (std::ptrdiff_t k = 0; k < N2; k += W) {
    O::store(qx + k, O::mul(O::load(qx + k), s));
    O::store(qy + k, O::mul(O::load(qy + k), s));
    O::store(qz + k, O::mul(O::load(qz + k), s));
  }
  // Chain 2's segments d - c and their lengths (broadcast once per column).
  T* vx = ws.vx.data();
  T* vy = ws.vy.data();
  T* vz = ws.vz.data();
  T* vn = ws.vn.data();
  for (std::ptrdiff_t k = 0; k + 1 < N2; k += W) {
    const auto x = O::sub(O::load(qx + k + 1), O::load(qx + k));
    const auto y = O::sub(O::load(qy + k + 1), O::load(qy + k));
    const auto z = O::sub(O::load(qz + k + 1), O::load(qz + k));
    O::store(vx + k, x);
    O::store(vy + k, y);
    O::store(vz + k, z);
    O::store(vn + k, O::sqrt(O::fmadd(z, z, O::fmadd(y, y, O::mul(x, x)))));
  }
  pc.vx = vx;
  pc.vy = vy;
  pc.vz = vz;
  pc.vn = vn;
  T* ux = ws.ux.data();
  T* uy = ws.uy.data();
  T* uz = ws.uz.data();
  T* un = ws.un.data();
  for (std::ptrdiff_t k = 0; k < n1 + W; k += W) {
    const auto x = O::sub(O::load(px + k + 1), O::load(px + k));
    const auto y = O::sub(O::load(py + k + 1), O::load(py + k));
    const auto z = O::sub(O::load(pz + k + 1), O::load(pz + k));
    O::store(ux + k, x);
    O::store(uy + k, y);
    O::store(uz + k, z);
    O::store(un + k, O::sqrt(O::fmadd(z, z, O::fmadd(y, y, O::mul(x, x)))));
  }
  pc.px = px;
  pc.py = py;
  pc.pz = pz;
  pc.qx = qx;
  pc.qy = qy;
  pc.qz = qz;
  pc.ux = ux;
  pc.uy = uy;
  pc.uz = uz;
  pc.un = un;
  pc.bad1 = ws.bad1.data();
  pc.bad2 = ws.bad2.data();
  return pc;
}

/// The start of every kernel call: clears the scratch's fallback counts and, when both chains have
/// a segment, prepares them into pc (prepare_points). False when there is nothing to compute.
template <class T, class D1, class D2>
inline bool start_call(const Eigen::MatrixBase<D1>& P1, const Eigen::MatrixBase<D2>& P2, bool self,
                       WritheScratch<T>& ws, PreparedChains<T>& pc) {
  ws.last_recomputed = 0;
  ws.last_alternate = 0;
  ws.last_precise = 0;
  if (P1.cols() <= 1 || P2.cols() <= 1) {
    return false;
  }
  pc = prepare_points<T>(P1, P2, self, ws);
  return true;
}

TOPOCOORDS_KERNEL_NAMESPACE_END

#endif  // per-pass guard
