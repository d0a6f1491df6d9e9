// topocoords/detail/numeric.hpp — the small numeric helpers every layer uses, in one copy:
// finiteness tests that also work for Eigen::AutoDiffScalar, a typed quiet NaN, and a plain
// entry sum (Eigen's packet reduction is avoided: with gcc 12 and AVX-512 it trips a false
// -Wmaybe-uninitialized in user builds). Not part of the public API.
#pragma once

#include <Eigen/Core>

#include <cmath>
#include <limits>
#include <type_traits>

namespace topocoords {
namespace detail {

/// True for finite values. Floating point: std::isfinite. Other scalars (AutoDiff): x - x == 0,
/// which is false exactly for infinities and NaN.
template <class S>
inline bool is_finite(const S& x) {
  if constexpr (std::is_floating_point<S>::value) {
    return std::isfinite(x);
  } else {
    return S(x - x) == S(0);
  }
}

/// Every entry finite (an empty matrix passes). Floating point: one vectorised reduction
/// (x * 0 is NaN exactly when x is NaN or infinite); other scalars: entry by entry.
template <class Derived>
inline bool all_finite(const Eigen::DenseBase<Derived>& m) {
  using S = typename Derived::Scalar;
  if (m.size() == 0) return true;
  if constexpr (std::is_floating_point<S>::value) {
    return !std::isnan((m.derived().array() * S(0)).sum());
  } else {
    for (Eigen::Index j = 0; j < m.cols(); ++j) {
      for (Eigen::Index i = 0; i < m.rows(); ++i) {
        if (!is_finite(m.derived().coeff(i, j))) return false;
      }
    }
    return true;
  }
}

/// A quiet NaN of type S (AutoDiff scalars through double).
template <class S>
inline S quiet_nan() {
  if constexpr (std::is_floating_point<S>::value) {
    return std::numeric_limits<S>::quiet_NaN();
  } else {
    return S(std::numeric_limits<double>::quiet_NaN());
  }
}

/// Sum of all entries, column by column with four partial sums (the order is fixed, so the
/// result does not depend on the instruction set).
template <class Derived>
inline typename Derived::Scalar entry_sum(const Eigen::DenseBase<Derived>& M) {
  using S = typename Derived::Scalar;
  S total = S(0);
  for (Eigen::Index j = 0; j < M.cols(); ++j) {
    S a0 = S(0), a1 = S(0), a2 = S(0), a3 = S(0);
    Eigen::Index i = 0;
    for (; i + 4 <= M.rows(); i += 4) {
      a0 += M.derived().coeff(i, j);
      a1 += M.derived().coeff(i + 1, j);
      a2 += M.derived().coeff(i + 2, j);
      a3 += M.derived().coeff(i + 3, j);
    }
    for (; i < M.rows(); ++i) a0 += M.derived().coeff(i, j);
    total += (a0 + a1) + (a2 + a3);
  }
  return total;
}

}  // namespace detail
}  // namespace topocoords
