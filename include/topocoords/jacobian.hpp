// topocoords/jacobian.hpp — derivatives of writhe matrices: with respect to the points (dense,
// sparse and blocked forms) and, by the chain rule, with respect to generalised coordinates q.
//
// Layout (docs/conventions.md). T is n1 x n2 (n1 = N1 - 1, n2 = N2 - 1); vec(T) is column-major,
// so entry (i, j) is row r = i + n1*j of every Jacobian here.
//   - Point Jacobian d vec(T) / d(points): (n1*n2) x 3*(N1+N2); column 3k + {0,1,2} is the x, y,
//     z coordinate of point k, P1's points first (k = 0 .. N1-1), then P2's (k = N1 .. N1+N2-1).
//     For a self-writhe matrix of P (3 x N) it is (n*n) x 3N.
//   - Each T(i, j) depends on four points only: a = P1.col(i), b = P1.col(i+1), c = P2.col(j),
//     d = P2.col(j+1). WritheGradients stores the 12 non-zeros of every row, g(r, 3q + x) =
//     dT(i, j) / d(point q of the pair, coordinate x), q = 0..3 for a, b, c, d — the order of
//     segment_gli_gradient — and point_index(r, q) maps them to the global point index k.
//     12 * n1 * n2 numbers instead of (n1*n2) x 3(N1+N2): use it for large chains.
//   - Point Jacobians of the kinematics, dP/dq, are (3N) x nq with row 3k + {x,y,z}. The chain
//     rule forms d vec(T)/dq = sum over the four points of g_block (1 x 3) * dP/dq rows (3 x nq)
//     directly from the blocks, at 12 nq multiply-adds per entry of T, never the dense point
//     Jacobian. Two variants: independent coordinates (q = [q1; q2], result (n1*n2) x (nq1+nq2))
//     and one shared q for both chains (two arms of one body; result (n1*n2) x nq, the two
//     contributions added).
//
// Values: the gradient of each entry is that of segment_gli_gradient (closed form,
// topocoords/gli.hpp): 0 for pairs that share a point (and on the diagonal and neighbours of a
// self-writhe matrix), NaN for pairs that touch a non-finite point. For float and double a
// batched kernel (detail/writhe_gradient_kernel.hpp) evaluates the same closed form column by
// column, sharing the edge terms between neighbouring pairs, and hands nearly touching pairs to
// segment_gli_gradient (relative agreement ~1e-14, docs/performance.md); other scalar
// types (long double, AutoDiff) call segment_gli_gradient for every pair. A WritheWorkspace with
// ParallelSettings (topocoords/parallel.hpp) splits large gradient blocks into tasks, with
// bit-identical results.
//
// The *_into variants write into caller-owned storage; WritheGradients keeps its buffer and the
// WritheWorkspace overloads keep the scratch, so recomputing gradients of chains of the same
// sizes does not allocate.
#pragma once

#include <Eigen/Core>
#include <Eigen/SparseCore>

#include <algorithm>
#include <limits>
#include <utility>

#include "topocoords/detail/first_touch.hpp"
#include "topocoords/detail/writhe_dispatch.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/gli.hpp"
#include "topocoords/writhe.hpp"

namespace topocoords {

/// The non-zeros of d vec(T) / d(points) of a writhe matrix T (n1 x n2), 12 per entry of T.
template <class Scalar>
struct WritheGradients {
  using DenseMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;
  Eigen::Index n1 = 0;             // rows of T (segments of chain 1)
  Eigen::Index n2 = 0;             // columns of T (segments of chain 2)
  Eigen::Index second_offset = 0;  // global index of chain 2's first point: N1, or 0 (self)
  Eigen::Index num_points = 0;     // N1 + N2, or N (self): the point Jacobian has 3 * this columns
  /// (n1*n2) x 12; row i + n1*j holds dT(i,j)/d(a, b, c, d), each (x, y, z).
  Eigen::Matrix<Scalar, Eigen::Dynamic, 12> g;

  Eigen::Index rows() const { return n1 * n2; }
  /// Global point index of point q (0..3 = a, b, c, d) of row r = i + n1*j:
  /// i, i+1, second_offset + j, second_offset + j + 1.
  Eigen::Index point_index(Eigen::Index r, int q) const {
    const Eigen::Index i = r % n1, j = r / n1;
    return q < 2 ? i + q : second_offset + j + (q - 2);
  }
};

namespace detail {

template <class S, class D1, class D2>
inline void gli_gradient_of_columns(const Eigen::MatrixBase<D1>& P1, Eigen::Index i,
                                    const Eigen::MatrixBase<D2>& P2, Eigen::Index j, S* out) {
  segment_gli_gradient_components<S>(
      P1.coeff(0, i), P1.coeff(1, i), P1.coeff(2, i), P1.coeff(0, i + 1), P1.coeff(1, i + 1),
      P1.coeff(2, i + 1), P2.coeff(0, j), P2.coeff(1, j), P2.coeff(2, j), P2.coeff(0, j + 1),
      P2.coeff(1, j + 1), P2.coeff(2, j + 1), out);
}

template <class S>
inline void resize_gradients(WritheGradients<S>& G, Eigen::Index n1, Eigen::Index n2,
                             Eigen::Index offset, Eigen::Index points) {
  G.n1 = n1;
  G.n2 = n2;
  G.second_offset = offset;
  G.num_points = points;
  const S* before = G.g.data();
  G.g.resize(n1 * n2, 12);  // no allocation when the size is unchanged
  if (G.g.data() != before) {
    advise_fresh_allocation(G.g.data(), sizeof(S) * static_cast<std::size_t>(G.g.size()));
  }
}

template <class S>
inline bool check_chain_rule_shapes(const WritheGradients<S>& G, Eigen::Index rows1,
                                    Eigen::Index rows2, const char* what) {
  // rows1: rows of the first point Jacobian (3 N1, or 3N for self); rows2 likewise.
  const bool self = G.second_offset == 0 && G.num_points > 0;
  const Eigen::Index N1 = self ? G.num_points : G.second_offset;
  const Eigen::Index N2 = self ? G.num_points : G.num_points - G.second_offset;
  const bool ok = rows1 == 3 * N1 && rows2 == 3 * N2;
  TOPOCOORDS_ENSURE(ok, what);
  static_cast<void>(what);
  return ok;
}

/// out(r, col0 + q) (+)= sum over the pair's points of chain `which` (0: a, b; 1: c, d) of
/// g(r, 3p + x) * J(3 k_local + x, q); J is the point Jacobian of that chain (3N x nq, column
/// q holds its 3N entries contiguously). overwrite: out's columns [col0, col0 + nq) are written
/// (=) instead of added to, so they need not be cleared first.
///
/// Loop order: blocks of columns j of T whose gradient rows fit in L1, then one coordinate q,
/// then rows i innermost (contiguous in g and in out). For chain 1 the J entries of points i and
/// i+1 change with i: each block of i reads them from column q once into three contiguous
/// arrays (x, y, z of the points), so the inner loop has no stride-3 reads and vectorises. For
/// chain 2 they are the same six numbers for a whole column j of T.
template <class S, class DJ, class Out>
inline void accumulate_chain(const WritheGradients<S>& G, int which, const Eigen::MatrixBase<DJ>& J,
                             Out& out, Eigen::Index col0, bool overwrite = false) {
  const Eigen::Index n1 = G.n1, n2 = G.n2, nq = J.cols();
  if (n1 == 0 || n2 == 0 || nq == 0) return;
  const Eigen::Index ld = G.g.rows();  // n1 * n2
  const S* g = G.g.data();
  const int c0 = which == 0 ? 0 : 6;  // first gradient column of this chain's two points
  const S* g0 = g + c0 * ld;          // the six gradient columns of the chain's two points
  // 6 gradient columns of n1 * block_j rows in about 16 KiB
  constexpr Eigen::Index kGradientBudget = 2048;
  const Eigen::Index block_j = std::max<Eigen::Index>(1, kGradientBudget / (6 * n1));
  constexpr Eigen::Index kBlockI = 64;  // points of chain 1 staged per block of rows i
  S staged[3][kBlockI + 1];             // staged[x][k] = J(3 (i0 + k) + x, q)
  for (Eigen::Index j0 = 0; j0 < n2; j0 += block_j) {
    const Eigen::Index j1 = std::min(n2, j0 + block_j);
    for (Eigen::Index q = 0; q < nq; ++q) {
      S* out_q = &out.coeffRef(0, col0 + q);
      if (which == 0) {
        for (Eigen::Index i0 = 0; i0 < n1; i0 += kBlockI) {
          const Eigen::Index bi = std::min(kBlockI, n1 - i0);
          for (Eigen::Index k = 0; k <= bi; ++k) {
            for (int x = 0; x < 3; ++x) staged[x][k] = J.coeff(3 * (i0 + k) + x, q);
          }
          for (Eigen::Index j = j0; j < j1; ++j) {
            const Eigen::Index r0 = n1 * j + i0;
            S* o = out_q + r0;
            const S* ga = g0 + r0;  // gradient wrt point i (x: + x ld), then point i+1 (+ 3 ld)
            for (Eigen::Index k = 0; k < bi; ++k) {
              S acc = overwrite ? S(0) : o[k];
              for (int x = 0; x < 3; ++x) {
                acc += ga[x * ld + k] * staged[x][k] + ga[(3 + x) * ld + k] * staged[x][k + 1];
              }
              o[k] = acc;
            }
          }
        }
      } else {
        for (Eigen::Index j = j0; j < j1; ++j) {
          // Points j and j+1 of chain 2: the same six J entries for the whole column of T.
          S jc[6];
          for (int x = 0; x < 3; ++x) {
            jc[x] = J.coeff(3 * j + x, q);
            jc[3 + x] = J.coeff(3 * (j + 1) + x, q);
          }
          const Eigen::Index r0 = n1 * j;
          S* o = out_q + r0;
          const S* gc = g0 + r0;
          for (Eigen::Index i = 0; i < n1; ++i) {
            S acc = overwrite ? S(0) : o[i];
            for (int x = 0; x < 6; ++x) acc += gc[x * ld + i] * jc[x];
            o[i] = acc;
          }
        }
      }
    }
  }
}

/// The chain rule of a pair in row-major form: row r = i + n1*j of out, (n1*n2) x (nq1 + nq2)
/// (shared: (n1*n2) x nq, nq1 == nq2 == nq), is
///   sum over x of g(r, x) J1(3i + x, :) + g(r, 3 + x) J1(3(i+1) + x, :)    (points a, b)
///   + the same with g(r, 6 + x), g(r, 9 + x) and J2's rows 3j + x, 3(j+1) + x  (points c, d),
/// chain 2's part in the columns after chain 1's, or added to them when shared. J1 (3N1 x nq1)
/// and J2 (3N2 x nq2) are row-major: the six rows of a segment's two points are contiguous, so
/// every entry of out is one pass over contiguous rows (the innermost loop runs along q and
/// vectorises). out is written (=), every entry. Each entry sums its terms in the order of
/// accumulate_chain (chain 1's, then chain 2's), so the two agree to rounding.
template <class S, class DJ1, class DJ2, class Out>
inline void chain_rule_rows(const WritheGradients<S>& G, const Eigen::MatrixBase<DJ1>& J1,
                            const Eigen::MatrixBase<DJ2>& J2, bool shared,
                            Eigen::MatrixBase<Out>& out) {
  static_assert(DJ1::IsRowMajor && DJ2::IsRowMajor && Out::IsRowMajor,
                "chain_rule_rows: J1, J2 and out are row-major");
  const Eigen::Index n1 = G.n1, n2 = G.n2, nq1 = J1.cols(), nq2 = J2.cols();
  const Eigen::Index ld = G.g.rows(), out_stride = out.outerStride();
  const Eigen::Index stride1 = J1.outerStride(), stride2 = J2.outerStride();
  const S* g = G.g.data();
  const S* rows1 = J1.derived().data();
  const S* rows2 = J2.derived().data();
  S* out_data = out.derived().data();
  for (Eigen::Index j = 0; j < n2; ++j) {
    const S* c = rows2 + 3 * j * stride2;  // J2 rows 3j .. 3j + 5: points j, j+1 of chain 2
    for (Eigen::Index i = 0; i < n1; ++i) {
      const Eigen::Index r = i + n1 * j;
      const S* gr = g + r;
      const S ga[3] = {gr[0], gr[ld], gr[2 * ld]}, gb[3] = {gr[3 * ld], gr[4 * ld], gr[5 * ld]};
      const S gc[3] = {gr[6 * ld], gr[7 * ld], gr[8 * ld]}, gd[3] = {gr[9 * ld], gr[10 * ld], gr[11 * ld]};
      const S* a = rows1 + 3 * i * stride1;  // J1 rows 3i .. 3i + 5: points i, i+1 of chain 1
      S* o = out_data + r * out_stride;
      for (Eigen::Index q = 0; q < nq1; ++q) {
        S acc = S(0);
        for (int x = 0; x < 3; ++x) acc += ga[x] * a[x * stride1 + q] + gb[x] * a[(3 + x) * stride1 + q];
        if (shared) {
          for (int x = 0; x < 3; ++x) acc += gc[x] * c[x * stride2 + q] + gd[x] * c[(3 + x) * stride2 + q];
        }
        o[q] = acc;
      }
      if (shared) continue;
      S* o2 = o + nq1;
      for (Eigen::Index q = 0; q < nq2; ++q) {
        S acc = S(0);
        for (int x = 0; x < 3; ++x) acc += gc[x] * c[x * stride2 + q] + gd[x] * c[(3 + x) * stride2 + q];
        o2[q] = acc;
      }
    }
  }
}

}  // namespace detail

/// Gradients of writhe_matrix(P1, P2) (P1: 3 x N1, P2: 3 x N2) into G, with the scratch in ws:
/// no allocation once G and ws have seen chains this large.
template <class D1, class D2>
inline void writhe_matrix_gradients_into(const Eigen::MatrixBase<D1>& P1,
                                         const Eigen::MatrixBase<D2>& P2,
                                         WritheGradients<typename D1::Scalar>& G,
                                         WritheWorkspace<typename D1::Scalar>& ws) {
  using S = typename D1::Scalar;
  detail::writhe_static_checks<D1, D2>();
  if (!detail::check_chain(P1, "writhe_matrix_gradients: P1 must be 3 x N1 with N1 >= 1") ||
      !detail::check_chain(P2, "writhe_matrix_gradients: P2 must be 3 x N2 with N2 >= 1")) {
    detail::resize_gradients(G, 0, 0, 0, 0);
    return;
  }
  const Eigen::Index n1 = P1.cols() - 1, n2 = P2.cols() - 1;
  detail::resize_gradients(G, n1, n2, P1.cols(), P1.cols() + P2.cols());
  if (n1 == 0 || n2 == 0) {
    return;
  }
  if constexpr (detail::is_fast_writhe_scalar<S>::value) {
    detail::dispatch_writhe_gradients<S>(
        P1, P2, false, G.g.data(), G.g.rows(), ws.scratch(),
        [&](std::ptrdiff_t i, std::ptrdiff_t j, S* out) {
          detail::gli_gradient_of_columns<S>(P1, i, P2, j, out);
        },
        ws.parallel());
  } else {
    S buf[12];
    for (Eigen::Index j = 0; j < n2; ++j) {
      for (Eigen::Index i = 0; i < n1; ++i) {
        detail::gli_gradient_of_columns<S>(P1, i, P2, j, buf);
        const Eigen::Index r = i + n1 * j;
        for (int k = 0; k < 12; ++k) {
          G.g(r, k) = buf[k];
        }
      }
    }
  }
}

/// Gradients of writhe_matrix(P1, P2) into G (scratch allocated per call).
template <class D1, class D2>
inline void writhe_matrix_gradients_into(const Eigen::MatrixBase<D1>& P1,
                                         const Eigen::MatrixBase<D2>& P2,
                                         WritheGradients<typename D1::Scalar>& G) {
  WritheWorkspace<typename D1::Scalar> ws;
  writhe_matrix_gradients_into(P1, P2, G, ws);
}

/// Gradients of writhe_matrix(P1, P2): (n1*n2) x 12 blocks plus the index rule.
template <class D1, class D2>
inline WritheGradients<typename D1::Scalar> writhe_matrix_gradients(
    const Eigen::MatrixBase<D1>& P1, const Eigen::MatrixBase<D2>& P2) {
  WritheGradients<typename D1::Scalar> G;
  writhe_matrix_gradients_into(P1, P2, G);
  return G;
}

/// Gradients of self_writhe_matrix(P) (P: 3 x N) into G: n1 = n2 = N - 1, point indices are P's
/// (second_offset = 0). Zero rows on the diagonal and for neighbours; row (j, i) is row (i, j)
/// with the roles of the two segments exchanged.
template <class D>
inline void self_writhe_matrix_gradients_into(const Eigen::MatrixBase<D>& P,
                                              WritheGradients<typename D::Scalar>& G,
                                              WritheWorkspace<typename D::Scalar>& ws) {
  using S = typename D::Scalar;
  detail::writhe_static_checks<D, D>();
  if (!detail::check_chain(P, "self_writhe_matrix_gradients: P must be 3 x N with N >= 1")) {
    detail::resize_gradients(G, 0, 0, 0, 0);
    return;
  }
  const Eigen::Index n = P.cols() - 1;
  detail::resize_gradients(G, n, n, 0, P.cols());
  if (n == 0) {
    return;
  }
  // Rows of the diagonal and of neighbours (|i - j| <= 1) are 0; every other row is written
  // below (computed for i < j - 1, mirrored for j < i - 1), so only those are cleared.
  for (Eigen::Index j = 0; j < n; ++j) {
    for (Eigen::Index i = std::max<Eigen::Index>(0, j - 1); i <= std::min(n - 1, j + 1); ++i) {
      G.g.row(i + n * j).setZero();
    }
  }
  if constexpr (detail::is_fast_writhe_scalar<S>::value) {
    detail::dispatch_writhe_gradients<S>(
        P, P, true, G.g.data(), G.g.rows(), ws.scratch(),
        [&](std::ptrdiff_t i, std::ptrdiff_t j, S* out) {
          detail::gli_gradient_of_columns<S>(P, i, P, j, out);
        },
        ws.parallel());
  } else {
    S buf[12];
    for (Eigen::Index j = 2; j < n; ++j) {
      for (Eigen::Index i = 0; i + 1 < j; ++i) {
        detail::gli_gradient_of_columns<S>(P, i, P, j, buf);
        for (int k = 0; k < 12; ++k) {
          G.g(i + n * j, k) = buf[k];
        }
      }
    }
  }
  // Row (j, i) is row (i, j) with (a,b,c,d) -> (c,d,a,b): gradient column k of the pairs, seen
  // as an n x n matrix, is transposed into column (k + 6) % 12, in square tiles (row by row the
  // copy touches 12 cache lines per entry).
  constexpr Eigen::Index tile = 32;
  for (int k = 0; k < 12; ++k) {
    const S* src = G.g.data() + k * G.g.rows();
    S* dst = G.g.data() + ((k + 6) % 12) * G.g.rows();
    for (Eigen::Index j0 = 0; j0 < n; j0 += tile) {
      const Eigen::Index j1 = std::min(n, j0 + tile);
      for (Eigen::Index i0 = 0; i0 <= j0; i0 += tile) {
        const Eigen::Index i1 = std::min(n, i0 + tile);
        for (Eigen::Index i = i0; i < i1; ++i) {
          for (Eigen::Index j = std::max(j0, i + 2); j < j1; ++j) {
            dst[j + n * i] = src[i + n * j];
          }
        }
      }
    }
  }
}

template <class D>
inline void self_writhe_matrix_gradients_into(const Eigen::MatrixBase<D>& P,
                                              WritheGradients<typename D::Scalar>& G) {
  WritheWorkspace<typename D::Scalar> ws;
  self_writhe_matrix_gradients_into(P, G, ws);
}

template <class D>
inline WritheGradients<typename D::Scalar> self_writhe_matrix_gradients(
    const Eigen::MatrixBase<D>& P) {
  WritheGradients<typename D::Scalar> G;
  self_writhe_matrix_gradients_into(P, G);
  return G;
}

/// The dense point Jacobian of the gradients: (n1*n2) x 3*num_points (layout above).
template <class Scalar>
inline Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> to_dense_jacobian(
    const WritheGradients<Scalar>& G) {
  Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> J =
      Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>::Zero(G.rows(), 3 * G.num_points);
  for (Eigen::Index r = 0; r < G.rows(); ++r) {
    for (int q = 0; q < 4; ++q) {
      const Eigen::Index k = G.point_index(r, q);
      for (int x = 0; x < 3; ++x) {
        J(r, 3 * k + x) += G.g(r, 3 * q + x);
      }
    }
  }
  return J;
}

/// The point Jacobian as a row-major sparse matrix, (n1*n2) x 3*num_points, into J: 12 stored
/// entries per row (the four points of the pair, x y z each, in increasing column order; for
/// self-writhe neighbours two points coincide and their entries are summed, all 0). Row-major
/// because every row has the same 12-entry structure; convert with
/// Eigen::SparseMatrix<Scalar>(J) if you need column-major. Reuses J's storage: no allocation
/// once J has held a Jacobian this large.
template <class Scalar>
inline void to_sparse_jacobian_into(const WritheGradients<Scalar>& G,
                                    Eigen::SparseMatrix<Scalar, Eigen::RowMajor>& J) {
  using SparseIndex = typename Eigen::SparseMatrix<Scalar, Eigen::RowMajor>::StorageIndex;
  J.resize(G.rows(), 3 * G.num_points);  // keeps the value / index capacity
  J.makeCompressed();
  // Written directly in compressed row storage: at most 12 entries per row, in column order.
  J.resizeNonZeros(12 * G.rows());
  SparseIndex* outer = J.outerIndexPtr();
  SparseIndex* inner = J.innerIndexPtr();
  Scalar* values = J.valuePtr();
  Eigen::Index nnz = 0;
  for (Eigen::Index r = 0; r < G.rows(); ++r) {
    outer[r] = static_cast<SparseIndex>(nnz);
    // The pair's points in increasing index order; coinciding points are merged.
    Eigen::Index k[4];
    int q[4];
    for (int p = 0; p < 4; ++p) {
      k[p] = G.point_index(r, p);
      q[p] = p;
    }
    for (int a = 1; a < 4; ++a) {
      for (int b = a; b > 0 && k[b - 1] > k[b]; --b) {
        std::swap(k[b - 1], k[b]);
        std::swap(q[b - 1], q[b]);
      }
    }
    for (int p = 0; p < 4; ++p) {
      if (p > 0 && k[p] == k[p - 1]) {
        continue;  // merged into the previous point below
      }
      for (int x = 0; x < 3; ++x) {
        Scalar v = G.g(r, 3 * q[p] + x);
        for (int o = p + 1; o < 4 && k[o] == k[p]; ++o) {
          v += G.g(r, 3 * q[o] + x);
        }
        inner[nnz] = static_cast<SparseIndex>(3 * k[p] + x);
        values[nnz] = v;
        ++nnz;
      }
    }
  }
  outer[G.rows()] = static_cast<SparseIndex>(nnz);
  J.resizeNonZeros(nnz);
}

/// The point Jacobian as a row-major sparse matrix (see to_sparse_jacobian_into).
template <class Scalar>
inline Eigen::SparseMatrix<Scalar, Eigen::RowMajor> to_sparse_jacobian(
    const WritheGradients<Scalar>& G) {
  Eigen::SparseMatrix<Scalar, Eigen::RowMajor> J;
  to_sparse_jacobian_into(G, J);
  return J;
}

/// d vec(writhe_matrix(P1, P2)) / d(points): (n1*n2) x 3*(N1+N2), dense.
template <class D1, class D2>
inline Eigen::Matrix<typename D1::Scalar, Eigen::Dynamic, Eigen::Dynamic> writhe_matrix_jacobian(
    const Eigen::MatrixBase<D1>& P1, const Eigen::MatrixBase<D2>& P2) {
  return to_dense_jacobian(writhe_matrix_gradients(P1, P2));
}

/// The same Jacobian as a row-major Eigen::SparseMatrix (12 stored entries per row).
template <class D1, class D2>
inline Eigen::SparseMatrix<typename D1::Scalar, Eigen::RowMajor> writhe_matrix_jacobian_sparse(
    const Eigen::MatrixBase<D1>& P1, const Eigen::MatrixBase<D2>& P2) {
  return to_sparse_jacobian(writhe_matrix_gradients(P1, P2));
}

/// d vec(self_writhe_matrix(P)) / d(points): (n*n) x 3N, dense.
template <class D>
inline Eigen::Matrix<typename D::Scalar, Eigen::Dynamic, Eigen::Dynamic>
self_writhe_matrix_jacobian(const Eigen::MatrixBase<D>& P) {
  return to_dense_jacobian(self_writhe_matrix_gradients(P));
}

/// Chain rule with independent coordinates q = [q1; q2]: out = d vec(T) / dq,
/// (n1*n2) x (nq1 + nq2), columns q1's then q2's. J1 = dP1/dq1 (3N1 x nq1), J2 = dP2/dq2
/// (3N2 x nq2). out must already have that shape. For a self-writhe G, use the shared variant.
template <class Scalar, class DJ1, class DJ2>
inline void writhe_jacobian_q_into(const WritheGradients<Scalar>& G,
                                   const Eigen::MatrixBase<DJ1>& J1,
                                   const Eigen::MatrixBase<DJ2>& J2,
                                   Eigen::Ref<typename WritheGradients<Scalar>::DenseMatrix> out) {
  if (!detail::check_chain_rule_shapes(G, J1.rows(), J2.rows(),
                                       "writhe_jacobian_q: J1 must be 3N1 x nq1, J2 3N2 x nq2")) {
    return;
  }
  const bool shape_ok = out.rows() == G.rows() && out.cols() == J1.cols() + J2.cols();
  TOPOCOORDS_ENSURE(shape_ok, "writhe_jacobian_q_into: out must be (n1*n2) x (nq1+nq2)");
  if (!shape_ok) {
    return;
  }
  // the two chains write disjoint column ranges: each is written, not accumulated
  detail::accumulate_chain(G, 0, J1, out, 0, true);
  detail::accumulate_chain(G, 1, J2, out, J1.cols(), true);
}

/// Chain rule with independent coordinates: (n1*n2) x (nq1 + nq2). See writhe_jacobian_q_into.
template <class Scalar, class DJ1, class DJ2>
inline Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> writhe_jacobian_q(
    const WritheGradients<Scalar>& G, const Eigen::MatrixBase<DJ1>& J1,
    const Eigen::MatrixBase<DJ2>& J2) {
  Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> out(G.rows(), J1.cols() + J2.cols());
  writhe_jacobian_q_into(G, J1, J2, out);
  return out;
}

/// Chain rule with one q shared by both chains (e.g. two arms of one body, or a self-writhe
/// matrix with J1 = J2 = dP/dq): out = d vec(T) / dq, (n1*n2) x nq. J1 = dP1/dq (3N1 x nq),
/// J2 = dP2/dq (3N2 x nq). out must already have that shape.
template <class Scalar, class DJ1, class DJ2>
inline void writhe_jacobian_q_shared_into(
    const WritheGradients<Scalar>& G, const Eigen::MatrixBase<DJ1>& J1,
    const Eigen::MatrixBase<DJ2>& J2,
    Eigen::Ref<typename WritheGradients<Scalar>::DenseMatrix> out) {
  if (!detail::check_chain_rule_shapes(
          G, J1.rows(), J2.rows(), "writhe_jacobian_q_shared: J1 must be 3N1 x nq, J2 3N2 x nq")) {
    return;
  }
  const bool shape_ok = J1.cols() == J2.cols() && out.rows() == G.rows() && out.cols() == J1.cols();
  TOPOCOORDS_ENSURE(shape_ok,
                    "writhe_jacobian_q_shared_into: J1, J2 must have the same nq and out must "
                    "be (n1*n2) x nq");
  if (!shape_ok) {
    return;
  }
  detail::accumulate_chain(G, 0, J1, out, 0, true);
  detail::accumulate_chain(G, 1, J2, out, 0);
}

/// Chain rule with one shared q: (n1*n2) x nq. See writhe_jacobian_q_shared_into.
template <class Scalar, class DJ1, class DJ2>
inline Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> writhe_jacobian_q_shared(
    const WritheGradients<Scalar>& G, const Eigen::MatrixBase<DJ1>& J1,
    const Eigen::MatrixBase<DJ2>& J2) {
  Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> out(G.rows(), J1.cols());
  writhe_jacobian_q_shared_into(G, J1, J2, out);
  return out;
}

/// d vec(writhe_matrix(P1, P2)) / d[q1; q2] from the point Jacobians J1 = dP1/dq1 (3N1 x nq1)
/// and J2 = dP2/dq2 (3N2 x nq2): (n1*n2) x (nq1 + nq2).
template <class D1, class D2, class DJ1, class DJ2>
inline Eigen::Matrix<typename D1::Scalar, Eigen::Dynamic, Eigen::Dynamic> writhe_matrix_jacobian_q(
    const Eigen::MatrixBase<D1>& P1, const Eigen::MatrixBase<D2>& P2,
    const Eigen::MatrixBase<DJ1>& J1, const Eigen::MatrixBase<DJ2>& J2) {
  return writhe_jacobian_q(writhe_matrix_gradients(P1, P2), J1, J2);
}

/// d vec(writhe_matrix(P1, P2)) / dq for one q shared by both chains: (n1*n2) x nq.
template <class D1, class D2, class DJ1, class DJ2>
inline Eigen::Matrix<typename D1::Scalar, Eigen::Dynamic, Eigen::Dynamic>
writhe_matrix_jacobian_q_shared(const Eigen::MatrixBase<D1>& P1, const Eigen::MatrixBase<D2>& P2,
                                const Eigen::MatrixBase<DJ1>& J1,
                                const Eigen::MatrixBase<DJ2>& J2) {
  return writhe_jacobian_q_shared(writhe_matrix_gradients(P1, P2), J1, J2);
}

}  // namespace topocoords
