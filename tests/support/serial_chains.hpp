// tests/support/serial_chains.hpp — the test scenes of the step: `count` serial chains of
// universal joints (segment 0.1) standing along z from roots in the x-y plane, with their
// forward kinematics, points and point Jacobians over the whole q.
#pragma once

#include <Eigen/Core>

#include <string>
#include <vector>

#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"

namespace topocoords_test {

struct SerialChains {
  topocoords::KinematicTree<double> tree;
  std::vector<topocoords::PointChain<double>> chains;
  topocoords::KinematicState<double> state;

  /// Chain k stands at roots[k] (x, y, 0), with `segments[k]` universal-joint segments of
  /// length `segment`; its first joint's axes are those of add_serial_body turned to z.
  SerialChains(const std::vector<int>& segments, const std::vector<Eigen::Vector3d>& roots,
               double segment = 0.1) {
    Eigen::Matrix3d up;  // x -> z
    up << 0, 0, -1, 0, 1, 0, 1, 0, 0;
    for (std::size_t k = 0; k < roots.size(); ++k) {
      const std::string name = "c" + std::to_string(k) + "_";
      const int base = tree.add_fixed(topocoords::kRootLink, roots[k], name + "base");
      tree.set_offset_rotation(base, up);
      const int tip = topocoords::add_serial_body<double>(
          tree, base, Eigen::Vector3d::Zero(), segments[k], topocoords::JointType::Universal, segment, name);
      chains.push_back(topocoords::point_path(tree, tree.find_link(name + "0"), tip));
    }
  }
  Eigen::Index nq() const { return tree.num_coordinates(); }
  void fk(const Eigen::VectorXd& q) { topocoords::forward_kinematics_into(tree, q, state); }
  Eigen::Matrix3Xd points(std::size_t k) const { return topocoords::chain_points(state, chains[k]); }
  Eigen::MatrixXd jacobian(std::size_t k) const {
    return topocoords::chain_jacobian(tree, state, chains[k]);
  }
  /// Compact Jacobian over chains[k].coordinates().
  Eigen::MatrixXd compact_jacobian(std::size_t k) const {
    return topocoords::chain_jacobian_compact(tree, state, chains[k]);
  }
};

}  // namespace topocoords_test
