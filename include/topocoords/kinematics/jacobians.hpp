// topocoords/kinematics/jacobians.hpp — analytic Jacobians of the kinematics: dP/dq of a point
// chain (full, (3N) x nq, or compact, (3N) x m over the m coordinates that move it), of one
// point on a link, of a link's rotation (angular), and of the centre of mass.
//
// For a world point x on link L and a coordinate i of a joint j on L's path to the root (o_j its
// centre, axis_i = state.axis.col(i)):  dx/dq_i = axis_i x (x - o_j) for a rotation, axis_i for a
// translation of a free joint, and 0 for joints off the path. Row 3k + {0,1,2} is {x,y,z} of
// point k. The _into forms write caller-owned outputs and allocate nothing after the first call.
// Docs: docs/kinematics.md ("Outputs").
#pragma once

#include <cstddef>

#include <Eigen/Core>

#include "topocoords/detail/numeric.hpp"
#include "topocoords/detail/output_shape.hpp"
#include "topocoords/detail/rotation.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/kinematics/point_chain.hpp"
#include "topocoords/kinematics/tree.hpp"

namespace topocoords {
namespace detail {
namespace kinematics {

/// True if every point of `chain` sits on a link of `tree` and of `state`; else fails the
/// precondition.
template <typename Scalar>
bool point_chain_matches(const KinematicTree<Scalar>& tree, const KinematicState<Scalar>& state,
                         const PointChain<Scalar>& chain) {
  bool chain_links_in_tree = true;
  for (const auto& p : chain.points()) {
    chain_links_in_tree = chain_links_in_tree && tree.valid_link(p.link) &&
                          static_cast<std::size_t>(p.link) < state.origin.size();
  }
  TOPOCOORDS_ENSURE(chain_links_in_tree, "the chain holds a link that is not in this tree");
  return chain_links_in_tree;
}

/// Calls put(c, column) for every coordinate c that moves the world point x fixed to `link`,
/// with column = dx/dq_c (3-vector).
template <typename Scalar, typename Put>
inline void for_each_point_column(const KinematicTree<Scalar>& tree,
                                  const KinematicState<Scalar>& state, int link,
                                  const Vector3<Scalar>& x, Put&& put) {
  for (int l = link; l >= 0;) {
    const Joint<Scalar>& j = tree.joint(l);
    const int first = j.first_coordinate;
    int c = first;
    const int end = first + j.dof;
    if (j.type == JointType::Free) {
      for (; c < first + 3; ++c) put(c, Vector3<Scalar>(state.axis.col(c)));
    }
    if (c < end) {
      const Vector3<Scalar> r = x - state.origin[static_cast<std::size_t>(l)];
      for (; c < end; ++c) put(c, cross(state.axis.col(c), r));
    }
    l = j.parent;
  }
}

/// dP/dq of `chain` into `jacobian_out`, (3N) x `columns`: the one routine behind
/// chain_jacobian_into and chain_jacobian_compact_into, which differ only in the column map.
/// Coordinate c, when it moves point k, goes to rows 3k .. 3k+2 of column column_of(c) (an int in
/// [0, columns)); every other entry is zero. Full: columns = nq, column_of(c) = c. Compact:
/// columns = chain.coordinates().size(), column_of = chain.compact_column (the inverse of
/// chain.coordinates()).
template <typename Scalar, typename ColumnOf, typename DerivedJ>
void chain_jacobian_columns_into(const KinematicTree<Scalar>& tree,
                                 const KinematicState<Scalar>& state,
                                 const PointChain<Scalar>& chain, Eigen::Index columns,
                                 const ColumnOf& column_of,
                                 const Eigen::MatrixBase<DerivedJ>& jacobian_out) {
  DerivedJ& jac = const_cast<DerivedJ&>(jacobian_out.derived());
  if (!prepare_output(jac, 3 * Eigen::Index(chain.size()), columns)) return;
  if (!state_matches(tree, state) || !point_chain_matches(tree, state, chain)) {
    jac.setConstant(quiet_nan<Scalar>());
    return;
  }
  jac.setZero();
  for (int k = 0; k < chain.size(); ++k) {
    const auto& p = chain.point(k);
    const auto ul = static_cast<std::size_t>(p.link);
    const Vector3<Scalar> x = state.rotation[ul] * p.local + state.origin[ul];
    for_each_point_column(tree, state, p.link, x, [&](int c, const Vector3<Scalar>& column) {
      jac.template block<3, 1>(3 * Eigen::Index(k), column_of(c)) = column;
    });
  }
}

}  // namespace kinematics
}  // namespace detail

/// dP/dq, (3N) x nq: row 3k + {0,1,2} = {x,y,z} of point k, column i = coordinate i of the whole
/// tree (columns of coordinates that move no point of the chain are exactly zero).
template <typename Scalar, typename DerivedJ>
void chain_jacobian_into(const KinematicTree<Scalar>& tree, const KinematicState<Scalar>& state,
                         const PointChain<Scalar>& chain,
                         const Eigen::MatrixBase<DerivedJ>& jacobian_out) {
  detail::kinematics::chain_jacobian_columns_into(
      tree, state, chain, tree.num_coordinates(), [](int c) { return c; }, jacobian_out);
}

template <typename Scalar>
Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> chain_jacobian(
    const KinematicTree<Scalar>& tree, const KinematicState<Scalar>& state,
    const PointChain<Scalar>& chain) {
  Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> jac;
  chain_jacobian_into(tree, state, chain, jac);
  return jac;
}

/// The nonzero columns of chain_jacobian only: (3N) x m with m = chain.coordinates().size();
/// column j is coordinate chain.coordinates()[j]. For a body with many coordinates (an octopus
/// leg moves 36 of 288) this is the cheap form to multiply with dT/dP.
template <typename Scalar, typename DerivedJ>
void chain_jacobian_compact_into(const KinematicTree<Scalar>& tree,
                                 const KinematicState<Scalar>& state,
                                 const PointChain<Scalar>& chain,
                                 const Eigen::MatrixBase<DerivedJ>& jacobian_out) {
  detail::kinematics::chain_jacobian_columns_into(
      tree, state, chain, static_cast<Eigen::Index>(chain.coordinates().size()),
      [&chain](int c) { return chain.compact_column(c); }, jacobian_out);
}

template <typename Scalar>
Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> chain_jacobian_compact(
    const KinematicTree<Scalar>& tree, const KinematicState<Scalar>& state,
    const PointChain<Scalar>& chain) {
  Eigen::Matrix<Scalar, Eigen::Dynamic, Eigen::Dynamic> jac;
  chain_jacobian_compact_into(tree, state, chain, jac);
  return jac;
}

/// d x / dq, 3 x nq, for the world point x of `local` (link frame) on `link`: an end effector,
/// a foot held in place.
template <typename Scalar, typename DerivedX, typename DerivedJ>
void point_jacobian_into(const KinematicTree<Scalar>& tree, const KinematicState<Scalar>& state,
                         int link, const Eigen::MatrixBase<DerivedX>& local,
                         const Eigen::MatrixBase<DerivedJ>& jacobian_out) {
  DerivedJ& jac = const_cast<DerivedJ&>(jacobian_out.derived());
  if (!detail::prepare_output(jac, 3, tree.num_coordinates())) return;
  const bool link_ok = tree.valid_link(link);
  TOPOCOORDS_ENSURE(tree.valid_link(link), "point_jacobian: link must be a link of the tree");
  if (!link_ok || !detail::kinematics::state_matches(tree, state)) {
    jac.setConstant(detail::quiet_nan<Scalar>());
    return;
  }
  jac.setZero();
  const auto ul = static_cast<std::size_t>(link);
  const Eigen::Matrix<Scalar, 3, 1> x = state.rotation[ul] * local + state.origin[ul];
  detail::kinematics::for_each_point_column(
      tree, state, link, x,
      [&](int c, const Eigen::Matrix<Scalar, 3, 1>& column) { jac.col(c) = column; });
}

template <typename Scalar, typename DerivedX>
Eigen::Matrix<Scalar, 3, Eigen::Dynamic> point_jacobian(const KinematicTree<Scalar>& tree,
                                                        const KinematicState<Scalar>& state,
                                                        int link,
                                                        const Eigen::MatrixBase<DerivedX>& local) {
  Eigen::Matrix<Scalar, 3, Eigen::Dynamic> jac(3, tree.num_coordinates());
  point_jacobian_into(tree, state, link, local, jac);
  return jac;
}

/// The angular Jacobian of `link`, 3 x nq: the link's world angular velocity is J dq
/// (d(R) R^T = [J dq]x). Linear coordinates and joints off the link's root path give zeros.
template <typename Scalar, typename DerivedJ>
void angular_jacobian_into(const KinematicTree<Scalar>& tree, const KinematicState<Scalar>& state,
                           int link, const Eigen::MatrixBase<DerivedJ>& jacobian_out) {
  DerivedJ& jac = const_cast<DerivedJ&>(jacobian_out.derived());
  if (!detail::prepare_output(jac, 3, tree.num_coordinates())) return;
  const bool link_ok = tree.valid_link(link);
  TOPOCOORDS_ENSURE(tree.valid_link(link), "angular_jacobian: link must be a link of the tree");
  if (!link_ok || !detail::kinematics::state_matches(tree, state)) {
    jac.setConstant(detail::quiet_nan<Scalar>());
    return;
  }
  jac.setZero();
  for (int l = link; l >= 0; l = tree.parent(l)) {
    const Joint<Scalar>& j = tree.joint(l);
    const int first = j.first_coordinate + (j.type == JointType::Free ? 3 : 0);
    for (int c = first; c < j.first_coordinate + j.dof; ++c) jac.col(c) = state.axis.col(c);
  }
}

template <typename Scalar>
Eigen::Matrix<Scalar, 3, Eigen::Dynamic> angular_jacobian(const KinematicTree<Scalar>& tree,
                                                          const KinematicState<Scalar>& state,
                                                          int link) {
  Eigen::Matrix<Scalar, 3, Eigen::Dynamic> jac(3, tree.num_coordinates());
  angular_jacobian_into(tree, state, link, jac);
  return jac;
}

/// d(centre of mass)/dq, 3 x nq. Column i of joint j: axis_i x (S_j - M_j o_j) / M for an angular
/// coordinate, axis_i M_j / M for a linear one, with M_j, S_j the mass and mass moment of j's
/// subtree, o_j its origin and M the total mass. O(nq), not a sum of point Jacobians.
template <typename Scalar, typename DerivedJ>
void center_of_mass_jacobian_into(const KinematicTree<Scalar>& tree,
                                  const KinematicState<Scalar>& state,
                                  const Eigen::MatrixBase<DerivedJ>& jacobian_out) {
  DerivedJ& jac = const_cast<DerivedJ&>(jacobian_out.derived());
  if (!detail::prepare_output(jac, 3, tree.num_coordinates())) return;
  const Scalar total = tree.total_mass();
  const bool ok = total > Scalar(0);
  TOPOCOORDS_ENSURE(total > Scalar(0), "center_of_mass_jacobian: the tree has no mass");
  if (!ok || !detail::kinematics::state_matches(tree, state)) {
    jac.setConstant(detail::quiet_nan<Scalar>());
    return;
  }
  for (int l = 0; l < tree.num_links(); ++l) {
    const auto ul = static_cast<std::size_t>(l);
    const Joint<Scalar>& j = tree.joint(l);
    const Scalar share = state.subtree_mass[ul] / total;
    const Eigen::Matrix<Scalar, 3, 1> arm =
        (state.subtree_moment[ul] - state.subtree_mass[ul] * state.origin[ul]) / total;
    int c = j.first_coordinate;
    if (j.type == JointType::Free) {
      for (; c < j.first_coordinate + 3; ++c) jac.col(c) = share * state.axis.col(c);
    }
    for (; c < j.first_coordinate + j.dof; ++c) {
      jac.col(c) = detail::kinematics::cross(state.axis.col(c), arm);
    }
  }
}

template <typename Scalar>
Eigen::Matrix<Scalar, 3, Eigen::Dynamic> center_of_mass_jacobian(
    const KinematicTree<Scalar>& tree, const KinematicState<Scalar>& state) {
  Eigen::Matrix<Scalar, 3, Eigen::Dynamic> jac(3, tree.num_coordinates());
  center_of_mass_jacobian_into(tree, state, jac);
  return jac;
}

}  // namespace topocoords
