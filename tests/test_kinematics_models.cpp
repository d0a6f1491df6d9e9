// Tests for topocoords/kinematics/models.hpp: the humanoid's size, height, names and mirror
// symmetry, two humanoids in one tree, the octopus's legs and reach, the serial body.
#include "support/eigen_assert_counter.hpp"

#include <catch2/catch.hpp>

#include <cmath>
#include <cstddef>
#include <random>
#include <set>
#include <string>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "support/kinematics_fixtures.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/kinematics/point_chain.hpp"
#include "topocoords/kinematics/tree.hpp"

using namespace kinematics_test;  // NOLINT(google-build-using-namespace): the shared fixtures

// ---------------------------------------------------------------------------------------------

TEST_CASE("kinematics: the ready-made models", "[kinematics]") {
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
  CHECK(topocoords::make_serial_body<double>(10, JointType::Universal).num_coordinates() == 20);
  CHECK(g_eigen_failures == 0);
}
