// topocoords/qp/detail/gram_schmidt.hpp — v <- (I - Q Q') v for the first q columns of an
// orthonormal Q, by classical Gram–Schmidt applied twice, and a third time when the second pass
// still removed more than half (Daniel, Gragg, Kaufman & Stewart 1976); v lies in span(Q) to
// working precision when the third removes more than half again. The coefficients Q'v (summed over the
// passes) are returned too: they are the new column of R in F^-1 N = Q R. Used by
// qp/hessian_factor.hpp and qp/dual_active_set.hpp; docs/qp.md, "Factorisation". Not public.
#pragma once

#include <Eigen/Core>


namespace topocoords {
namespace detail {

/// Projects v onto the orthogonal complement of span(Q(:, 0:q)); coefficients (size >= q)
/// receives Q'v, correction (size >= q) is scratch. Returns |v| after the projection and sets
/// in_span when the passes show v to lie in the span.
template <class Basis, class VectorType, class Coefficients, class Correction>
typename VectorType::Scalar project_out(const Basis& Q, Eigen::Index q, VectorType& v, Coefficients&& coefficients,
                                        Correction&& correction, bool& in_span) {
  using Scalar = typename VectorType::Scalar;
  in_span = false;
  if (q == 0) return v.norm();
  const auto basis = Q.leftCols(q);
  auto c = coefficients.head(q);
  auto dc = correction.head(q);
  c.noalias() = basis.transpose() * v;
  v.noalias() -= basis * c;
  Scalar previous = v.norm();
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
