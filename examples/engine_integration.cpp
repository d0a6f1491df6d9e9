// examples/engine_integration.cpp — topocoords inside an engine that has its own skeleton: no
// KinematicTree, no include of topocoords/kinematics/, only points and point Jacobians that the
// engine computes itself (docs/integration.md walks through every call of this file).
//
//   engine_integration                 the table and the RESULT line (well under a second)
//   engine_integration --steps N       N frames instead of 100
//   engine_integration --svg PATH      a row of snapshots of the motion
//   engine_integration --frames PATH   the motion as CSV "frame,chain,point,x,y,z" (+ .json sidecar)
//   engine_integration --quiet         only the RESULT line
//
// The engine (namespace `engine`, which knows nothing of topocoords): a body of float arrays —
// a root with a position (metres) and a unit quaternion (w, x, y, z; body to world), and 12
// revolute joints (radians): per arm shoulder yaw, shoulder pitch, elbow; per leg hip pitch, knee,
// ankle pitch. Its own forward kinematics writes 19 points into one float buffer and, per limb,
// an analytic point Jacobian (3N x 9, column-major floats: the root's 6 tangent columns and the
// limb's 3 joints). The tangent of the configuration space (the step's dq, 18 entries):
//   dq[0..2]  root translation (world, metres)   dq[3..5]  root rotation (world axis-angle, rad)
//   dq[6..17] the joints (radians)
// and the engine applies a step by its own retraction: x += dq[0..2], quaternion <- exp(dq[3..5])
// * quaternion (renormalised), angles += dq[6..]. The step's q (joint limits, the certification
// callback) is a chart at the current frame: 0 for the six root entries, the joint angles after.
//
// The task, per frame (one TopologyStep::solve each): the two arms' writhe goes from its rest
// value to kWritheGoal (pair tracking on (w, d, c) with the frame's own density and centre: the
// forearms cross in front of the chest) while a soft row lowers the pelvis by 0.15 m; four hard
// inequality rows keep both ankles and toes above the floor (z >= 0) and four soft rows keep the
// feet where they stand; a diagonal metric makes root translation 20x and root rotation 10x as
// costly as a joint radian, and per-coordinate step limits keep the root within 1 cm and the
// joints within 0.05 rad a frame. Capsule radii and the distance guard: arm-arm (the tracked pair),
// arm-torso and leg-leg (set_distance_guard); every frame is certified on the engine's own
// forward kinematics (solve(q, points_at)).
//
// Built with the Ipopt adapter (topocoords::ipopt found by CMake), a second step with
// IpoptQpSolver solves every frame's same problem and the largest |dq_ipopt - dq|_inf is reported
// (the motion follows the built-in solver's dq).
//
// Measured on the motion, never from the step's report: contacts = frame pairs whose swept
// capsules (topocoords::swept_contact) cannot be certified apart, over the guarded pairs;
// min_foot_height = the lowest ankle or toe over all frames (forward kinematics, float);
// writhe_error = |w - kWritheGoal| at the last frame; quaternion_error = max ||q| - 1| over frames.
//
// Last line: RESULT engine_integration frames=.. writhe=.. writhe_error=.. pelvis_drop=..
//            min_foot_height=.. contacts=.. quaternion_error=.. step_us_median=..
//            ipopt_max_dq_difference=.. (n/a without the adapter)
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/motion.hpp"
#include "common/sidecar.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"
#ifdef TOPOCOORDS_EXAMPLE_HAVE_IPOPT
#include "topocoords/qp/ipopt.hpp"
#endif

// ---- the engine: its own rig, forward kinematics and Jacobians over float arrays -------------
namespace engine {

constexpr int kLimbs = 4;                  // left arm, right arm, left leg, right leg
constexpr int kJoints = 3 * kLimbs;        // 12 revolute joints
constexpr int kDofs = 6 + kJoints;         // the tangent: root translation, root rotation, joints
constexpr int kLimbPoints = 4;             // shoulder/hip, elbow/knee, wrist/ankle, hand tip/toe
constexpr int kTorsoPoints = 3;            // pelvis, chest, head top
constexpr int kPoints = kTorsoPoints + kLimbs * kLimbPoints;
constexpr int kLimbColumns = 9;            // root (6) + the limb's joints (3)

struct Rig {
  float root_position[3] = {0.f, 0.f, 0.9f};
  float root_orientation[4] = {1.f, 0.f, 0.f, 0.f};  // unit quaternion w, x, y, z
  float angle[kJoints] = {};
};

/// One limb in the root frame: its base point, the joint axes at zero angle and the three bones
/// (offsets in the frame of the joint before them). Joint j turns about axis[j] at point
/// origin[j] of the limb (arms: both shoulder joints at the shoulder, the elbow at the elbow).
struct LimbModel {
  float base[3];
  float axis[3][3];
  float bone[3][3];
  int origin[3];
  float lower[3], upper[3];
};

inline const LimbModel& limb_model(int limb) {
  static const LimbModel models[kLimbs] = {
      // left arm: yaw about +z, pitch about +y, elbow about -z (bends inwards)
      {{0.f, 0.2f, 0.45f}, {{0, 0, 1}, {0, 1, 0}, {0, 0, -1}}, {{0.30f, 0, 0}, {0.27f, 0, 0}, {0.09f, 0, 0}},
       {0, 0, 1}, {-1.2f, -1.2f, 0.f}, {1.2f, 1.5f, 2.6f}},
      // right arm: the mirror image through the xz-plane
      {{0.f, -0.2f, 0.45f}, {{0, 0, -1}, {0, 1, 0}, {0, 0, 1}}, {{0.30f, 0, 0}, {0.27f, 0, 0}, {0.09f, 0, 0}},
       {0, 0, 1}, {-1.2f, -1.2f, 0.f}, {1.2f, 1.5f, 2.6f}},
      // legs: hip pitch, knee, ankle pitch, all about +y (a planar leg); thigh, shank, foot
      {{0.f, 0.1f, 0.f}, {{0, 1, 0}, {0, 1, 0}, {0, 1, 0}}, {{0, 0, -0.45f}, {0, 0, -0.45f}, {0.15f, 0, 0}},
       {0, 1, 2}, {-1.5f, 0.f, -0.8f}, {0.5f, 2.4f, 0.8f}},
      {{0.f, -0.1f, 0.f}, {{0, 1, 0}, {0, 1, 0}, {0, 1, 0}}, {{0, 0, -0.45f}, {0, 0, -0.45f}, {0.15f, 0, 0}},
       {0, 1, 2}, {-1.5f, 0.f, -0.8f}, {0.5f, 2.4f, 0.8f}},
  };
  return models[limb];
}

/// What the engine's forward kinematics writes: every point (x, y, z consecutive: a 3 x N
/// column-major block per chain) and each limb's point Jacobian (3 * 4 x 9, column-major).
struct Pose {
  float point[kPoints][3];
  float limb_jacobian[kLimbs][3 * kLimbPoints * kLimbColumns];
  float torso_jacobian[3 * kTorsoPoints * 6];
};

// Small float vector helpers (an engine has its own; these keep the engine free of Eigen).
struct V3 {
  float x, y, z;
};
inline V3 add(V3 a, V3 b) { return {a.x + b.x, a.y + b.y, a.z + b.z}; }
inline V3 sub(V3 a, V3 b) { return {a.x - b.x, a.y - b.y, a.z - b.z}; }
inline V3 cross(V3 a, V3 b) { return {a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x}; }
struct M3 {
  float m[3][3];
};
inline V3 mul(const M3& R, V3 v) {
  return {R.m[0][0] * v.x + R.m[0][1] * v.y + R.m[0][2] * v.z,
          R.m[1][0] * v.x + R.m[1][1] * v.y + R.m[1][2] * v.z,
          R.m[2][0] * v.x + R.m[2][1] * v.y + R.m[2][2] * v.z};
}
inline M3 mul(const M3& A, const M3& B) {
  M3 C{};
  for (int i = 0; i < 3; ++i)
    for (int j = 0; j < 3; ++j)
      for (int k = 0; k < 3; ++k) C.m[i][j] += A.m[i][k] * B.m[k][j];
  return C;
}
/// Rotation by `angle` about the unit `axis` (Rodrigues).
inline M3 axis_angle(V3 a, float angle) {
  const float c = std::cos(angle), s = std::sin(angle), t = 1.f - c;
  return {{{t * a.x * a.x + c, t * a.x * a.y - s * a.z, t * a.x * a.z + s * a.y},
           {t * a.x * a.y + s * a.z, t * a.y * a.y + c, t * a.y * a.z - s * a.x},
           {t * a.x * a.z - s * a.y, t * a.y * a.z + s * a.x, t * a.z * a.z + c}}};
}
inline M3 quaternion_matrix(const float q[4]) {
  const float w = q[0], x = q[1], y = q[2], z = q[3];
  return {{{1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)},
           {2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)},
           {2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)}}};
}

/// Index of limb `limb`'s first point in Pose::point.
constexpr int first_point(int limb) { return kTorsoPoints + kLimbPoints * limb; }

/// The engine's forward kinematics and analytic Jacobians. Point p's Jacobian columns: root
/// translation I, root rotation e_k x (p - x_root), joint j: axis_j x (p - origin_j) for the
/// points after joint j.
inline void forward_kinematics(const Rig& rig, Pose& pose) {
  const V3 x{rig.root_position[0], rig.root_position[1], rig.root_position[2]};
  const M3 R = quaternion_matrix(rig.root_orientation);
  const V3 torso_local[kTorsoPoints] = {{0, 0, 0}, {0, 0, 0.45f}, {0, 0, 0.82f}};
  auto put = [&pose](int k, V3 p) {
    pose.point[k][0] = p.x;
    pose.point[k][1] = p.y;
    pose.point[k][2] = p.z;
  };
  // Jacobian entry (row r of point k, column col) of a 3N x cols column-major block.
  auto root_columns = [](float* J, int rows, int k, V3 r) {
    for (int i = 0; i < 3; ++i) J[(3 * k + i) + rows * i] = 1.f;  // translation: identity
    const V3 e[3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    for (int c = 0; c < 3; ++c) {
      const V3 d = cross(e[c], r);
      J[(3 * k + 0) + rows * (3 + c)] = d.x;
      J[(3 * k + 1) + rows * (3 + c)] = d.y;
      J[(3 * k + 2) + rows * (3 + c)] = d.z;
    }
  };
  std::fill(std::begin(pose.torso_jacobian), std::end(pose.torso_jacobian), 0.f);
  for (int k = 0; k < kTorsoPoints; ++k) {
    const V3 p = add(x, mul(R, torso_local[k]));
    put(k, p);
    root_columns(pose.torso_jacobian, 3 * kTorsoPoints, k, sub(p, x));
  }
  for (int limb = 0; limb < kLimbs; ++limb) {
    const LimbModel& L = limb_model(limb);
    float* J = pose.limb_jacobian[limb];
    std::fill(J, J + 3 * kLimbPoints * kLimbColumns, 0.f);
    V3 p[kLimbPoints];
    V3 axis_world[3];
    M3 frame = R;  // the frame of the current joint
    p[0] = add(x, mul(R, V3{L.base[0], L.base[1], L.base[2]}));
    for (int j = 0; j < 3; ++j) {
      const V3 a{L.axis[j][0], L.axis[j][1], L.axis[j][2]};
      axis_world[j] = mul(frame, a);
      frame = mul(frame, axis_angle(a, rig.angle[3 * limb + j]));
    }
    // Points: bones in the frame after all joints that precede them.
    frame = R;
    int next_joint = 0;
    for (int k = 0; k + 1 < kLimbPoints; ++k) {
      while (next_joint < 3 && L.origin[next_joint] == k) {
        const V3 a{L.axis[next_joint][0], L.axis[next_joint][1], L.axis[next_joint][2]};
        frame = mul(frame, axis_angle(a, rig.angle[3 * limb + next_joint]));
        ++next_joint;
      }
      p[k + 1] = add(p[k], mul(frame, V3{L.bone[k][0], L.bone[k][1], L.bone[k][2]}));
    }
    const int rows = 3 * kLimbPoints;
    for (int k = 0; k < kLimbPoints; ++k) {
      put(first_point(limb) + k, p[k]);
      root_columns(J, rows, k, sub(p[k], x));
      for (int j = 0; j < 3; ++j) {
        if (k <= L.origin[j]) continue;  // the joint's own point and those before it do not move
        const V3 d = cross(axis_world[j], sub(p[k], p[L.origin[j]]));
        J[(3 * k + 0) + rows * (6 + j)] = d.x;
        J[(3 * k + 1) + rows * (6 + j)] = d.y;
        J[(3 * k + 2) + rows * (6 + j)] = d.z;
      }
    }
  }
}

/// The engine's retraction: the rig moved by a tangent step dq (kDofs floats or doubles).
template <class T>
Rig retract(const Rig& rig, const T* dq) {
  Rig r = rig;
  for (int i = 0; i < 3; ++i) r.root_position[i] += static_cast<float>(dq[i]);
  // quaternion <- exp(omega) * quaternion, omega = dq[3..5] in the world frame
  const double wx = static_cast<double>(dq[3]), wy = static_cast<double>(dq[4]),
               wz = static_cast<double>(dq[5]);
  const double angle = std::sqrt(wx * wx + wy * wy + wz * wz);
  const double s = angle > 1e-12 ? std::sin(angle / 2) / angle : 0.5;
  const double e[4] = {std::cos(angle / 2), s * wx, s * wy, s * wz};
  const float* q = rig.root_orientation;
  double p[4] = {e[0] * q[0] - e[1] * q[1] - e[2] * q[2] - e[3] * q[3],
                 e[0] * q[1] + e[1] * q[0] + e[2] * q[3] - e[3] * q[2],
                 e[0] * q[2] - e[1] * q[3] + e[2] * q[0] + e[3] * q[1],
                 e[0] * q[3] + e[1] * q[2] - e[2] * q[1] + e[3] * q[0]};
  const double n = std::sqrt(p[0] * p[0] + p[1] * p[1] + p[2] * p[2] + p[3] * p[3]);
  for (int i = 0; i < 4; ++i) r.root_orientation[i] = static_cast<float>(p[i] / n);
  for (int j = 0; j < kJoints; ++j) r.angle[j] += static_cast<float>(dq[6 + j]);
  return r;
}

}  // namespace engine

// ---- the integration: the engine's buffers seen through Eigen::Map, handed to the step -------
namespace {

namespace ex = topocoords_examples;
using VecX = Eigen::VectorXd;
using Coords = topocoords::TopologyCoordinates<double>;
using PointsMap = Eigen::Map<const Eigen::Matrix<float, 3, Eigen::Dynamic>>;
using JacobianMap = Eigen::Map<const Eigen::MatrixXf>;

constexpr double kWritheGoal = 0.25;  // the arms' writhe at the end of the ramp
constexpr int kRampFrames = 60;       // frames over which the writhe target moves
constexpr double kPelvisDrop = 0.15;  // metres
constexpr double kFloor = 0.0;
/// The step's chains (and the recorded motion's): 0 left arm, 1 right arm, 2 torso, 3 left leg,
/// 4 right leg.
constexpr int kLeftArm = 0, kRightArm = 1, kTorso = 2, kLeftLeg = 3, kRightLeg = 4;
const std::vector<double> kRadii = {0.04, 0.04, 0.11, 0.06, 0.06};
const std::vector<std::pair<std::size_t, std::size_t>> kGuarded = {{0, 1}, {0, 2}, {1, 2}, {3, 4}};
const std::vector<std::string> kNames = {"left arm", "right arm", "torso", "left leg", "right leg"};

/// Chain c's first point in engine::Pose::point and its point count.
std::pair<int, int> chain_span(int c) {
  if (c == kTorso) return {0, engine::kTorsoPoints};
  const int limb = c < kTorso ? c : c - 1;
  return {engine::first_point(limb), engine::kLimbPoints};
}
PointsMap chain_points(const engine::Pose& pose, int c) {
  const auto s = chain_span(c);
  return PointsMap(&pose.point[s.first][0], 3, s.second);
}
JacobianMap chain_jacobian(const engine::Pose& pose, int c) {
  if (c == kTorso) return JacobianMap(pose.torso_jacobian, 3 * engine::kTorsoPoints, 6);
  const int limb = c < kTorso ? c : c - 1;
  return JacobianMap(pose.limb_jacobian[limb], 3 * engine::kLimbPoints, engine::kLimbColumns);
}
/// The step's coordinates of chain c's Jacobian columns: the root's six, then the limb's joints.
std::vector<int> chain_columns(int c) {
  std::vector<int> cols = {0, 1, 2, 3, 4, 5};
  if (c == kTorso) return cols;
  const int limb = c < kTorso ? c : c - 1;
  for (int j = 0; j < 3; ++j) cols.push_back(6 + 3 * limb + j);
  return cols;
}
/// The step's q: a chart at the current frame (root entries 0, then the joint angles).
VecX step_coordinates(const engine::Rig& rig) {
  VecX q = VecX::Zero(engine::kDofs);
  for (int j = 0; j < engine::kJoints; ++j) q(6 + j) = rig.angle[j];
  return q;
}
/// The rig at the step's chart coordinates q_trial (root entries: a tangent step from `rig`).
engine::Rig rig_at(const engine::Rig& rig, const VecX& q_trial) {
  VecX dq = q_trial - step_coordinates(rig);
  return engine::retract(rig, dq.data());
}

/// Everything set once: chains, radii, the tracked pair, guards, rows, limits, metric.
struct Tasks {
  int arms = -1, pelvis = -1, feet_above = -1, feet_planted = -1;
};

template <class Step>
Tasks configure(Step& step) {
  for (int c = 0; c < 5; ++c) {
    const auto s = chain_span(c);
    step.add_chain(s.second, chain_columns(c));
    step.set_chain_radius(c, kRadii[static_cast<std::size_t>(c)]);
  }
  Tasks t;
  t.arms = step.add_pair_tracking(kLeftArm, kRightArm, 20.0);  // guarded: a task names the pair
  step.set_distance_guard(kLeftArm, kTorso, true);
  step.set_distance_guard(kRightArm, kTorso, true);
  step.set_distance_guard(kLeftLeg, kRightLeg, true);
  t.pelvis = step.add_kinematic_rows(1, topocoords::KinematicMode::Soft, 200.0);
  t.feet_above = step.add_inequality_rows(4, topocoords::KinematicMode::Hard);
  t.feet_planted = step.add_kinematic_rows(4, topocoords::KinematicMode::Soft, 50.0);
  VecX lo(engine::kDofs), hi(engine::kDofs), W(engine::kDofs), slo(engine::kDofs), shi(engine::kDofs);
  for (int i = 0; i < engine::kDofs; ++i) {
    const bool root = i < 6;
    const engine::LimbModel& L = engine::limb_model(root ? 0 : (i - 6) / 3);
    lo(i) = root ? -std::numeric_limits<double>::infinity() : L.lower[(i - 6) % 3];
    hi(i) = root ? std::numeric_limits<double>::infinity() : L.upper[(i - 6) % 3];
    W(i) = i < 3 ? 20.0 : (root ? 10.0 : 1.0);      // the engine's metric: metres, radians
    shi(i) = i < 3 ? 0.01 : (root ? 0.02 : 0.05);    // per-frame limits: 1 cm, 0.02 rad, 0.05 rad
    slo(i) = -shi(i);
  }
  step.set_joint_limits(lo, hi);
  step.set_metric(W);
  step.set_step_limits(slo, shi);
  return t;
}

/// Row `axis` of point k of chain c's Jacobian, spread onto all kDofs coordinates.
Eigen::RowVectorXd full_row(const engine::Pose& pose, int c, int k, int axis) {
  Eigen::RowVectorXd row = Eigen::RowVectorXd::Zero(engine::kDofs);
  const JacobianMap J = chain_jacobian(pose, c);
  const std::vector<int> cols = chain_columns(c);
  for (std::size_t j = 0; j < cols.size(); ++j)
    row(cols[j]) = static_cast<double>(J(3 * k + axis, static_cast<Eigen::Index>(j)));
  return row;
}

/// This frame's inputs: chains from the engine's buffers, the arms' target, the rows.
template <class Step>
void load_frame(Step& step, const Tasks& t, const engine::Pose& pose, double writhe_target,
                double pelvis_target, const Eigen::Matrix<double, 2, 4>& feet_xy) {
  for (int c = 0; c < 5; ++c) step.set_chain(c, chain_points(pose, c), chain_jacobian(pose, c));
  const Coords now = topocoords::topology_coordinates(
      topocoords::writhe_matrix(chain_points(pose, kLeftArm).cast<double>(),
                                chain_points(pose, kRightArm).cast<double>()));
  step.set_target(t.arms, Coords{writhe_target, now.density, now.center});
  const double pelvis_z = static_cast<double>(pose.point[0][2]);
  Eigen::RowVectorXd K = Eigen::RowVectorXd::Zero(engine::kDofs);
  K(2) = 1.0;
  step.set_kinematic_rows(t.pelvis, K, Eigen::VectorXd::Constant(1, std::clamp(pelvis_target - pelvis_z, -0.01, 0.01)));
  // The feet: ankle (point 2) and toe (point 3) of both legs above the floor, and kept in place.
  Eigen::MatrixXd A(4, engine::kDofs), P(4, engine::kDofs);
  Eigen::VectorXd lower(4), upper(4), r(4);
  int row = 0;
  for (int c : {kLeftLeg, kRightLeg}) {
    for (int k : {2, 3}) {
      const auto s = chain_span(c);
      A.row(row) = full_row(pose, c, k, 2);
      lower(row) = kFloor - static_cast<double>(pose.point[s.first + k][2]);
      upper(row) = std::numeric_limits<double>::infinity();
      ++row;
    }
  }
  for (int f = 0; f < 2; ++f) {  // the ankles' horizontal position
    const int c = f == 0 ? kLeftLeg : kRightLeg;
    const auto s = chain_span(c);
    for (int axis = 0; axis < 2; ++axis) {
      P.row(2 * f + axis) = full_row(pose, c, 2, axis);
      r(2 * f + axis) = feet_xy(axis, 2 * f) - static_cast<double>(pose.point[s.first + 2][axis]);
    }
  }
  step.set_inequality_rows(t.feet_above, A, lower, upper);
  step.set_kinematic_rows(t.feet_planted, P, r);
}

/// The recorded frame: every chain's points in double.
ex::Motion::Frame frame_of(const engine::Pose& pose) {
  ex::Motion::Frame f;
  for (int c = 0; c < 5; ++c) f.push_back(chain_points(pose, c).cast<double>());
  return f;
}

double lowest_foot(const engine::Pose& pose) {
  double z = std::numeric_limits<double>::infinity();
  for (int c : {kLeftLeg, kRightLeg})
    for (int k : {2, 3}) z = std::min(z, static_cast<double>(pose.point[chain_span(c).first + k][2]));
  return z;
}

}  // namespace

int main(int argc, char** argv) {
  long steps = 100;
  const ex::Options opt = ex::parse_options(
      argc, argv, "[--steps N] [--frames PATH] [--svg PATH] [--quiet]", {{"--steps", &steps}});
  if (opt.help) return 0;
  if (!opt.ok) return 2;
  if (steps < 1) steps = 1;

  // The engine's rest pose: arms forward and a little down, elbows slightly bent inwards.
  engine::Rig rig;
  for (int side = 0; side < 2; ++side) {
    rig.angle[3 * side + 0] = 0.f;          // arms: yaw
    rig.angle[3 * side + 1] = 0.35f;        // pitch down
    rig.angle[3 * side + 2] = 0.3f;         // elbow bent inwards
    rig.angle[6 + 3 * side + 0] = -0.25f;   // legs: hip pitch (thigh forward)
    rig.angle[6 + 3 * side + 1] = 0.5f;     // knee bent (off its straight-leg singularity)
    rig.angle[6 + 3 * side + 2] = -0.25f;   // ankle: the foot flat
  }
  // The pelvis at the height that puts the ankles on the floor.
  rig.root_position[2] = static_cast<float>(0.9 * std::cos(0.25));
  engine::Pose pose;
  engine::forward_kinematics(rig, pose);
  const double pelvis_start = static_cast<double>(pose.point[0][2]);
  Eigen::Matrix<double, 2, 4> feet_xy;  // the ankles' start (x, y), columns 0 and 2 used
  feet_xy.setZero();
  for (int f = 0; f < 2; ++f)
    for (int axis = 0; axis < 2; ++axis)
      feet_xy(axis, 2 * f) = static_cast<double>(pose.point[chain_span(f == 0 ? kLeftLeg : kRightLeg).first + 2][axis]);
  const double w_start = topocoords::writhe(chain_points(pose, kLeftArm).cast<double>(),
                                            chain_points(pose, kRightArm).cast<double>());

  topocoords::TopologyStep<double> step(engine::kDofs);
  const Tasks tasks = configure(step);
#ifdef TOPOCOORDS_EXAMPLE_HAVE_IPOPT
  topocoords::TopologyStep<double, topocoords::IpoptQpSolver<double>> ipopt_step(engine::kDofs);
  configure(ipopt_step);
  double ipopt_max_diff = 0;
  int ipopt_failed = 0;
#endif

  ex::Motion motion;
  motion.add_frame(frame_of(pose));
  std::vector<double> step_us;
  double min_foot = lowest_foot(pose), quaternion_error = 0;
  int not_solved = 0;
  struct Row {
    long frame;
    Coords c;
    double pelvis, foot, gap;
    long active_rows;
    const char* status;
  };
  std::vector<Row> table;
  for (long f = 1; f <= steps; ++f) {
    const double t = std::min(1.0, static_cast<double>(f) / kRampFrames);
    const double w_target = w_start + t * (kWritheGoal - w_start);
    const double pelvis_target = pelvis_start - t * kPelvisDrop;
    load_frame(step, tasks, pose, w_target, pelvis_target, feet_xy);
    const VecX q = step_coordinates(rig);
    // Certification on the engine's own kinematics: the points at a trial q of the step's chart.
    auto points_at = [&rig](const VecX& q_trial, std::vector<Eigen::Matrix3Xd>& points) {
      engine::Pose trial;
      engine::forward_kinematics(rig_at(rig, q_trial), trial);
      for (int c = 0; c < 5; ++c) points[static_cast<std::size_t>(c)] = chain_points(trial, c).cast<double>();
    };
    const auto t0 = std::chrono::steady_clock::now();
    const VecX dq = step.solve(q, points_at);
    step_us.push_back(std::chrono::duration<double, std::micro>(std::chrono::steady_clock::now() - t0).count());
    const auto& rep = step.report();
    if (rep.status != topocoords::StepStatus::Solved) ++not_solved;
#ifdef TOPOCOORDS_EXAMPLE_HAVE_IPOPT
    load_frame(ipopt_step, tasks, pose, w_target, pelvis_target, feet_xy);
    const VecX dq_ipopt = ipopt_step.solve(q, points_at);
    if (ipopt_step.report().status != rep.status) ++ipopt_failed;
    ipopt_max_diff = std::max(ipopt_max_diff, (dq_ipopt - dq).cwiseAbs().maxCoeff());
#endif
    rig = engine::retract(rig, dq.data());  // the engine applies the step its own way
    engine::forward_kinematics(rig, pose);
    motion.add_frame(frame_of(pose));
    min_foot = std::min(min_foot, lowest_foot(pose));
    const float* qr = rig.root_orientation;
    quaternion_error = std::max(
        quaternion_error, std::abs(std::sqrt(static_cast<double>(qr[0] * qr[0] + qr[1] * qr[1] + qr[2] * qr[2] + qr[3] * qr[3])) - 1.0));
    if (f % 10 == 0 || f == 1 || f == steps)
      table.push_back({f,
                       topocoords::topology_coordinates(topocoords::writhe_matrix(
                           chain_points(pose, kLeftArm).cast<double>(), chain_points(pose, kRightArm).cast<double>())),
                       static_cast<double>(pose.point[0][2]), lowest_foot(pose), static_cast<double>(rep.min_gap),
                       static_cast<long>(rep.active_inequality), topocoords::to_string(rep.status)});
  }

  const int contacts = motion.count_contacts(kGuarded, kRadii);
  const double min_clearance = motion.min_swept_clearance(kGuarded, kRadii);
  const double w_end = topocoords::writhe(chain_points(pose, kLeftArm).cast<double>(),
                                          chain_points(pose, kRightArm).cast<double>());
  const double writhe_error = std::abs(w_end - kWritheGoal);
  const double pelvis_drop = pelvis_start - static_cast<double>(pose.point[0][2]);
  std::vector<double> sorted = step_us;
  std::sort(sorted.begin(), sorted.end());
  const double step_median = sorted[sorted.size() / 2];

  if (!opt.quiet) {
    std::printf("engine_integration: an engine's own rig (float arrays, quaternion root, 12 joints, "
                "18 tangent coordinates), its own FK and Jacobians, no topocoords/kinematics\n");
    std::printf("arms' writhe %+.4f -> target %+.2f over %d frames; pelvis %.3f m -> %.3f m; feet "
                "kept above z = %.2f (4 hard inequality rows)\n\n",
                w_start, kWritheGoal, kRampFrames, pelvis_start, pelvis_start - kPelvisDrop, kFloor);
    std::printf("frame  w(arms)  d(arms)  c(arms)           pelvis z  lowest foot  min gap  "
                "active ineq  status\n");
    for (const Row& r : table)
      std::printf("%5ld  %+.4f  %+.4f  (%+.3f, %+.3f)  %.4f    %+.5f     %.4f   %ld            %s\n",
                  r.frame, r.c.writhe, r.c.density, r.c.center(0), r.c.center(1), r.pelvis, r.foot,
                  r.gap, r.active_rows, r.status);
    std::printf("\nswept contacts %d over %zu guarded pairs, min clearance %.4f m; steps not Solved "
                "%d; step median %.1f us (certified on the engine's FK)\n",
                contacts, kGuarded.size(), min_clearance, not_solved, step_median);
#ifdef TOPOCOORDS_EXAMPLE_HAVE_IPOPT
    std::printf("IpoptQpSolver on every frame's same problem: max |dq_ipopt - dq|_inf %.2e, status "
                "differs in %d frames\n",
                ipopt_max_diff, ipopt_failed);
#else
    std::printf("(built without the Ipopt adapter: no comparison)\n");
#endif
  }
  if (!opt.frames_path.empty()) {
    ex::SidecarInfo s = ex::sidecar_for(motion, "engine_integration: an engine's own rig", kNames,
                                        {{0, 1}}, {false, false, false, false, false});
    s.radii = kRadii;
    if (!ex::write_motion(opt.frames_path, motion, s)) return 1;
    if (!opt.quiet) std::printf("wrote %s (and its .json)\n", opt.frames_path.c_str());
  }
  if (!opt.svg_path.empty()) {
    ex::SvgOptions so;
    so.title = "engine_integration: an engine's own rig driven by TopologyStep";
    char sub[200];
    std::snprintf(sub, sizeof sub,
                  "Arms' writhe %+.2f -> %+.2f while the pelvis drops %.2f m; feet held above the "
                  "floor by inequality rows; %d contacts.",
                  w_start, w_end, pelvis_drop, contacts);
    so.subtitle = sub;
    const std::size_t n = motion.frames();
    so.row_frames = {{0, n / 5, 2 * n / 5, 3 * n / 5, 4 * n / 5, n - 1}};
    so.row_titles = {"frames of the motion (seen from the front left, 40 degrees above)"};
    so.chain_names = kNames;
    so.snapshots = 6;
    so.view = ex::view_from(40, 60);  // from the front left, 40 degrees above
    if (!ex::svg_motions({&motion}, so).write(opt.svg_path)) {
      std::fprintf(stderr, "cannot write %s\n", opt.svg_path.c_str());
      return 1;
    }
    if (!opt.quiet) std::printf("wrote %s\n", opt.svg_path.c_str());
  }

  const bool ok = contacts == 0 && min_foot >= kFloor - 1e-4 && not_solved == 0 &&
                  (steps < kRampFrames + 20 || writhe_error <= 0.05);
  std::printf("RESULT engine_integration frames=%zu writhe=%.4f writhe_error=%.4f pelvis_drop=%.4f "
              "min_foot_height=%.5f contacts=%d quaternion_error=%.1e step_us_median=%.1f "
              "ipopt_max_dq_difference=",
              motion.frames(), w_end, writhe_error, pelvis_drop, min_foot, contacts, quaternion_error,
              step_median);
#ifdef TOPOCOORDS_EXAMPLE_HAVE_IPOPT
  std::printf("%.1e\n", ipopt_max_diff);
#else
  std::printf("n/a\n");
#endif
  return ok ? 0 : 1;
}
