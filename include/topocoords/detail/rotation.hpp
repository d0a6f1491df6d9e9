// topocoords/detail/rotation.hpp — the rotations behind the kinematics (kinematics/tree.hpp):
// Rodrigues' formula for the revolute axes and the exponential map of SO(3) with its left
// Jacobian for ball and free joints. Not included directly; docs/kinematics.md has the long form.
//
// Column vectors, right-handed frames, radians. skew(v) * x == v.cross(x).
#pragma once

#include <cmath>
#include <limits>

#include <Eigen/Core>

namespace topocoords {
namespace detail {
namespace kinematics {

template <typename Scalar>
using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
template <typename Scalar>
using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;

/// a x b (the kinematics need only Eigen/Core, not Eigen/Geometry).
template <typename DerivedA, typename DerivedB>
inline Vector3<typename DerivedA::Scalar> cross(const Eigen::MatrixBase<DerivedA>& a,
                                                const Eigen::MatrixBase<DerivedB>& b) {
  return Vector3<typename DerivedA::Scalar>(a(1) * b(2) - a(2) * b(1), a(2) * b(0) - a(0) * b(2),
                                            a(0) * b(1) - a(1) * b(0));
}

/// The cross-product matrix: skew(v) x = v x x.
template <typename Scalar>
inline Matrix3<Scalar> skew(const Vector3<Scalar>& v) {
  Matrix3<Scalar> k;
  k << Scalar(0), -v.z(), v.y(),  //
      v.z(), Scalar(0), -v.x(),   //
      -v.y(), v.x(), Scalar(0);
  return k;
}

/// Rotation by `angle` about the unit `axis` (Rodrigues): R = cI + s[a]x + (1 - c) a a^T.
/// Right-handed: a positive angle turns counter-clockwise looking down the axis towards the origin.
template <typename Scalar>
inline Matrix3<Scalar> axis_rotation(const Vector3<Scalar>& axis, const Scalar& angle) {
  using std::cos;
  using std::sin;
  const Scalar c = cos(angle);
  const Scalar s = sin(angle);
  const Scalar t = Scalar(1) - c;
  const Scalar& x = axis.x();
  const Scalar& y = axis.y();
  const Scalar& z = axis.z();
  Matrix3<Scalar> r;
  r << c + t * x * x, t * x * y - s * z, t * x * z + s * y,  //
      t * x * y + s * z, c + t * y * y, t * y * z - s * x,   //
      t * x * z - s * y, t * y * z + s * x, c + t * z * z;
  return r;
}

/// Below this |phi|^2 the rotation-vector coefficients are evaluated by their Taylor series
/// (keeps phi = 0 free of 0/0, and AutoDiff derivatives free of sqrt'(0)).
template <typename Scalar>
inline Scalar small_angle_squared() {
  using std::sqrt;
  return Scalar(sqrt(std::numeric_limits<Scalar>::epsilon()));
}

/// The exponential map of SO(3) and its left Jacobian, for the rotation vector phi (|phi| is the
/// angle in radians, phi / |phi| the axis):
///   R  = exp([phi]x) = I + a K + b K^2,      a = sin t / t,        b = (1 - cos t) / t^2,
///   Jl = I + b K + c K^2,                                          c = (t - sin t) / t^3,
/// with K = [phi]x and t = |phi|. Jl maps d(phi) to the angular velocity in the frame R is
/// expressed in: d(R) R^T = [Jl d(phi)]x. Jl is singular at t = 2 pi k, k >= 1 (and nowhere else).
template <typename Scalar>
inline void rotation_vector_exp(const Vector3<Scalar>& phi, Matrix3<Scalar>& rotation,
                                Matrix3<Scalar>& left_jacobian) {
  using std::sin;
  using std::sqrt;
  const Scalar t2 = phi.squaredNorm();
  Scalar a, b, c;
  if (t2 < small_angle_squared<Scalar>()) {
    // Taylor series, truncation error O(t^6) ~ epsilon^(3/2): below rounding. Constants are
    // Literal (double for AutoDiff) so that no derivative-free AutoDiff temporaries mix in.
    using L = typename Eigen::NumTraits<Scalar>::Literal;
    a = L(1) - t2 / L(6) * (L(1) - t2 / L(20));
    b = L(0.5) - t2 / L(24) * (L(1) - t2 / L(30));
    c = L(1) / L(6) - t2 / L(120) * (L(1) - t2 / L(42));
  } else {
    // NaN phi lands here too (the comparison is false) and propagates.
    const Scalar t = sqrt(t2);
    const Scalar s = sin(t);
    const Scalar h = sin(t / Scalar(2));
    a = s / t;
    b = Scalar(2) * h * h / t2;  // (1 - cos t) / t^2 without cancellation
    c = (t - s) / (t2 * t);      // cancels for small t, but c K^2 is O(t^2 c): absolute error ~ eps
  }
  const Matrix3<Scalar> k = skew(phi);
  const Matrix3<Scalar> k2 = k * k;
  rotation = Matrix3<Scalar>::Identity() + a * k + b * k2;
  left_jacobian = Matrix3<Scalar>::Identity() + b * k + c * k2;
}

}  // namespace kinematics
}  // namespace detail
}  // namespace topocoords
