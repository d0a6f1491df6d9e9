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
//
// The example's authoring and topology-space motion, shared with planner_baseline (which runs
// them against a defender frozen at one pose): the defender is a NelsonPartnerAt (clip time ->
// its three paths), the captured clip or a constant.
//   full_nelson_keyframes(body, partner_at)        // rest + the five holds (make_keyframe)
//   full_nelson_topology(body, partner_at, keys)   // rest -> K1 .. K5 (Motion, per-frame segment)
#pragma once

#include <algorithm>
#include <cmath>
#include <cstddef>
#include <functional>
#include <string>
#include <utility>
#include <vector>

#include <Eigen/Core>

#include "common/bvh.hpp"
#include "common/motion.hpp"
#include "topocoords/coordinates.hpp"
#include "topocoords/interpolate.hpp"
#include "topocoords/keyframe.hpp"
#include "topocoords/kinematics.hpp"
#include "topocoords/kinematics/models.hpp"
#include "topocoords/paths.hpp"
#include "topocoords/step.hpp"
#include "topocoords/writhe.hpp"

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
        {"CC_Base_Head_end", "CC_Base_Head", "CC_Base_NeckTwist01", "CC_Base_L_Clavicle",
         "CC_Base_L_Upperarm", "CC_Base_L_Forearm", "CC_Base_L_Hand", "CC_Base_L_Hand_end"},
        {"CC_Base_Head_end", "CC_Base_Head", "CC_Base_NeckTwist01", "CC_Base_R_Clavicle",
         "CC_Base_R_Upperarm", "CC_Base_R_Forearm", "CC_Base_R_Hand", "CC_Base_R_Hand_end"},
        {"CC_Base_Hip", "CC_Base_Waist", "CC_Base_Spine01", "CC_Base_Spine02",
         "CC_Base_NeckTwist01", "CC_Base_Head", "CC_Base_Head_end"}};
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
      for (std::size_t k = 0; k < joints.size(); ++k)
        C.col(static_cast<Eigen::Index>(k)) = P.col(joints[k]) + shift;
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
  std::vector<std::string> names = {"attacker left arm",        "attacker right arm",
                                    "attacker torso",           "defender head-left hand",
                                    "defender head-right hand", "defender torso"};

  explicit FullNelsonBody(const std::vector<Eigen::Matrix3Xd>& partner) {
    const int m = paths.add_model(tree, 0);
    const auto link = [this](const char* name) { return tree.find_link(name); };
    path = {paths.add_path(m, topocoords::point_path(tree, link("l_shoulder"), link("l_hand_tip"))),
            paths.add_path(m, topocoords::point_path(tree, link("r_shoulder"), link("r_hand_tip"))),
            paths.add_path(m, topocoords::point_path(tree, link("pelvis"), link("head_top")))};
    for (const Eigen::Matrix3Xd& P : partner) path.push_back(paths.add_object(P));
  }
  Eigen::Index nq() const { return tree.num_coordinates(); }
  int coordinate(const char* link, int k) const {
    return tree.joint(tree.find_link(link)).first_coordinate + k;
  }
  /// The defender's points of this frame.
  void set_partner(const std::vector<Eigen::Matrix3Xd>& partner) {
    for (std::size_t k = 0; k < partner.size(); ++k)
      paths.set_object_points(path[3 + k], partner[k]);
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
  return {kNelsonArmRadius, kNelsonArmRadius, kNelsonTorsoRadius,
          kNelsonArmRadius, kNelsonArmRadius, kNelsonTorsoRadius};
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
    Eigen::VectorXd lo = Eigen::VectorXd::Constant(b.nq(), -1e9),
                    hi = Eigen::VectorXd::Constant(b.nq(), 1e9);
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

/// The tracked pairs: attacker arm (0 left, 1 right) with defender path (3 head-left hand,
/// 4 head-right hand, 5 torso).
inline std::vector<std::pair<std::size_t, std::size_t>> full_nelson_tracked() {
  return {{0, 3}, {0, 4}, {1, 3}, {1, 4}, {0, 5}, {1, 5}};
}
constexpr int kNelsonSegmentFrames = 35;  // clip frames between keyframes
/// Steps per clip frame (the defender linear in between): the synthesis runs at 120 Hz against
/// the 30 Hz capture, so that a punch moves the defender's hand a few cm per step, not 15.
constexpr int kNelsonSubsteps = 4;
/// The guard's margin (authoring and motion): the defender's limbs move up to 7 cm a clip
/// frame; 4 cm of room, recovered whenever it moves in (GuardSettings::recover = 1), and the
/// defender's points taken one clip frame ahead when the step is solved, keep every pair apart.
constexpr double kNelsonMargin = 0.04;
constexpr double kNelsonLookahead = 1.0;  // clip frames

/// One authored keyframe: its name and its writhe targets (index into full_nelson_tracked(), w).
struct NelsonHold {
  const char* name;
  std::vector<std::pair<std::size_t, double>> targets;
};

/// K1: the left arm hooks the defender's left arm (a half nelson); K2: both arms (the full
/// hold); K3: the left arm lets go almost entirely, the right keeps its hook; K4: both hook
/// deeper; K5: the right lets go (the defender's right arm is punching away), the left holds.
inline std::vector<NelsonHold> full_nelson_holds() {
  return {
      {"left hook (half nelson)", {{0, 0.40}}},
      {"both hooks (full hold)", {{0, 0.40}, {3, -0.40}}},
      {"left lets go, right holds", {{0, 0.10}, {3, -0.40}}},
      {"both hook deeper", {{0, 0.50}, {3, -0.50}}},
      {"the right lets go, the left holds", {{0, 0.40}}},
  };
}

/// The defender at a clip time (in clip frames): its three paths (the captured clip:
/// FullNelsonPartner::chains_at; frozen: a constant).
using NelsonPartnerAt = std::function<std::vector<Eigen::Matrix3Xd>(double)>;

/// The tracked pairs' topology coordinates on the chains P.
inline std::vector<topocoords::TopologyCoordinates<double>> full_nelson_tracked_coords(
    const std::vector<Eigen::Matrix3Xd>& P) {
  std::vector<topocoords::TopologyCoordinates<double>> c;
  for (const auto& p : full_nelson_tracked())
    c.push_back(
        topocoords::topology_coordinates(topocoords::writhe_matrix(P[p.first], P[p.second])));
  return c;
}

/// The keyframes: q[0] the rest pose, q[k] hold k (k = 1 .. holds.size()) authored against the
/// defender at partner_at(35 k), from the rest pose, by make_keyframe with writhe targets of the
/// tracked pairs (writhe tasks, weight 10 on the targeted ones, 0 on the others, which stay
/// guarded), guards on every other pair that can touch (margin 0.04 m), a soft pull to the rest
/// pose (0.005), joint limits, trust region 0.05 rad, certified on the forward kinematics.
struct NelsonKeys {
  std::vector<Eigen::VectorXd> q;
  std::vector<topocoords::KeyframeResult<double>> authored;
  int reached = 0;
};

inline NelsonKeys full_nelson_keyframes(
    FullNelsonBody& body, const NelsonPartnerAt& partner_at,
    const std::vector<NelsonHold>& holds = full_nelson_holds()) {
  using VecX = Eigen::VectorXd;
  const auto tracked = full_nelson_tracked();
  const VecX q_rest = body.rest_pose();
  FullNelsonStep author(body);
  std::vector<int> writhe_task;
  for (const auto& p : tracked) {
    const int t = author.step.add_writhe_tracking({{author.chain[p.first], author.chain[p.second]}},
                                                  {1.0}, 0.0);
    author.step.set_writhe_target(t, 0.0);
    writhe_task.push_back(t);
  }
  for (const auto& p : full_nelson_pairs())
    if (std::find(tracked.begin(), tracked.end(), p) == tracked.end())
      author.step.add_guard_pair(author.chain[p.first], author.chain[p.second]);
  author.step.settings().guard.margin = kNelsonMargin;
  const int rest_task =
      author.step.add_kinematic_rows(body.nq(), topocoords::KinematicMode::Soft, 0.005);
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(body.nq(), body.nq());
  auto load = [&](const VecX& q) {
    author.load(q);
    author.step.set_kinematic_rows(rest_task, I, q_rest - q);
  };
  auto points_at = [&](const VecX& q, std::vector<Eigen::Matrix3Xd>& points) {
    author.trial_points(q, points);
  };
  NelsonKeys keys;
  keys.q.push_back(q_rest);
  for (std::size_t k = 0; k < holds.size(); ++k) {
    body.set_partner(partner_at(static_cast<double>((k + 1) * kNelsonSegmentFrames)));
    for (int t : writhe_task) author.step.set_weight(t, 0.0);
    std::vector<topocoords::KeyframeTarget<double>> t;
    for (const auto& target : holds[k].targets) {
      author.step.set_weight(writhe_task[target.first], 10.0);
      t.push_back(
          topocoords::KeyframeTarget<double>::writhe(writhe_task[target.first], target.second));
    }
    keys.authored.push_back(topocoords::make_keyframe(
        author.step, t, q_rest, load, topocoords::KeyframeAuthoringOptions<double>(),
        [](int, const VecX&) {}, points_at));
    if (keys.authored.back().status == topocoords::KeyframeStatus::Reached) ++keys.reached;
    keys.q.push_back(keys.authored.back().q);
  }
  return keys;
}

/// The topology-space motion: frame 0 = keys[0] against partner_at(0), then one frame per step
/// (the attacker after it, the defender at its clip time).
struct NelsonTopology {
  Motion motion;
  std::vector<double> clip_time;  // of each recorded frame, in clip frames
  std::vector<int> segment;  // per frame f: the segment of the motion from f - 1 to f (frame 0: 0)
  std::vector<Eigen::VectorXd> last_stepped;
  std::vector<topocoords::SegmentResult<double>> segments;
  int not_solved = 0, backtracks = 0;
};

/// rest -> K1 .. K5, 140 steps a segment, 4 per clip frame (keyframe k against partner_at(35 k));
/// before each step the defender's points are set one clip frame ahead (where it is about to
/// be); the six tracked pairs' writhes go linearly from keyframe k - 1's to keyframe k's (writhe
/// tasks, weight 10: the hold is the twist, where along the arms it sits is free, so an arm can
/// slide away from a limb the defender moves into it), a soft pull to the segment's keyframe
/// pose (weight 10 t^2), every other pair guarded (margin 0.04 m, GuardSettings::recover = 1).
inline NelsonTopology full_nelson_topology(FullNelsonBody& body, const NelsonPartnerAt& partner_at,
                                           const std::vector<Eigen::VectorXd>& keys) {
  using VecX = Eigen::VectorXd;
  const auto tracked = full_nelson_tracked();
  FullNelsonStep s(body);
  s.step.settings().guard.margin = kNelsonMargin;
  s.step.settings().guard.recover = 1.0;  // the defender moves in on its own: step back out
  std::vector<int> tasks;
  for (const auto& p : tracked) {
    tasks.push_back(
        s.step.add_writhe_tracking({{s.chain[p.first], s.chain[p.second]}}, {1.0}, 10.0));
  }
  for (const auto& p : full_nelson_pairs())
    if (std::find(tracked.begin(), tracked.end(), p) == tracked.end())
      s.step.add_guard_pair(s.chain[p.first], s.chain[p.second]);
  const int pose = s.step.add_kinematic_rows(body.nq(), topocoords::KinematicMode::Soft, 0.0);
  const Eigen::MatrixXd I = Eigen::MatrixXd::Identity(body.nq(), body.nq());
  std::vector<std::vector<double>> w_key;
  for (std::size_t k = 0; k < keys.size(); ++k) {
    body.set_partner(partner_at(static_cast<double>(k * kNelsonSegmentFrames)));
    std::vector<double> w;
    for (const auto& c : full_nelson_tracked_coords(body.points(keys[k]))) w.push_back(c.writhe);
    w_key.push_back(w);
  }
  auto points_at = [&](const VecX& q, std::vector<Eigen::Matrix3Xd>& points) {
    s.trial_points(q, points);
  };
  NelsonTopology run;
  long step = 0;
  body.set_partner(partner_at(0.0));
  run.motion.add_frame(body.points(keys[0]));
  run.clip_time.push_back(0);
  run.segment.push_back(0);
  VecX q = keys[0];
  const int n = kNelsonSegmentFrames * kNelsonSubsteps;
  for (std::size_t k = 1; k < keys.size(); ++k) {
    topocoords::SegmentResult<double> seg;
    seg.ok = true;
    for (int f = 1; f <= n; ++f) {
      ++step;
      const double t = static_cast<double>(f) / n,
                   clip = static_cast<double>(step) / kNelsonSubsteps;
      body.set_partner(partner_at(clip + kNelsonLookahead));  // where the defender will be
      s.load(q);
      for (std::size_t p = 0; p < tasks.size(); ++p)
        s.step.set_writhe_target(tasks[p], (1 - t) * w_key[k - 1][p] + t * w_key[k][p]);
      s.step.set_weight(pose, 10.0 * t * t);
      s.step.set_kinematic_rows(pose, I, keys[k] - q);
      q += s.step.solve(q, points_at);
      const auto& r = s.step.report();
      if (r.status != topocoords::StepStatus::Solved) ++run.not_solved, ++seg.failed_steps;
      run.backtracks += r.backtracks;
      ++seg.frames;
      body.set_partner(partner_at(clip));
      run.motion.add_frame(body.points(q));
      run.clip_time.push_back(clip);
      run.segment.push_back(static_cast<int>(k - 1));
    }
    seg.max_pose_gap = (keys[k] - q).cwiseAbs().maxCoeff();
    run.last_stepped.push_back(q);
    seg.q = q;
    run.segments.push_back(seg);
  }
  return run;
}

}  // namespace topocoords_examples
