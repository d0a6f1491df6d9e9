// topocoords/detail/writhe_scratch.hpp — the storage and input preparation of the batched writhe
// kernels: thresholds, the SIMD width per scalar type, the per-task column arrays (one fixed
// stride, three base pointers), the workspace's scratch, and the loading of two chains (finite
// test, scale by a power of two, padding, segment vectors). Not part of the public API;
// detail/writhe_kernel.hpp is the kernel, docs/math.md §7 the method.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <cstring>
#include <limits>
#include <type_traits>
#include <vector>

#include "topocoords/detail/gli_kernel.hpp"  // prescale_factor
#include "topocoords/detail/simd.hpp"

namespace topocoords {
namespace detail {

template <class T>
struct is_fast_writhe_scalar : std::integral_constant<bool, std::is_same<T, float>::value ||
                                                                std::is_same<T, double>::value> {};

/// Thresholds of the risky-lane test. A split is ill-conditioned for a lane when, for one of its
/// triangles t, K^2 (N^2 + D_t^2) < (M_t + E_N)^2 (M_t = product of the triangle's corner norms,
/// E_N = |X_min||b-a||d-c| the scale of N's rounding error), when min(M1, M2) < tiny (a vanishing
/// corner, or corner products near underflow), or when |N| < sign_eps (M1 + M2 + 2 E_N) while a
/// triangle contains the origin's projection (D_t < 0: a crossing whose side is decided by
/// rounding). K = 16 keeps the error of an accepted lane below 1e-15 absolute in double.
template <class T>
struct WritheKernelTraits;
template <>
struct WritheKernelTraits<double> {
  static constexpr double k2 = 256.0;       // K^2, K = 16
  static constexpr double tiny = 0x1p-300;  // scaled coordinates are < 1
  static constexpr double sign_eps = 64.0 * std::numeric_limits<double>::epsilon();
  static constexpr std::ptrdiff_t block = 256;  // rows per block: ~30 KB of per-column arrays
  // The precise tier (double-double): K = 2^45, sign test at 2^-96.
  static constexpr double precise_k2 = 0x1p90;
  static constexpr double precise_sign_eps = 0x1p-96;
};
template <>
struct WritheKernelTraits<float> {
  static constexpr float k2 = 256.0f;
  static constexpr float tiny = 0x1p-40f;
  static constexpr float sign_eps = 64.0f * std::numeric_limits<float>::epsilon();
  static constexpr std::ptrdiff_t block = 512;
  static constexpr float precise_k2 = 0x1p40f;  // float-float: K = 2^20
  static constexpr float precise_sign_eps = 0x1p-44f;
};

template <class T>
using AlignedVector = std::vector<T, Eigen::aligned_allocator<T>>;

/// The SIMD operations of the kernels for T (width 1 for scalar types without a batched kernel).
template <class T>
using KernelOps = typename std::conditional<is_fast_writhe_scalar<T>::value,
                                            typename simd::NativeOps<T>::type, simd::Ops1<T>>::type;

/// Layout of the per-task arrays of one row block and one column: every array has the fixed
/// stride block + 2 W (so that the kernels address all of them from three base pointers with
/// constant offsets). Two "sides" (the corners at the column's points c and d; they swap roles
/// from one column to the next) and the arrays shared by both.
template <class T>
struct ColumnLayout {
  static constexpr std::ptrdiff_t width = KernelOps<T>::width;
  static constexpr std::ptrdiff_t stride = WritheKernelTraits<T>::block + 2 * width;
  // Per side: corners p_k - q, their norms, (p_k - q).(p_{k+1} - q); for the gradient kernel the
  // horizontal edge vectors, their well-conditioned flags (1 / 0) and -scale / (4 pi |p_k - q|).
  enum Side : int { ex, ey, ez, nrm, hor, chx, chy, chz, hok, wgt, side_arrays };
  // Shared: (p_k - c).(p_k - d); chain 1's segment vectors and lengths for the block's rows; for
  // the gradient kernel the vertical edge vectors and their flags.
  enum Shared : int { ver, ux, uy, uz, un, cvx, cvy, cvz, vok, shared_arrays };
  static constexpr std::ptrdiff_t side_size = side_arrays * stride;
  static constexpr std::ptrdiff_t size = (2 * side_arrays + shared_arrays) * stride;
  static constexpr std::ptrdiff_t chunks = stride / width + 1;  // vectors per column, bound
};

/// Per-slot scratch (detail::run_tasks: one per thread, or per task of a ParallelFor): the
/// column arrays (ColumnLayout), the risky vectors of the current column and the counts of the
/// call's tasks run in the slot. Grown once, never shrunk. Cache-line aligned: the slots sit
/// side by side in a vector and two threads write their own slot's counts and staged lanes.
template <class T>
struct alignas(64) WritheColumnScratch {
  AlignedVector<T> buf;                   // ColumnLayout<T>::size, zero-filled
  std::vector<std::int32_t> risky_chunk;  // first row of each vector with risky lanes
  std::vector<std::uint32_t> risky_bits;  // and its lane mask
  std::ptrdiff_t recomputed = 0;          // lanes sent to the accurate scalar kernel
  std::ptrdiff_t alternate = 0;           // lanes evaluated with the other diagonal
  std::ptrdiff_t precise = 0;             // lanes evaluated in double-double
  // Lanes waiting for the precise tier: the four points (scaled) of each, where the result goes
  // and its (row, column) for the accurate fallback.
  static constexpr int width = static_cast<int>(KernelOps<T>::width);
  T stage[12][width];
  T* stage_out[width];
  std::ptrdiff_t stage_row[width], stage_col[width];
  int staged = 0;

  void resize() {
    using L = ColumnLayout<T>;
    if (static_cast<std::ptrdiff_t>(buf.size()) < L::size) {
      buf.assign(static_cast<std::size_t>(L::size), T(0));  // padding lanes read finite values
      risky_chunk.resize(static_cast<std::size_t>(L::chunks));
      risky_bits.resize(static_cast<std::size_t>(L::chunks));
    }
  }
  void reset_counts() {
    recomputed = 0;
    alternate = 0;
    precise = 0;
    staged = 0;
  }
  T* side(int s) { return buf.data() + s * ColumnLayout<T>::side_size; }
  T* shared() { return buf.data() + 2 * ColumnLayout<T>::side_size; }
};

/// Scratch storage of the batched kernels (grown, never shrunk: no allocation once warm).
/// Instantiated for every scalar type (the workspace type is generic), used for float/double.
template <class T>
struct WritheScratch {
  static constexpr std::ptrdiff_t width = KernelOps<T>::width;
  static constexpr std::ptrdiff_t block_size() {
    if constexpr (is_fast_writhe_scalar<T>::value) {
      return WritheKernelTraits<T>::block;
    } else {
      return 1;
    }
  }
  AlignedVector<T> px, py, pz;      // chain 1 (rows) points, scaled, padded
  AlignedVector<T> qx, qy, qz;      // chain 2 (columns) points, scaled
  AlignedVector<T> ux, uy, uz, un;  // chain 1 segment vectors and lengths, padded
  AlignedVector<T> vx, vy, vz, vn;  // chain 2 segment vectors and lengths
  std::vector<unsigned char> bad1, bad2;  // points with a non-finite coordinate
  std::vector<WritheColumnScratch<T>> slots;  // per-slot column arrays; [0] is the serial one
  std::ptrdiff_t points1 = 0, points2 = 0;    // capacity in points of chain 1 / chain 2
  std::ptrdiff_t last_recomputed = 0;  // entries recomputed by the scalar kernel in the last call
  std::ptrdiff_t last_alternate = 0;   // entries evaluated with the other diagonal split
  std::ptrdiff_t last_precise = 0;     // entries evaluated in double-double

  void resize(std::ptrdiff_t N1, std::ptrdiff_t N2) {
    if constexpr (is_fast_writhe_scalar<T>::value) {
      if (N1 > points1 || N2 > points2 || slots.empty()) {
        grow_points(std::max(N1, points1), std::max(N2, points2));
      }
    } else {
      static_cast<void>(N1);
      static_cast<void>(N2);
    }
  }

  /// Makes sure slots 0 .. n-1 have their column arrays.
  void resize_slots(std::ptrdiff_t n) {
    if constexpr (is_fast_writhe_scalar<T>::value) {
      if (static_cast<std::ptrdiff_t>(slots.size()) < n) {
        slots.resize(static_cast<std::size_t>(n));
      }
      for (std::ptrdiff_t t = 0; t < n; ++t) {
        slots[static_cast<std::size_t>(t)].resize();
      }
    } else {
      static_cast<void>(n);
    }
  }

 private:
  void grow_points(std::ptrdiff_t N1, std::ptrdiff_t N2) {
    const auto n1 = static_cast<std::size_t>(N1 + 2 * width);
    const auto n2 = static_cast<std::size_t>(N2 + 2 * width);
    for (auto* v : {&px, &py, &pz, &ux, &uy, &uz, &un}) {
      v->resize(n1, T(0));
    }
    for (auto* v : {&qx, &qy, &qz, &vx, &vy, &vz, &vn}) {
      v->resize(n2, T(0));
    }
    bad1.resize(n1);
    bad2.resize(n2);
    points1 = N1;
    points2 = N2;
    resize_slots(1);
  }
};

/// The power of two k with k * m in [1/2, 1), clamped like prescale_factor (gli_kernel.hpp),
/// from the exponent bits (no libm call); m finite and > 0.
template <class T>
inline T power_of_two_scale(T m) {
  using Bits = typename std::conditional<sizeof(T) == 8, std::uint64_t, std::uint32_t>::type;
  constexpr int mant = std::numeric_limits<T>::digits - 1;  // 52 / 23
  constexpr int bias = std::numeric_limits<T>::max_exponent - 1;  // 1023 / 127
  Bits b;
  std::memcpy(&b, &m, sizeof(T));
  const int biased = static_cast<int>((b >> mant) & Bits((1u << (sizeof(T) == 8 ? 11 : 8)) - 1u));
  if (biased == 0) {
    return prescale_factor(m);  // subnormal m: the rare exact path
  }
  int e = biased - bias + 1;  // m = f 2^e, f in [1/2, 1)
  constexpr int lo = std::numeric_limits<T>::min_exponent + 2;
  constexpr int hi = std::numeric_limits<T>::max_exponent - 2;
  e = e < lo ? lo : (e > hi ? hi : e);
  const Bits out = static_cast<Bits>(static_cast<Bits>(bias - e) << mant);
  T k;
  std::memcpy(&k, &out, sizeof(T));
  return k;
}

/// True for a column-major 3 x N matrix stored contiguously (Matrix3Xd, Map of one, ...).
template <class D>
inline bool dense_3xN(const Eigen::MatrixBase<D>& P) {
  if constexpr ((D::Flags & Eigen::DirectAccessBit) != 0 && (D::Flags & Eigen::RowMajorBit) == 0) {
    return P.rows() == 3 && P.derived().innerStride() == 1 && P.derived().outerStride() == 3;
  } else {
    static_cast<void>(P);
    return false;
  }
}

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

/// The prepared (scaled, padded) points of one call; the kernels only read it.
template <class T>
struct PreparedChains {
  const T *px, *py, *pz, *qx, *qy, *qz, *ux, *uy, *uz, *un, *vx, *vy, *vz, *vn;
  const unsigned char *bad1, *bad2;
  bool any_bad1 = false, any_bad2 = false;
  T scale = T(1);
  bool row_bad(std::ptrdiff_t i) const {
    return any_bad1 && (bad1[i] != 0 || bad1[i + 1] != 0);
  }
  bool col_bad(std::ptrdiff_t j) const {
    return any_bad2 && (bad2[j] != 0 || bad2[j + 1] != 0);
  }
};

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

}  // namespace detail
}  // namespace topocoords
