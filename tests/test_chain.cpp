// Tests for topocoords/kinematics: forward kinematics against closed forms and an AngleAxis oracle,
// analytic point Jacobians against central differences and AutoDiff, trees and shared paths,
// root transforms and offsets, the centre of mass, allocation-free _into paths, bad input.
//
// Eigen's allocations are caught with EIGEN_RUNTIME_NO_MALLOC and an eigen_assert that counts
// failures (so every Eigen assertion is live in this file, also in Release); the standard
// library's through the replaced global operator new below.
#include <cstddef>
#include <cstdlib>
#include <new>

void chain_test_eigen_assert_failed(const char* condition, const char* file, int line);
#define EIGEN_RUNTIME_NO_MALLOC
#define eigen_assert(x) \
  ((x) ? static_cast<void>(0) : ::chain_test_eigen_assert_failed(#x, __FILE__, __LINE__))

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <unsupported/Eigen/AutoDiff>

#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"

// ---------------------------------------------------------------------------------------------
// Allocation counting.
namespace {
long g_eigen_failures = 0;
std::string g_eigen_last;
}  // namespace

void chain_test_eigen_assert_failed(const char* condition, const char* file, int line) {
  ++g_eigen_failures;
  g_eigen_last = std::string(condition) + " at " + file + ":" + std::to_string(line);
}

#include "support/counting_new.hpp"

namespace {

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

constexpr double kEps = std::numeric_limits<double>::epsilon();

/// Counts operator new calls and Eigen heap allocations inside its lifetime.
class NoAllocationScope {
 public:
  NoAllocationScope() : news_(g_new_calls), eigen_(g_eigen_failures) {
    Eigen::internal::set_is_malloc_allowed(false);
  }
  ~NoAllocationScope() { Eigen::internal::set_is_malloc_allowed(true); }
  NoAllocationScope(const NoAllocationScope&) = delete;
  NoAllocationScope& operator=(const NoAllocationScope&) = delete;
  long new_calls() const { return g_new_calls - news_; }
  long eigen_allocations() const { return g_eigen_failures - eigen_; }

 private:
  long news_;
  long eigen_;
};

/// Installs a precondition handler that counts and returns, for the "handler returns" paths.
int g_ensure_calls = 0;
void counting_handler(const char*, const char*, const char*, int) { ++g_ensure_calls; }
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

double uniform(std::mt19937_64& rng, double lo, double hi) {
  return std::uniform_real_distribution<double>(lo, hi)(rng);
}

Vec3 random_unit(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Vec3 v;
  for (int i = 0; i < 3; ++i) v(i) = n(rng);  // sequenced: the same draws with every compiler
  return v.normalized();
}

/// Uniform in [-half, half]^3.
Vec3 random_box(std::mt19937_64& rng, double half) {
  Vec3 v;
  for (int i = 0; i < 3; ++i) v(i) = uniform(rng, -half, half);
  return v;
}

Mat3 random_rotation(std::mt19937_64& rng) {
  std::normal_distribution<double> n(0.0, 1.0);
  Eigen::Vector4d c;
  for (int i = 0; i < 4; ++i) c(i) = n(rng);
  Eigen::Quaterniond qt(c(0), c(1), c(2), c(3));
  return qt.normalized().toRotationMatrix();
}

/// Angles in [-1.2, 1.2], rotation vectors with components in [-1, 1] (|phi| < 1.8 < pi),
/// translations in [-0.5, 0.5].
VecX random_q(const KinematicTree<double>& tree, std::mt19937_64& rng) {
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
KinematicTree<double> random_tree(std::mt19937_64& rng, int links) {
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
double point_scale(const Mat3X& points) { return std::max(1.0, points.cwiseAbs().maxCoeff()); }

/// Central differences of the chain's points: (3N) x nq, step h.
MatX fd_jacobian(const KinematicTree<double>& tree, const PointChain<double>& chain, const VecX& q,
                 double h) {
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
MatX ad_jacobian(const KinematicTree<double>& tree, const PointChain<double>& chain,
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
void oracle_frames(const KinematicTree<long double>& tree,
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

struct NamedModel {
  std::string name;
  KinematicTree<double> tree;
  PointChain<double> chain;
};

/// The models the Jacobian sweeps run on.
std::vector<NamedModel> jacobian_models() {
  std::vector<NamedModel> models;
  std::mt19937_64 rng(20090301);
  {
    auto t = topocoords::make_serial_chain<double>(10, JointType::Universal, 0.1);
    auto c = topocoords::point_path(t, 0, t.num_links() - 1);
    models.push_back({"universal chain x10", t, c});
  }
  {
    // Gimbal chain with non-orthogonal axes and offset rotations: exercises every offset.
    KinematicTree<double> t;
    int link = topocoords::kRootLink;
    for (int k = 0; k < 6; ++k) {
      Mat3 axes;
      axes << random_unit(rng), random_unit(rng), random_unit(rng);
      link = t.add_joint(link, JointType::Gimbal, Vec3(0.15, 0.02 * k, -0.01), axes,
                         "g" + std::to_string(k), random_rotation(rng));
    }
    t.add_fixed(link, Vec3(0.1, 0.05, 0.0), "tip");
    t.set_root_transform(random_rotation(rng), Vec3(0.3, -0.2, 1.0));
    auto c = topocoords::point_path(t, 0, t.num_links() - 1);
    models.push_back({"gimbal chain x6, offsets", t, c});
  }
  {
    auto t = topocoords::make_serial_chain<double>(5, JointType::Ball, 0.2);
    auto c = topocoords::point_path(t, 0, t.num_links() - 1);
    models.push_back({"ball chain x5", t, c});
  }
  {
    auto t = topocoords::make_humanoid<double>(JointType::Free);
    t.set_root_transform(random_rotation(rng), Vec3(1.0, 2.0, 0.0));
    auto c = all_links(t);
    models.push_back({"humanoid, free root, all links", t, c});
  }
  {
    auto t = topocoords::make_octopus<double>(3, 5);
    auto c = all_links(t);
    models.push_back({"octopus 3 x 5 gimbal", t, c});
  }
  for (int r = 0; r < 3; ++r) {
    auto t = random_tree(rng, 14);
    auto c = all_links(t);
    // and two points off the link origins
    c.add_point(t, 13, Vec3(0.1, -0.2, 0.05));
    c.add_point(t, 5, Vec3(-0.3, 0.0, 0.2));
    models.push_back({"random tree " + std::to_string(r), t, c});
  }
  return models;
}

}  // namespace

// ---------------------------------------------------------------------------------------------

TEST_CASE("chain: planar two-link arm matches the closed form", "[chain]") {
  const double l1 = 0.7, l2 = 0.4;
  KinematicTree<double> arm;
  const int shoulder = arm.add_revolute(topocoords::kRootLink, Vec3::Zero(), Vec3::UnitZ());
  const int elbow = arm.add_revolute(shoulder, Vec3(l1, 0, 0), Vec3::UnitZ());
  const int hand = arm.add_fixed(elbow, Vec3(l2, 0, 0));
  REQUIRE(arm.num_coordinates() == 2);
  REQUIRE(arm.num_links() == 3);
  const PointChain<double> chain = topocoords::point_path(arm, shoulder, hand);
  REQUIRE(chain.size() == 3);

  std::mt19937_64 rng(1);
  KinematicState<double> state;
  Mat3X p;
  MatX jac;
  for (int trial = 0; trial < 50; ++trial) {
    const double a = uniform(rng, -3.1, 3.1);
    const double b = uniform(rng, -3.1, 3.1);
    CAPTURE(a, b);
    topocoords::forward_kinematics_into(arm, Eigen::Vector2d(a, b), state);
    topocoords::chain_points_into(state, chain, p);
    topocoords::chain_jacobian_into(arm, state, chain, jac);
    Mat3X expected(3, 3);
    expected.col(0).setZero();
    expected.col(1) = Vec3(l1 * std::cos(a), l1 * std::sin(a), 0);
    expected.col(2) = expected.col(1) + Vec3(l2 * std::cos(a + b), l2 * std::sin(a + b), 0);
    CHECK((p - expected).cwiseAbs().maxCoeff() <= 8 * kEps);
    MatX expected_jac = MatX::Zero(9, 2);
    expected_jac.block<3, 1>(3, 0) = Vec3(-l1 * std::sin(a), l1 * std::cos(a), 0);
    expected_jac.block<3, 1>(6, 0) =
        Vec3(-l1 * std::sin(a) - l2 * std::sin(a + b), l1 * std::cos(a) + l2 * std::cos(a + b), 0);
    expected_jac.block<3, 1>(6, 1) = Vec3(-l2 * std::sin(a + b), l2 * std::cos(a + b), 0);
    CHECK((jac - expected_jac).cwiseAbs().maxCoeff() <= 8 * kEps);
    // The joint's own point never moves with its own coordinate, the base never moves.
    CHECK(jac.block<3, 2>(0, 0).isZero(0.0));
    CHECK(jac.block<3, 1>(3, 1).isZero(0.0));
  }
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: straight chains at q = 0 lie on the x axis", "[chain]") {
  for (JointType type : {JointType::Fixed, JointType::Revolute, JointType::Universal,
                         JointType::Gimbal, JointType::Ball, JointType::Free}) {
    CAPTURE(static_cast<int>(type));
    const int segments = 7;
    const auto tree = topocoords::make_serial_chain<double>(segments, type, 0.25);
    REQUIRE(tree.num_links() == segments + 1);
    REQUIRE(tree.num_coordinates() == segments * topocoords::joint_dof(type));
    const auto chain = topocoords::point_path(tree, 0, tree.num_links() - 1);
    REQUIRE(chain.size() == segments + 1);
    const auto state = topocoords::forward_kinematics(tree, VecX::Zero(tree.num_coordinates()));
    const Mat3X p = topocoords::chain_points(state, chain);
    for (int k = 0; k <= segments; ++k) {
      CAPTURE(k);
      CHECK((p.col(k) - Vec3(0.25 * k, 0, 0)).norm() <= 4 * kEps * k);
      CHECK(state.rotation[std::size_t(k)].isIdentity(0.0));
    }
  }
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: joint conventions (intrinsic Euler order, rotation vector, free joint)",
          "[chain]") {
  const Vec3 q3(0.3, -0.7, 1.1);
  {
    KinematicTree<double> t;
    Mat3 axes;
    axes << Vec3::UnitZ(), Vec3::UnitX(), Vec3::UnitY();  // columns: z, x, y
    t.add_gimbal(topocoords::kRootLink, Vec3::Zero(), axes);
    const auto s = topocoords::forward_kinematics(t, q3);
    const Mat3 expected =
        (Eigen::AngleAxisd(q3(0), Vec3::UnitZ()) * Eigen::AngleAxisd(q3(1), Vec3::UnitX()) *
         Eigen::AngleAxisd(q3(2), Vec3::UnitY()))
            .toRotationMatrix();
    CHECK((s.rotation[0] - expected).cwiseAbs().maxCoeff() <= 8 * kEps);
  }
  {
    KinematicTree<double> t;
    t.add_universal(topocoords::kRootLink, Vec3::Zero(), Vec3(0, 0, 2), Vec3(0, 3, 0));  // scaled
    const auto s = topocoords::forward_kinematics(t, Eigen::Vector2d(0.4, -0.9));
    const Mat3 expected =
        (Eigen::AngleAxisd(0.4, Vec3::UnitZ()) * Eigen::AngleAxisd(-0.9, Vec3::UnitY()))
            .toRotationMatrix();
    CHECK((s.rotation[0] - expected).cwiseAbs().maxCoeff() <= 8 * kEps);
    CHECK(t.joint(0).axes.col(0).isApprox(Vec3::UnitZ()));  // axes are normalised
  }
  {
    KinematicTree<double> t;
    t.add_ball(topocoords::kRootLink, Vec3::Zero());
    const auto s = topocoords::forward_kinematics(t, q3);
    const Mat3 expected = Eigen::AngleAxisd(q3.norm(), q3.normalized()).toRotationMatrix();
    CHECK((s.rotation[0] - expected).cwiseAbs().maxCoeff() <= 8 * kEps);
  }
  {
    KinematicTree<double> t;
    const Mat3 turn = Eigen::AngleAxisd(0.5, Vec3::UnitZ()).toRotationMatrix();
    t.add_joint(topocoords::kRootLink, JointType::Free, Vec3(1, 2, 3), Mat3::Identity(), "root",
                turn);
    const int tip = t.add_fixed(0, Vec3(0, 0, 1));
    VecX q(6);
    q << 0.1, 0.2, 0.3, q3;
    const auto s = topocoords::forward_kinematics(t, q);
    const Vec3 origin = Vec3(1, 2, 3) + turn * Vec3(0.1, 0.2, 0.3);
    const Mat3 rot = turn * Eigen::AngleAxisd(q3.norm(), q3.normalized()).toRotationMatrix();
    CHECK((s.origin[0] - origin).norm() <= 8 * kEps);
    CHECK((s.rotation[0] - rot).cwiseAbs().maxCoeff() <= 8 * kEps);
    CHECK((s.origin[std::size_t(tip)] - (origin + rot * Vec3(0, 0, 1))).norm() <= 16 * kEps);
    CHECK(t.coordinate_is_linear(2));
    CHECK_FALSE(t.coordinate_is_linear(3));
  }
  {
    // A revolute joint with an offset and an offset rotation, computed by hand:
    // child = (1,2,3) + Rz(pi/2) Rx(q) (0,1,0) = (1 - cos q, 2, 3 + sin q).
    KinematicTree<double> t;
    const Mat3 rz = Eigen::AngleAxisd(std::acos(-1.0) / 2, Vec3::UnitZ()).toRotationMatrix();
    const int j = t.add_joint(topocoords::kRootLink, JointType::Revolute, Vec3(1, 2, 3),
                              Mat3::Identity(), "", rz);
    const int child = t.add_fixed(j, Vec3(0, 1, 0));
    for (double q : {-2.0, -0.3, 0.0, 0.8, 3.0}) {
      CAPTURE(q);
      Eigen::Matrix<double, 1, 1> qv;
      qv << q;
      const auto s = topocoords::forward_kinematics(t, qv);
      CHECK((s.origin[std::size_t(child)] - Vec3(1 - std::cos(q), 2, 3 + std::sin(q))).norm() <=
            16 * kEps);
    }
  }
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: forward kinematics matches an AngleAxis oracle in long double", "[chain]") {
  std::mt19937_64 rng(7);
  double worst = 0;
  for (int trial = 0; trial < 20; ++trial) {
    const auto tree = random_tree(rng, 16);
    const auto tree_ld = tree.cast<long double>();
    std::vector<Eigen::Matrix<long double, 3, 3>> rotations;
    std::vector<Eigen::Matrix<long double, 3, 1>> origins;
    for (int c = 0; c < 5; ++c) {
      const VecX q = random_q(tree, rng);
      const auto state = topocoords::forward_kinematics(tree, q);
      oracle_frames(tree_ld, q.cast<long double>(), rotations, origins);
      for (int l = 0; l < tree.num_links(); ++l) {
        CAPTURE(trial, c, l);
        const double er = static_cast<double>(
            (state.rotation[std::size_t(l)].cast<long double>() - rotations[std::size_t(l)])
                .cwiseAbs()
                .maxCoeff());
        const double eo = static_cast<double>(
            (state.origin[std::size_t(l)].cast<long double>() - origins[std::size_t(l)])
                .cwiseAbs()
                .maxCoeff());
        worst = std::max({worst, er, eo});
        // Rounding grows with depth (<= 16 joints, a few unit-size products each); seen: 4.5 eps.
        CHECK(er <= 64 * kEps);
        CHECK(eo <= 64 * kEps);
      }
    }
  }
  CHECK(worst / kEps <= 64);  // in units of eps; -s shows the worst seen
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: analytic Jacobian matches central differences", "[chain]") {
  std::mt19937_64 rng(11);
  // h = eps^(1/3) balances truncation (h^2 |x'''| / 6) and rounding (eps |x| / h): each is
  // ~ eps^(2/3) |x| for unit-size links, |x'''| <= reach.
  const double h = std::cbrt(kEps);
  for (const auto& model : jacobian_models()) {
    double worst = 0;
    for (int trial = 0; trial < 6; ++trial) {
      const VecX q = random_q(model.tree, rng);
      const auto state = topocoords::forward_kinematics(model.tree, q);
      const MatX jac = topocoords::chain_jacobian(model.tree, state, model.chain);
      const MatX fd = fd_jacobian(model.tree, model.chain, q, h);
      const double scale = point_scale(topocoords::chain_points(state, model.chain));
      const double err = (jac - fd).cwiseAbs().maxCoeff() / scale;
      worst = std::max(worst, err);
      CAPTURE(model.name, trial, q.transpose(), err);
      CHECK(err <= 20 * std::pow(kEps, 2.0 / 3.0));  // seen: <= 1.8 eps^(2/3)
    }
    CAPTURE(model.name);
    CHECK(worst / std::pow(kEps, 2.0 / 3.0) <= 20);  // in units of eps^(2/3)
  }
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: analytic Jacobian matches AutoDiff", "[chain]") {
  std::mt19937_64 rng(13);
  for (const auto& model : jacobian_models()) {
    double worst = 0;
    for (int trial = 0; trial < 4; ++trial) {
      const VecX q = random_q(model.tree, rng);
      const auto state = topocoords::forward_kinematics(model.tree, q);
      const MatX jac = topocoords::chain_jacobian(model.tree, state, model.chain);
      const MatX ad = ad_jacobian(model.tree, model.chain, q);
      const double scale = point_scale(topocoords::chain_points(state, model.chain));
      const double err = (jac - ad).cwiseAbs().maxCoeff() / scale;
      worst = std::max(worst, err);
      CAPTURE(model.name, trial, q.transpose(), err);
      // Two evaluation orders of the same derivative: rounding ~ depth x a few eps (seen 4.5).
      CHECK(err <= 64 * kEps);
    }
    CAPTURE(model.name);
    CHECK(worst / kEps <= 64);  // in units of eps
  }
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: float and long double agree with double", "[chain]") {
  std::mt19937_64 rng(17);
  auto tree = topocoords::make_humanoid<double>(JointType::Free);
  const auto chain = all_links(tree);
  const auto tree_f = tree.cast<float>();
  const auto chain_f = chain.cast<float>();
  const auto tree_l = tree.cast<long double>();
  const auto chain_l = chain.cast<long double>();
  const auto direct_f = topocoords::make_humanoid<float>(JointType::Free);
  REQUIRE(direct_f.num_coordinates() == tree.num_coordinates());
  for (int trial = 0; trial < 10; ++trial) {
    const VecX q = random_q(tree, rng);
    const auto s_l = topocoords::forward_kinematics(tree_l, q.cast<long double>());
    const auto s_d = topocoords::forward_kinematics(tree, q);
    const auto s_f = topocoords::forward_kinematics(tree_f, q.cast<float>());
    const auto s_fd = topocoords::forward_kinematics(direct_f, q.cast<float>());
    const auto j_l = topocoords::chain_jacobian(tree_l, s_l, chain_l);
    const MatX j_d = topocoords::chain_jacobian(tree, s_d, chain);
    const auto j_f = topocoords::chain_jacobian(tree_f, s_f, chain_f);
    const auto p_l = topocoords::chain_points(s_l, chain_l);
    const auto p_f = topocoords::chain_points(s_f, chain_f);
    const auto p_fd = topocoords::chain_points(s_fd, chain_f);
    const double fe = double(std::numeric_limits<float>::epsilon());
    CAPTURE(trial);
    // 48 coordinates, depth <= 12, reach ~2 m; seen: 2.2 float eps (q itself rounded to float).
    CHECK((j_f.cast<double>() - j_d).cwiseAbs().maxCoeff() <= 16 * fe);
    CHECK((p_f.cast<long double>() - p_l).cwiseAbs().maxCoeff() <= 16 * fe);
    CHECK((p_fd.cast<long double>() - p_l).cwiseAbs().maxCoeff() <= 16 * fe);
    CHECK(static_cast<double>((j_d.cast<long double>() - j_l).cwiseAbs().maxCoeff()) <= 64 * kEps);
  }
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: ball joint near zero angle and across the series threshold", "[chain]") {
  const auto tree = topocoords::make_serial_chain<double>(2, JointType::Ball, 0.5);
  const auto chain = topocoords::point_path(tree, 0, tree.num_links() - 1);
  const double threshold = std::sqrt(topocoords::detail::kinematics::small_angle_squared<double>());
  std::mt19937_64 rng(19);
  for (double t :
       {0.0, 1e-300, 1e-12, 1e-6, threshold * (1 - 1e-9), threshold * (1 + 1e-9), 1e-2, 1.0, 3.0}) {
    for (int trial = 0; trial < 3; ++trial) {
      VecX q(6);
      q << t * random_unit(rng), t * random_unit(rng);
      CAPTURE(t, trial);
      const auto state = topocoords::forward_kinematics(tree, q);
      const MatX jac = topocoords::chain_jacobian(tree, state, chain);
      CHECK((jac - ad_jacobian(tree, chain, q)).cwiseAbs().maxCoeff() <= 16 * kEps);
      CHECK((jac - fd_jacobian(tree, chain, q, std::cbrt(kEps))).cwiseAbs().maxCoeff() <=
            20 * std::pow(kEps, 2.0 / 3.0));
      // Against the long double oracle (AngleAxis), both branches.
      std::vector<Eigen::Matrix<long double, 3, 3>> rl;
      std::vector<Eigen::Matrix<long double, 3, 1>> ol;
      oracle_frames(tree.cast<long double>(), q.cast<long double>(), rl, ol);
      for (int l = 0; l < tree.num_links(); ++l) {
        CHECK(static_cast<double>(
                  (state.rotation[std::size_t(l)].cast<long double>() - rl[std::size_t(l)])
                      .cwiseAbs()
                      .maxCoeff()) <= 8 * kEps);
      }
      // The rotation stays orthonormal.
      CHECK((state.rotation[1].transpose() * state.rotation[1] - Mat3::Identity())
                .cwiseAbs()
                .maxCoeff() <= 8 * kEps);
    }
  }
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: paths sharing joints share Jacobian columns, others are zero", "[chain]") {
  const auto tree = topocoords::make_humanoid<double>(JointType::Free);
  const int pelvis = tree.find_link("pelvis");
  const int chest = tree.find_link("chest");
  const int l_hand = tree.find_link("l_hand_tip");
  const int r_hand = tree.find_link("r_hand_tip");
  const int l_clav = tree.find_link("l_clavicle");
  REQUIRE(pelvis == 0);
  const auto left = topocoords::point_path(tree, pelvis, l_hand);
  const auto right = topocoords::point_path(tree, pelvis, r_hand);
  // pelvis, spine, chest, clavicle, shoulder, elbow, wrist, hand tip
  REQUIRE(left.size() == 8);
  REQUIRE(right.size() == 8);
  std::mt19937_64 rng(23);
  for (int trial = 0; trial < 5; ++trial) {
    const VecX q = random_q(tree, rng);
    const auto state = topocoords::forward_kinematics(tree, q);
    const MatX jl = topocoords::chain_jacobian(tree, state, left);
    const MatX jr = topocoords::chain_jacobian(tree, state, right);
    // The three shared points have bitwise identical rows.
    CHECK(jl.topRows(9) == jr.topRows(9));
    for (int c = 0; c < tree.num_coordinates(); ++c) {
      const int owner = tree.coordinate_link(c);
      const bool on_left = tree.is_ancestor(owner, l_hand);
      const bool on_right = tree.is_ancestor(owner, r_hand);
      CAPTURE(trial, c, tree.joint(owner).name);
      CHECK(on_left == (left.compact_column(c) >= 0));
      if (!on_left) CHECK(jl.col(c).isZero(0.0));
      if (!on_right) CHECK(jr.col(c).isZero(0.0));
      if (on_left) CHECK_FALSE(jl.col(c).isZero(0.0));
      // Columns of a shared joint agree on the shared points.
      if (on_left && on_right) CHECK(jl.col(c).head(9) == jr.col(c).head(9));
    }
    // The compact form is the nonzero columns, in the order of coordinates().
    const MatX compact = topocoords::chain_jacobian_compact(tree, state, left);
    REQUIRE(compact.cols() == static_cast<Eigen::Index>(left.coordinates().size()));
    for (std::size_t i = 0; i < left.coordinates().size(); ++i) {
      CHECK(compact.col(Eigen::Index(i)) == jl.col(left.coordinates()[i]));
    }
    // 6 (root) + 3 + 3 (spine, chest) + 2 + 3 + 1 + 2 (arm) coordinates move the left arm.
    CHECK(left.coordinates().size() == 20);
  }
  CHECK(tree.is_ancestor(chest, l_clav));
  CHECK_FALSE(tree.is_ancestor(l_clav, chest));
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: point_path goes up to the common ancestor and down", "[chain]") {
  const auto tree = topocoords::make_humanoid<double>();
  const auto name_of = [&tree](const PointChain<double>& c) {
    std::vector<std::string> names;
    for (const auto& p : c.points()) names.push_back(tree.joint(p.link).name);
    return names;
  };
  const auto across =
      topocoords::point_path(tree, tree.find_link("l_hand_tip"), tree.find_link("r_hand_tip"));
  const std::vector<std::string> expected = {"l_hand_tip", "l_wrist", "l_elbow",    "l_shoulder",
                                             "l_clavicle", "chest",   "r_clavicle", "r_shoulder",
                                             "r_elbow",    "r_wrist", "r_hand_tip"};
  CHECK(name_of(across) == expected);
  const auto up =
      topocoords::point_path(tree, tree.find_link("l_toe_tip"), tree.find_link("pelvis"));
  CHECK(name_of(up) ==
        std::vector<std::string>{"l_toe_tip", "l_toe", "l_ankle", "l_knee", "l_hip", "pelvis"});
  const auto one = topocoords::point_path(tree, 3, 3);
  CHECK(one.size() == 1);
  // link_chain keeps the given order and may skip links.
  const auto skip = topocoords::link_chain(
      tree,
      {tree.find_link("l_clavicle"), tree.find_link("r_clavicle"), tree.find_link("head_top")});
  CHECK(name_of(skip) == std::vector<std::string>{"l_clavicle", "r_clavicle", "head_top"});
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: root transform moves points and turns Jacobian rows", "[chain]") {
  std::mt19937_64 rng(29);
  auto moved = topocoords::make_humanoid<double>(JointType::Free);
  const auto fixed = moved;
  const Mat3 r = random_rotation(rng);
  const Vec3 t(0.5, -1.5, 2.0);
  REQUIRE(moved.set_root_transform(r, t));
  const auto chain = all_links(moved);
  for (int trial = 0; trial < 5; ++trial) {
    const VecX q = random_q(moved, rng);
    const auto s0 = topocoords::forward_kinematics(fixed, q);
    const auto s1 = topocoords::forward_kinematics(moved, q);
    const Mat3X p0 = topocoords::chain_points(s0, chain);
    const Mat3X p1 = topocoords::chain_points(s1, chain);
    const MatX j0 = topocoords::chain_jacobian(fixed, s0, chain);
    const MatX j1 = topocoords::chain_jacobian(moved, s1, chain);
    CHECK(((r * p0).colwise() + t - p1).cwiseAbs().maxCoeff() <= 32 * kEps);
    for (int k = 0; k < chain.size(); ++k) {
      CAPTURE(trial, k);
      CHECK((r * j0.middleRows<3>(3 * k) - j1.middleRows<3>(3 * k)).cwiseAbs().maxCoeff() <=
            32 * kEps);
    }
  }
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: point and angular Jacobians, gimbal lock", "[chain]") {
  std::mt19937_64 rng(31);
  const double h = std::cbrt(kEps);
  for (int trial = 0; trial < 4; ++trial) {
    const auto tree = random_tree(rng, 12);
    const VecX q = random_q(tree, rng);
    const auto state = topocoords::forward_kinematics(tree, q);
    const int link = 11;
    const Vec3 local(0.2, -0.1, 0.3);
    const Mat3X jp = topocoords::point_jacobian(tree, state, link, local);
    const Mat3X jw = topocoords::angular_jacobian(tree, state, link);
    for (int i = 0; i < tree.num_coordinates(); ++i) {
      VecX qp = q, qm = q;
      qp(i) += h;
      qm(i) -= h;
      const auto sp = topocoords::forward_kinematics(tree, qp);
      const auto sm = topocoords::forward_kinematics(tree, qm);
      const Vec3 dp =
          (topocoords::link_point(sp, link, local) - topocoords::link_point(sm, link, local)) /
          (2 * h);
      // d(R) R^T = [w]x:  (R+ R-^T - R- R+^T) / 2 ~ 2h [w]x.
      const Mat3 m = sp.rotation[std::size_t(link)] * sm.rotation[std::size_t(link)].transpose();
      const Mat3 k = (m - m.transpose()) / (4 * h);
      const Vec3 w(k(2, 1), k(0, 2), k(1, 0));
      CAPTURE(trial, i);
      CHECK((jp.col(i) - dp).cwiseAbs().maxCoeff() <= 20 * std::pow(kEps, 2.0 / 3.0));
      CHECK((jw.col(i) - w).cwiseAbs().maxCoeff() <= 20 * std::pow(kEps, 2.0 / 3.0));
    }
  }
  // Gimbal x, y, z at q1 = pi/2: the first and last axes coincide in the world (rank 2).
  KinematicTree<double> g;
  g.add_gimbal(topocoords::kRootLink, Vec3::Zero());
  const auto s = topocoords::forward_kinematics(g, Vec3(0.3, std::acos(-1.0) / 2, -0.4));
  const Mat3X jw = topocoords::angular_jacobian(g, s, 0);
  CHECK(jw.col(0).cross(jw.col(2)).norm() <= 4 * kEps);
  const Mat3 jw3 = jw;
  Eigen::JacobiSVD<Mat3> svd(jw3);
  CHECK(svd.singularValues()(2) <= 4 * kEps);
  // The ball joint has no lock there.
  KinematicTree<double> b;
  b.add_ball(topocoords::kRootLink, Vec3::Zero());
  const auto sb = topocoords::forward_kinematics(b, Vec3(0.3, std::acos(-1.0) / 2, -0.4));
  const Mat3 jb3 = topocoords::angular_jacobian(b, sb, 0);
  Eigen::JacobiSVD<Mat3> svd_b(jb3);
  CHECK(svd_b.singularValues()(2) >= 0.1);
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: centre of mass and its Jacobian", "[chain]") {
  std::mt19937_64 rng(37);
  const double h = std::cbrt(kEps);
  std::vector<KinematicTree<double>> trees = {topocoords::make_humanoid<double>(JointType::Free),
                                              random_tree(rng, 15)};
  for (const auto& tree : trees) {
    for (int trial = 0; trial < 3; ++trial) {
      const VecX q = random_q(tree, rng);
      const auto state = topocoords::forward_kinematics(tree, q);
      // Brute force: sum of mass-weighted centres and of point Jacobians.
      Vec3 com = Vec3::Zero();
      Mat3X jac = Mat3X::Zero(3, tree.num_coordinates());
      for (int l = 0; l < tree.num_links(); ++l) {
        const auto& j = tree.joint(l);
        com += j.mass * topocoords::link_point(state, l, j.local_com);
        jac += j.mass * topocoords::point_jacobian(tree, state, l, j.local_com);
      }
      com /= tree.total_mass();
      jac /= tree.total_mass();
      CAPTURE(trial);
      CHECK((topocoords::center_of_mass(tree, state) - com).cwiseAbs().maxCoeff() <= 64 * kEps);
      const Mat3X jc = topocoords::center_of_mass_jacobian(tree, state);
      CHECK((jc - jac).cwiseAbs().maxCoeff() <= 64 * kEps);
      for (int i = 0; i < tree.num_coordinates(); ++i) {
        VecX qp = q, qm = q;
        qp(i) += h;
        qm(i) -= h;
        const Vec3 d =
            (topocoords::center_of_mass(tree, topocoords::forward_kinematics(tree, qp)) -
             topocoords::center_of_mass(tree, topocoords::forward_kinematics(tree, qm))) /
            (2 * h);
        CHECK((jc.col(i) - d).cwiseAbs().maxCoeff() <= 20 * std::pow(kEps, 2.0 / 3.0));
      }
    }
  }
  // AutoDiff of the centre of mass against its analytic Jacobian.
  {
    const auto& tree = trees[1];
    const VecX q = random_q(tree, rng);
    const int nq = tree.num_coordinates();
    const auto tree_ad = tree.cast<AD>();
    Eigen::Matrix<AD, Eigen::Dynamic, 1> q_ad(nq);
    for (int i = 0; i < nq; ++i) q_ad(i) = AD(q(i), nq, i);
    const auto com_ad =
        topocoords::center_of_mass(tree_ad, topocoords::forward_kinematics(tree_ad, q_ad));
    const Mat3X jc =
        topocoords::center_of_mass_jacobian(tree, topocoords::forward_kinematics(tree, q));
    for (int r = 0; r < 3; ++r) {
      CAPTURE(r);
      REQUIRE(com_ad(r).derivatives().size() == nq);
      CHECK((jc.row(r).transpose() - com_ad(r).derivatives()).cwiseAbs().maxCoeff() <= 16 * kEps);
    }
  }
  // The humanoid's total mass and its centre at q = 0 (symmetric: y = 0).
  const auto hum = topocoords::make_humanoid<double>();
  CHECK(std::abs(hum.total_mass() - 75.0) <= 1e-12);
  const auto s0 = topocoords::forward_kinematics(hum, VecX::Zero(hum.num_coordinates()));
  CHECK(std::abs(topocoords::center_of_mass(hum, s0).y()) <= 16 * kEps);
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: the allocation counters see allocations", "[chain]") {
  const long failures_before = g_eigen_failures;
  long news = 0, eigen = 0;
  {
    NoAllocationScope scope;
    MatX m(10, 10);  // Eigen's aligned_malloc
    m.setZero();
    std::vector<int> v(10);  // operator new
    v[3] = 1;
    news = scope.new_calls();
    eigen = scope.eigen_allocations();
    CHECK(m.sum() == 0.0);
  }
  CHECK(news >= 1);
  CHECK(eigen >= 1);
  g_eigen_failures = failures_before;
}

TEST_CASE("chain: the _into path does not allocate after warm-up", "[chain]") {
  std::vector<KinematicTree<double>> trees = {topocoords::make_humanoid<double>(JointType::Free),
                                              topocoords::make_octopus<double>()};
  std::mt19937_64 rng(41);
  for (const auto& tree : trees) {
    const auto all = all_links(tree);
    const auto path = topocoords::point_path(tree, 0, tree.num_links() - 1);
    KinematicState<double> state;
    Mat3X points;
    MatX jac, compact;
    Mat3X jp, jw, jc;
    MatX stacked(3 * (all.size() + path.size()), tree.num_coordinates());
    VecX q = random_q(tree, rng);
    const VecX dq = random_q(tree, rng) * 1e-3;
    const auto run = [&]() {
      topocoords::forward_kinematics_into(tree, q, state);
      topocoords::chain_points_into(state, all, points);
      topocoords::chain_jacobian_into(tree, state, all, jac);
      topocoords::chain_jacobian_compact_into(tree, state, path, compact);
      topocoords::point_jacobian_into(tree, state, 5, Vec3(0.1, 0.2, 0.3), jp);
      topocoords::angular_jacobian_into(tree, state, 5, jw);
      topocoords::center_of_mass_jacobian_into(tree, state, jc);
      // straight into blocks of a caller's stacked matrix
      topocoords::chain_jacobian_into(tree, state, all, stacked.topRows(3 * all.size()));
      topocoords::chain_jacobian_into(tree, state, path, stacked.bottomRows(3 * path.size()));
      q += dq;
    };
    run();  // warm-up: sizes everything
    long news = 0, eigen = 0;
    {
      NoAllocationScope scope;
      for (int frame = 0; frame < 10; ++frame) run();
      news = scope.new_calls();
      eigen = scope.eigen_allocations();
    }
    CHECK(news == 0);
    CHECK(eigen == 0);
    CHECK(stacked.topRows(3 * all.size()) == jac);
    CHECK(points.allFinite());
    // A column block of q (e.g. one frame of a trajectory) maps without a copy as well.
    MatX frames(tree.num_coordinates(), 3);
    frames.setRandom();
    {
      NoAllocationScope scope;
      topocoords::forward_kinematics_into(tree, frames.col(1), state);
      news = scope.new_calls();
      eigen = scope.eigen_allocations();
    }
    CHECK(news == 0);
    CHECK(eigen == 0);
  }
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: bad input", "[chain]") {
  const auto tree = topocoords::make_humanoid<double>();
  const auto chain = all_links(tree);
  const int nq = tree.num_coordinates();
  KinematicState<double> state;

  SECTION("q of the wrong size fails the precondition; a returning handler gets NaN") {
    REQUIRE_THROWS_AS(topocoords::forward_kinematics_into(tree, VecX::Zero(nq - 1), state),
                      topocoords::EnsureFailure);
    REQUIRE_THROWS_AS(topocoords::forward_kinematics_into(tree, MatX::Zero(6, 7), state),
                      topocoords::EnsureFailure);
    ReturningHandlerScope handler;
    topocoords::forward_kinematics_into(tree, VecX::Zero(nq + 3), state);
    CHECK(g_ensure_calls == 1);
    REQUIRE(state.origin.size() == std::size_t(tree.num_links()));
    CHECK(all_nan(topocoords::chain_points(state, chain)));
    CHECK(all_nan(state.axis));
    // The Jacobian keeps its structural zeros; every column that moves a point is NaN.
    const MatX jac = topocoords::chain_jacobian(tree, state, chain);
    for (int c = 0; c < nq; ++c) {
      CAPTURE(c);
      CHECK(jac.col(c).array().isNaN().any() == (chain.compact_column(c) >= 0));
    }
    CHECK(g_ensure_calls == 1);  // a NaN state is a valid state
  }
  SECTION("a row vector q is fine") {
    const Eigen::RowVectorXd qr = Eigen::RowVectorXd::Constant(nq, 0.1);
    const auto s_row = topocoords::forward_kinematics(tree, qr);
    const auto s_col = topocoords::forward_kinematics(tree, VecX::Constant(nq, 0.1));
    CHECK(topocoords::chain_points(s_row, chain) == topocoords::chain_points(s_col, chain));
  }
  SECTION("NaN in q gives NaN in the links it moves, and only there") {
    const int elbow = tree.find_link("l_elbow");
    VecX q = VecX::Zero(nq);
    q(tree.joint(elbow).first_coordinate) = std::numeric_limits<double>::quiet_NaN();
    topocoords::forward_kinematics_into(tree, q, state);
    const MatX jac = topocoords::chain_jacobian(tree, state, chain);
    for (int l = 0; l < tree.num_links(); ++l) {
      CAPTURE(tree.joint(l).name);
      const bool moved = tree.is_ancestor(elbow, l) && l != elbow;  // its own centre stays
      CHECK(state.origin[std::size_t(l)].array().isNaN().all() == moved);
      CHECK(state.origin[std::size_t(l)].allFinite() == !moved);
      CHECK(state.rotation[std::size_t(l)].allFinite() == !tree.is_ancestor(elbow, l));
      if (!tree.is_ancestor(elbow, l)) CHECK(jac.middleRows<3>(3 * l).allFinite());
    }
    q.setConstant(std::numeric_limits<double>::infinity());
    topocoords::forward_kinematics_into(tree, q, state);  // sin(inf): NaN, no trap
    CHECK(topocoords::chain_points(state, chain).array().isNaN().any());
  }
  SECTION("links and outputs that do not fit") {
    REQUIRE_THROWS_AS(topocoords::point_path(tree, 0, tree.num_links()), topocoords::EnsureFailure);
    REQUIRE_THROWS_AS(topocoords::point_path(tree, topocoords::kNoLink, 3),
                      topocoords::EnsureFailure);
    topocoords::forward_kinematics_into(tree, VecX::Zero(nq), state);
    MatX big = MatX::Zero(200, 200);
    REQUIRE_THROWS_AS(topocoords::chain_jacobian_into(tree, state, chain, big.block(0, 0, 5, 5)),
                      topocoords::EnsureFailure);
    Eigen::Matrix<double, 3, 4> fixed_points;
    REQUIRE_THROWS_AS(topocoords::chain_points_into(state, chain, fixed_points),
                      topocoords::EnsureFailure);
    KinematicState<double> stale;
    REQUIRE_THROWS_AS(topocoords::chain_jacobian(tree, stale, chain), topocoords::EnsureFailure);
    REQUIRE_THROWS_AS(topocoords::point_jacobian(tree, state, 99, Vec3::Zero()),
                      topocoords::EnsureFailure);
    KinematicTree<double> massless;
    massless.add_revolute(topocoords::kRootLink, Vec3::Zero(), Vec3::UnitZ());
    const auto sm = topocoords::forward_kinematics(massless, VecX::Zero(1));
    REQUIRE_THROWS_AS(topocoords::center_of_mass(massless, sm), topocoords::EnsureFailure);

    ReturningHandlerScope handler;
    topocoords::chain_jacobian_into(tree, state, chain, big.block(0, 0, 5, 5));
    CHECK(all_nan(big.block(0, 0, 5, 5)));
    CHECK(big.block(5, 5, 10, 10).isZero(0.0));  // nothing written outside the block
    CHECK(all_nan(topocoords::chain_jacobian(tree, stale, chain)));
    CHECK(all_nan(topocoords::point_jacobian(tree, state, 99, Vec3::Zero())));
    CHECK(all_nan(topocoords::angular_jacobian(tree, state, -1)));
    CHECK(all_nan(topocoords::center_of_mass(massless, sm)));
    CHECK(all_nan(topocoords::center_of_mass_jacobian(massless, sm)));
    CHECK(all_nan(topocoords::link_point(state, 1000, Vec3::Zero())));
    CHECK(topocoords::point_path(tree, 0, 1000).size() == 0);
    CHECK(g_ensure_calls == 8);
  }
  SECTION("model building preconditions") {
    KinematicTree<double> t;
    REQUIRE_THROWS_AS(t.add_revolute(0, Vec3::Zero(), Vec3::UnitZ()), topocoords::EnsureFailure);
    REQUIRE_THROWS_AS(t.add_revolute(topocoords::kRootLink, Vec3::Zero(), Vec3::Zero()),
                      topocoords::EnsureFailure);
    REQUIRE_THROWS_AS(
        t.add_fixed(topocoords::kRootLink, Vec3(std::numeric_limits<double>::quiet_NaN(), 0, 0)),
        topocoords::EnsureFailure);
    REQUIRE_THROWS_AS(t.add_joint(topocoords::kRootLink, JointType::Ball, Vec3::Zero(),
                                  Mat3::Identity(), "", Mat3::Identity() * 2.0),
                      topocoords::EnsureFailure);
    Mat3 reflection = Mat3::Identity();
    reflection(2, 2) = -1;
    REQUIRE_THROWS_AS(t.set_root_transform(reflection, Vec3::Zero()), topocoords::EnsureFailure);
    const int j = t.add_gimbal(topocoords::kRootLink, Vec3::Zero());
    REQUIRE_THROWS_AS(t.set_limits(j, Vec3(1, 1, 1), Vec3(0, 2, 2)), topocoords::EnsureFailure);
    REQUIRE_THROWS_AS(t.set_limits(j, Eigen::Vector2d(0, 0), Eigen::Vector2d(1, 1)),
                      topocoords::EnsureFailure);
    REQUIRE_THROWS_AS(t.set_limits(j, Vec3(0, 3, 0), Vec3(1, 2, 1)), topocoords::EnsureFailure);
    CHECK(std::isinf(t.upper_limits()(0)));  // a failed set_limits changes nothing
    REQUIRE_THROWS_AS(t.set_mass(j, -1.0), topocoords::EnsureFailure);
    REQUIRE(t.num_links() == 1);
    REQUIRE(t.num_coordinates() == 3);

    ReturningHandlerScope handler;
    CHECK(t.add_revolute(5, Vec3::Zero(), Vec3::UnitZ()) == topocoords::kNoLink);
    CHECK(t.add_fixed(topocoords::kNoLink, Vec3::Zero()) == topocoords::kNoLink);
    CHECK_FALSE(t.set_offset_rotation(0, Mat3::Zero()));
    CHECK(t.num_links() == 1);  // nothing was added
    CHECK(g_ensure_calls == 3);
  }
  CHECK(g_eigen_failures == 0);
}

TEST_CASE("chain: joint limits are stored per coordinate", "[chain]") {
  KinematicTree<double> t;
  const int a = t.add_universal(topocoords::kRootLink, Vec3::Zero(), Vec3::UnitX(), Vec3::UnitY());
  const int b = t.add_revolute(a, Vec3(1, 0, 0), Vec3::UnitZ());
  REQUIRE(t.lower_limits().size() == 3);
  CHECK(std::isinf(t.lower_limits()(0)));
  CHECK(t.lower_limits()(0) < 0);
  CHECK(std::isinf(t.upper_limits()(2)));
  REQUIRE(t.set_limits(a, Eigen::Vector2d(-1, -0.5), Eigen::Vector2d(1, 0.5)));
  REQUIRE(t.set_coordinate_limits(t.joint(b).first_coordinate, 0.0, 2.5));
  CHECK(t.lower_limits() == Vec3(-1, -0.5, 0));
  CHECK(t.upper_limits() == Vec3(1, 0.5, 2.5));
  // Limits survive adding joints and cast().
  t.add_ball(b, Vec3(1, 0, 0));
  CHECK(t.lower_limits().head<3>() == Vec3(-1, -0.5, 0));
  CHECK(t.cast<float>().upper_limits().head<3>() == Eigen::Vector3f(1, 0.5f, 2.5f));
  // The humanoid's ranges contain its zero pose.
  const auto hum = topocoords::make_humanoid<double>(JointType::Free);
  for (int i = 0; i < hum.num_coordinates(); ++i) {
    CAPTURE(i);
    CHECK(hum.lower_limits()(i) <= 0.0);
    CHECK(hum.upper_limits()(i) >= 0.0);
    CHECK(hum.lower_limits()(i) < hum.upper_limits()(i));
  }
}

TEST_CASE("chain: the ready-made models", "[chain]") {
  const auto hum = topocoords::make_humanoid<double>();
  CHECK(hum.num_coordinates() == 42);
  CHECK(hum.num_links() == 28);
  CHECK(topocoords::make_humanoid<double>(JointType::Free).num_coordinates() == 48);
  std::set<std::string> names;
  for (const auto& j : hum.joints()) names.insert(j.name);
  CHECK(names.size() == 28);
  // Feet on the ground plane's side of the pelvis; standing height about 1.8 m.
  const auto s0 = topocoords::forward_kinematics(hum, VecX::Zero(42));
  const Vec3 head_top = s0.origin[std::size_t(hum.find_link("head_top"))];
  const Vec3 heel = s0.origin[std::size_t(hum.find_link("l_heel"))];
  CHECK(head_top.z() == Approx(1.82));
  CHECK(heel.z() == Approx(0.0).margin(1e-12));
  // Mirror symmetry: equal q on both sides gives mirror poses.
  std::mt19937_64 rng(43);
  VecX q = random_q(hum, rng);
  for (const std::string part :
       {"clavicle", "shoulder", "elbow", "wrist", "hip", "knee", "ankle", "toe"}) {
    const auto& l = hum.joint(hum.find_link("l_" + part));
    const auto& r = hum.joint(hum.find_link("r_" + part));
    q.segment(r.first_coordinate, r.dof) = q.segment(l.first_coordinate, l.dof);
  }
  q.head(12).setZero();  // trunk straight
  const auto s = topocoords::forward_kinematics(hum, q);
  for (const std::string part : {"hand_tip", "elbow", "toe_tip", "heel"}) {
    const Vec3 pl = s.origin[std::size_t(hum.find_link("l_" + part))];
    const Vec3 pr = s.origin[std::size_t(hum.find_link("r_" + part))];
    CAPTURE(part);
    CHECK((pl - Vec3(pr.x(), -pr.y(), pr.z())).norm() <= 16 * kEps);
  }
  // Two humanoids in one tree: 84 coordinates, the second facing the first.
  KinematicTree<double> two;
  topocoords::add_humanoid<double>(two, topocoords::kRootLink, Mat3::Identity(), Vec3(0, 0, 0.95),
                                   JointType::Fixed, "a_");
  topocoords::add_humanoid<double>(
      two, topocoords::kRootLink,
      Eigen::AngleAxisd(std::acos(-1.0), Vec3::UnitZ()).toRotationMatrix(), Vec3(1.0, 0, 0.95),
      JointType::Fixed, "b_");
  CHECK(two.num_coordinates() == 84);
  CHECK(two.find_link("b_pelvis") == 28);
  REQUIRE_THROWS_AS(
      topocoords::point_path(two, two.find_link("a_l_hand_tip"), two.find_link("b_l_hand_tip")),
      topocoords::EnsureFailure);
  // The octopus: 8 legs x 12 gimbal segments.
  const auto oct = topocoords::make_octopus<double>();
  CHECK(oct.num_coordinates() == 288);
  CHECK(oct.num_links() == 1 + 8 * 13);
  const auto leg = topocoords::point_path(oct, oct.find_link("leg3_0"), oct.find_link("leg3_tip"));
  CHECK(leg.size() == 13);
  CHECK(leg.coordinates().size() == 36);
  const auto so = topocoords::forward_kinematics(oct, VecX::Zero(288));
  const Mat3X pts = topocoords::chain_points(so, leg);
  const double pi = std::acos(-1.0);
  double reach = 0.1;
  for (int k = 0; k < 12; ++k) reach += 0.12 * std::pow(0.92, k);
  CHECK((pts.col(12) - reach * Vec3(std::cos(3 * pi / 4), std::sin(3 * pi / 4), 0)).norm() <=
        64 * kEps);
  // A chain of 10 universal segments.
  CHECK(topocoords::make_serial_chain<double>(10, JointType::Universal).num_coordinates() == 20);
  CHECK(g_eigen_failures == 0);
}
