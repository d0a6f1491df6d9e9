// topocoords/detail/writhe_kernel.hpp — the batched writhe-matrix kernel for float and double,
// explicitly vectorised with detail/simd.hpp. Not part of the public API: use
// topocoords/writhe.hpp. docs/math.md ("The batched kernel") has the derivation and the
// accuracy argument, docs/performance.md the measurements.
//
// For segment a->b of chain 1 and c->d of chain 2 the corners of the parallelogram
// {g1(s) - g2(t)} are (loop order) X00 = a - c, X10 = b - c, X11 = b - d, X01 = a - d, and
// T = Omega / (4 pi). Split along the diagonal X00-X11 into two triangles with the shared
// Van Oosterom–Strackee numerator N = X_min . ((b-a) x (d-c)) (X_min the shortest corner) and
// denominators D1, D2, Omega / 2 = atan2(N (D1 + D2), D1 D2 - N^2): one atan2 per pair. Corners,
// their norms and the dot products of corners that share a point are computed once per point
// and column and shared by the pairs that use them. Lanes on which that split is
// ill-conditioned ("risky") go to two fallback tiers: (2) the same formula split along the other
// diagonal X10-X01, when that split passes the same test (the origin near one diagonal is far
// from the other); (3) the accurate scalar kernel segment_gli (origin near an edge: an endpoint
// close to the other segment, shared or vanishing corners, crossings decided by rounding).
//
// Coordinates are prescaled by one power of two (exact) so that the largest finite coordinate
// is in [1/2, 1). Points with a non-finite coordinate are replaced by 0 in the scaled copy and
// the entries of their segments are set to NaN at the end, exactly as segment_gli gives them.
// Every entry is computed by the same vector arithmetic whatever its position (tails are padded
// lanes, not a scalar loop), so results do not depend on sizes of blocks, tasks or threads.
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

#include "topocoords/detail/double_double.hpp"
#include "topocoords/detail/gli_kernel.hpp"  // prescale_factor
#include "topocoords/detail/numeric.hpp"
#include "topocoords/detail/parallel.hpp"
#include "topocoords/detail/simd.hpp"
#include "topocoords/detail/simd_atan.hpp"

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

/// Per-task scratch: the column arrays (ColumnLayout) and the risky vectors of the current
/// column. Grown once, never shrunk.
template <class T>
struct WritheColumnScratch {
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
  std::vector<WritheColumnScratch<T>> tasks;  // per-task column arrays; [0] is the serial one
  std::ptrdiff_t points1 = 0, points2 = 0;    // capacity in points of chain 1 / chain 2
  std::ptrdiff_t last_recomputed = 0;  // entries recomputed by the scalar kernel in the last call
  std::ptrdiff_t last_alternate = 0;   // entries evaluated with the other diagonal split
  std::ptrdiff_t last_precise = 0;     // entries evaluated in double-double

  void resize(std::ptrdiff_t N1, std::ptrdiff_t N2) {
    if constexpr (is_fast_writhe_scalar<T>::value) {
      if (N1 > points1 || N2 > points2 || tasks.empty()) {
        grow_points(std::max(N1, points1), std::max(N2, points2));
      }
    } else {
      static_cast<void>(N1);
      static_cast<void>(N2);
    }
  }

  /// Makes sure tasks 0 .. n-1 have their column arrays.
  void resize_tasks(std::ptrdiff_t n) {
    if constexpr (is_fast_writhe_scalar<T>::value) {
      if (static_cast<std::ptrdiff_t>(tasks.size()) < n) {
        tasks.resize(static_cast<std::size_t>(n));
      }
      for (std::ptrdiff_t t = 0; t < n; ++t) {
        tasks[static_cast<std::size_t>(t)].resize();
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
    resize_tasks(1);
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

/// Copies a 3 x N point matrix into x, y, z (unscaled), marks non-finite points in bad and
/// replaces them by 0; returns the largest finite |coordinate| and sets any_bad. (bad is only
/// written when a point is non-finite: PreparedChains reads it only then.)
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

/// Segment j of chain 2.
template <class T>
inline ColumnSegment<T> column_segment(const PreparedChains<T>& pc, std::ptrdiff_t j) {
  return {pc.vx[j], pc.vy[j], pc.vz[j], pc.vn[j]};
}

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

/// Fills the n1 x n2 matrix at `out` (column-major, leading dimension ld) with the writhe matrix
/// of P1 (3 x N1) and P2 (3 x N2); or, with self = true (P2 is P1), its strict upper triangle
/// without the first superdiagonal (pairs i < j - 1); the caller fills the rest.
/// accurate(i, j) recomputes one entry with the scalar kernel. par splits large matrices into
/// column blocks run as tasks (results identical to the serial ones).
template <class T, class D1, class D2, class Accurate>
inline void batched_writhe(const Eigen::MatrixBase<D1>& P1, const Eigen::MatrixBase<D2>& P2,
                           bool self, T* out, std::ptrdiff_t ld, WritheScratch<T>& ws,
                           const Accurate& accurate, const ParallelSettings& par) {
  const std::ptrdiff_t N1 = P1.cols(), N2 = P2.cols();
  const std::ptrdiff_t n1 = N1 - 1, n2 = N2 - 1;
  ws.last_recomputed = 0;
  ws.last_alternate = 0;
  ws.last_precise = 0;
  if (n1 <= 0 || n2 <= 0) {
    return;
  }
  const PreparedChains<T> pc = prepare_points<T>(P1, P2, self, ws);
  const std::ptrdiff_t pairs = self ? n1 * (n1 - 1) / 2 : n1 * n2;
  const std::ptrdiff_t tasks = task_count(par, pairs, n2);
  ws.resize_tasks(tasks);
  if (N1 <= KernelOps<T>::width && tasks == 1) {
    WritheColumnScratch<T>& cs = ws.tasks[0];
    cs.recomputed = 0;
    cs.alternate = 0;
    cs.precise = 0;
    cs.staged = 0;
    small_writhe(pc, n1, n2, self, out, ld, cs, accurate);
    ws.last_recomputed = cs.recomputed;
    ws.last_alternate = cs.alternate;
    ws.last_precise = cs.precise;
    return;
  }
  constexpr std::ptrdiff_t B = WritheKernelTraits<T>::block;
  auto run = [&](std::ptrdiff_t t) {
    WritheColumnScratch<T>& cs = ws.tasks[static_cast<std::size_t>(t)];
    cs.recomputed = 0;
    cs.alternate = 0;
    cs.precise = 0;
    cs.staged = 0;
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
  for (std::ptrdiff_t t = 0; t < tasks; ++t) {
    ws.last_recomputed += ws.tasks[static_cast<std::size_t>(t)].recomputed;
    ws.last_alternate += ws.tasks[static_cast<std::size_t>(t)].alternate;
    ws.last_precise += ws.tasks[static_cast<std::size_t>(t)].precise;
  }
}

}  // namespace detail
}  // namespace topocoords
