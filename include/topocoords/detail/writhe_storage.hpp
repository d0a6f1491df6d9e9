// topocoords/detail/writhe_storage.hpp — the storage of the batched writhe kernels, shared by
// their compilation passes (detail/kernel_pass.hpp): thresholds, the per-slot column arrays
// (one fixed stride, three base pointers), the workspace's scratch and the prepared points of a
// call. The types take the SIMD width W of the pass that uses them; their member functions
// are compiled for the build's own flags. Not part of the public API; detail/writhe_scratch.hpp
// loads the chains, detail/writhe_kernel.hpp is the kernel, docs/math.md §7 the method.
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

// The types the kernels take as arguments live in a namespace of their own: argument-dependent
// lookup then finds no kernel function of another pass (detail/kernel_pass.hpp).
namespace kernel_storage {

/// Layout of the per-task arrays of one row block and one column: every array has the fixed
/// stride block + 2 W (so that the kernels address all of them from three base pointers with
/// constant offsets). Two "sides" (the corners at the column's points c and d; they swap roles
/// from one column to the next) and the arrays shared by both.
template <class T, int W>
struct ColumnLayoutOf {
  static constexpr std::ptrdiff_t width = W;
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
/// column arrays (ColumnLayoutOf), the risky vectors of the current column and the counts of the
/// call's tasks run in the slot. Grown once, never shrunk. Cache-line aligned: the slots sit
/// side by side in a vector and two threads write their own slot's counts and staged lanes.
template <class T, int W>
struct alignas(64) WritheColumnScratchOf {
  AlignedVector<T> buf;                   // ColumnLayout<T>::size, zero-filled
  std::vector<std::int32_t> risky_chunk;  // first row of each vector with risky lanes
  std::vector<std::uint32_t> risky_bits;  // and its lane mask
  std::ptrdiff_t recomputed = 0;          // lanes sent to the accurate scalar kernel
  std::ptrdiff_t alternate = 0;           // lanes evaluated with the other diagonal
  std::ptrdiff_t precise = 0;             // lanes evaluated in double-double
  // Lanes waiting for the precise tier: the four points (scaled) of each, where the result goes
  // and its (row, column) for the accurate fallback.
  static constexpr int width = W;
  T stage[12][width];
  T* stage_out[width];
  std::ptrdiff_t stage_row[width], stage_col[width];
  int staged = 0;

  void resize() {
    using L = ColumnLayoutOf<T, W>;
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
  T* side(int s) { return buf.data() + s * ColumnLayoutOf<T, W>::side_size; }
  T* shared() { return buf.data() + 2 * ColumnLayoutOf<T, W>::side_size; }
};

/// Scratch storage of the batched kernels (grown, never shrunk: no allocation once warm).
/// Instantiated for every scalar type (the workspace type is generic), used for float/double.
template <class T, int W>
struct WritheScratchOf {
  static constexpr std::ptrdiff_t width = W;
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
  std::vector<WritheColumnScratchOf<T, W>> slots;  // per-slot column arrays; [0] is the serial one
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

/// The caller's accurate(i, j) of one kernel call (segment_gli of entry (i, j)), type-erased: the
/// kernels' column code is then instantiated once per scalar type and target, whatever the
/// caller's matrix expressions (each fallback lane pays one indirect call, next to a
/// segment_gli). Refers to f: valid while f is.
template <class T>
class AccurateEntry {
 public:
  template <class F, class = std::enable_if_t<!std::is_same<std::decay_t<F>, AccurateEntry>::value>>
  explicit AccurateEntry(const F& f) : f_(&f), call_(&call<F>) {}
  T operator()(std::ptrdiff_t i, std::ptrdiff_t j) const { return call_(f_, i, j); }

 private:
  template <class F>
  static T call(const void* f, std::ptrdiff_t i, std::ptrdiff_t j) {
    return (*static_cast<const F*>(f))(i, j);
  }
  const void* f_;
  T (*call_)(const void*, std::ptrdiff_t, std::ptrdiff_t);
};

/// The caller's accurate(i, j, out) of one gradient call (the 12 entries of row (i, j)), as
/// AccurateEntry.
template <class T>
class AccurateGradient {
 public:
  template <class F,
            class = std::enable_if_t<!std::is_same<std::decay_t<F>, AccurateGradient>::value>>
  explicit AccurateGradient(const F& f) : f_(&f), call_(&call<F>) {}
  void operator()(std::ptrdiff_t i, std::ptrdiff_t j, T* out) const { call_(f_, i, j, out); }

 private:
  template <class F>
  static void call(const void* f, std::ptrdiff_t i, std::ptrdiff_t j, T* out) {
    (*static_cast<const F*>(f))(i, j, out);
  }
  const void* f_;
  void (*call_)(const void*, std::ptrdiff_t, std::ptrdiff_t, T*);
};

}  // namespace kernel_storage

using kernel_storage::AccurateEntry;
using kernel_storage::AccurateGradient;
using kernel_storage::ColumnLayoutOf;
using kernel_storage::PreparedChains;
using kernel_storage::WritheColumnScratchOf;
using kernel_storage::WritheScratchOf;

}  // namespace detail
}  // namespace topocoords
