// tests/support/kinematics_fixtures.hpp — what the tests of include/topocoords/kinematics/
// share: random trees, configurations and rotations (fixed seeds, the same draws with every
// compiler), the reference Jacobians (central differences, AutoDiff), an independent forward
// kinematics in long double (Eigen::AngleAxis), and a precondition handler that counts and
// returns. Include it after support/eigen_assert_counter.hpp (random_tree REQUIREs, so after
// Catch).
#pragma once

#include <catch2/catch.hpp>

#include <algorithm>
#include <cstddef>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <unsupported/Eigen/AutoDiff>

#include "topocoords/ensure.hpp"
#include "topocoords/kinematics/point_chain.hpp"
#include "topocoords/kinematics/tree.hpp"

namespace kinematics_test {

using topocoords::JointType;
using topocoords::KinematicState;
using topocoords::KinematicTree;
using topocoords::PointChain;

using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
using VecX = Eigen::VectorXd;
using MatX = Eigen::MatrixXd;
using Mat3X = Eigen::Matrix3Xd;
using AD = Eigen::AutoDiffScalar<Eigen::VectorXd>;

inline constexpr double kEps = std::numeric_limits<double>::epsilon();

/// Installs a precondition handler that counts and returns, for the "handler returns" paths.
inline int g_ensure_calls = 0;
inline void counting_handler(const char*, const char*, const char*, int) { ++g_ensure_calls; }
class ReturningHandlerScope {
 public:
  ReturningHandlerScope() : previous_(topocoords::set_ensure_handler(&counting_handler)) {
    g_ensure_calls = 0;
  }
  ~ReturningHandlerScope() { topocoords::set_ensure_handler(previous_); }
  ReturningHandlerScope(const ReturningHandlerScope&) = delete;
  ReturningHandlerScope& operator=(const ReturningHandlerScope&) = delete;

 private:
  topocoords::EnsureHandler previous_;
};

template <typename Derived>
bool all_nan(const Eigen::MatrixBase<Derived>& m) {
  return m.size() > 0 && m.array().isNaN().all();
}

inline double uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

inline Vec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Vec3 v;
  for (int i = 0; i < 3; ++i) v(i) = n(rng);  // sequenced: the same draws with every compiler
  return v.normalized();
}

/// Uniform in [-half, half]^3.
inline Vec3 random_box(std::mt19937_64& rng, double half) {
  Vec3 v;
  for (int i = 0; i < 3; ++i) v(i) = uniform(rng, -half, half);
  return v;
}

inline Mat3 random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector4d c;
  for (int i = 0; i < 4; ++i) c(i) = n(rng);
  Eigen::Quaterniond qt(c(0), c(1), c(2), c(3));
  return qt.normalized().toRotationMatrix();
}

/// Angles in [-1.2, 1.2], rotation vectors with components in [-1, 1] (|phi| < 1.8 < pi),
/// translations in [-0.5, 0.5].
inline VecX random_q(const KinematicTree<double>& tree, std::mt19937_64& rng) {
  VecX q(tree.num_coordinates());
  for (int i = 0; i < tree.num_coordinates(); ++i) {
    const auto& j = tree.joint(tree.coordinate_link(i));
    if (tree.coordinate_is_linear(i)) {
      q(i) = uniform(rng, -0.5, 0.5);
    } else if (j.type == JointType::Ball || j.type == JointType::Free) {
      q(i) = uniform(rng, -1.0, 1.0);
    } else {
      q(i) = uniform(rng, -1.2, 1.2);
    }
  }
  return q;
}

/// A random tree of `links` links: random parents (mostly the previous link), types, offsets,
/// offset rotations, non-orthogonal axes, and a random root transform.
inline KinematicTree<double> random_tree(std::mt19937_64& rng, int links) {
  KinematicTree<double> tree;
  const Mat3 root_rotation = random_rotation(rng);
  tree.set_root_transform(root_rotation, random_box(rng, 1.0));
  const JointType types[] = {JointType::Fixed,  JointType::Revolute, JointType::Universal,
                             JointType::Gimbal, JointType::Ball,     JointType::Free};
  for (int l = 0; l < links; ++l) {
    int parent = topocoords::kRootLink;
    if (l > 0) {
      parent =
          uniform(rng, 0, 1) < 0.6 ? l - 1 : std::uniform_int_distribution<int>(-1, l - 1)(rng);
    }
    const JointType type = types[std::uniform_int_distribution<int>(0, 5)(rng)];
    Mat3 axes;
    axes << random_unit(rng), random_unit(rng), random_unit(rng);
    const Vec3 offset = random_box(rng, 0.3);
    const Mat3 offset_rotation = random_rotation(rng);
    const int added =
        tree.add_joint(parent, type, offset, axes, "j" + std::to_string(l), offset_rotation);
    REQUIRE(added == l);
    const double mass = uniform(rng, 0.1, 2.0);
    tree.set_mass(l, mass, random_box(rng, 0.1));
  }
  return tree;
}

/// All links' origins, in link order.
template <typename Scalar>
PointChain<Scalar> all_links(const KinematicTree<Scalar>& tree) {
  std::vector<int> links;
  for (int l = 0; l < tree.num_links(); ++l) links.push_back(l);
  return topocoords::link_chain(tree, links);
}

/// Largest |x| over the chain's points at q (the scale of the Jacobian entries), at least 1.
inline double point_scale(const Mat3X& points) {
  return std::max(1.0, points.cwiseAbs().maxCoeff());
}

/// Central differences of the chain's points: (3N) x nq, step h.
inline MatX fd_jacobian(const KinematicTree<double>& tree, const PointChain<double>& chain,
                        const VecX& q, double h) {
  MatX jac(3 * chain.size(), tree.num_coordinates());
  KinematicState<double> state;
  for (int i = 0; i < tree.num_coordinates(); ++i) {
    VecX qp = q, qm = q;
    qp(i) += h;
    qm(i) -= h;
    topocoords::forward_kinematics_into(tree, qp, state);
    const Mat3X pp = topocoords::chain_points(state, chain);
    topocoords::forward_kinematics_into(tree, qm, state);
    const Mat3X pm = topocoords::chain_points(state, chain);
    const Mat3X d = (pp - pm) / (2 * h);
    jac.col(i) = Eigen::Map<const VecX>(d.data(), d.size());
  }
  return jac;
}

/// The chain's points in AutoDiff with q_i seeded as the i-th unit derivative: (3N) x nq.
inline MatX ad_jacobian(const KinematicTree<double>& tree, const PointChain<double>& chain,
                        const VecX& q) {
  const int nq = tree.num_coordinates();
  const KinematicTree<AD> tree_ad = tree.cast<AD>();
  const PointChain<AD> chain_ad = chain.cast<AD>();
  Eigen::Matrix<AD, Eigen::Dynamic, 1> q_ad(nq);
  for (int i = 0; i < nq; ++i) q_ad(i) = AD(q(i), nq, i);
  const KinematicState<AD> state = topocoords::forward_kinematics(tree_ad, q_ad);
  const Eigen::Matrix<AD, 3, Eigen::Dynamic> p = topocoords::chain_points(state, chain_ad);
  MatX jac = MatX::Zero(3 * chain.size(), nq);
  for (int k = 0; k < chain.size(); ++k) {
    for (int r = 0; r < 3; ++r) {
      const VecX& d = p(r, k).derivatives();
      if (d.size() == nq) jac.row(3 * k + r) = d.transpose();
    }
  }
  return jac;
}

/// Independent forward kinematics: Eigen::AngleAxis products, in long double.
inline void oracle_frames(const KinematicTree<long double>& tree,
                          const Eigen::Matrix<long double, Eigen::Dynamic, 1>& q,
                          std::vector<Eigen::Matrix<long double, 3, 3>>& rotations,
                          std::vector<Eigen::Matrix<long double, 3, 1>>& origins) {
  using L = long double;
  using M3 = Eigen::Matrix<L, 3, 3>;
  using V3 = Eigen::Matrix<L, 3, 1>;
  rotations.assign(static_cast<std::size_t>(tree.num_links()), M3::Identity());
  origins.assign(static_cast<std::size_t>(tree.num_links()), V3::Zero());
  const auto rotvec = [](const V3& phi) -> M3 {
    const L n = phi.norm();
    if (n == L(0)) return M3::Identity();
    return Eigen::AngleAxis<L>(n, phi / n).toRotationMatrix();
  };
  for (int l = 0; l < tree.num_links(); ++l) {
    const auto& j = tree.joint(l);
    const M3 rp = j.parent < 0 ? tree.root_rotation() : rotations[std::size_t(j.parent)];
    const V3 op = j.parent < 0 ? tree.root_translation() : origins[std::size_t(j.parent)];
    M3 f = rp * j.offset_rotation;
    V3 o = op + rp * j.offset_translation;
    const int c = j.first_coordinate;
    switch (j.type) {
      case JointType::Fixed:
        break;
      case JointType::Revolute:
      case JointType::Universal:
      case JointType::Gimbal:
        for (int i = 0; i < j.dof; ++i) {
          f = f * Eigen::AngleAxis<L>(q(c + i), V3(j.axes.col(i))).toRotationMatrix();
        }
        break;
      case JointType::Ball:
        f = f * rotvec(q.segment<3>(c));
        break;
      case JointType::Free:
        o += f * q.segment<3>(c);
        f = f * rotvec(q.segment<3>(c + 3));
        break;
    }
    rotations[std::size_t(l)] = f;
    origins[std::size_t(l)] = o;
  }
}

}  // namespace kinematics_test
