// topocoords/qp/detail/dense_kernels.hpp — the dense kernels of the built-in QP solver, none of
// which allocates (a plain Eigen product or triangular solve of these sizes would allocate its
// packing buffers):
//   gram_lower:            lower triangle of M'M
//   gram_lower_by_support: the same for few columns, each dot product over the rows where both
//                          columns can be nonzero
//   cholesky_in_place:     A = L L' (lower triangle)
//   lower_solve_in_place:  B <- L^-1 B (L lower triangular), by block forward substitution
//   multiply_add:          C += alpha A B        multiply_transpose_add:  C += alpha A' B
// Level-3 products run on 64 x 64 tiles of the result, 128 deep (64 * 128 * sizeof(long double)
// = 128 KiB, Eigen's EIGEN_STACK_ALLOCATION_LIMIT, keeps the packing on the stack); small
// Gram matrices and Cholesky factors use column dot products and matrix-vector products,
// which have less overhead at those sizes (docs/performance.md, QP). Not part of the public API.
#pragma once

#include <Eigen/Cholesky>
#include <Eigen/Core>

#include <algorithm>
#include <cmath>
#include <limits>

namespace topocoords {
namespace detail {

inline constexpr Eigen::Index kProductTile = 64;
inline constexpr Eigen::Index kProductDepth = 128;
/// Up to this many columns a Gram matrix is formed by dot products, and up to this size a
/// Cholesky factorisation is left-looking by matrix-vector products.
inline constexpr Eigen::Index kSmallGramColumns = 32;
inline constexpr Eigen::Index kSmallCholeskySize = 160;

template <class Scalar>
using DynamicMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;

/// The lower triangle (diagonal included) of M'M (M rows x cols) into G (cols x cols or
/// larger, top-left block). The strict upper triangle of that block is not meaningful (the
/// diagonal tiles leave zeros there); readers use the lower triangle only.
template <class Scalar>
void gram_lower(const Eigen::Ref<const DynamicMatrix<Scalar>>& M, Eigen::Ref<DynamicMatrix<Scalar>> G) {
  using Index = Eigen::Index;
  const Index cols = M.cols(), depth = M.rows();
  if (cols <= kSmallGramColumns) {
    for (Index j = 0; j < cols; ++j)
      for (Index i = j; i < cols; ++i) G(i, j) = M.col(i).dot(M.col(j));
    return;
  }
  for (Index j = 0; j < cols; j += kProductTile) {
    const Index bj = std::min(kProductTile, cols - j);
    for (Index i = j; i < cols; i += kProductTile) {
      const Index bi = std::min(kProductTile, cols - i);
      auto block = G.block(i, j, bi, bj);
      block.setZero();
      for (Index d = 0; d < depth; d += kProductDepth) {
        const Index bd = std::min(kProductDepth, depth - d);
        if (i == j) {  // a diagonal tile: its lower triangle only (half the flops)
          block.template selfadjointView<Eigen::Lower>().rankUpdate(M.block(d, i, bd, bi).transpose());
        } else {
          block.noalias() += M.block(d, i, bd, bi).transpose() * M.block(d, j, bd, bj);
        }
      }
    }
  }
}

/// gram_lower for at most kSmallGramColumns columns (else gram_lower itself), each entry the
/// dot product over the overlap of the two columns' supports: column j of M is zero outside
/// rows [first[j], end[j]) (found here; first and end hold at least M.cols() entries). The
/// rows of a QP's working set that touch disjoint coordinates (the feet of a body, the legs of
/// an octopus) give zero entries at no cost.
template <class Scalar, class Indices>
void gram_lower_by_support(const Eigen::Ref<const DynamicMatrix<Scalar>>& M, Indices& first,
                           Indices& end, Eigen::Ref<DynamicMatrix<Scalar>> G) {
  using Index = Eigen::Index;
  const Index cols = M.cols(), rows = M.rows();
  if (cols > kSmallGramColumns) {
    gram_lower<Scalar>(M, G);
    return;
  }
  for (Index j = 0; j < cols; ++j) {
    Index a = 0, b = rows;
    while (a < rows && M(a, j) == Scalar(0)) ++a;
    while (b > a && M(b - 1, j) == Scalar(0)) --b;
    first[static_cast<std::size_t>(j)] = a;
    end[static_cast<std::size_t>(j)] = b;
  }
  for (Index j = 0; j < cols; ++j) {
    for (Index i = j; i < cols; ++i) {
      const Index a =
          std::max(first[static_cast<std::size_t>(i)], first[static_cast<std::size_t>(j)]);
      const Index b = std::min(end[static_cast<std::size_t>(i)], end[static_cast<std::size_t>(j)]);
      G(i, j) = b > a ? M.col(i).segment(a, b - a).dot(M.col(j).segment(a, b - a)) : Scalar(0);
    }
  }
}

/// A = L L' in place on the lower triangle of A (the strict upper triangle is not read).
/// False when a pivot is not positive or not finite.
template <class Scalar>
bool cholesky_in_place(Eigen::Ref<DynamicMatrix<Scalar>> A) {
  using Index = Eigen::Index;
  using std::sqrt;
  const Index n = A.rows();
  if (n > kSmallCholeskySize) {
    Eigen::LLT<Eigen::Ref<DynamicMatrix<Scalar>>, Eigen::Lower> llt(A);
    if (llt.info() != Eigen::Success) return false;
    return A.diagonal().allFinite();
  }
  for (Index j = 0; j < n; ++j) {
    if (j > 0) A.col(j).tail(n - j).noalias() -= A.bottomLeftCorner(n - j, j) * A.row(j).head(j).transpose();
    const Scalar pivot = A(j, j);
    if (!(pivot > 0) || !(pivot <= std::numeric_limits<Scalar>::max())) return false;
    A.col(j).tail(n - j) /= sqrt(pivot);
  }
  return true;
}

/// B <- L^-1 B for the lower triangle of L (size x size, top-left block of the argument) and
/// B (size x any).
template <class Scalar>
void lower_solve_in_place(const Eigen::Ref<const DynamicMatrix<Scalar>>& L, Eigen::Ref<DynamicMatrix<Scalar>> B) {
  using Index = Eigen::Index;
  const Index size = B.rows(), cols = B.cols();
  for (Index c = 0; c < cols; c += kProductTile) {
    const Index bc = std::min(kProductTile, cols - c);
    for (Index i = 0; i < size; i += kProductTile) {
      const Index bi = std::min(kProductTile, size - i);
      auto rows = B.block(i, c, bi, bc);
      for (Index d = 0; d < i; d += kProductDepth) {
        const Index bd = std::min(kProductDepth, i - d);
        rows.noalias() -= L.block(i, d, bi, bd) * B.block(d, c, bd, bc);
      }
      L.block(i, i, bi, bi).template triangularView<Eigen::Lower>().solveInPlace(rows);
    }
  }
}

/// C += alpha A B (A rows x depth, B depth x cols).
template <class Scalar>
void multiply_add(Scalar alpha, const Eigen::Ref<const DynamicMatrix<Scalar>>& A,
                  const Eigen::Ref<const DynamicMatrix<Scalar>>& B, Eigen::Ref<DynamicMatrix<Scalar>> C) {
  using Index = Eigen::Index;
  const Index rows = C.rows(), cols = C.cols(), depth = A.cols();
  for (Index c = 0; c < cols; c += kProductTile) {
    const Index bc = std::min(kProductTile, cols - c);
    for (Index i = 0; i < rows; i += kProductTile) {
      const Index bi = std::min(kProductTile, rows - i);
      for (Index d = 0; d < depth; d += kProductDepth) {
        const Index bd = std::min(kProductDepth, depth - d);
        C.block(i, c, bi, bc).noalias() += alpha * (A.block(i, d, bi, bd) * B.block(d, c, bd, bc));
      }
    }
  }
}

/// C += alpha A' B (A depth x rows, B depth x cols).
template <class Scalar>
void multiply_transpose_add(Scalar alpha, const Eigen::Ref<const DynamicMatrix<Scalar>>& A,
                            const Eigen::Ref<const DynamicMatrix<Scalar>>& B,
                            Eigen::Ref<DynamicMatrix<Scalar>> C) {
  using Index = Eigen::Index;
  const Index rows = C.rows(), cols = C.cols(), depth = A.rows();
  for (Index c = 0; c < cols; c += kProductTile) {
    const Index bc = std::min(kProductTile, cols - c);
    for (Index i = 0; i < rows; i += kProductTile) {
      const Index bi = std::min(kProductTile, rows - i);
      for (Index d = 0; d < depth; d += kProductDepth) {
        const Index bd = std::min(kProductDepth, depth - d);
        C.block(i, c, bi, bc).noalias() += alpha * (A.block(d, i, bd, bi).transpose() * B.block(d, c, bd, bc));
      }
    }
  }
}

}  // namespace detail
}  // namespace topocoords
