// examples/common/crossing_arms_scene.hpp — the scene of the `crossing_arms` example (Fig. 1 of
// Ho & Komura 2009) and its topology-space motion, shared with `planner_baseline` (never part of
// the library).
//
//   CrossingArmsBody body = make_crossing_arms_body();   // 12 coordinates, 3 chains
//   body.points(q)                  // left arm, right arm, torso at q (3 x 4 each)
//   body.coords(q)                  // topology coordinates of the left-right pair
//   crossing_arms_keyframe_a()      // q_A: left forearm over the right
//   crossing_arms_keyframe_b()      // q_B: the mirror image (right over left), w_B = -w_A
//   run_crossing_arms_topology(body, q_A, q_B, corrected)   // the topology-space motion
//
// The body (metres, radians, x forward, y to the left, z up): a fixed torso chain pelvis ->
// chest -> neck -> head top (3 segments, a capsule of radius kCrossingArmsTorsoRadius = 0.11 m),
// and two arms (capsules of radius kCrossingArmsArmRadius = 0.04 m), each shoulder (gimbal: yaw,
// pitch, twist) -> elbow (revolute) -> wrist (universal) -> hand tip, i.e. 3 segments and 6
// coordinates per arm, 12 in all; the right arm mirrors the left. Chains: 0 = left arm, 1 =
// right arm, 2 = torso; the pairs that can touch: kCrossingArmsPairs (arm-arm, both arm-torso).
// The topology motion is the one examples/crossing_arms.cpp describes (track_keyframes, 120
// steps of eq. (9), the keyframes' own matrices, up to 60 settling steps, the snap to q_B).
#pragma once

#include <algorithm>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>
#include <Eigen/Geometry>

#include "common/motion.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/interpolate.hpp"
#include "topocoords/keyframe.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace topocoords_examples {

constexpr double kCrossingArmsArmRadius = 0.04;    // upper arm and forearm, one radius per chain
constexpr double kCrossingArmsTorsoRadius = 0.11;  // chest depth about 0.22 m
/// The chains' radii: 0 = left arm, 1 = right arm, 2 = torso.
inline const std::vector<double> kCrossingArmsRadii = {kCrossingArmsArmRadius, kCrossingArmsArmRadius,
                                                       kCrossingArmsTorsoRadius};
/// The chain pairs that can touch: arm-arm, left arm-torso, right arm-torso.
inline const std::vector<std::pair<std::size_t, std::size_t>> kCrossingArmsPairs = {{0, 1}, {0, 2}, {1, 2}};

struct CrossingArmsBody {
  topocoords::KinematicTree<double> tree;
  topocoords::PointChain<double> left, right, torso;
  topocoords::KinematicState<double> ks;

  /// Left arm, right arm, torso at q (3 x 4 each).
  std::vector<Eigen::Matrix3Xd> points(const Eigen::VectorXd& q) {
    topocoords::forward_kinematics_into(tree, q, ks);
    return {topocoords::chain_points(ks, left), topocoords::chain_points(ks, right),
            topocoords::chain_points(ks, torso)};
  }
  topocoords::TopologyCoordinates<double> coords(const Eigen::VectorXd& q) {
    const auto P = points(q);
    return topocoords::topology_coordinates(topocoords::writhe_matrix(P[0], P[1]));
  }
};

inline CrossingArmsBody make_crossing_arms_body() {
  using Vec3 = Eigen::Vector3d;
  using VecX = Eigen::VectorXd;
  CrossingArmsBody b;
  auto& t = b.tree;
  const int pelvis = t.add_fixed(topocoords::kRootLink, Vec3(0, 0, 1.0), "pelvis");
  const int chest = t.add_fixed(pelvis, Vec3(0, 0, 0.45), "chest");
  const int neck = t.add_fixed(chest, Vec3(0, 0, 0.12), "neck");
  const int head = t.add_fixed(neck, Vec3(0, 0, 0.25), "head_top");
  b.torso = topocoords::point_path(t, pelvis, head);
  for (int side = 0; side < 2; ++side) {
    const double m = side == 0 ? 1.0 : -1.0;  // mirror through the xz-plane: axial x, z flip
    const std::string p = side == 0 ? "l_" : "r_";
    Eigen::Matrix3d sh;
    sh.col(0) = Vec3(0, 0, m);   // yaw: + turns the arm outwards
    sh.col(1) = Vec3(0, 1, 0);   // pitch: + turns the arm down
    sh.col(2) = Vec3(m, 0, 0);   // twist about the upper arm
    const int shoulder = t.add_gimbal(chest, Vec3(0, 0.2 * m, 0), sh, p + "shoulder");
    const int elbow = t.add_revolute(shoulder, Vec3(0.30, 0, 0), Vec3(0, 0, -m), p + "elbow");
    const int wrist = t.add_universal(elbow, Vec3(0.27, 0, 0), Vec3(0, 0, -m), Vec3(0, 1, 0),
                                      p + "wrist");
    const int tip = t.add_fixed(wrist, Vec3(0.09, 0, 0), p + "hand_tip");
    VecX lo(3), hi(3);
    lo << -1.2, -1.2, -1.0;
    hi << 1.2, 1.5, 1.0;
    t.set_limits(shoulder, lo, hi);
    VecX elo(1), ehi(1);
    elo << 0.0;
    ehi << 2.6;
    t.set_limits(elbow, elo, ehi);
    VecX wlo(2), whi(2);
    wlo << -1.0, -1.0;
    whi << 1.0, 1.0;
    t.set_limits(wrist, wlo, whi);
    (side == 0 ? b.left : b.right) = topocoords::point_path(t, shoulder, tip);
  }
  return b;
}

/// q of one arm pose: shoulder yaw, pitch, twist, elbow, wrist (2), left arm first.
inline Eigen::VectorXd crossing_arms_pose(double yaw_l, double pitch_l, double yaw_r, double pitch_r,
                                          double elbow) {
  Eigen::VectorXd q = Eigen::VectorXd::Zero(12);
  q.segment<6>(0) << yaw_l, pitch_l, 0, elbow, 0.15, 0;
  q.segment<6>(6) << yaw_r, pitch_r, 0, elbow, 0.15, 0;
  return q;
}
/// Keyframe A: left forearm over the right (left upper arm pitched less down: higher hand); the
/// forearms' axes 0.119 m apart (0.039 m between the capsules).
inline Eigen::VectorXd crossing_arms_keyframe_a() { return crossing_arms_pose(-0.3, 0.2, -0.3, 0.55, 1.0); }
/// Keyframe B: the mirror image of A (right over left), w_B = -w_A.
inline Eigen::VectorXd crossing_arms_keyframe_b() { return crossing_arms_pose(-0.3, 0.55, -0.3, 0.2, 1.0); }

/// What the step reported for one frame of the topology motion (frame 0 and the snap: none).
struct CrossingArmsFrameReport {
  const char* status = "";
  long guard_rows = 0, active_guard = 0;
  int backtracks = 0;
};

/// The topology-space motion from q_A to q_B: frame 0 = q_A, one frame per step, the snap to q_B.
struct CrossingArmsTopologyRun {
  Motion motion;
  topocoords::SegmentResult<double> segment;
  Eigen::VectorXd q_last_step;   // after the last step, before the snap
  std::vector<double> target_w;  // per frame, the interpolated target writhe
  std::vector<CrossingArmsFrameReport> reports;
  double max_penetration_excess = 0;
  int not_solved = 0, backtracks = 0;
};

/// corrected: track_keyframes with the keyframes' own matrices and settling steps (the
/// example's motion); otherwise track_keyframe_segment's behaviour (eq. (4) targets of the
/// interpolated coordinates, no settling steps).
inline CrossingArmsTopologyRun run_crossing_arms_topology(CrossingArmsBody& body, const Eigen::VectorXd& qA,
                                                          const Eigen::VectorXd& qB, bool corrected) {
  using VecX = Eigen::VectorXd;
  using Coords = topocoords::TopologyCoordinates<double>;
  const Eigen::Index nq = body.tree.num_coordinates();
  const Coords cA = body.coords(qA), cB = body.coords(qB);
  topocoords::TopologyStep<double> step(nq);
  const int cl = step.add_chain(body.left.size(), body.left.coordinates());
  const int cr = step.add_chain(body.right.size(), body.right.coordinates());
  const int ct = step.add_constant_chain(body.torso.size());
  step.set_chain_radius(cl, kCrossingArmsArmRadius);
  step.set_chain_radius(cr, kCrossingArmsArmRadius);
  step.set_chain_radius(ct, kCrossingArmsTorsoRadius);
  const int pair = step.add_pair_tracking(cl, cr, 20.0);
  step.add_guard_pair(cl, ct);
  step.add_guard_pair(cr, ct);
  const int pose_task = step.add_kinematic_rows(nq, topocoords::KinematicMode::Soft, 0.0);
  step.set_joint_limits(body.tree.lower_limits(), body.tree.upper_limits());
  step.settings().max_step = 0.05;
  auto load = [&](const VecX& q) {
    topocoords::forward_kinematics_into(body.tree, q, body.ks);
    step.set_chain(cl, topocoords::chain_points(body.ks, body.left),
                   topocoords::chain_jacobian_compact(body.tree, body.ks, body.left));
    step.set_chain(cr, topocoords::chain_points(body.ks, body.right),
                   topocoords::chain_jacobian_compact(body.tree, body.ks, body.right));
    step.set_chain_points(ct, topocoords::chain_points(body.ks, body.torso));
  };
  // The forward kinematics as the step's certification callback: chains cl, cr, ct at q_trial.
  auto points_at = [&body](const VecX& q_trial, std::vector<Eigen::Matrix3Xd>& points) {
    topocoords::forward_kinematics_into(body.tree, q_trial, body.ks);
    topocoords::chain_points_into(body.ks, body.left, points[0]);
    topocoords::chain_points_into(body.ks, body.right, points[1]);
  };
  CrossingArmsTopologyRun run;
  run.motion.add_frame(body.points(qA));
  run.target_w.push_back(cA.writhe);
  run.reports.emplace_back();
  const int frames = 120;
  auto record = [&](int, int f, const VecX& q) {
    run.q_last_step = q;
    run.motion.add_frame(body.points(q));
    const double t = std::min(1.0, static_cast<double>(f) / frames);
    run.target_w.push_back(topocoords::interpolate_coordinates(cA, cB, t).writhe);
    const auto& r = step.report();
    run.max_penetration_excess = std::max(run.max_penetration_excess, r.penetration_excess);
    run.reports.push_back({topocoords::to_string(r.status), static_cast<long>(r.guard_rows),
                           static_cast<long>(r.active_guard), r.backtracks});
    if (r.status != topocoords::StepStatus::Solved) ++run.not_solved;
    run.backtracks += r.backtracks;
  };
  // Without the correction: the defaults, i.e. exactly track_keyframe_segment (eq. (4)
  // targets, no settling steps), with the same weights.
  topocoords::KeyframeTrackingOptions<double> kopt;
  kopt.frames = frames;
  kopt.pose_task = pose_task;
  kopt.pose_weight = 1.0;
  if (corrected) {
    kopt.settle_frames = 60;
    kopt.settle_tolerance = 1e-4;
    const auto PA = body.points(qA), PB = body.points(qB);
    kopt.keyframe_matrices = {{topocoords::writhe_matrix(PA[0], PA[1])},
                              {topocoords::writhe_matrix(PB[0], PB[1])}};
  }
  const auto results = topocoords::track_keyframes(step, std::vector<int>{pair},
                                                   std::vector<VecX>{qA, qB}, {{cA}, {cB}}, load,
                                                   kopt, record, points_at);
  if (!results.empty()) run.segment = results.front();
  run.motion.add_frame(body.points(qB));  // the snap
  run.target_w.push_back(cB.writhe);
  run.reports.emplace_back();
  return run;
}

}  // namespace topocoords_examples
