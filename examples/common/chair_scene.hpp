// examples/common/chair_scene.hpp — the scene of the `chair` example (Fig. 14 left, 15 of Ho &
// Komura 2009), shared with bench_step's chair row (never part of the library).
//
//   ChairBody body(make_chair());   // the humanoid and its paths: left arm, right arm, torso,
//                                   // then the 18 pipes as objects (world frame, metres)
//   ChairStep s(body);              // a step: chain k = path k; radii, limits, trust region
//   s.load(q);                      // this frame's points (and Jacobians) into the step
//
// The chair is held in front of the character at chest height, its back towards the body: the
// backrest's plane is x = 0.34 m, the seat goes from there to x = 0.76 at z = 1.02, the legs
// down to z = 0.60. Pipes are constant chains (segments of at most 0.1 m), radius 0.015 m; arms
// are capsules of 0.04 m, the torso 0.09 m. Only the arms move (clavicle, shoulder, elbow,
// wrist: 8 coordinates each); trunk and legs are frozen by step limits.
#pragma once

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/paths.hpp"
#include "topocoords/step.hpp"

namespace topocoords_examples {

struct ChairPipe {
  std::string name;
  Eigen::Matrix3Xd points;  // 3 x N, N >= 2
};

constexpr double kChairArmRadius = 0.04;
constexpr double kChairTorsoRadius = 0.09;
constexpr double kChairPipeRadius = 0.015;

/// A straight pipe from a to b in segments of at most 0.1 m.
inline ChairPipe chair_pipe(const std::string& name, const Eigen::Vector3d& a, const Eigen::Vector3d& b) {
  const int n = std::max(2, static_cast<int>(std::ceil((b - a).norm() / 0.1)));
  ChairPipe p{name, Eigen::Matrix3Xd(3, n + 1)};
  for (int k = 0; k <= n; ++k) p.points.col(k) = a + (b - a) * (static_cast<double>(k) / n);
  return p;
}

/// The 18 pipes: 4 legs, 4 seat rails, 1 seat cross bar, 2 back uprights, 3 back rails, 4 leg
/// stretchers. Left = +y (the character's left), front = +x (away from the character).
inline std::vector<ChairPipe> make_chair() {
  const double xb = 0.40, xf = 0.82, yl = 0.21, yr = -0.21;
  const double z_floor = 0.35, z_seat = 0.77, z_stretcher = 0.50;
  const double z_low = 0.92, z_mid = 1.08, z_top = 1.25;
  using V = Eigen::Vector3d;
  std::vector<ChairPipe> p;
  p.push_back(chair_pipe("leg back left", V(xb, yl, z_floor), V(xb, yl, z_seat)));
  p.push_back(chair_pipe("leg back right", V(xb, yr, z_floor), V(xb, yr, z_seat)));
  p.push_back(chair_pipe("leg front left", V(xf, yl, z_floor), V(xf, yl, z_seat)));
  p.push_back(chair_pipe("leg front right", V(xf, yr, z_floor), V(xf, yr, z_seat)));
  p.push_back(chair_pipe("seat back", V(xb, yr, z_seat), V(xb, yl, z_seat)));
  p.push_back(chair_pipe("seat front", V(xf, yr, z_seat), V(xf, yl, z_seat)));
  p.push_back(chair_pipe("seat left", V(xb, yl, z_seat), V(xf, yl, z_seat)));
  p.push_back(chair_pipe("seat right", V(xb, yr, z_seat), V(xf, yr, z_seat)));
  p.push_back(chair_pipe("seat cross bar", V((xb + xf) / 2, yr, z_seat), V((xb + xf) / 2, yl, z_seat)));
  p.push_back(chair_pipe("upright left", V(xb, yl, z_seat), V(xb, yl, z_top)));
  p.push_back(chair_pipe("upright right", V(xb, yr, z_seat), V(xb, yr, z_top)));
  p.push_back(chair_pipe("back rail low", V(xb, yr, z_low), V(xb, yl, z_low)));
  p.push_back(chair_pipe("back rail middle", V(xb, yr, z_mid), V(xb, yl, z_mid)));
  p.push_back(chair_pipe("back rail top", V(xb, yr, z_top), V(xb, yl, z_top)));
  p.push_back(chair_pipe("stretcher back", V(xb, yr, z_stretcher), V(xb, yl, z_stretcher)));
  p.push_back(chair_pipe("stretcher front", V(xf, yr, z_stretcher), V(xf, yl, z_stretcher)));
  p.push_back(chair_pipe("stretcher left", V(xb, yl, z_stretcher), V(xf, yl, z_stretcher)));
  p.push_back(chair_pipe("stretcher right", V(xb, yr, z_stretcher), V(xf, yr, z_stretcher)));
  return p;
}

/// The character: the library's humanoid (42 coordinates, pelvis fixed) and its three paths,
/// then the chair's pipes as objects of the same Paths (constant chains).
struct ChairBody {
  topocoords::KinematicTree<double> tree = topocoords::make_humanoid<double>();
  topocoords::Paths<double> paths{tree.num_coordinates()};
  std::vector<int> path;  // left arm, right arm, torso, pipe 0, pipe 1, ...
  std::vector<std::string> names;

  explicit ChairBody(const std::vector<ChairPipe>& pipes) {
    const int m = paths.add_model(tree, 0);
    const auto link = [this](const char* name) { return tree.find_link(name); };
    path = {paths.add_path(m, topocoords::point_path(tree, link("l_shoulder"), link("l_hand_tip"))),
            paths.add_path(m, topocoords::point_path(tree, link("r_shoulder"), link("r_hand_tip"))),
            paths.add_path(m, topocoords::point_path(tree, link("pelvis"), link("head_top")))};
    names = {"left arm", "right arm", "torso"};
    for (const ChairPipe& p : pipes) {
      path.push_back(paths.add_object(p.points));
      names.push_back(p.name);
    }
  }
  std::size_t num_pipes() const { return path.size() - 3; }
  Eigen::Index nq() const { return tree.num_coordinates(); }
  int coordinate(const char* link, int k) const {
    return tree.joint(tree.find_link(link)).first_coordinate + k;
  }
  /// Every path's points at q (the scene's chains: arms, torso, pipes).
  std::vector<Eigen::Matrix3Xd> points(const Eigen::VectorXd& q) {
    paths.update(q);
    std::vector<Eigen::Matrix3Xd> P;
    for (int p : path) P.push_back(paths.points(p));
    return P;
  }
  /// The rest pose: arms hanging down beside the body, a little forward, elbows slightly bent.
  Eigen::VectorXd rest_pose() const {
    Eigen::VectorXd q = Eigen::VectorXd::Zero(nq());
    for (const char* side : {"l_", "r_"}) {
      const std::string s(side);
      q(coordinate((s + "shoulder").c_str(), 0)) = -1.35;
      q(coordinate((s + "shoulder").c_str(), 2)) = -0.15;
      q(coordinate((s + "elbow").c_str(), 0)) = 0.4;
    }
    return q;
  }
};

/// The chain pairs of the scene that can touch: L-R, L-T, R-T and each arm with each pipe
/// (chain ids: 0 left arm, 1 right arm, 2 torso, 3 + k pipe k).
inline std::vector<std::pair<std::size_t, std::size_t>> chair_pairs(std::size_t pipes) {
  std::vector<std::pair<std::size_t, std::size_t>> p = {{0, 1}, {0, 2}, {1, 2}};
  for (std::size_t arm = 0; arm < 2; ++arm)
    for (std::size_t k = 0; k < pipes; ++k) p.emplace_back(arm, 3 + k);
  return p;
}

/// The chains' radii in that order.
inline std::vector<double> chair_radii(std::size_t pipes) {
  std::vector<double> r = {kChairArmRadius, kChairArmRadius, kChairTorsoRadius};
  r.resize(3 + pipes, kChairPipeRadius);
  return r;
}

/// A step on the scene: chain k of the step = path k of the body (arms, torso, pipes), radii,
/// joint limits, frozen trunk and legs, a trust region of 0.05 rad. No task yet: the caller adds
/// them (every pair a task names is guarded by default).
struct ChairStep {
  topocoords::TopologyStep<double> step;
  ChairBody* body;
  std::vector<int> chain;  // step chain of each path

  explicit ChairStep(ChairBody& b) : step(b.nq()), body(&b) {
    for (int p : b.path) chain.push_back(b.paths.add_chain_to(step, p));
    const std::vector<double> radii = chair_radii(b.num_pipes());
    for (std::size_t c = 0; c < chain.size(); ++c) step.set_chain_radius(chain[c], radii[c]);
    step.set_joint_limits(b.tree.lower_limits(), b.tree.upper_limits());
    Eigen::VectorXd lo = Eigen::VectorXd::Constant(b.nq(), -1e9), hi = Eigen::VectorXd::Constant(b.nq(), 1e9);
    for (Eigen::Index i = 0; i < b.coordinate("l_clavicle", 0); ++i) lo(i) = hi(i) = 0;
    for (Eigen::Index i = b.coordinate("l_hip", 0); i < b.nq(); ++i) lo(i) = hi(i) = 0;
    step.set_step_limits(lo, hi);
    step.settings().max_step = 0.05;
  }
  /// This frame's points and Jacobians into the step.
  void load(const Eigen::VectorXd& q) {
    body->paths.update(q);
    body->paths.set_chains(step);
  }
  /// The step's certification callback: the paths' points at a trial q.
  void trial_points(const Eigen::VectorXd& q, std::vector<Eigen::Matrix3Xd>& points) {
    body->paths.trial_points(q, points);
  }
};

}  // namespace topocoords_examples
