// topocoords/configuration_space.hpp — the configuration space of the keyframe helpers
// (interpolate.hpp): how a tangent step dq (nq, the step's size) moves an ambient configuration
// q (nx), and which dq takes one configuration to another. docs/step.md, "Manifold
// configurations", has the quaternion example.
//
//   retract(q, dq)       q ⊕ dq: nx-vector q, nq-vector dq  -> nx-vector
//   difference(qb, qa)   qb ⊖ qa: two nx-vectors            -> the nq-vector dq with qa ⊕ dq = qb
//   tangent_size(q)      nq at the ambient q (negative: q has no valid shape)
//
// The convention is the right plus / right minus of Solà, Deray & Atchuthan 2018, "A micro Lie
// theory", eq. (25), (26): q ⊕ dq = q Exp(dq), qb ⊖ qa = Log(qa^-1 qb), as manif's rplus and
// rminus; the target comes first in difference(qb, qa) as in manif's qb.rminus(qa) (Pinocchio's
// difference(q0, q1) takes them the other way round). VectorSpace (q + dq, qb - qa, nx = nq) is
// the default of every helper.
#pragma once

#include <Eigen/Core>

#include <type_traits>
#include <utility>

#include "topocoords/ensure.hpp"

namespace topocoords {

/// The flat configuration space R^n: retract(q, dq) = q + dq, difference(qb, qa) = qb - qa,
/// tangent_size(q) = q.size(). The default of track_keyframe_segment and track_keyframes.
///
/// A configuration space of your own is any type with these three const (or static) members,
/// called with Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1> (is_configuration_space_v
/// checks them at compile time):
/// \code
/// struct BallJointChain {  // J unit quaternions: nx = 4 J, nq = 3 J
///   Eigen::Index tangent_size(const Vector& q) const;                  // 3 q.size() / 4, or -1
///   Vector retract(const Vector& q, const Vector& dq) const;           // q_j Exp(dq_j), nx
///   Vector difference(const Vector& q_b, const Vector& q_a) const;     // Log(q_a^-1 q_b), nq
/// };
/// \endcode
/// retract must return nx entries and difference tangent_size(q) entries (checked with
/// TOPOCOORDS_ENSURE by the helpers); retract(q, 0) should be q and difference(retract(q, v), q)
/// should be v for the v the steps take.
struct VectorSpace {
  template <class Derived>
  static Eigen::Index tangent_size(const Eigen::MatrixBase<Derived>& q) {
    return q.size();
  }

  /// q + dq (both n). Sizes that differ fail TOPOCOORDS_ENSURE and return an empty vector.
  template <class DQ, class DV>
  static Eigen::Matrix<typename DQ::Scalar, Eigen::Dynamic, 1> retract(
      const Eigen::MatrixBase<DQ>& q, const Eigen::MatrixBase<DV>& dq) {
    const bool ok = q.size() == dq.size();
    TOPOCOORDS_ENSURE(ok, "VectorSpace::retract: q and dq must have the same size");
    if (!ok) return Eigen::Matrix<typename DQ::Scalar, Eigen::Dynamic, 1>();
    return q + dq;
  }

  /// q_b - q_a (both n). Sizes that differ fail TOPOCOORDS_ENSURE and return an empty vector.
  template <class DB, class DA>
  static Eigen::Matrix<typename DB::Scalar, Eigen::Dynamic, 1> difference(
      const Eigen::MatrixBase<DB>& q_b, const Eigen::MatrixBase<DA>& q_a) {
    const bool ok = q_b.size() == q_a.size();
    TOPOCOORDS_ENSURE(ok, "VectorSpace::difference: q_b and q_a must have the same size");
    if (!ok) return Eigen::Matrix<typename DB::Scalar, Eigen::Dynamic, 1>();
    return q_b - q_a;
  }
};

namespace detail {
template <class Space, class Scalar, class = void>
struct configuration_space_check : std::false_type {};
template <class Space, class Scalar>
struct configuration_space_check<
    Space, Scalar,
    std::void_t<decltype(std::declval<const Space&>().tangent_size(
                    std::declval<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>&>())),
                decltype(std::declval<const Space&>().retract(
                    std::declval<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>&>(),
                    std::declval<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>&>())),
                decltype(std::declval<const Space&>().difference(
                    std::declval<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>&>(),
                    std::declval<const Eigen::Matrix<Scalar, Eigen::Dynamic, 1>&>()))>> {
  using Vector = Eigen::Matrix<Scalar, Eigen::Dynamic, 1>;
  static constexpr bool value =
      std::is_convertible<decltype(std::declval<const Space&>().tangent_size(
                              std::declval<const Vector&>())),
                          Eigen::Index>::value &&
      std::is_convertible<decltype(std::declval<const Space&>().retract(
                              std::declval<const Vector&>(), std::declval<const Vector&>())),
                          Vector>::value &&
      std::is_convertible<decltype(std::declval<const Space&>().difference(
                              std::declval<const Vector&>(), std::declval<const Vector&>())),
                          Vector>::value;
};
}  // namespace detail

/// True when Space has tangent_size, retract and difference as above for Scalar.
template <class Space, class Scalar>
inline constexpr bool is_configuration_space_v =
    detail::configuration_space_check<Space, Scalar>::value;

}  // namespace topocoords
