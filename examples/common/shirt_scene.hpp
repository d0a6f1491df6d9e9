// examples/common/shirt_scene.hpp — the scene of examples/shirt.cpp (Fig. 2d and Fig. 14 right
// of Ho & Komura 2009: a character putting on a shirt), shared with bench/bench_step.cpp
// (BM_Step_shirt). Never part of the library.
//
//   topocoords_examples::shirt::Scene s;   // the body at its rest pose, the shirt at frame 0
//   while (!s.done() && s.frame < kMaxFrames) s.advance();   // one step of eq. (9) a frame
//   s.points()                             // this frame's chains: 3 limbs, then the 6 rings
//
// The body: the library's humanoid (make_humanoid, 42 coordinates, pelvis fixed); legs, spine
// and chest frozen by step limits; clavicles, shoulders, elbows, wrists (0.03 rad a step), neck
// and head (0.01 rad a step) move, within the model's joint limits.
// Paths: left arm, right arm (shoulder -> elbow -> wrist -> hand tip, capsules r = 0.04 m) and
// the head path (pelvis -> spine -> chest -> neck -> head -> head top, r = 0.06 m: what has to
// go through the collar is the neck and the head).
// The shirt: six rings (closed ellipses of 16 segments, constant chains of the step moved every
// frame with set_chain_points), each oriented so that its limb passing along +normal gives
// writhe +1:
//   0 left armhole, 1 left cuff, 2 right armhole, 3 right cuff (the sleeves), 4 hem, 5 collar.
// shirt_shapes(frame) is the cloth's scripted motion, a function of the frame only: the sleeves
// are offered at the hands and pulled up the arms (frames 20-340), then the shirt's body is
// lifted in front of the face, over the head and lowered onto the neck (frames 300-700); every
// ring wobbles (semi-axes +-3 %, centre +-3 mm).
// Control (one TopologyStep): one LoopSequence (eq. (10)) per limb: left arm through rings 0,
// 1; right arm through 2, 3; head path through 4, 5. Guards: every limb-ring pair (18: the
// penetration bound and the distance guard) and the limb-limb pairs (3), on capsules padded by
// kStepPadding; far guard pairs skipped (far_distance 0.15 m); soft rows pulling the relaxed
// joints towards the rest pose; soft rows keeping each passed ring's limb near its centre;
// joint limits; every step certified on the forward kinematics (Paths::trial_points).
// docs/scenes.md ("shirt") has the numbers and why each choice.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <string>
#include <utility>
#include <vector>

#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/loops.hpp"
#include "topocoords/paths.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

namespace topocoords_examples {
namespace shirt {

using Step = topocoords::TopologyStep<double>;
using Vec3 = Eigen::Vector3d;
using VecX = Eigen::VectorXd;
using P3 = Eigen::Matrix3Xd;

constexpr double kPi = 3.14159265358979323846;
constexpr double kArmRadius = 0.04;
constexpr double kHeadRadius = 0.06;
/// The step guards fatter capsules than the ones measured (kArmRadius, kHeadRadius): the
/// distance guard only keeps a pair from closing in once inside its margin and pushes it apart
/// only once the capsules touch, so a ring that the cloth moves into a limb is pushed off by
/// the step kStepPadding before the measured capsules meet.
constexpr double kStepPadding = 0.015;
constexpr int kRingSegments = 16;
constexpr int kMaxFrames = 1200;
/// The cloth's script ends here (the shirt on the neck); a run goes on to this frame at least.
constexpr int kScriptEnd = 700;
/// Chains of a recorded frame (and of the step): limbs 0..2, rings 3..8.
constexpr std::size_t kLimbs = 3, kRings = 6;
inline const std::vector<std::string>& chain_names() {
  static const std::vector<std::string> n = {"left arm",      "right arm",  "head path",
                                             "left armhole",  "left cuff",  "right armhole",
                                             "right cuff",    "hem",        "collar"};
  return n;
}
/// Ring k's limb (0 left arm, 1 right arm, 2 head path).
inline std::size_t limb_of_ring(std::size_t k) { return k / 2; }
inline std::vector<double> radii() {
  return {kArmRadius, kArmRadius, kHeadRadius, 0, 0, 0, 0, 0, 0};
}

/// One ring: an ellipse of semi-axes a (along u) and b (along normal x u) about centre.
struct RingShape {
  Vec3 centre, normal, u;
  double a, b;
};

/// The closed polygon of a ring (kRingSegments + 1 points, the last == the first), oriented so
/// that a line along +normal through it has writhe +1.
inline P3 ring_points(const RingShape& r) {
  const Vec3 n = r.normal.normalized();
  const Vec3 u = (r.u - r.u.dot(n) * n).normalized(), v = n.cross(u);
  P3 P(3, kRingSegments + 1);
  for (int k = 0; k < kRingSegments; ++k) {
    const double t = 2 * kPi * k / kRingSegments;
    P.col(k) = r.centre + r.a * std::cos(t) * u + r.b * std::sin(t) * v;
  }
  P.col(kRingSegments) = P.col(0);
  P3 line(3, 2);
  line.col(0) = r.centre - 100 * n;
  line.col(1) = r.centre + 100 * n;
  if (topocoords::writhe(line, P) < 0) P = P.rowwise().reverse().eval();
  return P;
}

/// 0 before t0, 1 after t1, smooth (C1) in between.
inline double ease(double f, double t0, double t1) {
  const double s = std::clamp((f - t0) / (t1 - t0), 0.0, 1.0);
  return s * s * (3 - 2 * s);
}

/// The point at share s in [0, 1] of the arc length along the polyline through waypoints w.
inline Vec3 along(const std::vector<Vec3>& w, double s) {
  double total = 0;
  for (std::size_t i = 0; i + 1 < w.size(); ++i) total += (w[i + 1] - w[i]).norm();
  double left = std::clamp(s, 0.0, 1.0) * total;
  for (std::size_t i = 0; i + 1 < w.size(); ++i) {
    const double len = (w[i + 1] - w[i]).norm();
    if (left <= len && len > 0) return w[i] + (left / len) * (w[i + 1] - w[i]);
    left -= len;
  }
  return w.back();
}

/// The cloth's scripted motion: the six rings at frame f (see the header comment).
inline std::vector<RingShape> shirt_shapes(double f) {
  std::vector<RingShape> rings;
  // The sleeves: offered at the hands along the rest forearms (start), pulled up the arms to
  // their final place along the arm's reach (end): armhole 0.24 m, cuff 0.47 m from the shoulder.
  const double s = ease(f, 20, 340);
  for (int side = 0; side < 2; ++side) {
    const double m = side == 0 ? 1.0 : -1.0;
    const Vec3 shoulder(0, m * 0.19, 1.47);
    const Vec3 d_end = Vec3(0.95, m * 0.28, 0.12).normalized();
    const Vec3 hand_rest(0.43, m * 0.20, 1.41);
    const Vec3 d_start = Vec3(0.86, m * -0.05, 0.50).normalized();
    const Vec3 d = ((1 - s) * d_start + s * d_end).normalized();
    const Vec3 armhole_start = hand_rest + 0.08 * d_start, armhole_end = shoulder + 0.24 * d_end;
    const Vec3 armhole = (1 - s) * armhole_start + s * armhole_end;
    const Vec3 cuff = armhole + 0.23 * d;
    const double phase = side * 1.3;
    const double wob = 1 + 0.03 * std::sin(2 * kPi * f / 80 + phase);
    const Vec3 shake(0, 0, 0.003 * std::sin(2 * kPi * f / 110 + phase));
    rings.push_back({armhole + shake, d, Vec3::UnitZ(), 0.11 * wob, 0.10 / wob});
    rings.push_back({cuff + shake, d, Vec3::UnitZ(), 0.10 / wob, 0.095 * wob});
  }
  // The shirt's body, upright (hem below the collar, both horizontal): hanging in front of the
  // belly, lifted in front of the face, over the head, lowered onto the neck.
  const double b = ease(f, 300, kScriptEnd);
  const std::vector<Vec3> hem_way = {{0.50, 0, 0.85}, {0.45, 0, 1.55}, {0.20, 0, 2.00}, {0.0, 0, 2.00},
                                     {0.0, 0, 1.57}};
  const std::vector<Vec3> collar_way = {{0.50, 0, 1.10}, {0.45, 0, 1.80}, {0.20, 0, 2.22}, {0.0, 0, 2.22},
                                        {0.0, 0, 1.63}};
  const double wob = 1 + 0.03 * std::sin(2 * kPi * f / 90 + 2.1);
  const Vec3 shake(0.003 * std::sin(2 * kPi * f / 70), 0, 0);
  rings.push_back({along(hem_way, b) + shake, Vec3::UnitZ(), Vec3::UnitY(), 0.15 * wob, 0.14 / wob});
  rings.push_back({along(collar_way, b) + shake, Vec3::UnitZ(), Vec3::UnitY(), 0.12 / wob, 0.11 * wob});
  return rings;
}

inline std::vector<P3> shirt_rings(double f) {
  std::vector<P3> P;
  for (const RingShape& r : shirt_shapes(f)) P.push_back(ring_points(r));
  return P;
}

/// The character, the shirt and the step (not copyable: the paths and the sequences refer to
/// the tree and the step).
struct Scene {
  topocoords::KinematicTree<double> tree = topocoords::make_humanoid<double>();
  topocoords::Paths<double> paths{tree.num_coordinates()};
  std::vector<int> path;   // 3 limbs, then 6 ring objects
  std::vector<int> chain;  // the step's chain of path k
  Step step{tree.num_coordinates()};
  std::vector<topocoords::LoopSequence<Step>> seq;  // left arm, right arm, head path
  VecX q, q_rest;
  /// The relaxed joints (clavicles, shoulder twists, wrists, neck, head): soft rows pulling them
  /// back towards the rest pose, 5 % of the gap a frame.
  std::vector<int> relaxed;
  int posture_task = -1;
  Eigen::MatrixXd posture_K;
  VecX posture_r;
  /// A passed ring keeps its limb near its centre: two soft rows per ring (the in-plane offset
  /// of the limb's crossing point from the ring's centre, 10 % of it a frame); zero rows for a
  /// ring not passed yet (the sequences' writhe tasks do that part).
  int centre_task = -1;
  Eigen::MatrixXd centre_K;
  VecX centre_r;
  std::vector<RingShape> shapes;
  long frame = 0;
  std::vector<P3> rings;
  int not_solved = 0, starts_in_contact = 0, shortened = 0, backtracks = 0;

  Scene(const Scene&) = delete;
  Scene& operator=(const Scene&) = delete;

  int coordinate(const char* link, int k) const {
    return tree.joint(tree.find_link(link)).first_coordinate + k;
  }

  Scene() {
    const int m = paths.add_model(tree, 0);
    const auto link = [this](const char* name) { return tree.find_link(name); };
    path = {paths.add_path(m, topocoords::point_path(tree, link("l_shoulder"), link("l_hand_tip"))),
            paths.add_path(m, topocoords::point_path(tree, link("r_shoulder"), link("r_hand_tip"))),
            paths.add_path(m, topocoords::point_path(tree, link("pelvis"), link("head_top")))};
    shapes = shirt_shapes(0);
    rings = shirt_rings(0);
    for (const P3& r : rings) path.push_back(paths.add_object(r));
    for (int p : path) chain.push_back(paths.add_chain_to(step, p));
    const std::vector<double> r = radii();
    for (std::size_t c = 0; c < kLimbs; ++c) step.set_chain_radius(chain[c], r[c] + kStepPadding);
    const Eigen::Index nq = tree.num_coordinates();
    step.set_joint_limits(tree.lower_limits(), tree.upper_limits());
    VecX lo = VecX::Constant(nq, -1e9), hi = VecX::Constant(nq, 1e9);
    // spine and chest stand still (neck and head move), and so do the legs
    for (Eigen::Index i = 0; i < coordinate("neck", 0); ++i) lo(i) = hi(i) = 0;
    for (Eigen::Index i = coordinate("neck", 0); i < coordinate("l_clavicle", 0); ++i) {
      lo(i) = -0.01;
      hi(i) = 0.01;
    }
    for (Eigen::Index i = coordinate("l_hip", 0); i < nq; ++i) lo(i) = hi(i) = 0;
    step.set_step_limits(lo, hi);
    step.settings().max_step = 0.03;
    step.settings().far_distance = 0.15;  // far guard pairs (an arm and the other sleeve) skipped
    // Guards: every limb against every ring (the penetration bound and the distance guard),
    // and the limbs against each other.
    for (std::size_t l = 0; l < kLimbs; ++l)
      for (std::size_t k = 0; k < kRings; ++k) step.add_guard_pair(chain[l], chain[kLimbs + k]);
    step.add_guard_pair(chain[0], chain[1]);
    step.add_guard_pair(chain[0], chain[2]);
    step.add_guard_pair(chain[1], chain[2]);
    topocoords::LoopSequenceSettings<double> arm;
    arm.final_target = 0.95;
    arm.threshold = 0.93;
    arm.rate = 0.01;
    arm.weight = 10;
    arm.hold_weight = 0.2;
    topocoords::LoopSequenceSettings<double> head = arm;
    head.final_target = 0.93;
    head.threshold = 0.90;
    head.weight = 2;
    seq.reserve(kLimbs);
    for (std::size_t l = 0; l < kLimbs; ++l)
      seq.emplace_back(step, chain[l], std::vector<int>{chain[kLimbs + 2 * l], chain[kLimbs + 2 * l + 1]},
                       l < 2 ? arm : head);
    q = VecX::Zero(nq);
    for (const char* side : {"l_", "r_"}) {
      const std::string sd(side);
      q(coordinate((sd + "shoulder").c_str(), 0)) = -1.4;  // arms down
      q(coordinate((sd + "shoulder").c_str(), 2)) = -0.2;  // a little forward
      q(coordinate((sd + "elbow").c_str(), 0)) = 1.9;      // forearms forward and up
    }
    q_rest = q;
    for (const char* side : {"l_", "r_"}) {
      const std::string sd(side);
      for (int k = 0; k < 2; ++k) relaxed.push_back(coordinate((sd + "clavicle").c_str(), k));
      relaxed.push_back(coordinate((sd + "shoulder").c_str(), 1));
      for (int k = 0; k < 2; ++k) relaxed.push_back(coordinate((sd + "wrist").c_str(), k));
    }
    for (int k = 0; k < 3; ++k) relaxed.push_back(coordinate("neck", k));
    for (int k = 0; k < 3; ++k) relaxed.push_back(coordinate("head", k));
    const auto rows = static_cast<Eigen::Index>(relaxed.size());
    posture_task = step.add_kinematic_rows(rows, topocoords::KinematicMode::Soft, 1.0);
    posture_K = Eigen::MatrixXd::Zero(rows, nq);
    posture_r = VecX::Zero(rows);
    for (Eigen::Index i = 0; i < rows; ++i) posture_K(i, relaxed[static_cast<std::size_t>(i)]) = 1;
    centre_task = step.add_kinematic_rows(2 * static_cast<Eigen::Index>(kRings), topocoords::KinematicMode::Soft, 50.0);
    centre_K = Eigen::MatrixXd::Zero(2 * static_cast<Eigen::Index>(kRings), nq);
    centre_r = VecX::Zero(2 * static_cast<Eigen::Index>(kRings));
    paths.update(q);
  }

  bool done() const {
    for (const auto& s : seq)
      if (!s.done()) return false;
    return true;
  }
  std::size_t passed() const {
    std::size_t n = 0;
    for (const auto& s : seq) n += s.passed();
    return n;
  }

  /// This frame's chains (the limbs at q, the rings at `frame`), as recorded.
  std::vector<P3> points() const {
    std::vector<P3> P;
    for (std::size_t l = 0; l < kLimbs; ++l) P.push_back(paths.points(path[l]));
    for (const P3& r : rings) P.push_back(r);
    return P;
  }

  /// One frame: the rings at this frame, the limbs at q, the sequences' targets, one certified
  /// step, the sequences' switches, q += dq, frame + 1. Returns the number of switches.
  int advance() {
    shapes = shirt_shapes(static_cast<double>(frame));
    rings = shirt_rings(static_cast<double>(frame));
    for (std::size_t k = 0; k < kRings; ++k) paths.set_object_points(path[kLimbs + k], rings[k]);
    paths.update(q);
    paths.set_chains(step);
    centre_rows();
    for (std::size_t i = 0; i < relaxed.size(); ++i)
      posture_r(static_cast<Eigen::Index>(i)) = 0.05 * (q_rest(relaxed[i]) - q(relaxed[i]));
    step.set_kinematic_rows(posture_task, posture_K, posture_r);
    for (auto& s : seq) s.prepare();
    const VecX& dq = step.solve(q, [this](const VecX& qt, std::vector<P3>& pts) { paths.trial_points(qt, pts); });
    const auto& rep = step.report();
    if (rep.status != topocoords::StepStatus::Solved) ++not_solved;
    if (rep.status == topocoords::StepStatus::StartsInContact) ++starts_in_contact;
    if (rep.step_scale < 1) ++shortened;
    backtracks += rep.backtracks;
    int switched = 0;
    for (auto& s : seq) switched += s.update(frame) ? 1 : 0;
    q += dq;
    ++frame;
    return switched;
  }

  /// The centring rows of this frame (centre_task): for every passed ring whose plane the limb
  /// crosses, the limb's crossing point x (on segment i, x = (1 - t) P_i + t P_i+1) is pulled
  /// towards the ring's centre c in the ring's plane: u' J_x dq = 0.1 u' (c - x), likewise v.
  void centre_rows() {
    centre_K.setZero();
    centre_r.setZero();
    for (std::size_t k = 0; k < kRings; ++k) {
      const std::size_t l = limb_of_ring(k);
      if (seq[l].passed() <= k % 2) continue;
      const RingShape& r = shapes[k];
      const Vec3 n = r.normal.normalized();
      const Vec3 u = (r.u - r.u.dot(n) * n).normalized(), v = n.cross(u);
      const P3& P = paths.points(path[l]);
      const Eigen::MatrixXd& J = paths.jacobian(path[l]);
      const std::vector<int>& cols = paths.columns(path[l]);
      for (Eigen::Index i = 0; i + 1 < P.cols(); ++i) {
        const double h0 = n.dot(P.col(i) - r.centre), h1 = n.dot(P.col(i + 1) - r.centre);
        if (!(h0 <= 0 && h1 > 0)) continue;
        const double t = h0 / (h0 - h1);
        const Vec3 x = (1 - t) * P.col(i) + t * P.col(i + 1);
        const Eigen::MatrixXd Jx = (1 - t) * J.middleRows(3 * i, 3) + t * J.middleRows(3 * (i + 1), 3);
        const auto row = static_cast<Eigen::Index>(2 * k);
        for (std::size_t j = 0; j < cols.size(); ++j) {
          centre_K(row, cols[j]) = u.dot(Jx.col(static_cast<Eigen::Index>(j)));
          centre_K(row + 1, cols[j]) = v.dot(Jx.col(static_cast<Eigen::Index>(j)));
        }
        centre_r(row) = 0.1 * u.dot(r.centre - x);
        centre_r(row + 1) = 0.1 * v.dot(r.centre - x);
        break;
      }
    }
    step.set_kinematic_rows(centre_task, centre_K, centre_r);
  }

  /// The limbs at q and the rings at `frame` (after advance(): the next frame's input).
  std::vector<P3> current_points() {
    rings = shirt_rings(static_cast<double>(frame));
    paths.update(q);
    return points();
  }
};

}  // namespace shirt
}  // namespace topocoords_examples
