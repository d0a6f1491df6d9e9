// topocoords/qp/detail/dense_kernels.hpp — the dense kernels of the built-in QP solver, none of
// which allocates (a plain Eigen product of these sizes would allocate its packing buffers):
//   gram_lower:  lower triangle of M'M, on 64 x 64 tiles of the result, 128 deep
//                (64 * 128 * sizeof(long double) = 128 KiB, Eigen's EIGEN_STACK_ALLOCATION_LIMIT,
//                keeps the packing on the stack).
// Not part of the public API.
#pragma once

#include <Eigen/Core>

#include <algorithm>

namespace topocoords {
namespace detail {

inline constexpr Eigen::Index kProductTile = 64;
inline constexpr Eigen::Index kProductDepth = 128;

template <class Scalar>
using DynamicMatrix = Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic>;

/// The lower triangle (diagonal included) of M'M (M rows x cols) into G (cols x cols or
/// larger, top-left block); the strict upper triangle of that block is left as it was.
template <class Scalar>
void gram_lower(const Eigen::Ref<const DynamicMatrix<Scalar>>& M, Eigen::Ref<DynamicMatrix<Scalar>> G) {
  using Index = Eigen::Index;
  const Index cols = M.cols(), depth = M.rows();
  for (Index j = 0; j < cols; j += kProductTile) {
    const Index bj = std::min(kProductTile, cols - j);
    for (Index i = j; i < cols; i += kProductTile) {
      const Index bi = std::min(kProductTile, cols - i);
      auto block = G.block(i, j, bi, bj);
      block.setZero();
      for (Index d = 0; d < depth; d += kProductDepth) {
        const Index bd = std::min(kProductDepth, depth - d);
        block.noalias() += M.block(d, i, bd, bi).transpose() * M.block(d, j, bd, bj);
      }
    }
  }
}

}  // namespace detail
}  // namespace topocoords
