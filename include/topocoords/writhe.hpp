// topocoords/writhe.hpp — writhe matrices (section 2.1 of the paper), writhe, self-writhe and
// linking numbers of polygonal chains.
//
// Shapes and conventions (docs/conventions.md):
//   - A chain of N points is a 3 x N matrix (points are columns) with N - 1 segments; segment i
//     runs from column i to column i + 1. A closed curve repeats its first point at the end.
//   - writhe_matrix(P1, P2) is (N1 - 1) x (N2 - 1): rows are chain 1's segments, columns chain
//     2's, T(i, j) = segment_gli(P1.col(i), P1.col(i+1), P2.col(j), P2.col(j+1)) (eq. (1) with its
//     sign and 1/(4 pi), topocoords/gli.hpp). Eq. (2): the writhe is the sum of its entries.
//   - A chain of one point has no segments: its matrices are empty and its sums 0. A chain of
//     zero points, or a matrix with other than 3 rows, is a precondition failure
//     (TOPOCOORDS_ENSURE); if the handler returns, the result is empty (sums: NaN).
//   - Entries of segments that touch a point with a non-finite coordinate are NaN; all others
//     are finite.
//
// Accuracy and speed: for float and double a batched, explicitly vectorised kernel
// (detail/writhe_kernel.hpp; SSE2, AVX, AVX-512 or plain scalar code, whatever the compiler
// flags enable, and on x86-64 also AVX2 + FMA and AVX-512 copies chosen at run time:
// topocoords/kernel_target.hpp) computes whole columns of T with a two-triangle solid-angle
// formula. Pairs that are ill-conditioned for it are evaluated with the other diagonal split
// when that one is well-conditioned, else (an endpoint near the other segment) with the same
// formula in double-double, else (shared or vanishing corners, crossings decided by rounding) by
// segment_gli. Entries are within ~1e-15 of the exact GLI (double; a few float eps in float;
// relative 1e-12 for far pairs) except those taken from segment_gli, which carry its accuracy
// (gli.hpp), and are exactly 0 where segment_gli is 0 because of a shared or coincident point
// (pairs that segment_gli sets to 0 for being exactly coplanar or parallel come out as 0 or
// within a few eps of it). Scaling all points by a power of two gives bit-identical results.
// Other scalar types (long double, Eigen::AutoDiffScalar, ...) call segment_gli for every
// pair. docs/math.md §7 has the method, docs/performance.md the rates per compiler flag set.
//
// The *_into variants write into caller-owned storage and keep their scratch in a
// WritheWorkspace: once the workspace has seen the largest chain sizes they do not allocate
// (serial path). A workspace given ParallelSettings (topocoords/parallel.hpp) splits large
// matrices into tasks; the results are bit-identical to the serial ones.
#pragma once

#include <Eigen/Core>

#include <algorithm>
#include <cstddef>
#include <limits>
#include <type_traits>

#include "topocoords/detail/first_touch.hpp"
#include "topocoords/detail/numeric.hpp"
#include "topocoords/detail/writhe_dispatch.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/gli.hpp"
#include "topocoords/parallel.hpp"

namespace topocoords {

/// A dense writhe matrix: rows are chain 1's segments, columns chain 2's (column-major).
template <class Scalar>
using WritheMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;

/// Reusable scratch for writhe_matrix_into / self_writhe_matrix_into (and the functions built on
/// them). Not thread-safe: one workspace per thread (a workspace with ParallelSettings runs its
/// own tasks and keeps their scratch).
template <class Scalar>
class WritheWorkspace {
 public:
  /// Number of entries of the last call that the batched kernel recomputed with segment_gli
  /// (its "risky" lanes); 0 for scalar types without a batched kernel.
  std::ptrdiff_t last_recomputed() const { return scratch_.last_recomputed; }

  /// Number of entries of the last call that the batched kernel evaluated with its second
  /// diagonal split (ill-conditioned for the first, well-conditioned for the second).
  std::ptrdiff_t last_alternate() const { return scratch_.last_alternate; }

  /// Number of entries of the last call that the batched kernel evaluated in double-double
  /// (ill-conditioned for both splits in double: an endpoint near the other segment).
  std::ptrdiff_t last_precise() const { return scratch_.last_precise; }

  /// Grows the scratch for chains of up to N1 and N2 points (optional: calls grow it as needed).
  void reserve(Eigen::Index N1, Eigen::Index N2) { scratch_.resize(N1, N2); }

  /// Splits matrices of at least settings.min_pairs pairs into settings.threads tasks, run through
  /// settings.parallel_for (default: std::thread). Results are bit-identical to the serial ones.
  /// The default is ParallelSettings::serial(). With the std::thread default, every parallel call
  /// starts threads (and allocates); a job-system hook need not.
  void set_parallel(const ParallelSettings& settings) { parallel_ = settings; }

  /// The current parallel settings.
  const ParallelSettings& parallel() const { return parallel_; }

  /// The kernels' scratch, one per kernel target (internal; used by jacobian.hpp).
  detail::KernelScratch<Scalar>& scratch() { return scratch_; }

 private:
  detail::KernelScratch<Scalar> scratch_;
  ParallelSettings parallel_ = ParallelSettings::serial();
};

namespace detail {

template <class D>
inline bool check_chain(const Eigen::MatrixBase<D>& P, const char* what) {
  const bool ok = P.rows() == 3 && P.cols() >= 1;
  TOPOCOORDS_ENSURE(ok, what);
  static_cast<void>(what);
  return ok;
}

template <class D1, class D2>
inline void writhe_static_checks() {
  static_assert(std::is_same<typename D1::Scalar, typename D2::Scalar>::value,
                "writhe: both chains must have the same Scalar");
  static_assert(D1::RowsAtCompileTime == 3 || D1::RowsAtCompileTime == Eigen::Dynamic,
                "writhe: points must be a 3 x N matrix");
  static_assert(D2::RowsAtCompileTime == 3 || D2::RowsAtCompileTime == Eigen::Dynamic,
                "writhe: points must be a 3 x N matrix");
}

template <class S, class D1, class D2>
inline S gli_of_columns(const Eigen::MatrixBase<D1>& P1, Eigen::Index i,
                        const Eigen::MatrixBase<D2>& P2, Eigen::Index j) {
  return segment_gli_components<S>(P1.coeff(0, i), P1.coeff(1, i), P1.coeff(2, i),
                                   P1.coeff(0, i + 1), P1.coeff(1, i + 1), P1.coeff(2, i + 1),
                                   P2.coeff(0, j), P2.coeff(1, j), P2.coeff(2, j),
                                   P2.coeff(0, j + 1), P2.coeff(1, j + 1), P2.coeff(2, j + 1));
}

template <class S, class D1, class D2, class Out>
inline void writhe_matrix_impl(const Eigen::MatrixBase<D1>& P1, const Eigen::MatrixBase<D2>& P2,
                               Out& out, KernelScratch<S>& ws, const ParallelSettings& par) {
  const Eigen::Index n1 = P1.cols() - 1, n2 = P2.cols() - 1;
  static_cast<void>(par);
  if (n1 <= 0 || n2 <= 0) {
    ws.clear_counts();
    return;
  }
  if constexpr (is_fast_writhe_scalar<S>::value) {
    dispatch_writhe<S>(
        P1, P2, false, out.data(), out.outerStride(), ws,
        [&](std::ptrdiff_t i, std::ptrdiff_t j) { return gli_of_columns<S>(P1, i, P2, j); }, par);
  } else {
    ws.clear_counts();
    for (Eigen::Index j = 0; j < n2; ++j) {
      for (Eigen::Index i = 0; i < n1; ++i) {
        out(i, j) = gli_of_columns<S>(P1, i, P2, j);
      }
    }
  }
}

template <class S, class D, class Out>
inline void self_writhe_matrix_impl(const Eigen::MatrixBase<D>& P, Out& out, KernelScratch<S>& ws,
                                    const ParallelSettings& par) {
  const Eigen::Index n = P.cols() - 1;
  ws.clear_counts();
  static_cast<void>(par);
  if (n <= 0) {
    return;
  }
  if constexpr (is_fast_writhe_scalar<S>::value) {
    dispatch_writhe<S>(
        P, P, true, out.data(), out.outerStride(), ws,
        [&](std::ptrdiff_t i, std::ptrdiff_t j) { return gli_of_columns<S>(P, i, P, j); }, par);
  } else {
    for (Eigen::Index j = 2; j < n; ++j) {
      for (Eigen::Index i = 0; i + 1 < j; ++i) {
        out(i, j) = gli_of_columns<S>(P, i, P, j);
      }
    }
  }
  // Diagonal and first off-diagonals (neighbours share a point): exactly 0. Mirror the rest, in
  // square tiles (a column-by-column mirror writes rows: one cache line per entry).
  for (Eigen::Index j = 0; j < n; ++j) {
    out(j, j) = S(0);
    if (j + 1 < n) {
      out(j, j + 1) = S(0);
      out(j + 1, j) = S(0);
    }
  }
  constexpr Eigen::Index tile = 32;
  for (Eigen::Index j0 = 0; j0 < n; j0 += tile) {
    const Eigen::Index j1 = std::min(n, j0 + tile);
    for (Eigen::Index i0 = 0; i0 <= j0; i0 += tile) {
      const Eigen::Index i1 = std::min(n, i0 + tile);
      for (Eigen::Index i = i0; i < i1; ++i) {
        for (Eigen::Index j = std::max(j0, i + 2); j < j1; ++j) {
          out(j, i) = out(i, j);  // row j of column i (contiguous in j) from column j
        }
      }
    }
  }
}


}  // namespace detail

/// Returns true when the chain is closed: its last point equals its first exactly (the
/// convention for closed curves). 3 x N, N >= 1.
template <class D>
inline bool is_closed_curve(const Eigen::MatrixBase<D>& P) {
  if (!detail::check_chain(P, "is_closed_curve: P must be 3 x N with N >= 1")) {
    return false;
  }
  return P.cols() >= 2 && P.col(0) == P.col(P.cols() - 1);
}

/// Writhe matrix of chain P1 (3 x N1) against chain P2 (3 x N2), written into `out`, which must
/// be (N1 - 1) x (N2 - 1) (a block of a larger matrix is fine). Does not allocate once `ws` has
/// seen chains this large.
template <class D1, class D2>
inline void writhe_matrix_into(const Eigen::MatrixBase<D1>& P1, const Eigen::MatrixBase<D2>& P2,
                               Eigen::Ref<WritheMatrix<typename D1::Scalar>> out,
                               WritheWorkspace<typename D1::Scalar>& ws) {
  using S = typename D1::Scalar;
  detail::writhe_static_checks<D1, D2>();
  if (!detail::check_chain(P1, "writhe_matrix: P1 must be 3 x N1 with N1 >= 1")) {
    return;
  }
  if (!detail::check_chain(P2, "writhe_matrix: P2 must be 3 x N2 with N2 >= 1")) {
    return;
  }
  const bool shape_ok = out.rows() == P1.cols() - 1 && out.cols() == P2.cols() - 1;
  TOPOCOORDS_ENSURE(shape_ok, "writhe_matrix_into: out must be (N1-1) x (N2-1)");
  if (!shape_ok) {
    return;
  }
  detail::writhe_matrix_impl<S>(P1, P2, out, ws.scratch(), ws.parallel());
}

/// Writhe matrix of P1 (3 x N1) against P2 (3 x N2): (N1 - 1) x (N2 - 1),
/// T(i, j) = segment_gli(P1.col(i), P1.col(i+1), P2.col(j), P2.col(j+1)).
template <class D1, class D2>
inline WritheMatrix<typename D1::Scalar> writhe_matrix(const Eigen::MatrixBase<D1>& P1,
                                                       const Eigen::MatrixBase<D2>& P2) {
  using S = typename D1::Scalar;
  detail::writhe_static_checks<D1, D2>();
  if (!detail::check_chain(P1, "writhe_matrix: P1 must be 3 x N1 with N1 >= 1") ||
      !detail::check_chain(P2, "writhe_matrix: P2 must be 3 x N2 with N2 >= 1")) {
    return WritheMatrix<S>();
  }
  WritheMatrix<S> T(P1.cols() - 1, P2.cols() - 1);
  detail::advise_fresh_allocation(T.data(), sizeof(S) * static_cast<std::size_t>(T.size()));
  detail::KernelScratch<S> ws;
  detail::writhe_matrix_impl<S>(P1, P2, T, ws, ParallelSettings::serial());
  return T;
}

/// Self-writhe matrix of P (3 x N) into `out`, (N - 1) x (N - 1). See self_writhe_matrix.
template <class D>
inline void self_writhe_matrix_into(const Eigen::MatrixBase<D>& P,
                                    Eigen::Ref<WritheMatrix<typename D::Scalar>> out,
                                    WritheWorkspace<typename D::Scalar>& ws) {
  using S = typename D::Scalar;
  detail::writhe_static_checks<D, D>();
  if (!detail::check_chain(P, "self_writhe_matrix: P must be 3 x N with N >= 1")) {
    return;
  }
  const bool shape_ok = out.rows() == P.cols() - 1 && out.cols() == P.cols() - 1;
  TOPOCOORDS_ENSURE(shape_ok, "self_writhe_matrix_into: out must be (N-1) x (N-1)");
  if (!shape_ok) {
    return;
  }
  detail::self_writhe_matrix_impl<S>(P, out, ws.scratch(), ws.parallel());
}

/// Self-writhe matrix of P (3 x N): (N - 1) x (N - 1), symmetric, T(i, j) = segment_gli of
/// segments i and j for |i - j| >= 2, exactly 0 on the diagonal and for neighbours |i - j| = 1
/// (they share a point). For a closed curve (last point == first) segments 0 and N - 2 also
/// share a point, and their entries are exactly 0 as well. Only the upper triangle is computed.
template <class D>
inline WritheMatrix<typename D::Scalar> self_writhe_matrix(const Eigen::MatrixBase<D>& P) {
  using S = typename D::Scalar;
  detail::writhe_static_checks<D, D>();
  if (!detail::check_chain(P, "self_writhe_matrix: P must be 3 x N with N >= 1")) {
    return WritheMatrix<S>();
  }
  WritheMatrix<S> T(P.cols() - 1, P.cols() - 1);
  detail::advise_fresh_allocation(T.data(), sizeof(S) * static_cast<std::size_t>(T.size()));
  detail::KernelScratch<S> ws;
  detail::self_writhe_matrix_impl<S>(P, T, ws, ParallelSettings::serial());
  return T;
}

/// Writhe of two chains, eq. (2): the sum of writhe_matrix(P1, P2). For two closed curves
/// (first point repeated at the end) it is their linking number, an integer up to rounding.
/// NaN after a failed precondition.
template <class D1, class D2>
inline typename D1::Scalar writhe(const Eigen::MatrixBase<D1>& P1,
                                  const Eigen::MatrixBase<D2>& P2) {
  using S = typename D1::Scalar;
  if (!detail::check_chain(P1, "writhe: P1 must be 3 x N1 with N1 >= 1") ||
      !detail::check_chain(P2, "writhe: P2 must be 3 x N2 with N2 >= 1")) {
    return std::numeric_limits<S>::quiet_NaN();
  }
  return detail::entry_sum(writhe_matrix(P1, P2));
}

/// Self-writhe of a chain: the sum of self_writhe_matrix(P), i.e. every unordered pair of
/// non-neighbouring segments counted twice. For a closed curve (first point repeated at the
/// end) this is its writhe Wr = 1/(4 pi) OInt OInt over the curve with itself (the
/// Calugareanu–White convention); for an open chain it is the same double sum over its
/// segments. NaN after a failed precondition.
template <class D>
inline typename D::Scalar self_writhe(const Eigen::MatrixBase<D>& P) {
  using S = typename D::Scalar;
  if (!detail::check_chain(P, "self_writhe: P must be 3 x N with N >= 1")) {
    return std::numeric_limits<S>::quiet_NaN();
  }
  return detail::entry_sum(self_writhe_matrix(P));
}

/// Linking number of two closed curves, each given with its first point repeated at the end:
/// the writhe of the two chains, returned unrounded (an integer up to rounding, about
/// 1e-13 for a few thousand segments in double; round it yourself if you need an int). For
/// open chains it is simply writhe(P1, P2); check with is_closed_curve() when it matters.
template <class D1, class D2>
inline typename D1::Scalar linking_number(const Eigen::MatrixBase<D1>& P1,
                                          const Eigen::MatrixBase<D2>& P2) {
  return writhe(P1, P2);
}

}  // namespace topocoords
