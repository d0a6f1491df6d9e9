// topocoords/qp/detail/gram_schmidt.hpp — v <- (I - Q Q') v for the first q columns of an
// orthonormal Q, by classical Gram–Schmidt, repeated only while a pass cancels much of v
// (Daniel, Gragg, Kaufman & Stewart 1976): a second pass when the first left less than 1/8 of
// |v|, a third when the second removed more than half; v lies in span(Q) to working
// precision when the third removes more than half again. The coefficients Q'v (summed over the
// passes) are returned too: they are the new column of R in F^-1 N = Q R. Used by
// qp/hessian_factor.hpp and qp/dual_active_set.hpp; docs/qp.md, "Factorisation". Not public.
#pragma once

#include <Eigen/Core>

#include <cmath>

namespace topocoords {
namespace detail {

/// Projects v onto the orthogonal complement of span(Q(:, 0:q)); coefficients (size >= q)
/// receives Q'v, correction (size >= q) is scratch. Returns |v| after the projection and sets
/// in_span when the passes show v to lie in the span.
template <class Basis, class VectorType, class Coefficients, class Correction>
typename VectorType::Scalar project_out(const Basis& Q, Eigen::Index q, VectorType& v, Coefficients&& coefficients,
                                        Correction&& correction, bool& in_span) {
  using Scalar = typename VectorType::Scalar;
  using std::sqrt;
  in_span = false;
  if (q == 0) return v.norm();
  const auto basis = Q.leftCols(q);
  auto c = coefficients.head(q);
  auto dc = correction.head(q);
  const Scalar before = v.norm();
  c.noalias() = basis.transpose() * v;
  v.noalias() -= basis * c;
  Scalar previous = v.norm();
  // One pass leaves v_perp orthogonal to Q up to about (|v| / |v_perp|) units of the rounding
  // of the pass; when |v_perp| >= |v| / 8 that is at most 8 units, and a second pass is spent
  // only below that.
  if (previous * Scalar(8) >= before) return previous;
  for (int pass = 0; pass < 2; ++pass) {
    dc.noalias() = basis.transpose() * v;
    v.noalias() -= basis * dc;
    c += dc;
    const Scalar now = v.norm();
    if (now >= Scalar(0.5) * previous) return now;
    previous = now;
  }
  in_span = true;
  return previous;
}

}  // namespace detail
}  // namespace topocoords
