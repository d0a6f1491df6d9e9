// tests/support/two_humanoids.hpp — two humanoids facing each other in one q (84 coordinates)
// with one arm path each, and a step on the two arms: the fixture of test_characters and
// test_drag (topocoords/characters.hpp, topocoords/drag.hpp).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <string>
#include <vector>

#include <catch2/catch.hpp>

#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/paths.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace two_humanoids {

using VecX = Eigen::VectorXd;
using P3 = Eigen::Matrix3Xd;
constexpr double kPi = 3.14159265358979323846;
constexpr double kArmRadius = 0.04;

/// Two humanoids facing each other 0.9 m apart (A at the origin facing +x, B facing -x); A's
/// right arm reaches forward and up, B's left arm forward and down, in one vertical plane,
/// 0.10 m apart (capsule surfaces): w = +0.068.
struct Duo {
  topocoords::KinematicTree<double> a = topocoords::make_humanoid<double>(), b;
  topocoords::Paths<double> paths{84};
  int arm_a = -1, arm_b = -1;
  VecX q0 = VecX::Zero(84);

  Duo() {
    topocoords::add_humanoid<double>(b, topocoords::kRootLink,
                                     Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitZ()).toRotationMatrix(),
                                     Eigen::Vector3d(0.9, 0, 0.95));
    const int ma = paths.add_model(a, 0), mb = paths.add_model(b, 42);
    arm_a = paths.add_path(ma, topocoords::point_path(a, a.find_link("r_shoulder"), a.find_link("r_hand_tip")));
    arm_b = paths.add_path(mb, topocoords::point_path(b, b.find_link("l_shoulder"), b.find_link("l_hand_tip")));
    for (const char* side : {"l_", "r_"}) {
      const std::string s(side);
      q0(coordinate(a, s + "shoulder", 1)) = -0.2;
      q0(coordinate(a, s + "shoulder", 2)) = -1.5;
      q0(coordinate(a, s + "elbow", 0)) = 0.2;
      q0(42 + coordinate(b, s + "shoulder", 1)) = 0.2;
      q0(42 + coordinate(b, s + "shoulder", 2)) = -1.5;
      q0(42 + coordinate(b, s + "elbow", 0)) = 0.2;
    }
  }
  static Eigen::Index coordinate(const topocoords::KinematicTree<double>& t, const std::string& link, int k) {
    return t.joint(t.find_link(link)).first_coordinate + k;
  }
  VecX lower() const {
    VecX l(84);
    l << a.lower_limits(), b.lower_limits();
    return l;
  }
  VecX upper() const {
    VecX u(84);
    u << a.upper_limits(), b.upper_limits();
    return u;
  }
};

/// A step on the two arms (chains 0 = A's arm, 1 = B's arm), their writhe tracked towards w.
struct DuoStep {
  topocoords::TopologyStep<double> step{84};
  int task = -1;
  DuoStep(Duo& d, double w) {
    d.paths.add_chain_to(step, d.arm_a);
    d.paths.add_chain_to(step, d.arm_b);
    step.set_chain_radius(0, kArmRadius);
    step.set_chain_radius(1, kArmRadius);
    step.set_joint_limits(d.lower(), d.upper());
    step.settings().max_step = 0.05;
    task = step.add_writhe_tracking({{0, 1}}, {1.0}, 10.0);
    step.set_writhe_target(task, w);
  }
  /// n frames from q; returns the final q.
  VecX run(Duo& d, VecX q, int n) {
    for (int f = 0; f < n; ++f) {
      d.paths.update(q);
      d.paths.set_chains(step);
      q += step.solve(q, [&d](const VecX& trial, std::vector<P3>& points) { d.paths.trial_points(trial, points); });
      REQUIRE(step.report().status == topocoords::StepStatus::Solved);
    }
    return q;
  }
};

inline double pair_writhe(Duo& d, const VecX& q) {
  d.paths.update(q);
  return topocoords::writhe(d.paths.points(d.arm_a), d.paths.points(d.arm_b));
}

/// The arms tangled: 40 frames of both characters moving (no step limits) from q0 with the
/// pair's writhe tracked towards 0.3.
inline VecX tangled(Duo& duo) {
  DuoStep s(duo, 0.3);
  return s.run(duo, duo.q0, 40);
}

}  // namespace two_humanoids
