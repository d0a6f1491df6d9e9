// Tests for topocoords/kinematics/tree.hpp: forward kinematics against closed forms and an
// AngleAxis oracle in long double, the joint conventions, the ball joint across its series
// threshold (detail/rotation.hpp), joint limits, bad input to building and to forward kinematics.
// Every Eigen assertion is live and counted (support/eigen_assert_counter.hpp).
#include "support/eigen_assert_counter.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstddef>
#include <limits>
#include <random>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "support/kinematics_fixtures.hpp"
#include "topocoords/kinematics/jacobians.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/kinematics/point_chain.hpp"
#include "topocoords/kinematics/tree.hpp"

using namespace kinematics_test;  // NOLINT(google-build-using-namespace): the shared fixtures

// ---------------------------------------------------------------------------------------------

TEST_CASE("kinematics: straight chains at q = 0 lie on the x axis", "[kinematics]") {
  for (JointType type : {JointType::Fixed, JointType::Revolute, JointType::Universal,
                         JointType::Gimbal, JointType::Ball, JointType::Free}) {
    CAPTURE(static_cast<int>(type));
    const int segments = 7;
    const auto tree = topocoords::make_serial_body<double>(segments, type, 0.25);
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

TEST_CASE("kinematics: joint conventions (intrinsic Euler order, rotation vector, free joint)",
          "[kinematics]") {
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

TEST_CASE("kinematics: forward kinematics matches an AngleAxis oracle in long double",
          "[kinematics]") {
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

TEST_CASE("kinematics: ball joint near zero angle and across the series threshold",
          "[kinematics]") {
  const auto tree = topocoords::make_serial_body<double>(2, JointType::Ball, 0.5);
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

TEST_CASE("kinematics: bad input", "[kinematics]") {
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

TEST_CASE("kinematics: joint limits are stored per coordinate", "[kinematics]") {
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
