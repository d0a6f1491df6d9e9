// Tests for topocoords/kinematics/jacobians.hpp: the analytic point Jacobians against a closed
// form, central differences and AutoDiff (float, double, long double), shared and zero columns
// of paths through one tree, the compact form, root transforms, point and angular Jacobians and
// gimbal lock, the centre of mass and its Jacobian, allocation-free _into paths, bad input.
//
// Eigen's allocations are caught with EIGEN_RUNTIME_NO_MALLOC and a counting eigen_assert
// (support/eigen_assert_counter.hpp), the standard library's through the replaced global
// operator new (support/counting_new.hpp).
#include "support/eigen_assert_counter.hpp"

#include <catch2/catch.hpp>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <unsupported/Eigen/AutoDiff>

#include "support/counting_new.hpp"
#include "support/kinematics_fixtures.hpp"
#include "topocoords/kinematics/jacobians.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/kinematics/point_chain.hpp"
#include "topocoords/kinematics/tree.hpp"

using namespace kinematics_test;  // NOLINT(google-build-using-namespace): the shared fixtures

namespace {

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
    auto t = topocoords::make_serial_body<double>(10, JointType::Universal, 0.1);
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
    auto t = topocoords::make_serial_body<double>(5, JointType::Ball, 0.2);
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

TEST_CASE("kinematics: planar two-link arm matches the closed form", "[kinematics]") {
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

TEST_CASE("kinematics: analytic Jacobian matches central differences", "[kinematics]") {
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

TEST_CASE("kinematics: analytic Jacobian matches AutoDiff", "[kinematics]") {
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

TEST_CASE("kinematics: float and long double agree with double", "[kinematics]") {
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

TEST_CASE("kinematics: paths sharing joints share Jacobian columns, others are zero",
          "[kinematics]") {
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

TEST_CASE("kinematics: root transform moves points and turns Jacobian rows", "[kinematics]") {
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

TEST_CASE("kinematics: point and angular Jacobians, gimbal lock", "[kinematics]") {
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

TEST_CASE("kinematics: centre of mass and its Jacobian", "[kinematics]") {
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

TEST_CASE("kinematics: the allocation counters see allocations", "[kinematics]") {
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

TEST_CASE("kinematics: the _into path does not allocate after warm-up", "[kinematics]") {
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

TEST_CASE("kinematics: bad input: links and outputs that do not fit", "[kinematics]") {
  const auto tree = topocoords::make_humanoid<double>();
  const auto chain = all_links(tree);
  const int nq = tree.num_coordinates();
  KinematicState<double> state;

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
  CHECK(g_eigen_failures == 0);
}
