// topocoords/detail/output_shape.hpp — the shape contract of the `_into` outputs of the
// kinematics: a resizable matrix is sized (no allocation when it already has the shape), a fixed
// one (a block, a Ref, a Map) must already have it. Not included directly; the contract is in
// docs/kinematics.md ("Outputs").
#pragma once

#include <type_traits>

#include <Eigen/Core>

#include "topocoords/detail/numeric.hpp"
#include "topocoords/ensure.hpp"

namespace topocoords {
namespace detail {

/// Sizes a resizable output to rows x cols, or checks the shape of a fixed one. On a wrong fixed
/// shape it fails the precondition, fills the output with NaN and returns false.
template <typename Derived>
bool prepare_output(const Eigen::MatrixBase<Derived>& out_const, Eigen::Index rows,
                    Eigen::Index cols) {
  Derived& out = const_cast<Derived&>(out_const.derived());
  using Plain = std::is_base_of<Eigen::PlainObjectBase<Derived>, Derived>;
  if constexpr (Plain::value) {
    const bool rows_fit =
        (Derived::RowsAtCompileTime == Eigen::Dynamic || Derived::RowsAtCompileTime == rows) &&
        (Derived::MaxRowsAtCompileTime == Eigen::Dynamic || rows <= Derived::MaxRowsAtCompileTime);
    const bool cols_fit =
        (Derived::ColsAtCompileTime == Eigen::Dynamic || Derived::ColsAtCompileTime == cols) &&
        (Derived::MaxColsAtCompileTime == Eigen::Dynamic || cols <= Derived::MaxColsAtCompileTime);
    if (rows_fit && cols_fit) {
      out.resize(rows, cols);
      return true;
    }
  }
  const bool ok = out.rows() == rows && out.cols() == cols;
  TOPOCOORDS_ENSURE(out.rows() == rows && out.cols() == cols, "output has the wrong shape");
  if (!ok) out.setConstant(quiet_nan<typename Derived::Scalar>());
  return ok;
}

}  // namespace detail
}  // namespace topocoords
