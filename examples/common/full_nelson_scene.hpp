// examples/common/full_nelson_scene.hpp — the scene of the `full_nelson` example (Fig. 12, 13b of
// Ho & Komura 2009), shared with bench_step's Full Nelson row (never part of the library).
//
//   FullNelsonPartner partner;                 // the defender: the shipped CMU clip
//   if (!partner.load(path)) ...               // examples/data/cmu_002_05_excerpt.bvh
//   FullNelsonBody body(partner.chains(0));    // the attacker (the humanoid) and both
//                                              // characters' paths: chain k = path k
//   FullNelsonStep s(body);                    // a step on them: radii, limits, trust region
//   partner.chains(f) -> body.set_partner(...) -> s.load(q)   // every frame
//
// The defender moves by captured motion only: its paths are objects of the attacker's Paths
// (constant chains of the step) whose points come from the clip's forward kinematics every
// frame, scaled to 0.85 of the capture (head top 1.64 m at frame 0) and placed 0.32 m in front of
// the attacker (its pelvis at x = 0.32 m at frame 0), both facing +x. Paths (chain index):
//   0 attacker left arm    l_shoulder -> l_hand_tip (3 segments, capsule 0.04 m)
//   1 attacker right arm   r_shoulder -> r_hand_tip
//   2 attacker torso       pelvis -> head_top (5 segments, 0.09 m)
//   3 defender head-left   head top -> head -> neck -> left clavicle -> upper arm -> forearm ->
//                          hand -> hand end (7 segments, 0.04 m)
//   4 defender head-right  the same on the right
//   5 defender torso       hip -> waist -> spine 1 -> spine 2 -> neck -> head -> head top (0.09 m)
// The attacker's arms move (clavicle, shoulder, elbow, wrist: 16 coordinates); its trunk and
// legs are frozen by step limits.
#pragma once

#include <algorithm>
#include <cmath>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/bvh.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/paths.hpp"
#include "topocoords/step.hpp"

namespace topocoords_examples {

constexpr double kNelsonArmRadius = 0.04;
constexpr double kNelsonTorsoRadius = 0.09;

/// The defender: the clip, its three paths' points per frame.
struct FullNelsonPartner {
  BvhClip clip;
  std::vector<std::vector<int>> path_joints;  // head-left, head-right, torso: joint indices
  Eigen::Vector3d shift = Eigen::Vector3d::Zero();
  static constexpr double kScale = 0.85;

  /// Reads and places the clip; false (with `error`) if it cannot be read or lacks a joint.
  bool load(const std::string& path, std::string& error) {
    BvhParseResult r = bvh_read_file(path);
    if (!r.ok) {
      error = path + ": " + r.error;
      return false;
    }
    clip = std::move(r.clip);
    bvh_scale(clip, 0.01 * kScale);  // centimetres to metres, and the defender a little smaller
    const std::vector<std::vector<const char*>> names = {
        {"CC_Base_Head_end", "CC_Base_Head", "CC_Base_NeckTwist01", "CC_Base_L_Clavicle", "CC_Base_L_Upperarm",
         "CC_Base_L_Forearm", "CC_Base_L_Hand", "CC_Base_L_Hand_end"},
        {"CC_Base_Head_end", "CC_Base_Head", "CC_Base_NeckTwist01", "CC_Base_R_Clavicle", "CC_Base_R_Upperarm",
         "CC_Base_R_Forearm", "CC_Base_R_Hand", "CC_Base_R_Hand_end"},
        {"CC_Base_Hip", "CC_Base_Waist", "CC_Base_Spine01", "CC_Base_Spine02", "CC_Base_NeckTwist01", "CC_Base_Head",
         "CC_Base_Head_end"}};
    path_joints.clear();
    for (const auto& list : names) {
      std::vector<int> joints;
      for (const char* n : list) {
        const int j = bvh_find_joint(clip, n);
        if (j < 0) {
          error = path + ": no joint " + n;
          return false;
        }
        joints.push_back(j);
      }
      path_joints.push_back(joints);
    }
    const Eigen::Matrix3Xd P = bvh_to_z_up(bvh_joint_positions(clip, 0));
    const int hip = path_joints[2][0];
    shift = Eigen::Vector3d(0.32 - P(0, hip), -P(1, hip), 0.0);
    return true;
  }
  Eigen::Index frames() const { return clip.num_frames(); }
  /// The defender's three paths at time t in clip frames (clamped to the clip), linear between
  /// two frames (as the swept contact check assumes the points move).
  std::vector<Eigen::Matrix3Xd> chains_at(double t) const {
    const double last = static_cast<double>(clip.num_frames() - 1);
    t = std::max(0.0, std::min(t, last));
    const auto f0 = static_cast<Eigen::Index>(std::floor(t));
    const double u = t - static_cast<double>(f0);
    std::vector<Eigen::Matrix3Xd> a = chains(f0);
    if (u == 0.0) return a;
    const std::vector<Eigen::Matrix3Xd> b = chains(f0 + 1);
    for (std::size_t k = 0; k < a.size(); ++k) a[k] = (1 - u) * a[k] + u * b[k];
    return a;
  }
  /// The defender's three paths at clip frame f (clamped to the clip).
  std::vector<Eigen::Matrix3Xd> chains(Eigen::Index f) const {
    f = std::max<Eigen::Index>(0, std::min(f, clip.num_frames() - 1));
    const Eigen::Matrix3Xd P = bvh_to_z_up(bvh_joint_positions(clip, f));
    std::vector<Eigen::Matrix3Xd> out;
    for (const auto& joints : path_joints) {
      Eigen::Matrix3Xd C(3, static_cast<Eigen::Index>(joints.size()));
      for (std::size_t k = 0; k < joints.size(); ++k) C.col(static_cast<Eigen::Index>(k)) = P.col(joints[k]) + shift;
      out.push_back(C);
    }
    return out;
  }
};

/// The attacker (the library's humanoid, 42 coordinates, pelvis fixed) and both characters'
/// paths in one Paths: three tree paths, three objects for the defender.
struct FullNelsonBody {
  topocoords::KinematicTree<double> tree = topocoords::make_humanoid<double>();
  topocoords::Paths<double> paths{tree.num_coordinates()};
  std::vector<int> path;  // chain order above
  std::vector<std::string> names = {"attacker left arm", "attacker right arm", "attacker torso",
                                    "defender head-left hand", "defender head-right hand", "defender torso"};

  explicit FullNelsonBody(const std::vector<Eigen::Matrix3Xd>& partner) {
    const int m = paths.add_model(tree, 0);
    const auto link = [this](const char* name) { return tree.find_link(name); };
    path = {paths.add_path(m, topocoords::point_path(tree, link("l_shoulder"), link("l_hand_tip"))),
            paths.add_path(m, topocoords::point_path(tree, link("r_shoulder"), link("r_hand_tip"))),
            paths.add_path(m, topocoords::point_path(tree, link("pelvis"), link("head_top")))};
    for (const Eigen::Matrix3Xd& P : partner) path.push_back(paths.add_object(P));
  }
  Eigen::Index nq() const { return tree.num_coordinates(); }
  int coordinate(const char* link, int k) const { return tree.joint(tree.find_link(link)).first_coordinate + k; }
  /// The defender's points of this frame.
  void set_partner(const std::vector<Eigen::Matrix3Xd>& partner) {
    for (std::size_t k = 0; k < partner.size(); ++k) paths.set_object_points(path[3 + k], partner[k]);
  }
  /// Every path's points at q (the defender's as last set).
  std::vector<Eigen::Matrix3Xd> points(const Eigen::VectorXd& q) {
    paths.update(q);
    std::vector<Eigen::Matrix3Xd> P;
    for (int p : path) P.push_back(paths.points(p));
    return P;
  }
  /// Standing behind the defender, arms down and a little forward, elbows bent.
  Eigen::VectorXd rest_pose() const {
    Eigen::VectorXd q = Eigen::VectorXd::Zero(nq());
    for (const char* side : {"l_", "r_"}) {
      const std::string s(side);
      q(coordinate((s + "shoulder").c_str(), 0)) = -1.3;
      q(coordinate((s + "shoulder").c_str(), 2)) = -0.2;
      q(coordinate((s + "elbow").c_str(), 0)) = 0.3;
    }
    return q;
  }
};

/// Chain pairs that can touch: the attacker's arms with each other, with its torso and with
/// every defender path; the attacker's torso with the defender's torso.
inline std::vector<std::pair<std::size_t, std::size_t>> full_nelson_pairs() {
  return {{0, 1}, {0, 2}, {1, 2}, {0, 3}, {0, 4}, {0, 5}, {1, 3}, {1, 4}, {1, 5}, {2, 5}};
}
inline std::vector<double> full_nelson_radii() {
  return {kNelsonArmRadius, kNelsonArmRadius, kNelsonTorsoRadius, kNelsonArmRadius, kNelsonArmRadius, kNelsonTorsoRadius};
}

/// A step on the scene: chain k = path k, radii, joint limits, the attacker's trunk and legs
/// frozen, trust region 0.05 rad. No task yet (every pair a task names is guarded by default).
struct FullNelsonStep {
  topocoords::TopologyStep<double> step;
  FullNelsonBody* body;
  std::vector<int> chain;

  explicit FullNelsonStep(FullNelsonBody& b) : step(b.nq()), body(&b) {
    for (int p : b.path) chain.push_back(b.paths.add_chain_to(step, p));
    const std::vector<double> radii = full_nelson_radii();
    for (std::size_t c = 0; c < chain.size(); ++c) step.set_chain_radius(chain[c], radii[c]);
    step.set_joint_limits(b.tree.lower_limits(), b.tree.upper_limits());
    Eigen::VectorXd lo = Eigen::VectorXd::Constant(b.nq(), -1e9), hi = Eigen::VectorXd::Constant(b.nq(), 1e9);
    for (Eigen::Index i = 0; i < b.coordinate("l_clavicle", 0); ++i) lo(i) = hi(i) = 0;
    for (Eigen::Index i = b.coordinate("l_hip", 0); i < b.nq(); ++i) lo(i) = hi(i) = 0;
    step.set_step_limits(lo, hi);
    step.settings().max_step = 0.05;
  }
  void load(const Eigen::VectorXd& q) {
    body->paths.update(q);
    body->paths.set_chains(step);
  }
  void trial_points(const Eigen::VectorXd& q, std::vector<Eigen::Matrix3Xd>& points) {
    body->paths.trial_points(q, points);
  }
};

}  // namespace topocoords_examples
