// Tests for topocoords/kinematics/point_chain.hpp: point_path up to the common ancestor and
// down, link_chain in the given order. (Points and Jacobians of point chains are checked in
// test_kinematics_tree.cpp and test_kinematics_jacobians.cpp.)
#include "support/eigen_assert_counter.hpp"

#include <catch2/catch.hpp>

#include <string>
#include <vector>

#include "support/kinematics_fixtures.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/kinematics/point_chain.hpp"

using namespace kinematics_test;  // NOLINT(google-build-using-namespace): the shared fixtures

// ---------------------------------------------------------------------------------------------

TEST_CASE("kinematics: point_path goes up to the common ancestor and down", "[kinematics]") {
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
