// topocoords/gli.hpp — the Gauss linking integral (GLI) of two straight segments and its gradient.
//
// For segment a->b and segment c->d (points in R^3), eq. (1) of the paper, with the sign and the
// 1/(4 pi) that its appendix omits:
//
//   T = 1/(4 pi) Int_0^1 Int_0^1 ((b-a) x (d-c)) . (g1(s) - g2(t)) / |g1(s) - g2(t)|^3 ds dt,
//   g1(s) = a + s (b-a),   g2(t) = c + t (d-c).
//
// Summed over the segment pairs of two closed polygons it gives their linking number (+1 for a
// right-handed Hopf link); |T| < 1/2.
//
// Conventions (docs/math.md has the derivations, the accuracy argument and the measured errors):
//   - exactly 0 for shared endpoints, a zero-length segment, touching, exactly parallel or
//     exactly coplanar (as computed) segments: zeros of eq. (1) itself;
//   - NaN when any coordinate is infinite or NaN (never a finite wrong number);
//   - invariant under uniform scaling (bit-identical for powers of two), finite for any finite
//     input;
//   - double: absolute error <= 4e-15 (generic, nearly touching, nearly coplanar, parallel, tiny),
//     relative <= 1e-12 for far pairs; an endpoint within g of the other segment is the inherent
//     ill-conditioned case (error ~ eps * length / g).
// Scalar: float, double, long double, Eigen::AutoDiffScalar (derivatives of the formula). The
// gradient functions use a closed form (Biot-Savart type), not differences.
#pragma once

#include <Eigen/Core>

#include <limits>
#include <type_traits>

#include "topocoords/detail/gli_kernel.hpp"
#include "topocoords/ensure.hpp"

namespace topocoords {

/// The value and the gradient of segment_gli, computed in one pass.
/// gradient = (dT/da, dT/db, dT/dc, dT/dd), each (x, y, z).
template <class Scalar>
struct SegmentGliWithGradient {
  Scalar value;
  Eigen::Matrix<Scalar, 12, 1> gradient;
};

/// Gauss linking integral of segment a->b with segment c->d, eq. (1) with its sign and 1/(4 pi).
/// a, b, c, d: 3 x 1 (or 1 x 3), same Scalar. |T| < 1/2; exactly 0 for shared endpoints,
/// zero-length, parallel, coplanar and touching pairs; NaN for non-finite input.
template <class DA, class DB, class DC, class DD>
inline typename DA::Scalar segment_gli(const Eigen::MatrixBase<DA>& a,
                                       const Eigen::MatrixBase<DB>& b,
                                       const Eigen::MatrixBase<DC>& c,
                                       const Eigen::MatrixBase<DD>& d) {
  using S = typename DA::Scalar;
  detail::gli_static_checks<DA, DB, DC, DD>();
  if (!detail::gli_check_shapes(a, b, c, d)) return std::numeric_limits<S>::quiet_NaN();
  const detail::CanonicalPair<S> p = detail::canonical_pair_of<S>(a, b, c, d);
  return detail::gli_value_of_canonical(p, detail::gli_loop_of_canonical(p));
}

/// Analytic gradient of segment_gli: (dT/da, dT/db, dT/dc, dT/dd), each (x, y, z).
/// Where the segments touch or share an endpoint T is not differentiable (it jumps when they
/// are pulled apart out of their common plane); the gradient returned there is 0, the derivative
/// along the motions that keep them touching. NaN for non-finite input.
template <class DA, class DB, class DC, class DD>
inline Eigen::Matrix<typename DA::Scalar, 12, 1> segment_gli_gradient(
    const Eigen::MatrixBase<DA>& a, const Eigen::MatrixBase<DB>& b, const Eigen::MatrixBase<DC>& c,
    const Eigen::MatrixBase<DD>& d) {
  using S = typename DA::Scalar;
  detail::gli_static_checks<DA, DB, DC, DD>();
  Eigen::Matrix<S, 12, 1> g;
  if (!detail::gli_check_shapes(a, b, c, d)) {
    g.setConstant(std::numeric_limits<S>::quiet_NaN());
    return g;
  }
  const detail::CanonicalPair<S> p = detail::canonical_pair_of<S>(a, b, c, d);
  detail::gli_gradient_of_canonical(p, detail::gli_loop_of_canonical(p), g.data());
  return g;
}

/// segment_gli and segment_gli_gradient in one pass (they share the loop's norms and directions).
template <class DA, class DB, class DC, class DD>
inline SegmentGliWithGradient<typename DA::Scalar> segment_gli_with_gradient(
    const Eigen::MatrixBase<DA>& a, const Eigen::MatrixBase<DB>& b, const Eigen::MatrixBase<DC>& c,
    const Eigen::MatrixBase<DD>& d) {
  using S = typename DA::Scalar;
  detail::gli_static_checks<DA, DB, DC, DD>();
  SegmentGliWithGradient<S> out;
  if (!detail::gli_check_shapes(a, b, c, d)) {
    out.value = std::numeric_limits<S>::quiet_NaN();
    out.gradient.setConstant(out.value);
    return out;
  }
  const detail::CanonicalPair<S> p = detail::canonical_pair_of<S>(a, b, c, d);
  const detail::GliLoop<S> L = detail::gli_loop_of_canonical(p);
  out.value = detail::gli_value_of_canonical(p, L);
  detail::gli_gradient_of_canonical(p, L, out.gradient.data());
  return out;
}

}  // namespace topocoords
