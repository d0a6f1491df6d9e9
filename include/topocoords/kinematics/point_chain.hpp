// topocoords/kinematics/point_chain.hpp — which points of a kinematic tree form a chain.
//
// A chain is a 3 x N polyline P; a PointChain is its description: N points, each a link and a
// point in that link's frame, in order. chain_points() evaluates it on a KinematicState:
// P.col(k) = rotation[link_k] * local_k + origin[link_k]. point_path() follows the tree from one
// link to another, link_chain() takes any links in any order. Its Jacobian dP/dq is in
// kinematics/jacobians.hpp. Docs: docs/kinematics.md ("Point chains").
#pragma once

#include <cstddef>
#include <vector>

#include <Eigen/Core>

#include "topocoords/detail/numeric.hpp"
#include "topocoords/detail/output_shape.hpp"
#include "topocoords/ensure.hpp"
#include "topocoords/kinematics/tree.hpp"

namespace topocoords {

/// An ordered list of points attached to links: the description of a chain, whose N columns
/// chain_points() puts into P (3 x N, N - 1 segments). Build it with point_path(), link_chain()
/// or add_point(); it remembers which coordinates move it (the compact Jacobian's columns).
template <typename Scalar_>
class PointChain {
 public:
  using Scalar = Scalar_;
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  struct Point {
    int link;
    Vector3 local;  // in the link frame; zero is the link's origin (its joint centre)
  };

  PointChain() = default;

  /// Appends the point `local` (link frame) of `link`. Returns false, adding nothing, if `link`
  /// is not a link of `tree` or `local` is not finite.
  bool add_point(const KinematicTree<Scalar>& tree, int link,
                 const Vector3& local = Vector3::Zero()) {
    const bool ok = tree.valid_link(link) && detail::all_finite(local);
    TOPOCOORDS_ENSURE(tree.valid_link(link) && detail::all_finite(local),
                      "add_point: needs a link of the tree and a finite local point");
    if (!ok) return false;
    points_.push_back(Point{link, local});
    const int nq = tree.num_coordinates();
    if (static_cast<int>(compact_column_.size()) < nq) {
      compact_column_.resize(static_cast<std::size_t>(nq), -1);
    }
    for (int l = link; l >= 0; l = tree.parent(l)) {
      const Joint<Scalar>& j = tree.joint(l);
      for (int c = j.first_coordinate; c < j.first_coordinate + j.dof; ++c) {
        compact_column_[static_cast<std::size_t>(c)] = 0;  // marked; numbered below
      }
    }
    coordinates_.clear();
    for (int c = 0; c < static_cast<int>(compact_column_.size()); ++c) {
      if (compact_column_[static_cast<std::size_t>(c)] >= 0) {
        compact_column_[static_cast<std::size_t>(c)] = static_cast<int>(coordinates_.size());
        coordinates_.push_back(c);
      }
    }
    return true;
  }

  /// N, the number of points (columns of P).
  int size() const noexcept { return static_cast<int>(points_.size()); }
  const std::vector<Point>& points() const noexcept { return points_; }
  const Point& point(int k) const { return points_[static_cast<std::size_t>(k)]; }

  /// The coordinates that move at least one point, ascending: the columns of the compact
  /// Jacobian. Every other column of the full Jacobian is zero.
  const std::vector<int>& coordinates() const noexcept { return coordinates_; }
  /// Column of coordinate i in the compact Jacobian, or -1 if it moves no point.
  int compact_column(int coordinate) const {
    if (coordinate < 0 || coordinate >= static_cast<int>(compact_column_.size())) return -1;
    return compact_column_[static_cast<std::size_t>(coordinate)];
  }

  template <typename NewScalar>
  PointChain<NewScalar> cast() const {
    PointChain<NewScalar> out;
    out.points_.reserve(points_.size());
    for (const Point& p : points_) {
      out.points_.push_back(
          typename PointChain<NewScalar>::Point{p.link, p.local.template cast<NewScalar>()});
    }
    out.coordinates_ = coordinates_;
    out.compact_column_ = compact_column_;
    return out;
  }

 private:
  template <typename>
  friend class PointChain;

  std::vector<Point> points_;
  std::vector<int> coordinates_;
  std::vector<int> compact_column_;
};

/// The origins of the links on the tree path from `from_link` to `to_link`, in that order: up
/// from `from_link` to the deepest common ancestor, then down to `to_link` (e.g. shoulder ->
/// hand, or left hand -> chest -> right hand). Both ends included; from == to gives one point.
/// Links in different bodies (no common ancestor) fail the precondition: empty chain.
template <typename Scalar>
PointChain<Scalar> point_path(const KinematicTree<Scalar>& tree, int from_link, int to_link) {
  PointChain<Scalar> chain;
  const bool ok = tree.valid_link(from_link) && tree.valid_link(to_link);
  TOPOCOORDS_ENSURE(tree.valid_link(from_link) && tree.valid_link(to_link),
                    "point_path: both ends must be links of the tree");
  if (!ok) return chain;
  int a = from_link;
  int b = to_link;
  while (a != b && a >= 0 && b >= 0) {  // parents have smaller indices: lift the larger
    if (a > b) {
      a = tree.parent(a);
    } else {
      b = tree.parent(b);
    }
  }
  const bool connected = a == b && a >= 0;
  TOPOCOORDS_ENSURE(a == b && a >= 0, "point_path: the two links share no ancestor");
  if (!connected) return chain;
  const int common = a;
  for (int l = from_link; l != common; l = tree.parent(l)) chain.add_point(tree, l);
  chain.add_point(tree, common);
  std::vector<int> down;
  for (int l = to_link; l != common; l = tree.parent(l)) down.push_back(l);
  for (auto it = down.rbegin(); it != down.rend(); ++it) chain.add_point(tree, *it);
  return chain;
}

/// The origins of `links`, in the given order (any links; consecutive ones need not be joined).
/// Stops at the first invalid link (precondition failure) and returns the points before it.
template <typename Scalar>
PointChain<Scalar> link_chain(const KinematicTree<Scalar>& tree, const std::vector<int>& links) {
  PointChain<Scalar> chain;
  for (int l : links) {
    if (!chain.add_point(tree, l)) break;
  }
  return chain;
}

/// P, 3 x N: column k is point k of the chain in the world.
template <typename Scalar, typename DerivedP>
void chain_points_into(const KinematicState<Scalar>& state, const PointChain<Scalar>& chain,
                       const Eigen::MatrixBase<DerivedP>& points_out) {
  DerivedP& points = const_cast<DerivedP&>(points_out.derived());
  if (!detail::prepare_output(points, 3, chain.size())) return;
  for (int k = 0; k < chain.size(); ++k) {
    const auto& p = chain.point(k);
    const bool ok = p.link >= 0 && static_cast<std::size_t>(p.link) < state.origin.size();
    TOPOCOORDS_ENSURE(p.link >= 0 && static_cast<std::size_t>(p.link) < state.origin.size(),
                      "chain_points: the chain holds a link that is not in the state");
    if (!ok) {
      points.setConstant(detail::quiet_nan<Scalar>());
      return;
    }
    const auto ul = static_cast<std::size_t>(p.link);
    points.col(k) = state.rotation[ul] * p.local + state.origin[ul];
  }
}

template <typename Scalar>
Eigen::Matrix<Scalar, 3, Eigen::Dynamic> chain_points(const KinematicState<Scalar>& state,
                                                      const PointChain<Scalar>& chain) {
  Eigen::Matrix<Scalar, 3, Eigen::Dynamic> points(3, chain.size());
  chain_points_into(state, chain, points);
  return points;
}

}  // namespace topocoords
