// topocoords/kinematics/models.hpp — ready-made kinematic trees for examples, tests and
// benchmarks: a serial body of n joints, a 42-DOF humanoid, an octopus (8 legs x 12 gimbals).
// Each has an add_* form that appends it below a link of an existing tree (several bodies in one
// tree, one q) and a make_* form that returns a tree holding it alone.
//
// All in metres and radians, z up, x forward, y to the left; q = 0 is the pose described.
// Docs: docs/kinematics.md ("Ready-made models").
#pragma once

#include <cmath>
#include <initializer_list>
#include <string>

#include <Eigen/Core>

#include "topocoords/kinematics/tree.hpp"

namespace topocoords {

/// Default joint axes for a serial body whose segments run along the link's x axis:
///   Revolute  z            (bends in the xy-plane)
///   Universal z, y         (bends sideways, then up/down)
///   Gimbal    z, x, y      (swing, twist about the segment, swing: the twist sits in the middle,
///                           so gimbal lock is at a twist of +-pi/2, not at a bend)
///   others    identity (unused).
template <typename Scalar>
Eigen::Matrix<Scalar, 3, 3> serial_axes_along_x(JointType type) {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  Eigen::Matrix<Scalar, 3, 3> axes = Eigen::Matrix<Scalar, 3, 3>::Identity();
  if (type == JointType::Revolute) {
    axes.col(0) = Vector3::UnitZ();
  } else if (type == JointType::Universal) {
    axes.col(0) = Vector3::UnitZ();
    axes.col(1) = Vector3::UnitY();
  } else if (type == JointType::Gimbal) {
    axes.col(0) = Vector3::UnitZ();
    axes.col(1) = Vector3::UnitX();
    axes.col(2) = Vector3::UnitY();
  }
  return axes;
}

/// Appends a serial body (one branch) of `segments` joints of `type` below `parent`: joint 0 at
/// `base` (parent frame), joint k at (segment_length, 0, 0) from joint k-1, then a Fixed tip at
/// (segment_length, 0, 0) from the last joint. Axes from serial_axes_along_x. Links are named
/// prefix + "0" .. prefix + "<segments-1>" and prefix + "tip". Returns the tip link; the body's
/// chain is point_path(tree, <first>, <tip>): segments + 1 points, one per joint plus the tip.
template <typename Scalar>
int add_serial_body(KinematicTree<Scalar>& tree, int parent,
                    const Eigen::Matrix<Scalar, 3, 1>& base, int segments, JointType type,
                    const Scalar& segment_length, const std::string& prefix = "link") {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  const Eigen::Matrix<Scalar, 3, 3> axes = serial_axes_along_x<Scalar>(type);
  int link = parent;
  for (int k = 0; k < segments; ++k) {
    const Vector3 offset = k == 0 ? base : Vector3(segment_length, Scalar(0), Scalar(0));
    link = tree.add_joint(link, type, offset, axes, prefix + std::to_string(k));
  }
  const Vector3 tip_offset = segments == 0 ? base : Vector3(segment_length, Scalar(0), Scalar(0));
  return tree.add_fixed(link, tip_offset, prefix + "tip");
}

/// A tree holding one serial body from the root frame's origin along +x (links 0 .. segments,
/// the last one the tip): add_serial_body on an empty tree.
template <typename Scalar = double>
KinematicTree<Scalar> make_serial_body(int segments, JointType type,
                                       const Scalar& segment_length = Scalar(0.1)) {
  KinematicTree<Scalar> tree;
  add_serial_body<Scalar>(tree, kRootLink, Eigen::Matrix<Scalar, 3, 1>::Zero(), segments, type,
                          segment_length);
  return tree;
}

/// Appends a humanoid of 42 joint coordinates (plus joint_dof(root) for the pelvis) below
/// `parent`, with the pelvis at `position` and turned by `rotation` (parent frame). Returns the
/// pelvis link. Zero pose: standing in a T-pose facing +x, pelvis 0.95 m above its frame, z up.
///
///   link (prefix + name)    joint      axes (joint frame)   coordinates
///   pelvis                  root       -                    joint_dof(root) (Fixed: 0, Free: 6)
///   spine, chest, neck, head gimbal    y, x, z              3 each (flex, side bend, twist)
///   head_top                fixed                           0
///   l_/r_clavicle           universal  x, z                 2 each (elevate, retract)
///   l_/r_shoulder           gimbal     x, y, z              3 each (raise, twist, swing back)
///   l_/r_elbow              revolute   -z (left) / z        1 each (flexion >= 0)
///   l_/r_wrist              universal  x, z                 2 each
///   l_/r_hand_tip           fixed                           0
///   l_/r_hip                gimbal     y, z, x              3 each (flex, twist, abduct)
///   l_/r_knee               revolute   y                    1 each (flexion >= 0)
///   l_/r_ankle              universal  y, x                 2 each
///   l_/r_toe                revolute   y                    1 each
///   l_/r_toe_tip, l_/r_heel fixed                           0
///
/// 28 links; 12 + 2 x 8 + 2 x 7 = 42 coordinates after the root's, depth-first in the order of
/// the table (left before right, arms before legs). The right side mirrors the left (axes
/// reflected through the xz-plane: x -> -x, z -> -z for axial vectors), so equal q on both sides
/// gives mirror poses. Shoulders and hips put the twist about the bone in the middle, so their
/// gimbal lock (twist = +-pi/2) lies outside the limits set here; the spine's lock is at a side
/// bend of +-pi/2, also outside. Limits are rough human ranges (radians), masses (75 kg in all)
/// and link centres rough anthropometry: enough for examples, not biomechanics.
template <typename Scalar>
int add_humanoid(KinematicTree<Scalar>& tree, int parent,
                 const Eigen::Matrix<Scalar, 3, 3>& rotation,
                 const Eigen::Matrix<Scalar, 3, 1>& position, JointType root = JointType::Fixed,
                 const std::string& prefix = std::string()) {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  const auto v = [](double x, double y, double z) {
    return Vector3(static_cast<Scalar>(x), static_cast<Scalar>(y), static_cast<Scalar>(z));
  };
  const auto axes3 = [](const Vector3& a0, const Vector3& a1, const Vector3& a2) {
    Matrix3 m;
    m.col(0) = a0;
    m.col(1) = a1;
    m.col(2) = a2;
    return m;
  };
  const Vector3 ex = Vector3::UnitX(), ey = Vector3::UnitY(), ez = Vector3::UnitZ();
  const auto limits = [&tree](int link, std::initializer_list<double> lo,
                              std::initializer_list<double> hi) {
    Eigen::Matrix<Scalar, Eigen::Dynamic, 1> l(static_cast<Eigen::Index>(lo.size()));
    Eigen::Matrix<Scalar, Eigen::Dynamic, 1> u(static_cast<Eigen::Index>(hi.size()));
    Eigen::Index i = 0;
    for (double x : lo) l(i++) = static_cast<Scalar>(x);
    i = 0;
    for (double x : hi) u(i++) = static_cast<Scalar>(x);
    tree.set_limits(link, l, u);
  };
  const auto mass = [&tree](int link, double m, const Vector3& com) {
    tree.set_mass(link, static_cast<Scalar>(m), com);
  };

  const int pelvis =
      tree.add_joint(parent, root, position, Matrix3::Identity(), prefix + "pelvis", rotation);
  mass(pelvis, 10.0, v(0, 0, 0.03));
  const Matrix3 trunk = axes3(ey, ex, ez);
  const int spine = tree.add_gimbal(pelvis, v(0, 0, 0.10), trunk, prefix + "spine");
  limits(spine, {-0.5, -0.4, -0.6}, {1.0, 0.4, 0.6});
  mass(spine, 8.0, v(0, 0, 0.11));
  const int chest = tree.add_gimbal(spine, v(0, 0, 0.22), trunk, prefix + "chest");
  limits(chest, {-0.3, -0.3, -0.4}, {0.5, 0.3, 0.4});
  mass(chest, 15.0, v(0, 0, 0.13));
  const int neck = tree.add_gimbal(chest, v(0, 0, 0.25), trunk, prefix + "neck");
  limits(neck, {-0.6, -0.5, -1.2}, {0.8, 0.5, 1.2});
  mass(neck, 1.0, v(0, 0, 0.05));
  const int head = tree.add_gimbal(neck, v(0, 0, 0.10), trunk, prefix + "head");
  limits(head, {-0.4, -0.3, -0.5}, {0.5, 0.3, 0.5});
  mass(head, 5.0, v(0.02, 0, 0.10));
  tree.add_fixed(head, v(0, 0, 0.20), prefix + "head_top");

  for (int side = 0; side < 2; ++side) {
    const double s = side == 0 ? 1.0 : -1.0;  // +y is left
    const Scalar m = static_cast<Scalar>(s);
    const std::string p = prefix + (side == 0 ? "l_" : "r_");
    const int clavicle = tree.add_universal(chest, v(0, s * 0.03, 0.20), Vector3(m * ex),
                                            Vector3(m * ez), p + "clavicle");
    limits(clavicle, {-0.2, -0.4}, {0.5, 0.3});
    mass(clavicle, 1.5, v(0, s * 0.08, 0));
    const int shoulder =
        tree.add_gimbal(clavicle, v(0, s * 0.16, 0), axes3(m * ex, ey, m * ez), p + "shoulder");
    limits(shoulder, {-1.7, -1.4, -2.0}, {1.6, 1.4, 0.8});
    mass(shoulder, 2.0, v(0, s * 0.14, 0));
    const int elbow = tree.add_revolute(shoulder, v(0, s * 0.28, 0), Vector3(-m * ez), p + "elbow");
    limits(elbow, {0.0}, {2.6});
    mass(elbow, 1.3, v(0, s * 0.12, 0));
    const int wrist =
        tree.add_universal(elbow, v(0, s * 0.25, 0), Vector3(m * ex), Vector3(m * ez), p + "wrist");
    limits(wrist, {-1.2, -0.5}, {1.2, 0.5});
    mass(wrist, 0.5, v(0, s * 0.08, 0));
    tree.add_fixed(wrist, v(0, s * 0.18, 0), p + "hand_tip");
  }
  for (int side = 0; side < 2; ++side) {
    const double s = side == 0 ? 1.0 : -1.0;
    const Scalar m = static_cast<Scalar>(s);
    const std::string p = prefix + (side == 0 ? "l_" : "r_");
    const int hip =
        tree.add_gimbal(pelvis, v(0, s * 0.09, -0.05), axes3(ey, m * ez, m * ex), p + "hip");
    limits(hip, {-2.0, -0.7, -0.5}, {0.5, 0.7, 0.8});
    mass(hip, 8.0, v(0, 0, -0.19));
    const int knee = tree.add_revolute(hip, v(0, 0, -0.42), ey, p + "knee");
    limits(knee, {0.0}, {2.5});
    mass(knee, 3.5, v(0, 0, -0.18));
    const int ankle = tree.add_universal(knee, v(0, 0, -0.41), ey, Vector3(m * ex), p + "ankle");
    limits(ankle, {-0.8, -0.4}, {0.6, 0.4});
    mass(ankle, 1.0, v(0.05, 0, -0.05));
    const int toe = tree.add_revolute(ankle, v(0.13, 0, -0.07), ey, p + "toe");
    limits(toe, {-0.6}, {0.9});
    mass(toe, 0.2, v(0.02, 0, 0));
    tree.add_fixed(toe, v(0.05, 0, 0), p + "toe_tip");
    tree.add_fixed(ankle, v(-0.05, 0, -0.07), p + "heel");
  }
  return pelvis;
}

/// A tree holding one humanoid (add_humanoid) standing on the world origin: 42 coordinates with
/// a Fixed root, 48 with a Free one (the pelvis's 6 first).
template <typename Scalar = double>
KinematicTree<Scalar> make_humanoid(JointType root = JointType::Fixed) {
  KinematicTree<Scalar> tree;
  add_humanoid<Scalar>(tree, kRootLink, Eigen::Matrix<Scalar, 3, 3>::Identity(),
                       Eigen::Matrix<Scalar, 3, 1>(Scalar(0), Scalar(0), Scalar(0.95)), root);
  return tree;
}

/// Appends an octopus below `parent`: a mantle link (joint `root`) at `position`, and `legs`
/// legs of `segments` joints of `type` each, spread evenly around the mantle's z axis (leg i
/// leaves at angle 2 pi i / legs, 0.1 m from the centre) and tapering (segment k is
/// 0.12 * 0.92^k m long), each ending in a Fixed tip. Leg i's links are prefix + "leg<i>_<k>" and
/// prefix + "leg<i>_tip"; point_path(tree, <leg i, 0>, <leg i tip>) gives segments + 1 points.
/// 8 legs x 12 gimbal segments = 288 coordinates. Returns the mantle link.
template <typename Scalar>
int add_octopus(KinematicTree<Scalar>& tree, int parent,
                const Eigen::Matrix<Scalar, 3, 1>& position, int legs = 8, int segments = 12,
                JointType type = JointType::Gimbal, JointType root = JointType::Fixed,
                const std::string& prefix = std::string()) {
  using Vector3 = Eigen::Matrix<Scalar, 3, 1>;
  using Matrix3 = Eigen::Matrix<Scalar, 3, 3>;
  const int mantle = tree.add_joint(parent, root, position, Matrix3::Identity(), prefix + "mantle");
  tree.set_mass(mantle, Scalar(2));
  const Matrix3 axes = serial_axes_along_x<Scalar>(type);
  const double pi = 3.14159265358979323846;
  for (int i = 0; i < legs; ++i) {
    const double angle = 2.0 * pi * double(i) / double(legs);
    const Scalar c = static_cast<Scalar>(std::cos(angle));
    const Scalar s = static_cast<Scalar>(std::sin(angle));
    Matrix3 turn;
    turn << c, -s, Scalar(0), s, c, Scalar(0), Scalar(0), Scalar(0), Scalar(1);
    const std::string name = prefix + "leg" + std::to_string(i) + "_";
    int link = mantle;
    double length = 0.12;
    for (int k = 0; k < segments; ++k) {
      const Vector3 offset = k == 0 ? Vector3(Scalar(0.1) * c, Scalar(0.1) * s, Scalar(0))
                                    : Vector3(static_cast<Scalar>(length), Scalar(0), Scalar(0));
      if (k > 0) length *= 0.92;
      link = tree.add_joint(link, type, offset, axes, name + std::to_string(k),
                            k == 0 ? turn : Matrix3::Identity());
      tree.set_mass(link, static_cast<Scalar>(0.1 * length / 0.12),
                    Vector3(static_cast<Scalar>(0.5 * length), Scalar(0), Scalar(0)));
    }
    tree.add_fixed(link, Vector3(static_cast<Scalar>(length), Scalar(0), Scalar(0)), name + "tip");
  }
  return mantle;
}

/// A tree holding one octopus (add_octopus) with its mantle at the root frame's origin.
template <typename Scalar = double>
KinematicTree<Scalar> make_octopus(int legs = 8, int segments = 12,
                                   JointType type = JointType::Gimbal) {
  KinematicTree<Scalar> tree;
  add_octopus<Scalar>(tree, kRootLink, Eigen::Matrix<Scalar, 3, 1>::Zero(), legs, segments, type);
  return tree;
}

}  // namespace topocoords
